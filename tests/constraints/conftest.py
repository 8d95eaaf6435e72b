"""Fixtures of the suction-constraint tests: the robot and random smooth trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.config import REPO_ROOT, load_params
from gompst.robot.model import load_robot_from_params


@pytest.fixture(scope="session")
def params():
    return load_params(REPO_ROOT / "params.yaml")


@pytest.fixture(scope="session")
def robot(params):
    return load_robot_from_params(params)


def random_trajectory(robot, n: int, seed: int, scale: float = 1.0):
    """(q, qd, qdd) each (n, 6): home pose plus smooth random motion (rad, rad/s, rad/s²)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)[:, None]
    freq = rng.uniform(0.5, 2.0, size=(1, 6))
    phase = rng.uniform(0, 2 * np.pi, size=(1, 6))
    amp = scale * rng.uniform(0.1, 0.4, size=(1, 6))
    w = 2 * np.pi * freq
    q = robot.home_q[None, :] + amp * np.sin(w * t + phase)
    qd = amp * w * np.cos(w * t + phase)
    qdd = -amp * w**2 * np.sin(w * t + phase)
    return q, qd, qdd


def fd_dense_jacobian(fn, q, qd, qdd, eps: float = 1e-6) -> np.ndarray:
    """Central-difference (M, N*18) Jacobian of ``fn(q, qd, qdd) -> (M,)``."""
    x = np.concatenate([q, qd, qdd], axis=1)  # (N, 18)
    n = x.shape[0]
    cols = []
    for k in range(n):
        for d in range(18):
            xp = x.copy()
            xm = x.copy()
            xp[k, d] += eps
            xm[k, d] -= eps
            fp = fn(xp[:, :6], xp[:, 6:12], xp[:, 12:])
            fm = fn(xm[:, :6], xm[:, 6:12], xm[:, 12:])
            cols.append((fp - fm) / (2 * eps))
    return np.stack(cols, axis=1)


@pytest.fixture(scope="session")
def make_trajectory():
    return random_trajectory


@pytest.fixture(scope="session")
def fd_jacobian():
    return fd_dense_jacobian
