"""GOMP-ST's learned suction constraint ``g_θ(s_{t−h+1}, …, s_t; m) ≤ d_safe`` (paper §4.2).

One row per waypoint ``t = 0..N−1``. Row ``t`` reads the window of the ``h`` specific-force samples
ending at ``t`` (oldest first); samples before the start are ``s_0`` (the paper's padding rule:
``x_{−k} := x_0``), so ``index[t, j] = max(t − h + 1 + j, 0)`` and the padded slots each carry
their own partial derivative (summed by :meth:`ConstraintValue.dense_jacobian`).

The Jacobian is the chain rule of the network's input gradient, computed for all windows in one
batched reverse pass (rows are independent: ``∂(Σ_t g_t)/∂X_t = ∂g_t/∂X_t``), and the analytic
specific-force Jacobian ``∂s_t/∂x_t`` (3, 18) of :mod:`gompst.robot.specific_force`. The network
is evaluated in float64 so the linearisation agrees with finite differences.
"""

from __future__ import annotations

import contextlib
import copy
from pathlib import Path

import numpy as np
import torch

from gompst.constraints.base import STATE_DIM, ConstraintValue
from gompst.constraints.suction import (
    SpecificForceJacobianFn,
    check_trajectory,
    default_value_fn,
    trajectory_specific_force,
)
from gompst.learn.mlp import SuctionMLP
from gompst.learn.modelfile import LoadedModel, ModelFileError, load_model
from gompst.robot.model import RobotModel


def window_index(n_waypoints: int, h: int) -> np.ndarray:
    """(N, h) waypoint index of each window slot, oldest first, start-padded with 0."""
    t = np.arange(n_waypoints)[:, None]
    j = np.arange(h)[None, :]
    return np.maximum(t - h + 1 + j, 0)


def network_inputs(s: np.ndarray, mass_kg: float, h: int) -> np.ndarray:
    """(N, 3h+1) network inputs of every waypoint window of the (N, 3) specific forces ``s``."""
    idx = window_index(s.shape[0], h)
    windows = s[idx].reshape(s.shape[0], 3 * h)
    return np.concatenate([windows, np.full((s.shape[0], 1), float(mass_kg))], axis=1)


@contextlib.contextmanager
def _single_thread():
    """Run torch ops on one intra-op thread, restoring the previous count afterwards.

    The batches here are small (N ≈ 60 windows): on a loaded 2-core machine torch's thread pool
    made one forward pass of a 128-wide network take ~26 ms instead of ~0.4 ms single-threaded."""
    n = torch.get_num_threads()
    if n == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


class LearnedSuctionConstraint:
    """``g_θ(window; m) ≤ d_safe`` at every waypoint, with its window Jacobian.

    ``model``: a :class:`LoadedModel`, a path to a model's ``.pt`` file, or a bare
    :class:`SuctionMLP` (then ``t_step_s`` cannot be checked). ``mass_kg``: held mass (kg).
    ``d_safe`` in [0, 1). ``t_step_s``: the trajectory's waypoint spacing; if given it must equal
    the model's (``ModelFileError`` otherwise), since the window spans ``h × t_step``.
    ``jacobian_fn`` replaces :func:`gompst.robot.specific_force.specific_force_jacobian`.

    ``scale``: ``"probability"`` gives rows ``g_θ ≤ d_safe``; ``"logit"`` gives the equivalent rows
    ``logit g_θ ≤ logit d_safe`` (the same feasible set, since the sigmoid is monotone). The planner
    linearises in logit space: a confident network's sigmoid saturates, so far inside the failure
    region ``∂g/∂s`` vanishes and the SQP gets no direction back to safety; the logit's gradient
    does not vanish.
    """

    name = "learned_suction"

    def __init__(
        self,
        robot: RobotModel,
        model: LoadedModel | SuctionMLP | str | Path,
        mass_kg: float,
        d_safe: float,
        *,
        t_step_s: float | None = None,
        jacobian_fn: SpecificForceJacobianFn | None = None,
        scale: str = "probability",
    ) -> None:
        if isinstance(model, str | Path):
            model = load_model(model, expected_t_step_s=t_step_s)
        if isinstance(model, LoadedModel):
            if t_step_s is not None and abs(model.card.t_step_s - float(t_step_s)) > 1e-9:
                raise ModelFileError(
                    model.path,
                    f"model was trained with t_step_s={model.card.t_step_s}, "
                    f"the trajectory uses {t_step_s}",
                )
            module = model.module
        elif isinstance(model, SuctionMLP):
            module = model
        else:
            raise TypeError(f"model must be a LoadedModel, SuctionMLP or path, got {type(model)}")
        if not (np.isfinite(mass_kg) and mass_kg > 0):
            raise ValueError(f"mass_kg must be > 0, got {mass_kg}")
        if not (0.0 <= d_safe < 1.0):
            raise ValueError(f"d_safe must be in [0, 1), got {d_safe}")
        if scale not in ("probability", "logit"):
            raise ValueError(f"scale must be 'probability' or 'logit', got {scale!r}")
        if scale == "logit" and d_safe <= 0.0:
            raise ValueError("d_safe must be > 0 with scale='logit' (logit 0 is -inf)")
        self.scale = scale
        self.robot = robot
        self.h = module.h
        self.mass_kg = float(mass_kg)
        self.d_safe = float(d_safe)
        self._net = copy.deepcopy(module).double().eval()
        for p in self._net.parameters():
            p.requires_grad_(False)
        self._jacobian_fn = jacobian_fn

    @property
    def upper_bound(self) -> float:
        """The row bound in the constraint's scale: d_safe, or logit(d_safe)."""
        if self.scale == "logit":
            return float(np.log(self.d_safe) - np.log1p(-self.d_safe))
        return self.d_safe

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        return self._net.logits(x) if self.scale == "logit" else self._net(x)

    def row_values(self, s: np.ndarray) -> np.ndarray:
        """(N,) row values (probability or logit, per ``scale``) of the (N, 3) specific forces."""
        x = network_inputs(np.asarray(s, dtype=float), self.mass_kg, self.h)
        with torch.no_grad(), _single_thread():
            return self._forward(torch.from_numpy(x)).numpy()

    def probabilities(self, s: np.ndarray) -> np.ndarray:
        """(N,) g_θ of every waypoint window of the (N, 3) specific forces ``s`` (m/s²)."""
        x = network_inputs(np.asarray(s, dtype=float), self.mass_kg, self.h)
        with torch.no_grad(), _single_thread():
            return self._net(torch.from_numpy(x)).numpy()

    def value_and_input_gradient(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row values (N,) (g_θ or its logit, per ``scale``) and their gradient per window slot
        (N, h, 3), one batched reverse pass."""
        x = torch.from_numpy(network_inputs(np.asarray(s, dtype=float), self.mass_kg, self.h))
        x.requires_grad_(True)
        with torch.enable_grad(), _single_thread():
            g = self._forward(x)
            (grad,) = torch.autograd.grad(g.sum(), x)
        n = s.shape[0]
        return g.detach().numpy(), grad[:, : 3 * self.h].numpy().reshape(n, self.h, 3)

    def _labels(self, n: int) -> tuple[str, ...]:
        return tuple(f"suction g_theta waypoint {t}" for t in range(n))

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Rows (N,) g_θ ≤ d_safe (or their logits); index (N, h); jacobian (N, h, 18)."""
        sf = trajectory_specific_force(self.robot, q, qd, qdd, self._jacobian_fn)
        n = sf.s.shape[0]
        g, dg_ds = self.value_and_input_gradient(sf.s)
        idx = window_index(n, self.h)
        jac = (dg_ds[:, :, None, :] @ sf.ds_dx[idx])[:, :, 0, :]  # (N, h, 18)
        return ConstraintValue(
            value=g,
            upper=np.full(n, self.upper_bound),
            index=idx,
            jacobian=jac,
            labels=self._labels(n),
        )

    def values(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Like :meth:`evaluate` with a zero Jacobian (no derivative computations)."""
        q, qd, qdd = check_trajectory(q, qd, qdd)
        if self._jacobian_fn is not None:
            s = np.asarray(self._jacobian_fn(self.robot, q, qd, qdd).s).reshape(-1, 3)
        else:
            s = default_value_fn()(self.robot, q, qd, qdd)
        n = s.shape[0]
        return ConstraintValue(
            value=self.row_values(s),
            upper=np.full(n, self.upper_bound),
            index=window_index(n, self.h),
            jacobian=np.zeros((n, self.h, STATE_DIM)),
            labels=self._labels(n),
        )


def g_along_trajectory(
    robot: RobotModel, model_path: Path | str, mass_kg: float, traj, d_safe: float = 0.5
) -> np.ndarray:
    """(N,) g_θ of the learned model at each waypoint of ``traj`` (a
    :class:`gompst.planner.trajectory.Trajectory`; window ending at each waypoint), as the
    planner sees it. Raises :class:`ModelFileError` for a model that cannot be used."""
    from gompst.robot.specific_force import specific_force

    constraint = LearnedSuctionConstraint(
        robot, model_path, mass_kg=mass_kg, d_safe=d_safe, t_step_s=float(traj.t_step_s)
    )
    return constraint.probabilities(specific_force(robot, traj.q, traj.qd, traj.qdd))
