"""Fixtures of the UR backend tests: the paper regime, its lift runner, the simulated UR."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gompst.cell.lift import LiftRunner
from gompst.config import compose_params, regime_view
from gompst.hardware.session import hardware_settings, open_ur_cell
from gompst.robot.model import load_robot_from_params


@pytest.fixture(scope="session")
def hw_params():
    return regime_view(compose_params(), "paper")


@pytest.fixture(scope="session")
def hw_robot(hw_params):
    return load_robot_from_params(hw_params)


@pytest.fixture(scope="session")
def hw_runner(hw_robot, hw_params) -> LiftRunner:
    return LiftRunner.from_params(hw_robot, hw_params)


@pytest.fixture(scope="session")
def hw_settings(hw_params):
    cfg = hardware_settings(hw_params, "simulated")
    # a quicker lowering than the lab's (not recorded; keeps the tests short)
    return dataclasses.replace(
        cfg, lift=dataclasses.replace(cfg.lift, lower_a_max=2.0, lower_j_max=30.0)
    )


@pytest.fixture
def open_sim(hw_params, hw_robot, hw_runner, hw_settings):
    """``open_sim(request, start_offset=None, settings=None) -> OpenCell`` at the lift's start."""

    def make(request, start_offset=None, settings=None):
        settings = settings or hw_settings
        start = hw_runner.setpoints(request, settings.period_s).q[0]
        if start_offset is not None:
            start = start + np.asarray(start_offset)
        return open_ur_cell(
            hw_params, hw_robot, settings, scene=hw_runner.scene(request.mass_kg), start_q=start
        )

    return make
