"""Shared fixtures for the robot-layer tests: one composed config and one robot model."""

from __future__ import annotations

import pytest

from gompst.config import compose_params, regime_view
from gompst.robot.model import RobotModel, load_robot_from_params


@pytest.fixture(scope="session")
def params():
    return regime_view(compose_params())


@pytest.fixture(scope="session")
def robot(params) -> RobotModel:
    return load_robot_from_params(params)
