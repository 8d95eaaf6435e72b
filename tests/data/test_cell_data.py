"""The data pipeline on real virtual-cell lifts: ingestion accepts them, the filter error is
small, and the pressure rule finds every true failure, never a held lift (issue 4, must show)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from datasynth import DETECTOR, INGEST

from gompst.config import load_params
from gompst.data.ingest import ingest_directories, summarise
from gompst.data.label import detect_all, detection_accuracy
from gompst.robot.model import load_robot_from_params

lift = pytest.importorskip("gompst.cell.lift")


@pytest.fixture(scope="module")
def cell_logs(tmp_path_factory) -> Path:
    """20 lifts at 0° on both sides of the boundary (two masses, slow to fast profiles)."""
    params = load_params()
    robot = load_robot_from_params(params)
    runner = lift.LiftRunner.from_params(robot, params)
    root = tmp_path_factory.mktemp("cell_raw")
    rng = np.random.default_rng(2024)
    for mass in (1.3, 2.0):
        for a_max in (2.0, 5.0, 10.0, 20.0, 45.0):
            for j_max in (80.0, 1500.0):
                seed = int(rng.integers(0, 2**31))
                runner.run(lift.LiftRequest(mass, 0.0, a_max, j_max, seed), log_dir=root)
    return root


@pytest.fixture(scope="module")
def ingested(cell_logs):
    robot = load_robot_from_params(load_params())
    return ingest_directories([cell_logs], robot, INGEST)


def test_cell_logs_ingest_cleanly(ingested):
    assert ingested.n_rejected == 0, ingested.rejected["reason"].tolist()
    assert ingested.n_accepted == 20


def test_filter_error_against_cell_truth(ingested):
    fe = summarise(ingested, INGEST)["filter_error"]
    assert fe["n_lifts_with_truth"] == 20
    # RMS error of the estimated specific force: a few % of the motion's own RMS
    assert fe["s_rms_m_s2_median"] < 0.1 * fe["s_true_motion_rms_m_s2_median"]


def test_pressure_rule_against_cell_truth(ingested):
    det = detect_all(ingested.pressure, ingested.lifts, DETECTOR)
    acc = detection_accuracy(det, 1.0 / 166.667, 0.024)
    assert acc["n_true_failures"] >= 5
    assert acc["n_true_held"] >= 5
    assert acc["held_labelled_failed"] == 0
    assert acc["failures_missed"] == 0
    # the loss of suction itself (all cups vented) is found within 2 joint periods (16 ms; the
    # sensor's lag puts the 95 %-of-rise point 3-12 ms after the venting)
    assert acc["vs_venting"]["within_2_joint_periods"] >= 0.95
    assert acc["vs_venting"]["error_min_s"] > -0.006  # never before the cups vent
    # the cell's true separation is the loss of the grasp (no cup holding: lips off the face or
    # vented), which the rule finds as it finds the venting: a few ms late, never early
    assert acc["vs_separation"]["within_2_joint_periods"] >= 0.95
    assert acc["vs_separation"]["error_min_s"] > -0.006
    assert acc["vs_separation"]["within_2_t_step"] >= 0.95
