"""Shared fixtures for the virtual-cell tests: the composed config (headline regime, and every
regime in turn for the properties each must keep), robot, cell and runners."""

from __future__ import annotations

import pytest

from gompst.cell.lift import LiftRunner
from gompst.cell.params import CellParams
from gompst.config import compose_params, regime_view, regimes
from gompst.robot.model import RobotModel, load_robot_from_params


@pytest.fixture(scope="session")
def params():
    """The strong regime's view: the unit tests of the cell's physics were written against its
    values; the paper regime has its own fixtures below and the regime-wide tests."""
    return regime_view(compose_params(), "strong")


@pytest.fixture(scope="session", params=regimes(compose_params()))
def regime_params(request):
    """The composed parameters as the view of each regime of ``experiment.regimes`` in turn."""
    return regime_view(compose_params(), request.param)


@pytest.fixture(scope="session")
def regime_runner(robot, regime_params) -> LiftRunner:
    """A lift runner in each regime's cell in turn (tests of properties every regime keeps)."""
    return LiftRunner.from_params(robot, regime_params)


@pytest.fixture(scope="session")
def strong_runner(runner) -> LiftRunner:
    """A lift runner in the strong cell (properties only that regime has)."""
    return runner


@pytest.fixture(scope="session")
def paper_runner(robot) -> LiftRunner:
    """A lift runner in the paper cell (the headline regime)."""
    return LiftRunner.from_params(robot, regime_view(compose_params(), "paper"))


@pytest.fixture(scope="session")
def robot(params) -> RobotModel:
    return load_robot_from_params(params)


@pytest.fixture(scope="session")
def cell(params) -> CellParams:
    return CellParams.from_config(params.cell)


@pytest.fixture(scope="session")
def runner(robot, params) -> LiftRunner:
    return LiftRunner.from_params(robot, params)
