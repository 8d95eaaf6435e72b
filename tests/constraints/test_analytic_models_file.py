"""The analytic models' JSON file (the `analytic` stage's output, GOMP-FIT's input) and the
analytic constraints' value-only path, their constructors and the per-mass lookup.

The expected messages are written out: a user with a broken file is told the file, the field
(with its index) and what is wrong, and a file that passes is read exactly as written.
"""

from __future__ import annotations

import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from gompst.constraints.analytic import (
    AnalyticModels,
    MultimodalConstraint,
    UnimodalConstraint,
    load_analytic_models,
    save_analytic_models,
)
from gompst.constraints.multimodal_model import MultimodalFit
from gompst.robot.specific_force import specific_force


def _entry(mass: float = 1.5, **override) -> dict:
    entry = {
        "mass_kg": mass,
        "a_fail_unimodal_m_s2": 40.0,
        "poly_coeffs_increasing_rad": [30.0, -2.0, 0.5, 0.0, 0.01],
        "theta_max_rad": 2.0,
    }
    entry.update(override)
    return entry


def _write(tmp_path, content) -> str:
    path = tmp_path / "analytic.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return str(path)


def test_a_valid_file_is_read_as_written(tmp_path):
    source = {"vacuum": "measured", "vacuum_kpa": 61.2}
    path = _write(
        tmp_path, {"source": source, "masses": [_entry(1.3), _entry(2.2, a_fail_unimodal_m_s2=3)]}
    )
    models = load_analytic_models(path)
    assert isinstance(models, AnalyticModels)
    assert sorted(models.entries) == [1.3, 2.2]
    assert models.source == source
    assert models.entry(2.2)["a_fail_unimodal_m_s2"] == 3
    # lookup tolerates float noise of 1e-6 kg, not more
    assert models.entry(1.3 + 5e-7) is models.entry(1.3)
    with pytest.raises(
        KeyError,
        match=re.escape(
            "no analytic model for mass 1.31 kg (have [1.3, 2.2]); compute it with "
            "gompst.constraints.multimodal_model.fit_multimodal"
        ),
    ):
        models.entry(1.31)
    # the edges of the ranges are allowed: θ_max = π, masses up to 1 t
    edge = _write(
        tmp_path, {"masses": [_entry(1000.0, theta_max_rad=math.pi, a_fail_unimodal_m_s2=1e4)]}
    )
    assert load_analytic_models(edge).source == {}


def test_models_build_the_constraints_of_their_entry(tmp_path, robot):
    path = _write(tmp_path, {"masses": [_entry(1.3), _entry(1.7, a_fail_unimodal_m_s2=25.0)]})
    models = load_analytic_models(path)
    uni = models.unimodal(robot, 1.7)
    assert isinstance(uni, UnimodalConstraint)
    assert uni.robot is robot
    assert uni.a_fail == 25.0
    multi = models.multimodal(robot, 1.3)
    assert isinstance(multi, MultimodalConstraint)
    assert multi.robot is robot
    np.testing.assert_array_equal(multi.coeffs, [30.0, -2.0, 0.5, 0.0, 0.01])
    assert multi.theta_max_rad == 2.0
    jac_fn = object()
    assert models.unimodal(robot, 1.3, jacobian_fn=jac_fn)._jacobian_fn is jac_fn
    assert models.multimodal(robot, 1.3, jacobian_fn=jac_fn)._jacobian_fn is jac_fn


def test_save_then_load_round_trips_the_fits(tmp_path, robot):
    fit = MultimodalFit(
        mass_kg=1.6,
        theta_rad=np.array([0.0, 1.0]),
        boundary=np.array([30.0, 20.0]),
        capped=np.array([False, True]),
        mode=("slip", "peel"),
        coeffs=np.array([30.0, -10.0]),
        theta_max_rad=1.0,
        a_grid=np.array([0.0, 50.0]),
        held_grid=np.ones((2, 2), dtype=bool),
        a_fail_unimodal=44.0,
    )
    path = tmp_path / "out" / "analytic.json"
    path.parent.mkdir()
    save_analytic_models(path, [fit], {"vacuum": "datasheet"})
    raw = json.loads(path.read_text())
    assert raw["source"] == {"vacuum": "datasheet"}
    assert raw["masses"] == [
        {
            "mass_kg": 1.6,
            "a_fail_unimodal_m_s2": 44.0,
            "poly_coeffs_increasing_rad": [30.0, -10.0],
            "theta_max_rad": 1.0,
            "fit_residual_max_m_s2": 0.0,
            "boundary_theta_deg": [0.0, pytest.approx(57.29577951308232)],
            "boundary_m_s2": [30.0, 20.0],
            "boundary_capped": [False, True],
            "boundary_mode": ["slip", "peel"],
        }
    ]
    models = load_analytic_models(path)
    con = MultimodalConstraint.from_fit(robot, fit)
    assert con.theta_max_rad == models.multimodal(robot, 1.6).theta_max_rad == 1.0
    np.testing.assert_array_equal(con.coeffs, models.multimodal(robot, 1.6).coeffs)
    assert MultimodalConstraint.from_fit(robot, fit, jacobian_fn=len)._jacobian_fn is len


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ([], "field 'masses': the file must be an object with a non-empty list 'masses'"),
        (
            {"masses": []},
            "field 'masses': the file must be an object with a non-empty list 'masses'",
        ),
        ({"masses": {"a": 1}}, "field 'masses': the file must be an object with a non-empty list"),
        ({"masses": [_entry(), 3]}, "field 'masses[1]': must be an object"),
        ({"masses": [_entry(mass=None)]}, "field 'masses[0].mass_kg': must be a number, got None"),
        ({"masses": [_entry(mass=True)]}, "field 'masses[0].mass_kg': must be a number, got True"),
        (
            {"masses": [_entry(mass="1.5")]},
            "field 'masses[0].mass_kg': must be a number, got '1.5'",
        ),
        (
            {"masses": [_entry(mass=0.0)]},
            "field 'masses[0].mass_kg': must be in (0.0, 1000], got 0.0",
        ),
        (
            {"masses": [_entry(mass=1000.5)]},
            "field 'masses[0].mass_kg': must be in (0.0, 1000], got 1000.5",
        ),
        (
            {"masses": [_entry(1.5), _entry(1.5)]},
            "field 'masses[1].mass_kg': mass 1.5 kg appears twice",
        ),
        (
            {"masses": [_entry(a_fail_unimodal_m_s2=-1.0)]},
            "field 'masses[0].a_fail_unimodal_m_s2': must be in (0.0, 10000], got -1.0",
        ),
        (
            {"masses": [_entry(a_fail_unimodal_m_s2=2e4)]},
            "field 'masses[0].a_fail_unimodal_m_s2': must be in (0.0, 10000], got 20000.0",
        ),
        (
            {"masses": [_entry(theta_max_rad=3.2)]},
            "field 'masses[0].theta_max_rad': must be in (0.0, 3.14159], got 3.2",
        ),
        (
            {"masses": [_entry(theta_max_rad=0)]},
            "field 'masses[0].theta_max_rad': must be in (0.0, 3.14159], got 0",
        ),
        (
            {"masses": [{k: v for k, v in _entry().items() if k != "theta_max_rad"}]},
            "field 'masses[0].theta_max_rad': must be a number, got None",
        ),
        (
            {"masses": [_entry(poly_coeffs_increasing_rad=[])]},
            "field 'masses[0].poly_coeffs_increasing_rad': must be a non-empty list of numbers",
        ),
        (
            {"masses": [_entry(poly_coeffs_increasing_rad=3.0)]},
            "field 'masses[0].poly_coeffs_increasing_rad': must be a non-empty list of numbers",
        ),
        (
            {"masses": [_entry(poly_coeffs_increasing_rad=[1.0, True])]},
            "field 'masses[0].poly_coeffs_increasing_rad': must be a non-empty list of numbers",
        ),
        (
            {"masses": [_entry(poly_coeffs_increasing_rad=[1.0, "2"])]},
            "field 'masses[0].poly_coeffs_increasing_rad': must be a non-empty list of numbers",
        ),
        ({"masses": [_entry()], "source": [1]}, "field 'source': must be an object"),
    ],
)
def test_malformed_files_name_the_file_and_field(tmp_path, content, message):
    path = _write(tmp_path, content)
    with pytest.raises(ValueError, match="^" + re.escape(f"{path}: {message}")):
        load_analytic_models(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"masses": [{"mass_kg": 1.5, "mass_kg": 1.6}]}', "duplicate"),
        ('{"masses": [', "not a valid analytic model file"),
        ('{"masses": [{"mass_kg": NaN}]}', "not a valid analytic model file"),
    ],
)
def test_files_that_are_not_strict_json_are_refused(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=message) as err:
        load_analytic_models(path)
    assert "analytic.json" in str(err.value)


@pytest.mark.parametrize("non_finite", [math.inf, -math.inf])
def test_non_finite_numbers_are_refused(tmp_path, non_finite):
    # json.dumps writes Infinity, which the strict reader refuses before any field is read
    path = _write(tmp_path, json.dumps({"masses": [_entry(a_fail_unimodal_m_s2=non_finite)]}))
    with pytest.raises(ValueError, match=r"analytic\.json"):
        load_analytic_models(path)


def test_constructors_refuse_bad_parameters(robot):
    for bad in (0.0, -3.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=re.escape(f"a_fail must be > 0 m/s², got {bad}")):
            UnimodalConstraint(robot, bad)
    UnimodalConstraint(robot, 1e-9)  # any positive limit
    with pytest.raises(ValueError, match="poly_coeffs must be finite numbers"):
        MultimodalConstraint(robot, [])
    with pytest.raises(ValueError, match="poly_coeffs must be finite numbers"):
        MultimodalConstraint(robot, [1.0, math.nan])
    for bad in (0.0, -1.0, math.pi + 1e-6):
        with pytest.raises(ValueError, match="theta_max_rad must be in"):
            MultimodalConstraint(robot, [10.0], theta_max_rad=bad)
    assert MultimodalConstraint(robot, [10.0], theta_max_rad=math.pi).theta_max_rad == math.pi
    assert MultimodalConstraint(robot, [[10.0, 2.0]]).coeffs.shape == (2,)
    assert MultimodalConstraint(robot, [10, 2]).coeffs.dtype == float
    np.testing.assert_array_equal(MultimodalConstraint(robot, [10.0, 2.0, 3.0]).dcoeffs, [2.0, 6.0])


def _counting_jacobian_fn(calls: list, expected_robot=None):
    """A specific-force Jacobian function reporting s = (0, 0, −k) at waypoint k, the same
    interface as :func:`specific_force_jacobian`; it checks that it gets the constraint's
    robot and all three arrays."""

    def fn(robot, q, qd, qdd):
        assert expected_robot is None or robot is expected_robot
        assert qd.shape == q.shape == qdd.shape
        calls.append(q.shape)
        n = q.shape[0]
        s = np.zeros((n, 3))
        s[:, 2] = -np.arange(1, n + 1, dtype=float)
        zeros = np.zeros((n, 3, 6))
        return SimpleNamespace(s=s, d_q=zeros, d_qd=zeros, d_qdd=zeros)

    return fn


@pytest.mark.parametrize("kind", ["unimodal", "multimodal"])
def test_values_use_the_given_jacobian_fn_and_report_rows_only(robot, make_trajectory, kind):
    q, qd, qdd = make_trajectory(robot, 5, seed=2)
    calls: list = []
    fn = _counting_jacobian_fn(calls, robot)
    if kind == "unimodal":
        con = UnimodalConstraint(robot, 3.5, jacobian_fn=fn)
        expected, upper = np.arange(1.0, 6.0), np.full(5, 3.5)
    else:
        con = MultimodalConstraint(robot, [2.0, 1.0], theta_max_rad=1.0, jacobian_fn=fn)
        expected, upper = np.arange(1.0, 6.0) - 2.0, np.zeros(5)  # θ = 0 along −z
    out = con.values(q, qd, qdd)
    assert calls == [(5, 6)]
    np.testing.assert_allclose(out.value, expected)
    np.testing.assert_array_equal(out.upper, upper)
    np.testing.assert_array_equal(out.index, np.arange(5)[:, None])
    assert out.jacobian.shape == (5, 1, 18)
    assert not out.jacobian.any()
    assert out.labels == tuple(f"{con.name} waypoint {t}" for t in range(5))
    full = con.evaluate(q, qd, qdd)
    np.testing.assert_allclose(full.value, out.value)
    assert full.labels == out.labels
    np.testing.assert_array_equal(full.index, out.index)
    assert len(calls) == 2


@pytest.mark.parametrize("kind", ["unimodal", "multimodal"])
def test_values_without_a_jacobian_fn_are_the_specific_force_rows(robot, make_trajectory, kind):
    q, qd, qdd = make_trajectory(robot, 6, seed=3)
    s = specific_force(robot, q, qd, qdd)
    if kind == "unimodal":
        con = UnimodalConstraint(robot, 12.0)
        expected = np.linalg.norm(s, axis=1)
    else:
        con = MultimodalConstraint(robot, [12.0], theta_max_rad=math.pi)
        expected = np.linalg.norm(s, axis=1) - 12.0
    out = con.values(q, qd, qdd)
    np.testing.assert_allclose(out.value, expected, rtol=1e-12)
    assert out.labels[0] == f"suction_{kind} waypoint 0"
    with pytest.raises(ValueError, match="'qd' must have shape"):
        con.values(q, qd[:, :5], qdd)


@pytest.mark.parametrize("bad", [0, 1, 2])
def test_trajectory_arrays_are_checked_by_name(bad):
    from gompst.constraints.suction import check_trajectory

    names = ("q", "qd", "qdd")
    arrays = [np.zeros((4, 6)) for _ in names]
    arrays[bad] = np.zeros((4, 5))
    with pytest.raises(
        ValueError,
        match=rf"^suction constraint: '{names[bad]}' must have shape \(N, 6\), got \(4, 5\)$",
    ):
        check_trajectory(*arrays)
    arrays = [np.zeros((4, 6)) for _ in names]
    arrays[bad][1, 2] = np.nan
    with pytest.raises(
        ValueError, match=rf"^suction constraint: '{names[bad]}' contains non-finite values$"
    ):
        check_trajectory(*arrays)
    arrays = [np.zeros((4, 6)) for _ in names]
    arrays[bad] = np.zeros((3, 6))
    with pytest.raises(ValueError, match=r"shapes differ"):
        check_trajectory(*arrays)
    with pytest.raises(ValueError, match=r"must have shape \(N, 6\), got \(0, 6\)"):
        check_trajectory(np.zeros((0, 6)), np.zeros((0, 6)), np.zeros((0, 6)))
    one = check_trajectory(*[np.zeros((1, 6), dtype=int) for _ in names])
    assert all(a.dtype == float and a.shape == (1, 6) for a in one)


def test_trajectory_specific_force_is_float_whatever_the_jacobian_fn_returns(robot):
    from gompst.constraints.suction import trajectory_specific_force

    def integer_fn(robot_, q, qd, qdd):
        n = q.shape[0]
        ones = np.ones((n, 3, 6), dtype=int)
        return SimpleNamespace(
            s=np.tile([0, 0, -10], (n, 1)), d_q=ones, d_qd=2 * ones, d_qdd=3 * ones
        )

    q = np.tile(robot.home_q, (2, 1))
    sf = trajectory_specific_force(robot, q, np.zeros((2, 6)), np.zeros((2, 6)), integer_fn)
    assert sf.s.dtype == float
    assert sf.s.tolist() == [[0.0, 0.0, -10.0]] * 2
    assert sf.ds_dx.shape == (2, 3, 18)
    np.testing.assert_array_equal(sf.ds_dx[0, 0], [1] * 6 + [2] * 6 + [3] * 6)
