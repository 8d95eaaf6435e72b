"""Analytic suction models: the rigid-cup solver against an LP, fits, and constraint Jacobians."""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from gompst.config import ConfigError, settings
from gompst.constraints.analytic import (
    MultimodalConstraint,
    UnimodalConstraint,
    load_analytic_models,
    multimodal_ratio,
    save_analytic_models,
)
from gompst.constraints.multimodal_model import (
    SuctionDatasheet,
    fit_multimodal,
    load_vectors,
    solve_quasi_static,
)
from gompst.constraints.suction import load_angle
from gompst.robot.model import GripperSpec, ObjectSettings
from gompst.robot.specific_force import specific_force


@pytest.fixture(scope="module")
def sheet(params):
    return SuctionDatasheet.from_settings(
        settings(params, "gripper", GripperSpec), settings(params, "object", ObjectSettings)
    )


def block_centroid_height_m(mass_kg: float) -> float:
    """Half the height of the steel block of ``conf/object/steel_block.yaml`` (100 × 100 mm
    face, 7850 kg/m³): the oracle's own geometry, not the datasheet's helper."""
    height = mass_kg / (7850.0 * 0.100 * 0.100)
    return height / 2.0


def test_centroid_height_is_half_the_block_height(sheet):
    # 1.57 kg of steel on a 100 × 100 mm face is 20 mm tall: the centroid is 10 mm above the face.
    assert sheet.centroid_height_m(1.57) == pytest.approx(0.010, rel=1e-9)
    for mass in (1.3, 1.5, 1.6, 1.7, 2.2):
        assert sheet.centroid_height_m(mass) == pytest.approx(block_centroid_height_m(mass))


def lp_holds(sheet: SuctionDatasheet, mass_kg: float, s: np.ndarray) -> bool:
    """Independent check: do cup forces exist that satisfy eqs. (1)–(5) with α ≥ 0, β ≤ μα?

    Variables α_i, β_i (friction along the tangential load direction t̂); force and the full
    3-D moment balance about the centroid as equalities; any load distribution allowed (no
    rigid-plate closure), so this is a relaxation of the solver's model.
    """
    n = sheet.n_cups
    fs = sheet.suction_force_per_cup_n
    c = block_centroid_height_m(mass_kg)
    x, y = sheet.cup_xy_m[:, 0], sheet.cup_xy_m[:, 1]
    st = np.hypot(s[0], s[1])
    t = s[:2] / st if st > 1e-12 else np.array([1.0, 0.0])
    a_eq, b_eq = [], []
    a_eq.append(np.r_[np.ones(n), np.zeros(n)])  # Σ(α − F_s) = m s_z
    b_eq.append(mass_kg * s[2] + n * fs)
    a_eq.append(np.r_[np.zeros(n), np.ones(n)])  # Σβ = m‖s_xy‖
    b_eq.append(mass_kg * st)
    # M_x: Σ y_i (α_i − F_s) + c Σ β_i t_y = 0;  M_y: −c Σ β_i t_x − Σ x_i (α_i − F_s) = 0
    a_eq.append(np.r_[y, c * t[1] * np.ones(n)])
    b_eq.append(fs * y.sum())
    a_eq.append(np.r_[-x, -c * t[0] * np.ones(n)])
    b_eq.append(-fs * x.sum())
    a_eq.append(np.r_[np.zeros(n), x * t[1] - y * t[0]])  # M_z
    b_eq.append(0.0)
    a_ub = np.hstack([-sheet.friction_mu * np.eye(n), np.eye(n)])  # β − μα ≤ 0
    res = linprog(
        np.zeros(2 * n),
        A_ub=a_ub,
        b_ub=np.zeros(n),
        A_eq=np.array(a_eq),
        b_eq=np.array(b_eq),
        bounds=[(0, None)] * (2 * n),
        method="highs",
    )
    return res.status == 0


def test_solver_satisfies_balance_equations(sheet):
    rng = np.random.default_rng(0)
    s = rng.normal(0, 15, size=(50, 3))
    m = 1.5
    sol = solve_quasi_static(sheet, m, s)
    fs, c = sheet.suction_force_per_cup_n, block_centroid_height_m(m)
    xy = sheet.cup_xy_m
    ok = np.isfinite(sol.gamma)
    for k in np.flatnonzero(ok):
        st = np.hypot(*s[k, :2])
        t = s[k, :2] / st
        forces = np.column_stack(
            [sol.beta[k] * t[0], sol.beta[k] * t[1], sol.alpha[k] - fs]
        )  # per cup, on the block
        np.testing.assert_allclose(forces.sum(0), m * s[k], atol=1e-9)
        r = np.column_stack([xy, -c * np.ones(4)])
        np.testing.assert_allclose(np.cross(r, forces).sum(0), 0.0, atol=1e-9)


def test_solver_agrees_with_linear_program(sheet):
    rng = np.random.default_rng(1)
    agree = total = 0
    for _ in range(150):
        m = float(rng.choice([1.3, 1.5, 2.0]))
        theta = rng.uniform(0, math.radians(150))
        psi = rng.uniform(0, 2 * math.pi)
        a = rng.uniform(1.0, 70.0)
        s = load_vectors(np.array(theta), np.array(a), psi)
        held = bool(solve_quasi_static(sheet, m, s).held)
        # Skip loads within 1 % of the boundary along the ray (solver tolerance).
        near = {bool(solve_quasi_static(sheet, m, s * f).held) for f in (0.99, 1.01)}
        if held:
            assert lp_holds(sheet, m, s), f"solver holds but LP infeasible at {s}"
        if len(near) == 1:
            total += 1
            agree += held == lp_holds(sheet, m, s)
    assert total > 100
    assert agree == total


def test_tall_block_fails_by_moment_and_stays_within_lp(params):
    # A light, tall block (low density): moment imbalance before sliding at shear loads.
    sheet = SuctionDatasheet.from_gripper(
        settings(params, "gripper", GripperSpec), params.object.footprint_m, 400.0
    )
    s = load_vectors(np.array(math.radians(80)), np.array(25.0), 0.0)
    sol = solve_quasi_static(sheet, 1.5, s)
    assert bool(sol.moment_imbalance)
    rng = np.random.default_rng(2)
    for _ in range(40):
        s = load_vectors(
            np.array(rng.uniform(0, 2.5)), np.array(rng.uniform(1, 60)), rng.uniform(0, 6.28)
        )
        if bool(solve_quasi_static(sheet, 1.5, s).held):
            assert lp_holds(sheet, 1.5, s)


def test_fit_converges_to_unimodal_and_fits_boundary(sheet):
    fit = fit_multimodal(sheet, 1.5, a_grid_step=0.02)
    a_fail = sheet.unimodal_a_fail(1.5)
    assert a_fail == pytest.approx(4 * 30e3 * math.pi * 0.026**2 / 4 / 1.5)
    assert fit.boundary[0] == pytest.approx(a_fail, abs=0.03)
    assert fit.mode[0] == "force_imbalance"
    assert fit.mode[len(fit.mode) // 2] == "sliding"
    # Not monotonic (paper Fig. a_v_theta): a minimum strictly inside the range.
    k = int(np.argmin(fit.boundary))
    assert 0 < k < len(fit.boundary) - 1
    # Sliding boundary in closed form: a = μ n F_s / (m (sin θ + μ cos θ)).
    th = fit.theta_rad[10:]
    mu, nfs = sheet.friction_mu, 4 * sheet.suction_force_per_cup_n
    closed = mu * nfs / (1.5 * (np.sin(th) + mu * np.cos(th)))
    np.testing.assert_allclose(fit.boundary[10:], np.minimum(closed, 150.0), atol=0.03)
    assert fit.fit_residual_max() < 0.05 * a_fail


def test_analytic_file_roundtrip(sheet, robot, tmp_path):
    fits = [fit_multimodal(sheet, m, a_grid_step=0.1) for m in (1.3, 2.0)]
    path = tmp_path / "analytic.json"
    save_analytic_models(path, fits, {"gripper": "test"})
    models = load_analytic_models(path)
    assert models.unimodal(robot, 2.0).a_fail == pytest.approx(sheet.unimodal_a_fail(2.0))
    np.testing.assert_allclose(models.multimodal(robot, 1.3).coeffs, fits[0].coeffs)
    with pytest.raises(KeyError, match=r"1\.6"):
        models.entry(1.6)
    path.write_text("{not json")
    with pytest.raises(ValueError, match=r"analytic\.json"):
        load_analytic_models(path)


def test_load_angle_convention_and_gradient():
    theta, _ = load_angle(np.array([[0.0, 0.0, -9.81], [3.0, 0.0, 0.0], [0.0, 0.0, 2.0]]))
    np.testing.assert_allclose(theta, [0.0, math.pi / 2, math.pi])
    rng = np.random.default_rng(4)
    s = rng.normal(0, 10, size=(20, 3))
    _, grad = load_angle(s)
    eps = 1e-6
    for d in range(3):
        e = np.zeros(3)
        e[d] = eps
        fd = (load_angle(s + e)[0] - load_angle(s - e)[0]) / (2 * eps)
        np.testing.assert_allclose(grad[:, d], fd, atol=1e-7)


@pytest.mark.parametrize("kind", ["unimodal", "multimodal"])
def test_constraint_jacobians_match_finite_differences(
    robot, sheet, make_trajectory, fd_jacobian, kind
):
    n = 10
    q, qd, qdd = make_trajectory(robot, n, seed=21)
    if kind == "unimodal":
        con = UnimodalConstraint(robot, sheet.unimodal_a_fail(1.5))
    else:
        con = MultimodalConstraint.from_fit(robot, fit_multimodal(sheet, 1.5, a_grid_step=0.1))
    out = con.evaluate(q, qd, qdd)
    s = specific_force(robot, q, qd, qdd)
    if kind == "unimodal":
        np.testing.assert_allclose(out.value, np.linalg.norm(s, axis=1))
    else:
        theta, _ = load_angle(s)
        # Rows on both sides of the clamp, none at its kink.
        assert np.any(theta < con.theta_max_rad)
        assert np.min(np.abs(theta - con.theta_max_rad)) > 1e-3
    fd = fd_jacobian(lambda a, b, c: con.values(a, b, c).value, q, qd, qdd)
    dense = out.dense_jacobian(n)
    np.testing.assert_allclose(dense, fd, atol=1e-5 * np.abs(fd).max(), rtol=1e-5)


def test_multimodal_limit_is_clamped_beyond_fit_range(robot):
    con = MultimodalConstraint(robot, [10.0, 1.0, 0.0, 0.0, 0.0], theta_max_rad=1.0)
    p, dp = con.limit(np.array([0.5, 2.0]))
    np.testing.assert_allclose(p, [10.5, 11.0])
    np.testing.assert_allclose(dp, [1.0, 0.0])


def test_multimodal_ratio_is_the_norm_over_the_clamped_polynomial():
    """‖s‖ / p(min(θ, θ_max)) by hand: p(θ) = 10 + 4θ, θ_max = π/2."""
    coeffs = np.array([10.0, 4.0, 0.0, 0.0, 0.0])
    s = np.array(
        [
            [0.0, 0.0, -12.0],  # θ = 0: 12 / 10
            [5.0, 0.0, -5.0],  # θ = π/4: √50 / (10 + π)
            [0.0, -3.0, 0.0],  # θ = π/2: 3 / (10 + 2π)
            [0.0, 0.0, 7.0],  # θ = π, clamped at π/2: 7 / (10 + 2π)
        ]
    )
    expected = [
        1.2,
        math.sqrt(50.0) / (10.0 + math.pi),
        3 / (10 + 2 * math.pi),
        7 / (10 + 2 * math.pi),
    ]
    np.testing.assert_allclose(multimodal_ratio(s, coeffs, math.pi / 2), expected, rtol=1e-12)
    # a limit that reaches zero must not divide by zero: the ratio is huge, not inf/nan
    tiny = multimodal_ratio(np.array([[0.0, 0.0, -1.0]]), np.zeros(5), 1.0)
    assert np.isfinite(tiny).all()
    assert tiny[0] > 1e8


def test_datasheet_at_another_vacuum_changes_only_the_vacuum(sheet):
    other = sheet.with_vacuum(55.0)
    assert other.vacuum_kpa_gauge == 55.0
    assert type(other.vacuum_kpa_gauge) is float
    assert other.suction_force_per_cup_n == pytest.approx(55.0e3 * sheet.cup_area_m2)
    np.testing.assert_array_equal(other.cup_xy_m, sheet.cup_xy_m)
    assert (other.cup_area_m2, other.friction_mu, other.footprint_m, other.density_kg_m3) == (
        sheet.cup_area_m2,
        sheet.friction_mu,
        sheet.footprint_m,
        sheet.density_kg_m3,
    )
    assert sheet.vacuum_kpa_gauge != 55.0  # the original is unchanged (frozen, replaced)
    assert sheet.with_vacuum(1e-6).vacuum_kpa_gauge == 1e-6
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        with pytest.raises(
            ConfigError, match=f"vacuum must be a positive number of kPa, got {bad}"
        ):
            sheet.with_vacuum(bad)


def test_datasheet_from_gripper_copies_the_gripper_and_the_block(params):
    gripper = settings(params, "gripper", GripperSpec)
    sheet = SuctionDatasheet.from_gripper(gripper, (0.08, 0.125), 7000.0)
    assert sheet.cup_xy_m.shape == (gripper.cup_positions_tool.shape[0], 2)
    np.testing.assert_array_equal(sheet.cup_xy_m, gripper.cup_positions_tool[:, :2])
    assert not np.shares_memory(sheet.cup_xy_m, gripper.cup_positions_tool)
    assert sheet.footprint_m == (0.08, 0.125)
    assert sheet.density_kg_m3 == 7000.0
    assert (sheet.cup_area_m2, sheet.vacuum_kpa_gauge, sheet.friction_mu) == (
        gripper.cup_area_m2,
        gripper.vacuum_kpa_gauge,
        gripper.friction_mu,
    )
    # a block of 0.08 × 0.125 m at 7000 kg/m³: 1.4 kg is 20 mm tall, centroid 10 mm
    assert sheet.centroid_height_m(1.4) == pytest.approx(0.010, rel=1e-12)
    assert SuctionDatasheet.from_gripper(gripper, [0.1, 0.1], 1e-3).density_kg_m3 == 1e-3
    for footprint in ((0.1,), (0.1, 0.1, 0.1), (0.0, 0.1), (0.1, -0.2)):
        with pytest.raises(
            ValueError, match=r"^block footprint must be 2 positive numbers, got \("
        ):
            SuctionDatasheet.from_gripper(gripper, footprint, 7850.0)
    for density in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match=f"^block density must be > 0, got {density}$"):
            SuctionDatasheet.from_gripper(gripper, (0.1, 0.1), density)


def test_load_angle_of_integer_small_and_zero_loads():
    # integer input: the angle and its gradient are computed in floating point
    theta, grad = load_angle(np.array([[3, 0, -4]]))
    assert grad.dtype == float
    np.testing.assert_allclose(theta, [math.atan2(3.0, 4.0)])
    np.testing.assert_allclose(grad, [[4.0 / 25.0, 0.0, 3.0 / 25.0]])
    # small loads (‖s‖ < 1 m/s²): the gradient scales as 1/‖s‖, checked by finite differences
    rng = np.random.default_rng(12)
    s = rng.normal(0.0, 0.2, size=(10, 3))
    _, grad = load_angle(s)
    for d in range(3):
        e = np.zeros(3)
        e[d] = 1e-7
        fd = (load_angle(s + e)[0] - load_angle(s - e)[0]) / 2e-7
        np.testing.assert_allclose(grad[:, d], fd, rtol=1e-5, atol=1e-6)
    # no load: an angle in [0, π] (atan2 of signed zeros: π for s_z = +0) and a finite, zero
    # gradient (no 0/0); every row it enters has ‖s‖ = 0 there
    theta, grad = load_angle(np.zeros((1, 3)))
    assert 0.0 <= theta[0] <= math.pi
    assert grad.tolist() == [[0.0, 0.0, 0.0]]


def _boundary_oracle(sheet, mass, theta_deg, a_values, azimuths_deg):
    """Boundary, capped flag and mode per θ by walking the grid point by point: the largest
    ‖s‖ before the first load that fails at any azimuth, the mode of the first azimuth (in the
    given order) that fails there (force imbalance over moment imbalance over sliding)."""
    boundary, capped, modes = [], [], []
    for th in np.radians(theta_deg):
        last_held, mode = 0.0, "none"
        for a in a_values:
            failing = None
            for psi in np.radians(azimuths_deg):
                s = load_vectors(np.array(th), np.array(a), float(psi))
                sol = solve_quasi_static(sheet, mass, s)
                if not bool(sol.held):
                    if bool(sol.force_imbalance):
                        failing = "force_imbalance"
                    elif bool(sol.moment_imbalance) and not bool(sol.sliding):
                        failing = "moment_imbalance"
                    else:
                        failing = "sliding"
                    break
            if failing is not None:
                mode = failing
                break
            last_held = float(a)
        boundary.append(last_held)
        capped.append(mode == "none")
        modes.append(mode)
    return np.array(boundary), np.array(capped), tuple(modes)


@pytest.mark.parametrize(
    ("mass", "vacuum", "density", "azimuths"),
    [
        (1.5, None, None, (0.0, 45.0)),
        (2.2, 20.0, None, (0.0, 45.0)),
        (2.0, 0.05, None, (0.0, 45.0)),
        (1.5, 3.0, None, (0.0, 45.0)),
        (2.0, None, 2000.0, (45.0, 0.0)),
    ],
)
def test_fit_multimodal_extracts_the_grid_boundary_point_by_point(
    sheet, mass, vacuum, density, azimuths
):
    """A coarse grid, walked by hand: boundary, capped rows (no failure up to the grid's top),
    modes, the grid itself and the polynomial (numpy's polyfit, highest power first). With a
    vacuum of 0.05 kPa the first grid load already fails (boundary 0), with 3 kPa the second
    (boundary = the first load); the tall block fails by moment imbalance at 45° and by sliding
    at 0°, later: every azimuth counts, and the mode is the first failing azimuth's."""
    sheet = sheet if vacuum is None else sheet.with_vacuum(vacuum)
    if density is not None:  # a tall block (a fifth of steel's density): it tips over
        sheet = dataclasses.replace(sheet, density_kg_m3=density)
    kwargs = {"theta_max_deg": 150.0, "n_theta": 6, "a_grid_max": 40.0, "a_grid_step": 4.0}
    fit = fit_multimodal(sheet, mass, azimuths_deg=azimuths, order=3, **kwargs)
    theta_deg = np.linspace(0.0, 150.0, 6)
    a_values = np.arange(1, 11) * 4.0
    boundary, capped, modes = _boundary_oracle(sheet, mass, theta_deg, a_values, azimuths)
    np.testing.assert_allclose(fit.a_grid, a_values)
    np.testing.assert_allclose(fit.theta_rad, np.radians(theta_deg))
    assert fit.theta_max_rad == pytest.approx(math.radians(150.0))
    np.testing.assert_array_equal(fit.boundary, boundary)
    np.testing.assert_array_equal(fit.capped, capped)
    assert fit.capped.dtype == bool
    assert fit.mode == modes
    assert fit.held_grid.shape == (6, 10)
    # the held grid is the boundary's: held below it, failed at the first load above
    for k in range(6):
        n_held = round(float(boundary[k]) / 4.0)
        assert fit.held_grid[k, :n_held].all()
        if not capped[k]:
            assert not fit.held_grid[k, n_held]
    np.testing.assert_allclose(
        fit.coeffs, np.polyfit(np.radians(theta_deg), boundary, 3)[::-1], atol=1e-8
    )
    assert fit.mass_kg == mass
    n_cups = sheet.cup_xy_m.shape[0]
    assert fit.a_fail_unimodal == pytest.approx(
        n_cups * sheet.vacuum_kpa_gauge * 1e3 * sheet.cup_area_m2 / mass
    )
    if vacuum == 0.05:
        assert boundary[0] == 0.0
    elif vacuum == 3.0:
        assert 4.0 in boundary
    else:
        assert len(set(modes)) >= 2, "the grid must see more than one failure mode"
    if density is not None:
        assert "moment_imbalance" in modes


def test_fit_multimodal_defaults_and_arguments(sheet):
    defaults = {
        k: p.default
        for k, p in inspect.signature(fit_multimodal).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    # the documented grid of the analytic stage (docs/planner.md, conf/analytic): 1° in θ up
    # to 120°, 0.05 m/s² in ‖s‖ up to 150 m/s², 4 azimuths, a quartic
    assert defaults == {
        "theta_max_deg": 120.0,
        "n_theta": 121,
        "a_grid_max": 150.0,
        "a_grid_step": 0.05,
        "azimuths_deg": (0.0, 15.0, 30.0, 45.0),
        "order": 4,
    }
    message = "fit_multimodal: need 0 < theta_max_deg <= 180, n_theta > order"
    for bad in (
        {"theta_max_deg": 0.0},
        {"theta_max_deg": 180.5},
        {"n_theta": 4, "order": 4},
        {"a_grid_step": 0.0},
        {"a_grid_step": -1.0},
    ):
        with pytest.raises(ValueError, match=f"^{message}$"):
            fit_multimodal(sheet, 1.5, **{"a_grid_max": 10.0, "a_grid_step": 5.0, **bad})
    edge = fit_multimodal(
        sheet, 1.5, theta_max_deg=180.0, n_theta=3, order=2, a_grid_max=10.0, a_grid_step=5.0
    )
    assert edge.theta_max_rad == pytest.approx(math.pi)
    assert fit_multimodal(
        sheet, 1.5, theta_max_deg=0.5, n_theta=2, order=1, a_grid_max=5.0, a_grid_step=5.0
    ).coeffs.shape == (2,)


def test_fit_multimodal_default_grid(sheet):
    """The documented default grid (called with defaults, not read from the signature): θ every
    1° to 120°, ‖s‖ every 0.05 m/s² to 150 m/s², a quartic."""
    fit = fit_multimodal(sheet, 1.5)
    np.testing.assert_allclose(np.degrees(fit.theta_rad), np.arange(121.0), atol=1e-9)
    assert fit.theta_max_rad == pytest.approx(math.radians(120.0))
    assert fit.a_grid.size == 3000
    np.testing.assert_allclose(fit.a_grid[[0, 1, -1]], [0.05, 0.10, 150.0])
    assert fit.coeffs.shape == (5,)


def test_a_pull_equal_to_the_suction_force_is_held_on_the_boundary(sheet):
    """m = 1 kg pulled straight off with exactly Σ f_s: the cups' total is 0 — not negative (no
    force imbalance), no cup below 0 (no moment imbalance), no shear (no sliding): held, on
    the boundary. A lateral load at the same pull slides (γ = ∞ with nothing pressing)."""
    n_fs = sheet.n_cups * sheet.suction_force_per_cup_n
    sol = solve_quasi_static(sheet, 1.0, np.array([0.0, 0.0, -n_fs]))
    assert float(sol.alpha.sum()) == 0.0
    assert not bool(sol.force_imbalance)
    assert not bool(sol.moment_imbalance)
    assert not bool(sol.sliding)
    assert float(sol.gamma) == 0.0
    assert bool(sol.held)
    shear = solve_quasi_static(sheet, 1.0, np.array([1.0, 0.0, -n_fs]))
    assert bool(shear.sliding)
    assert not bool(shear.held)
