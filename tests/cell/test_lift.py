"""The data-collection lift: straight vertical path, Ruckig timing, raw logs, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gompst.cell.lift import CellInputError, LiftRequest, grasp_rotation, ruckig_profile
from gompst.data.rawlog import read_raw_log

SLOW = (2.0, 20.0)
FASTEST = (40.0, 2000.0)  # beyond what the UR5 can track cleanly: its fastest lift


@pytest.mark.parametrize("angle", [0.0, 45.0, 90.0])
def test_joint_path_is_a_vertical_line_at_the_grasp_angle(runner, robot, angle):
    path = runner.joint_path(angle)
    start = runner.cell.lift.start(angle)
    rot = grasp_rotation(angle)
    assert rot[:, 2] @ np.array([0.0, 0.0, -1.0]) == pytest.approx(np.cos(np.deg2rad(angle)))
    for s in np.linspace(0.0, runner.cell.lift.height_m, 13):
        pose = robot.tool_pose(path(s))
        assert np.allclose(pose.translation, start + np.array([0.0, 0.0, s]), atol=2e-5)
        assert np.allclose(pose.rotation, rot, atol=1e-4)


def test_setpoints_follow_the_ruckig_profile(runner, robot):
    req = LiftRequest(1.5, 30.0, 8.0, 150.0, seed=0)
    sp = runner.setpoints(req)
    v_max = runner.path_speed_limit(30.0)
    _s, sd, sdd = ruckig_profile(runner.cell.lift.height_m, v_max, 8.0, 150.0, sp.period_s)
    assert np.max(np.abs(sdd)) <= 8.0 + 1e-9
    assert np.max(np.abs(sd)) <= v_max + 1e-9
    assert np.all(np.abs(sp.qd) <= 0.96 * robot.qd_max)
    # joint velocities are the time derivative of joint positions (central differences)
    fd = (sp.q[2:] - sp.q[:-2]) / (2 * sp.period_s)
    assert np.allclose(fd, sp.qd[1:-1], atol=0.02)
    assert np.allclose(sp.qd[[0, -1]], 0.0, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 90.0])
def test_slow_lift_holds_and_the_fastest_fails_for_1_3_kg(runner, angle):
    """Issue 3 property 2 on the nominal cell, and in three randomised trials (seeds 0–2; the
    calibration reports seeds 0–4, of which seed 3 holds the fastest lift at 0°)."""
    nominal = runner.cell.nominal()
    for physics, seed in [(nominal, 0), (None, 0), (None, 1), (None, 2)]:
        slow = runner.run(LiftRequest(1.3, angle, *SLOW, seed=seed), physics=physics)
        assert not slow.failed
        assert slow.t_fail_s is None
        assert slow.saturated_steps == 0
        fast = runner.run(LiftRequest(1.3, angle, *FASTEST, seed=seed), physics=physics)
        assert fast.failed
        assert fast.t_fail_s is not None
        assert fast.peak_specific_force > slow.peak_specific_force


def test_nominal_physics_option_runs_the_nominal_cell(runner, tmp_path):
    """``physics=cell.nominal()``: the seed then drives only the sensor noise, so two seeds give
    the same true manifold pressure and different readings; drawn trials (default) differ in
    both. Only such a log records the given physics in truth.json."""
    nominal = runner.cell.nominal()
    req = [LiftRequest(1.5, 0.0, 8.0, 150.0, seed=s) for s in (0, 1)]
    a, b = (
        runner.run(r, tmp_path / str(k), keep_record=True, physics=nominal)
        for k, r in enumerate(req)
    )
    assert np.array_equal(a.record.manifold_pa, b.record.manifold_pa)
    assert np.array_equal(a.record.separation_m, b.record.separation_m)
    assert a.record.pressure_pa.shape == b.record.pressure_pa.shape  # nominal phase: same clock
    assert not np.array_equal(a.record.pressure_pa, b.record.pressure_pa)
    c, d = (runner.run(r, keep_record=True) for r in req)
    assert not np.array_equal(c.record.manifold_pa, d.record.manifold_pa)
    assert not np.array_equal(a.record.manifold_pa, c.record.manifold_pa)
    truth = json.loads((a.log_dir / "truth.json").read_text())
    assert truth["trial_physics"]["ejector_vacuum_pa"] == nominal.ejector_vacuum_pa
    assert truth["trial_physics"]["block_offset_m"] == [0.0, 0.0]
    drawn = runner.run(req[0], tmp_path / "drawn").log_dir
    assert "trial_physics" not in json.loads((drawn / "truth.json").read_text())


def test_same_seed_same_bytes_different_seed_differs(runner, tmp_path):
    """Issue 3 property 6."""
    req = LiftRequest(1.7, 60.0, 12.0, 300.0, seed=4)
    a = runner.run(req, tmp_path / "a").log_dir
    b = runner.run(req, tmp_path / "b").log_dir
    for name in ("meta.json", "joints.csv", "pressure.csv", "truth.json", "truth.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    c = runner.run(LiftRequest(1.7, 60.0, 12.0, 300.0, seed=5), tmp_path / "c").log_dir
    assert (a / "pressure.csv").read_bytes() != (c / "pressure.csv").read_bytes()
    log_a, log_c = read_raw_log(a), read_raw_log(c)
    static_a = log_a.p_kpa[log_a.t_pressure_s < 0.2]
    static_c = log_c.p_kpa[log_c.t_pressure_s < 0.2]
    # different seeds: different cells, both inside the configured vacuum range
    vac = runner.cell.ejector_vacuum_kpa
    for static in (static_a, static_c):
        gauge = 101.325 - np.median(static)
        assert 0.4 * vac.low < gauge < vac.high
    assert abs(np.median(static_a) - np.median(static_c)) > 0.05


def test_raw_log_contents_and_truth(runner, tmp_path):
    res = runner.run(LiftRequest(2.0, 0.0, 30.0, 1000.0, seed=1), tmp_path)
    log = read_raw_log(res.log_dir)
    assert log.meta.source == "cell"
    assert log.meta.seed == 1
    assert log.meta.mass_kg == 2.0
    assert np.allclose(np.diff(log.t_joint_s), 0.008)
    rate = 1.0 / np.median(np.diff(log.t_pressure_s))
    assert rate == pytest.approx(166.7, rel=0.01)
    truth = json.loads((res.log_dir / "truth.json").read_text())
    assert truth["failed"] is res.failed is True
    assert truth["t_fail_s"] == pytest.approx(res.t_fail_s)
    with np.load(res.log_dir / "truth.npz") as npz:
        assert npz["specific_force"].shape == (len(log.t_joint_s), 3)
        at_rest = npz["specific_force"][npz["timestamp"] < 0.2]
        assert np.allclose(at_rest, [0.0, 0.0, -9.81], atol=0.05)  # top-down: s_z = -g
    assert log.meta.t_motion_start_s == pytest.approx(runner.cell.settle_s)


@pytest.mark.parametrize(
    ("mass", "angle", "a_max", "j_max"), [(2.0, 0.0, 30.0, 1000.0), (1.5, 90.0, 14.0, 500.0)]
)
def test_true_separation_is_the_grasp_loss_and_the_drop_confirms_it(
    runner, tmp_path, mass, angle, a_max, j_max
):
    """t_fail_s is the start of the no-cup-holding interval that ends in the drop; the 10 mm
    displacement (t_drop_s) comes after it."""
    res = runner.run(LiftRequest(mass, angle, a_max, j_max, seed=3), tmp_path, keep_record=True)
    assert res.failed
    rec = res.record
    truth = json.loads((res.log_dir / "truth.json").read_text())
    assert truth["t_fail_s"] == truth["t_separation_s"] == pytest.approx(res.t_fail_s)
    assert truth["t_drop_s"] == pytest.approx(res.t_drop_s)
    assert res.t_fail_s < res.t_drop_s < res.t_fail_s + 0.06
    t, held = rec.truth_t, rec.cups_holding
    k_sep = int(np.searchsorted(t, res.t_fail_s - 1e-9))
    k_drop = int(np.searchsorted(t, res.t_drop_s - 1e-9))
    assert held[k_sep - 1] > 0
    assert np.all(held[k_sep : k_drop + 1] == 0)
    if angle == 0.0:  # a peel failure: the lips let go while the block is still close
        assert rec.separation_m[k_sep] < 0.5 * runner.cell.separation_mm * 1e-3
    with np.load(res.log_dir / "truth.npz") as npz:
        assert np.array_equal(npz["fine_cups_holding"], held)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("mass_kg", {"mass_kg": 0.0}),
        ("mass_kg", {"mass_kg": float("nan")}),
        ("grasp_angle_deg", {"grasp_angle_deg": 91.0}),
        ("grasp_angle_deg", {"grasp_angle_deg": -1.0}),
        ("a_max", {"a_max": 0.0}),
        ("j_max", {"j_max": -5.0}),
        ("seed", {"seed": -1}),
    ],
)
def test_bad_lift_request_names_the_field(runner, field, kwargs):
    base = {"mass_kg": 1.3, "grasp_angle_deg": 0.0, "a_max": 5.0, "j_max": 50.0, "seed": 0}
    base.update(kwargs)
    with pytest.raises(CellInputError, match=field):
        runner.run(LiftRequest(**base))


def test_true_specific_force_matches_pinocchio_on_the_executed_motion(runner, robot):
    """The cell's recorded tool specific force (MuJoCo) equals s = R_toolᵀ(a − g) computed by
    pinocchio from the recorded true joint state (q, q̇, q̈) — the quantity the learner uses."""
    from gompst.robot.specific_force import specific_force

    res = runner.run(LiftRequest(1.5, 45.0, 10.0, 300.0, seed=2), keep_record=True)
    rec = res.record
    s = specific_force(robot, rec.joint_q, rec.joint_qd, rec.joint_qdd)
    assert np.max(np.abs(rec.specific_force_tool)) > 12.0
    assert np.allclose(s, rec.specific_force_tool, atol=0.05)
