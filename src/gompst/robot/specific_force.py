"""Specific force at the suction tool and its Jacobian w.r.t. (q, qd, qdd).

The specific force is what an accelerometer mounted at the ``suction_tool`` origin would read,
expressed in the tool frame (z along the suction normal, out of the gripper towards the object):

    s = R_toolᵀ (a_tool − g)                                       (3,) m/s²

with ``a_tool`` the *classical* acceleration (second time derivative of the tool origin's world
position) and ``g = model.gravity.linear`` (world, (0, 0, −9.81)). At rest with a top-down tool
(tool z = world −z) this is ``s = (0, 0, −9.81)``.

Working in the tool's LOCAL frame, with ``v, ω`` the LOCAL linear/angular velocity and ``a`` the
linear part of the LOCAL *spatial* acceleration (pinocchio's convention):

    s = a + ω × v − Rᵀ g

The Jacobian uses pinocchio's analytic kinematics derivatives in LOCAL (its LOCAL_WORLD_ALIGNED
derivatives have had bugs, pinocchio issue 2702; the ω × v terms as in crocoddyl's 3-D contact
model) plus

    d(ω × v) = −[v]× dω + [ω]× dv,        d(−Rᵀ g)/dq = −[Rᵀ g]× J_ω

(a LOCAL perturbation δθ = J_ω δq rotates the tool: R → R exp([δθ]×), so Rᵀ g → Rᵀ g + (Rᵀ g) × δθ).
Every result is checked against finite differences in ``tests/robot/test_specific_force.py``.

All functions take joint arrays of shape (N, 6) (a trajectory of N waypoints) or (6,) (one
waypoint; the outputs then drop the leading axis). They reuse one ``pinocchio.Data`` per call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from gompst.robot.model import RobotModel

__all__ = ["SpecificForceJacobian", "specific_force", "specific_force_jacobian"]

_LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class SpecificForceJacobian:
    """Specific force and its partial derivatives (tool frame, m/s²).

    Shapes for N waypoints: ``s`` (N, 3); ``d_q`` (N, 3, 6) in m/s² per rad; ``d_qd`` (N, 3, 6)
    in m/s² per rad/s; ``d_qdd`` (N, 3, 6) in m/s² per rad/s². For a single (6,) waypoint the
    leading axis is dropped.
    """

    s: np.ndarray
    d_q: np.ndarray
    d_qd: np.ndarray
    d_qdd: np.ndarray


def _as_batch(robot: RobotModel, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    arrays = []
    for name, value in (("q", q), ("qd", qd), ("qdd", qdd)):
        arr = np.asarray(value, dtype=float)
        single = arr.ndim == 1
        arr2 = arr.reshape(1, -1) if single else arr
        if arr2.ndim != 2 or arr2.shape[1] != robot.nq:
            raise ValueError(
                f"specific force: '{name}' must have shape (N, {robot.nq}) or "
                f"({robot.nq},), got {arr.shape}"
            )
        if not np.all(np.isfinite(arr2)):
            raise ValueError(f"specific force: '{name}' contains non-finite values")
        arrays.append((np.ascontiguousarray(arr2), single))
    shapes = {a.shape for a, _ in arrays}
    singles = {s for _, s in arrays}
    if len(shapes) != 1 or len(singles) != 1:
        raise ValueError(
            "specific force: q, qd, qdd must have the same shape, got "
            f"{[a.shape for a, _ in arrays]}"
        )
    return arrays[0][0], arrays[1][0], arrays[2][0], arrays[0][1]


def _tool_terms(robot: RobotModel, data: pin.Data | None):
    """(model, data, tool frame id, its parent joint, R_joint→frame, gravity (3,)) for a run."""
    model = robot.model
    frame = model.frames[robot.tool_frame_id]
    return (
        model,
        data if data is not None else robot.new_data(),
        robot.tool_frame_id,
        frame.parentJoint,
        frame.placement.rotation,
        model.gravity.linear.copy(),
    )


def _skew_batch(w: np.ndarray) -> np.ndarray:
    """(N, 3) vectors → (N, 3, 3) cross-product matrices."""
    out = np.zeros((w.shape[0], 3, 3))
    out[:, 0, 1] = -w[:, 2]
    out[:, 0, 2] = w[:, 1]
    out[:, 1, 0] = w[:, 2]
    out[:, 1, 2] = -w[:, 0]
    out[:, 2, 0] = -w[:, 1]
    out[:, 2, 1] = w[:, 0]
    return out


def specific_force(
    robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, data: pin.Data | None = None
) -> np.ndarray:
    """Specific force ``s`` (N, 3) (or (3,)) at the tool origin, tool frame, m/s².

    ``q`` rad, ``qd`` rad/s, ``qdd`` rad/s², each (N, 6) or (6,).
    """
    qb, vb, ab, single = _as_batch(robot, q, qd, qdd)
    model, data, fid, joint, r_jf, g = _tool_terms(robot, data)
    n = qb.shape[0]
    a_c = np.empty((n, 3))
    rot_joint = np.empty((n, 3, 3))
    fk = pin.forwardKinematics
    cls = pin.getFrameClassicalAcceleration
    omi = data.oMi
    for k in range(n):
        fk(model, data, qb[k], vb[k], ab[k])
        a_c[k] = cls(model, data, fid, _LOCAL).linear
        rot_joint[k] = omi[joint].rotation
    # Rᵀ g with R = R_joint R_jf, i.e. R_jfᵀ (R_jointᵀ g).
    g_local = (rot_joint.transpose(0, 2, 1) @ g) @ r_jf
    out = a_c - g_local
    return out[0] if single else out


def specific_force_jacobian(
    robot: RobotModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, data: pin.Data | None = None
) -> SpecificForceJacobian:
    """Specific force and its Jacobians w.r.t. ``q``, ``qd`` and ``qdd``; see the module text.

    ``q`` rad, ``qd`` rad/s, ``qdd`` rad/s², each (N, 6) or (6,). Returns
    :class:`SpecificForceJacobian` with ``s`` (N, 3) and ``d_q``, ``d_qd``, ``d_qdd`` (N, 3, 6).
    """
    qb, vb, ab, single = _as_batch(robot, q, qd, qdd)
    model, data, fid, joint, r_jf, g = _tool_terms(robot, data)
    n = qb.shape[0]
    dv_dq = np.empty((n, 6, 6))
    da_dq = np.empty((n, 6, 6))
    da_dv = np.empty((n, 6, 6))
    jac = np.empty((n, 6, 6))
    vel = np.empty((n, 6))
    acc_lin = np.empty((n, 3))
    rot_joint = np.empty((n, 3, 3))
    fkd = pin.computeForwardKinematicsDerivatives
    fad = pin.getFrameAccelerationDerivatives
    fvel = pin.getFrameVelocity
    facc = pin.getFrameAcceleration
    omi = data.oMi
    # Tight loop: only pinocchio calls and copies; all algebra is vectorised below.
    for k in range(n):
        fkd(model, data, qb[k], vb[k], ab[k])
        dv_dq[k], da_dq[k], da_dv[k], jac[k] = fad(model, data, fid, _LOCAL)
        vel[k] = fvel(model, data, fid, _LOCAL).vector
        acc_lin[k] = facc(model, data, fid, _LOCAL).linear
        rot_joint[k] = omi[joint].rotation
    g_local = (rot_joint.transpose(0, 2, 1) @ g) @ r_jf
    lin_v = vel[:, :3]
    ang_w = vel[:, 3:]
    s = acc_lin + np.cross(ang_w, lin_v) - g_local
    sk_v = _skew_batch(lin_v)
    sk_w = _skew_batch(ang_w)
    j_lin = jac[:, :3]
    j_ang = jac[:, 3:]
    # d(ω×v) = −[v]× dω + [ω]× dv; gravity term −[Rᵀg]× J_ω on q.
    d_q = da_dq[:, :3] - sk_v @ dv_dq[:, 3:] + sk_w @ dv_dq[:, :3] - _skew_batch(g_local) @ j_ang
    d_qd = da_dv[:, :3] - sk_v @ j_ang + sk_w @ j_lin
    d_qdd = j_lin.copy()
    if single:
        return SpecificForceJacobian(s[0], d_q[0], d_qd[0], d_qdd[0])
    return SpecificForceJacobian(s, d_q, d_qd, d_qdd)
