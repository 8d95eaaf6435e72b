"""Fixtures of the planner tests: the robot, a shared QP cache, and a hand-built suction network.

The network is a *known* synthetic suction model written as an ELU MLP (no training): its logit
is ``β · (mean over the window of (|s_x| + |s_y|) − a_thr)``, i.e. the grasp fails when the mean
lateral (shear) specific force of the last ``h`` samples exceeds ``a_thr`` m/s² — history-dependent
like the learned one (it ignores the mass input), with a closed form to check against.
``ELU(u) + ELU(−u)`` is a smooth ``|u|`` (exactly ``|u|`` away from 0).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gompst.config import load_params, settings
from gompst.learn.mlp import SuctionMLP, input_size
from gompst.learn.modelfile import ModelCard, save_model
from gompst.planner import PlannerSettings, QPCache
from gompst.problem import JointGoal, Problem
from gompst.robot.model import load_robot_from_params

SHEAR_THRESHOLD_M_S2 = 2.0
STEEPNESS = 2.0


def shear_network(h: int, threshold_m_s2: float = SHEAR_THRESHOLD_M_S2) -> SuctionMLP:
    """The synthetic shear model above as a ``SuctionMLP(h, (4h,))``."""
    net = SuctionMLP(h, (4 * h,))
    first, out = net.net[0], net.net[2]
    with torch.no_grad():
        first.weight.zero_()
        first.bias.zero_()
        out.weight.zero_()
        for j in range(h):
            for k, comp in enumerate((0, 1)):  # s_x, s_y of slot j
                for sign_i, sign in enumerate((1.0, -1.0)):
                    unit = 4 * j + 2 * k + sign_i
                    first.weight[unit, 3 * j + comp] = sign
                    out.weight[0, unit] = STEEPNESS / h
        out.bias.fill_(-STEEPNESS * threshold_m_s2)
    return net


def shear_probability_closed_form(
    s_window: np.ndarray, threshold_m_s2: float = SHEAR_THRESHOLD_M_S2
) -> np.ndarray:
    """Closed form of the synthetic model for windows (..., h, 3) (ELU pairs → smooth |u|)."""

    def elu(u):
        return np.where(u > 0, u, np.expm1(np.minimum(u, 0.0)))

    lat = s_window[..., :2]
    smooth_abs = elu(lat) + elu(-lat)
    mean = smooth_abs.sum(axis=(-1, -2)) / s_window.shape[-2]
    return 1.0 / (1.0 + np.exp(-STEEPNESS * (mean - threshold_m_s2)))


def write_shear_model(
    path, h: int, t_step_s: float, threshold_m_s2: float = SHEAR_THRESHOLD_M_S2
) -> None:
    net = shear_network(h, threshold_m_s2)
    n = input_size(h)
    card = ModelCard(
        h=h,
        t_step_s=t_step_s,
        hidden_sizes=(4 * h,),
        normalisation={"mean": [0.0] * n, "std": [1.0] * n},
        training_data_hash="synthetic-shear-test-model",
    )
    save_model(path, net, card)


@pytest.fixture(scope="session")
def params():
    return load_params("params.yaml")


@pytest.fixture(scope="session")
def robot(params):
    return load_robot_from_params(params)


@pytest.fixture(scope="session")
def planner_settings(params):
    """The committed ``planner`` settings."""
    return settings(params, "planner", PlannerSettings)


def make_joint_problem(start, goal, obstacles=(), name="test") -> Problem:
    """A problem with a joint goal and the paper's block (100 mm footprint, steel)."""
    return Problem(name, start, JointGoal(goal), tuple(obstacles), (0.100, 0.100), 7850.0)


@pytest.fixture(scope="session")
def joint_problem():
    """The :func:`make_joint_problem` function (a fixture, see ``shear_probability``)."""
    return make_joint_problem


@pytest.fixture(scope="session")
def qp_cache():
    return QPCache(max_entries=32)


@pytest.fixture(scope="session")
def shear_model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("models") / "h6" / "model.pt"
    write_shear_model(path, h=6, t_step_s=0.024)
    return path


@pytest.fixture(scope="session")
def loose_shear_model_path(tmp_path_factory):
    """Shear model with a 12 m/s² threshold: tilted tools at rest stay below it."""
    path = tmp_path_factory.mktemp("models_loose") / "h6" / "model.pt"
    write_shear_model(path, h=6, t_step_s=0.024, threshold_m_s2=12.0)
    return path


@pytest.fixture(scope="session")
def shear_probability():
    """:func:`shear_probability_closed_form`: the synthetic model's g for windows (..., h, 3).
    A fixture rather than an import: ``from conftest import`` picks whichever directory's
    conftest module was imported first when several test directories run together."""
    return shear_probability_closed_form


@pytest.fixture(scope="session")
def shear_model_writer():
    """The :func:`write_shear_model` function, for tests that need a model of their own."""
    return write_shear_model
