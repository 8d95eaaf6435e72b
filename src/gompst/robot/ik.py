"""Inverse kinematics of the ``suction_tool`` frame: Levenberg–Marquardt on pinocchio Jacobians.

Residual (world frame, the target minus the current pose):

- position, 3 rows: ``p_target − p`` (m), Jacobian the world-aligned linear frame Jacobian;
- full orientation, 3 rows: ``log3(R_target Rᵀ)`` (rad), Jacobian the world angular Jacobian;
- or, with ``free_axis_rotation=True`` (a suction cup does not care about its yaw about the
  suction normal), the tilt of the tool z axis only: ``z_target − z`` (3 rows of rank 2, exact
  Jacobian ``−[z]× J_ω``), so the task has 5 independent rows and the rotation about tool z stays
  free (it follows the seed). The reported rotation error is then the angle between the z axes.

Each iteration solves ``(JᵀJ + λI) δq = Jᵀe`` and accepts the step only if the residual norm
decreases (λ shrinks on success, grows on rejection). Steps are projected onto the joint limits
``[q_min, q_max]``. If the seed does not converge, seeded random restarts inside the limits are
tried. Typical cost from a near seed: a few iterations, ≈0.1 ms (see benchmarks/README.md).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from gompst.robot.model import RobotModel

__all__ = [
    "IKResult",
    "IKStatus",
    "UnreachablePose",
    "format_pose",
    "solve_ik",
    "solve_ik_or_raise",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class IKStatus(enum.Enum):
    """Outcome of :func:`solve_ik`."""

    SUCCESS = "success"
    UNREACHABLE = "unreachable"  # no attempt converged, not even with the joint limits lifted
    JOINT_LIMITS = "joint_limits"  # reachable from the seed only by leaving the joint limits


@dataclass(frozen=True)
class IKResult:
    """Result of an IK solve. ``q`` (6,) rad is the best configuration found (within limits)."""

    status: IKStatus
    q: np.ndarray
    position_error_m: float
    rotation_error_rad: float
    iterations: int

    @property
    def ok(self) -> bool:
        return self.status is IKStatus.SUCCESS


class UnreachablePose(RuntimeError):
    """Raised by :func:`solve_ik_or_raise`; the message gives the pose and the best errors."""

    def __init__(self, target: pin.SE3, result: IKResult, free_axis_rotation: bool):
        self.target = target
        self.result = result
        mode = "free rotation about tool z" if free_axis_rotation else "full orientation"
        super().__init__(
            f"IK failed ({result.status.value}, {mode}) for tool pose {format_pose(target)}: "
            f"best position error {result.position_error_m:.3g} m, rotation error "
            f"{result.rotation_error_rad:.3g} rad after {result.iterations} iterations"
        )


def format_pose(pose: pin.SE3) -> str:
    """Human-readable ``xyz=[..] m, rpy=[..] rad`` for messages."""
    xyz = np.array2string(np.asarray(pose.translation), precision=4, separator=", ")
    rpy = np.array2string(pin.rpy.matrixToRpy(pose.rotation), precision=4, separator=", ")
    return f"xyz={xyz} m, rpy={rpy} rad"


def _tilt_error(z: np.ndarray, z_target: np.ndarray) -> np.ndarray:
    """World rotation vector (3,) that turns ``z`` onto ``z_target`` by the shortest arc."""
    cross = np.cross(z, z_target)
    sin = np.linalg.norm(cross)
    cos = float(z @ z_target)
    angle = np.arctan2(sin, cos)
    if sin < 1e-12:
        if cos > 0:
            return np.zeros(3)
        # Antiparallel: any axis orthogonal to z works.
        axis = np.cross(z, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(z, [0.0, 1.0, 0.0])
        return np.pi * axis / np.linalg.norm(axis)
    return angle * cross / sin


class _Solver:
    """One LM run; holds the per-call scratch (Data, target) — never shared across calls."""

    def __init__(self, robot: RobotModel, target: pin.SE3, free_axis: bool, data: pin.Data):
        self.model = robot.model
        self.data = data
        self.fid = robot.tool_frame_id
        self.p_t = np.array(target.translation)
        self.r_t = np.array(target.rotation)
        self.free_axis = free_axis

    def residual(self, q: np.ndarray) -> tuple[np.ndarray, float, float, np.ndarray]:
        """(e, position error m, rotation error rad, tool rotation) at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        pose = self.data.oMf[self.fid]
        rot = pose.rotation
        e_p = self.p_t - pose.translation
        if self.free_axis:
            z = rot[:, 2]
            e_r = self.r_t[:, 2] - z
            e_w = _tilt_error(z, self.r_t[:, 2])
        else:
            e_w = pin.log3(self.r_t @ rot.T)
            e_r = e_w
        e = np.concatenate([e_p, e_r])
        return e, float(np.linalg.norm(e_p)), float(np.linalg.norm(e_w)), rot

    def jacobian(self, q: np.ndarray, rot: np.ndarray) -> np.ndarray:
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.fid, _LWA)
        if self.free_axis:
            # dz = δθ × z = −[z]× J_ω δq (exact Jacobian of the tool z axis).
            z = rot[:, 2]
            jz = np.cross(jac[3:].T, z).T
            return np.vstack([jac[:3], jz])
        return jac


def _run(
    solver: _Solver,
    q0: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    max_iterations: int,
    pos_tol: float,
    rot_tol: float,
) -> tuple[np.ndarray, float, float, int, bool]:
    q = np.clip(q0, q_min, q_max)
    e, ep, er, rot = solver.residual(q)
    cost = float(e @ e)
    lam = 1e-4
    eye = np.eye(q.size)
    jac = solver.jacobian(q, rot)
    it = 0
    while it < max_iterations:
        if ep <= pos_tol and er <= rot_tol:
            return q, ep, er, it, True
        it += 1
        jtj = jac.T @ jac
        grad = jac.T @ e
        step = np.linalg.solve(jtj + lam * eye, grad)
        q_new = np.clip(q + step, q_min, q_max)
        e_new, ep_new, er_new, rot_new = solver.residual(q_new)
        cost_new = float(e_new @ e_new)
        if cost_new < cost:
            q, e, ep, er, cost = q_new, e_new, ep_new, er_new, cost_new
            jac = solver.jacobian(q, rot_new)
            lam = max(lam * 0.1, 1e-9)
        else:
            lam *= 10.0
            if lam > 1e6:
                break
    return q, ep, er, it, ep <= pos_tol and er <= rot_tol


def solve_ik(
    robot: RobotModel,
    target: pin.SE3,
    q_seed: np.ndarray,
    free_axis_rotation: bool = False,
    *,
    restarts: int = 8,
    max_iterations: int = 60,
    position_tol_m: float = 1e-6,
    rotation_tol_rad: float = 1e-6,
    rng: np.random.Generator | None = None,
    data: pin.Data | None = None,
) -> IKResult:
    """Tool pose ``target`` (world ``SE3``) → joint configuration, starting at ``q_seed`` (6,).

    ``restarts`` extra attempts start from uniform random configurations inside the joint limits,
    drawn from ``rng`` (default ``np.random.default_rng(0)``, so a call is deterministic).
    Returns :class:`IKResult`; the status is ``SUCCESS`` when the position error is at most
    ``position_tol_m`` and the orientation error (tilt of the z axis only, with
    ``free_axis_rotation``) at most ``rotation_tol_rad``.
    """
    if not isinstance(target, pin.SE3):
        raise TypeError(f"solve_ik: target must be a pinocchio.SE3, got {type(target).__name__}")
    q_seed = np.asarray(q_seed, dtype=float)
    if q_seed.shape != (robot.nq,) or not np.all(np.isfinite(q_seed)):
        raise ValueError(f"solve_ik: q_seed must be {robot.nq} finite numbers, got {q_seed}")
    if not np.all(np.isfinite(target.homogeneous)):
        raise ValueError("solve_ik: target pose has non-finite entries")
    data = data if data is not None else robot.new_data()
    solver = _Solver(robot, target, free_axis_rotation, data)
    q_min, q_max = robot.q_min, robot.q_max
    total_it = 0
    best: tuple[float, np.ndarray, float, float] | None = None
    for attempt in range(restarts + 1):
        if attempt == 0:
            q0 = q_seed
        else:
            rng = rng if rng is not None else np.random.default_rng(0)
            q0 = rng.uniform(q_min, q_max)
        q, ep, er, it, ok = _run(
            solver, q0, q_min, q_max, max_iterations, position_tol_m, rotation_tol_rad
        )
        total_it += it
        if ok:
            return IKResult(IKStatus.SUCCESS, q, ep, er, total_it)
        score = ep + er * 0.1
        if best is None or score < best[0]:
            best = (score, q, ep, er)
    assert best is not None
    _, q, ep, er = best
    # Diagnose: does the pose have a solution once the joint limits are lifted (same seed)?
    free_min = np.full_like(q_min, -np.inf)
    free_max = np.full_like(q_max, np.inf)
    *_, it, free_ok = _run(
        solver, q_seed, free_min, free_max, max_iterations, position_tol_m, rotation_tol_rad
    )
    total_it += it
    status = IKStatus.JOINT_LIMITS if free_ok else IKStatus.UNREACHABLE
    return IKResult(status, q, ep, er, total_it)


def solve_ik_or_raise(
    robot: RobotModel,
    target: pin.SE3,
    q_seed: np.ndarray,
    free_axis_rotation: bool = False,
    **kwargs,
) -> np.ndarray:
    """Like :func:`solve_ik` but returns ``q`` (6,) or raises :class:`UnreachablePose`."""
    result = solve_ik(robot, target, q_seed, free_axis_rotation, **kwargs)
    if not result.ok:
        raise UnreachablePose(target, result, free_axis_rotation)
    return result.q
