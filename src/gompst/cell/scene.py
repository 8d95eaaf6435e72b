"""The cell's MuJoCo scene, built programmatically (``mujoco.MjSpec``) from the robot model.

The UR5 kinematic chain and link inertias are taken from example-robot-data's URDF through the
pinocchio model of :func:`gompst.robot.model.load_robot` (so the cell and the planner share one
description). Collision shapes are capsules along the links. The gripper body's frame *is* the
``suction_tool`` frame (origin at the cup-lip plane centre, z out of the gripper towards the
block). The steel block is a free body whose frame is at its centroid with axes aligned to the
tool frame when grasped; it is held only by the suction model's forces (no MuJoCo contact with
the gripper). Obstacles are static boxes; a floor plane at z = 0.

Contact filtering: arm/gripper geoms (contype 1) and the block (contype 2) touch only obstacles
and the floor (conaffinity 3); nothing else collides, so every contact is an event to report.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from gompst.robot.model import JOINT_NAMES, BlockSpec, RobotModel

ARM_LINK_RADII_M = (0.060, 0.054, 0.045, 0.040, 0.040, 0.035)  # UR5 link tube radii (approx.)
GRIPPER_BODY = "gripper"
BLOCK_BODY = "block"
FLOOR_GEOM = "floor"


@dataclass(frozen=True)
class CellScene:
    """A compiled scene: the immutable ``MjModel`` and name→id maps. Make data with ``new_data``."""

    model: mujoco.MjModel
    block: BlockSpec
    joint_ids: tuple[int, ...]
    dof_ids: tuple[int, ...]
    qpos_ids: tuple[int, ...]
    actuator_ids: tuple[int, ...]
    gripper_body: int
    block_body: int
    block_qpos: int  # first qpos index of the block's free joint (pos 3, quat 4)
    block_dof: int  # first dof index of the block's free joint (lin 3, ang 3)
    obstacle_geoms: dict[int, str]  # geom id -> obstacle name (incl. the floor)
    robot_geoms: dict[int, str]  # geom id -> body name for arm, gripper and block geoms
    effort_max: np.ndarray
    cup_positions_tool: np.ndarray  # (4, 3) lip centres in the tool (= gripper body) frame
    cup_area_m2: float
    extras: dict = field(default_factory=dict, compare=False, repr=False)

    def new_data(self) -> mujoco.MjData:
        return mujoco.MjData(self.model)


def _quat_from_matrix(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return quat


def _axis(joint_model: Any) -> np.ndarray:
    short = joint_model.shortname()
    axes = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
    if short not in axes:
        raise ValueError(f"unsupported joint type {short} in the robot model")
    return np.array(axes[short], dtype=float)


def _box_inertia(mass: float, size: Sequence[float]) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


def build_scene(
    robot: RobotModel,
    block: BlockSpec,
    obstacles: Sequence[Any] = (),
    params: Any = None,
    *,
    timestep_s: float | None = None,
    gravity_m_s2: float | None = None,
) -> CellScene:
    """Build and compile the cell.

    Args:
        robot: the arm + gripper model (pinocchio, from the URDF).
        block: the held steel block (mass kg, size m).
        obstacles: boxes with attributes ``name``, ``center`` (3,) m, ``size`` (3,) full side
            lengths m, ``yaw_rad`` (rotation about world z), in the robot base frame (= world).
        params: a :class:`gompst.cell.params.CellParams` (its ``timestep_s`` and
            ``gravity_m_s2``); the keywords below override it. Defaults 1 ms and 9.81 m/s².
        timestep_s: MuJoCo step (s), ≤ 1 ms.
        gravity_m_s2: magnitude of gravity along −z.
    """
    if timestep_s is None:
        timestep_s = float(params.timestep_s) if params is not None else 0.001
    if gravity_m_s2 is None:
        gravity_m_s2 = float(params.gravity_m_s2) if params is not None else 9.81
    if not 0 < timestep_s <= 0.001 + 1e-12:
        raise ValueError(f"timestep_s must be in (0, 0.001] s, got {timestep_s}")
    spec = mujoco.MjSpec()
    spec.modelname = "gompst_cell"
    spec.option.timestep = timestep_s
    spec.option.gravity = [0.0, 0.0, -gravity_m_s2]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.degree = False  # joint ranges in rad

    floor = spec.worldbody.add_geom(
        name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1]
    )
    floor.contype, floor.conaffinity = 0, 3

    pm = robot.model
    parent = spec.worldbody
    bodies = []
    for j in range(1, pm.njoints):
        placement = pm.jointPlacements[j]
        body = parent.add_body(name=pm.names[j].replace("_joint", "_link"))
        body.pos = placement.translation.copy()
        body.quat = _quat_from_matrix(placement.rotation)
        inertia = pm.inertias[j]
        body.explicitinertial = True
        body.mass = float(inertia.mass)
        body.ipos = inertia.lever.copy()
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        ine = inertia.inertia
        body.fullinertia = [ine[0, 0], ine[1, 1], ine[2, 2], ine[0, 1], ine[0, 2], ine[1, 2]]
        joint = body.add_joint(
            name=pm.names[j], type=mujoco.mjtJoint.mjJNT_HINGE, axis=_axis(pm.joints[j])
        )
        joint.range = [float(robot.q_min[j - 1]), float(robot.q_max[j - 1])]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.armature = 0.0
        bodies.append(body)
        parent = body
    # Link capsules: from each joint origin to the next (in the parent body's frame).
    for j in range(1, pm.njoints - 1):
        tip = pm.jointPlacements[j + 1].translation
        if np.linalg.norm(tip) > 1e-3:
            g = bodies[j - 1].add_geom(
                name=f"{bodies[j - 1].name}_capsule",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0.0, 0.0, 0.0, *tip],
                size=[ARM_LINK_RADII_M[j - 1], 0.0, 0.0],
            )
            g.contype, g.conaffinity = 1, 0
    # The gripper: a body at the suction_tool frame, fixed to wrist_3.
    gs = robot.gripper
    tool_in_joint = pm.frames[robot.tool_frame_id].placement
    gripper = bodies[-1].add_body(name=GRIPPER_BODY)
    gripper.pos = tool_in_joint.translation.copy()
    gripper.quat = _quat_from_matrix(tool_in_joint.rotation)
    plate_z = -(gs.cup_height_m + gs.plate_thickness_m / 2.0)
    plate_size = (gs.plate_size_m, gs.plate_size_m, gs.plate_thickness_m)
    gripper.explicitinertial = True
    gripper.mass = gs.mass_kg
    gripper.ipos = [0.0, 0.0, plate_z]
    gripper.inertia = _box_inertia(gs.mass_kg, plate_size)
    plate = gripper.add_geom(
        name="gripper_plate",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.0, 0.0, plate_z],
        size=[s / 2.0 for s in plate_size],
    )
    plate.contype, plate.conaffinity = 1, 0
    adapter_len = gs.plate_offset_m
    adapter = gripper.add_geom(
        name="gripper_adapter",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        pos=[0.0, 0.0, -(gs.tool_offset_m - adapter_len / 2.0)],
        size=[0.035, adapter_len / 2.0, 0.0],
    )
    adapter.contype, adapter.conaffinity = 1, 0
    cups = gs.cup_positions_tool
    for i, c in enumerate(cups):
        cup = gripper.add_geom(
            name=f"cup_{i}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            pos=[c[0], c[1], -gs.cup_height_m / 2.0],
            size=[gs.cup_diameter_m / 2.0, gs.cup_height_m / 2.0, 0.0],
            rgba=[0.1, 0.1, 0.1, 1.0],
        )
        cup.contype, cup.conaffinity = 0, 0
    # The block: free body, starts grasped (pose set by the simulator at reset).
    blk = spec.worldbody.add_body(name=BLOCK_BODY, pos=[0.5, 0.0, 0.5])
    blk.add_freejoint(name="block_free")
    blk.explicitinertial = True
    blk.mass = block.mass_kg
    blk.ipos = [0.0, 0.0, 0.0]
    blk.inertia = _box_inertia(block.mass_kg, block.size_m)
    bg = blk.add_geom(
        name="block_box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[s / 2.0 for s in block.size_m],
        rgba=[0.6, 0.6, 0.65, 1.0],
    )
    bg.contype, bg.conaffinity = 2, 0
    for k, obs in enumerate(obstacles):
        name = str(getattr(obs, "name", f"obstacle_{k}"))
        size = np.asarray(obs.size, dtype=float)
        center = np.asarray(obs.center, dtype=float)
        if size.shape != (3,) or not np.all(size > 0) or center.shape != (3,):
            raise ValueError(f"obstacle '{name}': size must be 3 positive lengths, center (3,)")
        yaw = float(getattr(obs, "yaw_rad", 0.0))
        og = spec.worldbody.add_geom(
            name=f"obstacle:{name}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=center,
            quat=[np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)],
            size=size / 2.0,
            rgba=[0.8, 0.3, 0.2, 1.0],
        )
        og.contype, og.conaffinity = 0, 3
    for name, effort in zip(JOINT_NAMES, robot.effort_max, strict=True):
        act = spec.add_actuator(name=f"{name}_motor", target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-float(effort), float(effort)]
    model = spec.compile()

    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    joint_ids = tuple(jid(n) for n in JOINT_NAMES)
    act_ids = tuple(
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_motor") for n in JOINT_NAMES
    )
    block_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BLOCK_BODY)
    gripper_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, GRIPPER_BODY)
    bj = jid("block_free")
    obstacle_geoms: dict[int, str] = {}
    robot_geoms: dict[int, str] = {}
    for g in range(model.ngeom):
        gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if gname == FLOOR_GEOM:
            obstacle_geoms[g] = FLOOR_GEOM
        elif gname.startswith("obstacle:"):
            obstacle_geoms[g] = gname.split(":", 1)[1]
        else:
            body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])
            robot_geoms[g] = body or ""
    return CellScene(
        model=model,
        block=block,
        joint_ids=joint_ids,
        dof_ids=tuple(int(model.jnt_dofadr[j]) for j in joint_ids),
        qpos_ids=tuple(int(model.jnt_qposadr[j]) for j in joint_ids),
        actuator_ids=act_ids,
        gripper_body=gripper_body,
        block_body=block_body,
        block_qpos=int(model.jnt_qposadr[bj]),
        block_dof=int(model.jnt_dofadr[bj]),
        obstacle_geoms=obstacle_geoms,
        robot_geoms=robot_geoms,
        effort_max=np.asarray(robot.effort_max, dtype=float).copy(),
        cup_positions_tool=np.asarray(cups, dtype=float).copy(),
        cup_area_m2=gs.cup_area_m2,
    )


def tool_pose_world(scene: CellScene, data: mujoco.MjData) -> pin.SE3:
    """Current world pose of the gripper body (= suction_tool frame) after kinematics."""
    b = scene.gripper_body
    return pin.SE3(data.xmat[b].reshape(3, 3).copy(), data.xpos[b].copy())
