"""The UR backend on the simulated UR: lifts and executions end to end, every abort path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gompst.cell.lift import LiftRequest
from gompst.data.rawlog import read_raw_log
from gompst.hardware.runs import run_lift
from gompst.hardware.ur import (
    ABORTED_DIR,
    CONTROL_METHODS,
    IO_METHODS,
    RECEIVE_METHODS,
    HardwareInputError,
    RunAborted,
)

#: a top-down 1.3 kg lift the paper cell holds, and a 45° 1.5 kg one it drops
HOLD = LiftRequest(1.3, 0.0, 2.0, 20.0, 2)
DROP = LiftRequest(1.5, 45.0, 2.0, 20.0, 3)


def test_real_ur_rtde_classes_have_every_method_the_backend_calls():
    import rtde_control
    import rtde_io
    import rtde_receive

    for cls, names in (
        (rtde_control.RTDEControlInterface, CONTROL_METHODS),
        (rtde_receive.RTDEReceiveInterface, RECEIVE_METHODS),
        (rtde_io.RTDEIOInterface, IO_METHODS),
    ):
        missing = [n for n in names if not callable(getattr(cls, n, None))]
        assert not missing, f"{cls.__name__} lacks {missing}"
    # servoJ takes (q, speed, acceleration, time, lookahead_time, gain), as the backend passes
    doc = rtde_control.RTDEControlInterface.servoJ.__doc__
    assert doc.startswith(
        "servoJ(self: rtde_control.RTDEControlInterface, arg0: list[float], arg1: float, "
        "arg2: float, arg3: float, arg4: float, arg5: float) -> bool"
    )


@pytest.mark.parametrize(("request_", "dropped"), [(HOLD, False), (DROP, True)])
def test_lift_on_the_simulated_ur_agrees_with_the_cell(
    tmp_path, open_sim, hw_runner, request_, dropped
):
    """The hardware path's verdict (pressure rule on its own log) is the cell's truth for the
    same nominal physics, the loss time within 60 ms, and the log reads back as hardware."""
    sim = open_sim(request_)
    result = run_lift(sim.cell, hw_runner, request_, tmp_path)
    truth = hw_runner.run(request_, physics=hw_runner.cell.nominal())
    assert result.failed is dropped
    assert truth.failed is dropped
    if dropped:
        t_cell = truth.t_fail_s - hw_runner.cell.nominal().settle_s
        assert result.t_loss_s == pytest.approx(t_cell, abs=0.06)
    raw = read_raw_log(result.log_dir)
    assert raw.meta.source == "hardware"
    assert raw.meta.seed is None
    assert raw.meta.extra["pressure_loss"]["failed"] is dropped
    # the sequence: vacuum on, lift, hold, lower, vacuum off; payload = gripper + block
    ur = sim.simulated
    assert [lvl for _, lvl in ur.calls.digital_out] == [True, False]
    assert ur.calls.payloads[0][0] == pytest.approx(
        sim.cell.settings.payload.gripper_mass_kg + request_.mass_kg
    )
    assert not ur.holding_block
    # joints recorded at the controller period on the controller clock
    t = raw.joints["timestamp"].to_numpy()
    assert np.allclose(np.diff(t), sim.cell.period_s)


def test_logs_of_the_hardware_path_are_ingested_and_labelled_like_the_cells(
    tmp_path, open_sim, hw_runner, hw_robot, hw_params
):
    """Ingest accepts the hardware logs and the label rule labels them as the cell's own logs
    of the same lifts (nominal physics): same verdict, loss times within 60 ms."""
    from gompst.config import settings
    from gompst.data.ingest import IngestConfig, ingest_directories
    from gompst.data.label import LossDetector, detect_all, lift_windows

    for req in (HOLD, DROP):
        run_lift(open_sim(req).cell, hw_runner, req, tmp_path / "ur")
        hw_runner.run(req, tmp_path / "cell", physics=hw_runner.cell.nominal())
    cfg = settings(hw_params, "ingest", IngestConfig, robot_name=str(hw_params["robot"]["name"]))
    detector = settings(hw_params, "label.detector", LossDetector)
    tables = {}
    for source in ("ur", "cell"):
        result = ingest_directories([tmp_path / source], hw_robot, cfg)
        assert len(result.rejected) == 0, result.rejected
        det = detect_all(result.pressure, result.lifts, detector).set_index("lift_id")
        tables[source] = (det, result.samples)
    det_ur, samples = tables["ur"]
    det_cell = tables["cell"][0]
    assert det_ur.loc[HOLD.lift_id, "failed"] == det_cell.loc[HOLD.lift_id, "failed"] == False  # noqa: E712
    assert det_ur.loc[DROP.lift_id, "failed"] == det_cell.loc[DROP.lift_id, "failed"] == True  # noqa: E712
    assert det_ur.loc[DROP.lift_id, "t_loss_s"] == pytest.approx(
        det_cell.loc[DROP.lift_id, "t_loss_s"], abs=0.06
    )
    drop = samples[samples["lift_id"] == DROP.lift_id]
    s = drop[["s_x", "s_y", "s_z"]].to_numpy()
    _, labels, _ = lift_windows(
        drop["t_s"].to_numpy(), s, 6, 0.024, det_ur.loc[DROP.lift_id, "t_loss_s"]
    )
    assert labels.min() == 0
    assert labels.max() == 1


def test_dry_run_moves_nothing(open_sim, hw_runner):
    sim = open_sim(HOLD)
    q_before = sim.simulated.q
    result = run_lift(sim.cell, hw_runner, HOLD, None, dry_run=True)
    ur = sim.simulated
    assert result.status == "dry_run"
    assert result.plan.describe()["setpoints"] == result.plan.setpoints.q.shape[0]
    assert ur.calls.servoj == 0
    assert not ur.calls.digital_out
    assert not ur.calls.payloads
    assert ur.calls.movej == []
    assert ur.time_s == 0.0
    assert np.array_equal(ur.q, q_before)


def test_start_mismatch_refused_without_the_flag_and_moved_with_it(tmp_path, open_sim, hw_runner):
    offset = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0]
    sim = open_sim(HOLD, start_offset=offset)
    with pytest.raises(HardwareInputError, match="--move-to-start"):
        run_lift(sim.cell, hw_runner, HOLD, tmp_path)
    assert sim.simulated.calls.servoj == 0
    assert sim.simulated.calls.movej == []
    sim = open_sim(HOLD, start_offset=offset)
    result = run_lift(sim.cell, hw_runner, HOLD, tmp_path, move_to_start=True)
    assert len(sim.simulated.calls.movej) == 1
    assert result.failed is False


def test_limit_violation_on_resampled_setpoints_is_refused(open_sim, hw_runner):
    fast = LiftRequest(1.3, 0.0, 40.0, 400.0, 0)  # exceeds the UR5's joint accelerations
    sim = open_sim(fast)
    with pytest.raises(HardwareInputError, match="'qdd'"):
        run_lift(sim.cell, hw_runner, fast, None)
    assert sim.simulated.calls.servoj == 0


def test_speed_slider_below_100_percent_refuses_the_run(open_sim, hw_runner):
    sim = open_sim(HOLD)
    sim.simulated.speed_scaling = 0.8
    with pytest.raises(HardwareInputError, match=r"speed slider at 80\.0 %"):
        run_lift(sim.cell, hw_runner, HOLD, None)
    assert sim.simulated.calls.servoj == 0


@pytest.mark.parametrize(
    ("fault", "value", "kind"),
    [
        ("protective_stop", None, "protective_stop"),
        ("emergency_stop", None, "emergency_stop"),
        ("disconnect", None, "connection_lost"),
        ("speed_scaling", 0.5, "speed_scaling"),
        ("sensor_stall", None, "pressure_sensor"),
    ],
)
def test_abort_during_motion_ends_cleanly_with_a_complete_log(
    tmp_path, open_sim, hw_runner, fault, value, kind
):
    sim = open_sim(HOLD)
    ur = sim.simulated
    # 0.6 s: in the lift (the grasp and the 0.3 s pre-motion rest come first)
    ur.inject(0.6, fault, value)
    with pytest.raises(RunAborted) as info:
        run_lift(sim.cell, hw_runner, HOLD, tmp_path)
    assert info.value.kind == kind
    if fault != "disconnect":  # on a dead link servoStop/stopScript cannot reach the arm
        assert ur.calls.servo_stops >= 1
        assert ur.calls.script_stops == 1
    assert ur.holding_block, "an abort leaves the vacuum on"
    # nothing in the data folder; a complete log marked aborted beside it
    assert [p.name for p in tmp_path.iterdir()] == [ABORTED_DIR]
    log_dir = info.value.log_dir
    assert log_dir.parent == tmp_path / ABORTED_DIR
    meta = json.loads((log_dir / "meta.json").read_text())
    assert meta["extra"]["aborted"] == kind
    assert meta["extra"]["abort_message"]
    joints = (log_dir / "joints.csv").read_text().splitlines()
    assert joints[0].startswith("timestamp,actual_q_0")
    assert len(joints) > 10
    assert all(len(r.split(",")) == 13 for r in joints)
    assert (log_dir / "pressure.csv").read_text().startswith("timestamp,p_kpa\n")
    assert not list(log_dir.parent.glob(".*tmp*"))
