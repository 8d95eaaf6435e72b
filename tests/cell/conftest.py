"""Shared fixtures for the virtual-cell tests: one composed config, robot, cell and runners."""

from __future__ import annotations

import pytest

from gompst.cell.lift import LiftRunner
from gompst.cell.params import CellParams
from gompst.config import compose_params, regime_view
from gompst.robot.model import RobotModel, load_robot


@pytest.fixture(scope="session")
def params():
    return regime_view(compose_params())


@pytest.fixture(scope="session")
def robot(params) -> RobotModel:
    return load_robot(params.robot, params.gripper)


@pytest.fixture(scope="session")
def cell(params) -> CellParams:
    return CellParams.from_config(params.cell)


@pytest.fixture(scope="session")
def runner(robot, params) -> LiftRunner:
    return LiftRunner.from_params(robot, params)
