"""The MuJoCo scene: built from the robot model, every block mass, with and without obstacles."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from gompst.cell.scene import build_scene
from gompst.cell.simulate import Setpoints, simulate
from gompst.robot.collision import Box
from gompst.robot.model import JOINT_NAMES, BlockSpec

OBSTACLES = (
    Box("table", np.array([0.35, 0.0, -0.05]), np.array([1.5, 2.0, 0.1])),
    Box("wall", np.array([0.65, -0.4, 0.125]), np.array([0.6, 0.1, 0.25]), 0.2),
)


def _block(params, mass):
    return BlockSpec.steel(mass, tuple(params.object.footprint_m), params.object.density_kg_m3)


@pytest.mark.parametrize("with_obstacles", [False, True])
def test_every_scene_compiles_and_holds_one_second_without_warnings(
    params, robot, cell, with_obstacles
):
    ph = cell.nominal()
    q0 = robot.home_q.copy()
    hold = Setpoints(ph.command_period_s, q0[None].repeat(2, 0), np.zeros((2, 6)), np.zeros((2, 6)))
    for mass in params.object.all_masses_kg:
        scene = build_scene(robot, _block(params, mass), OBSTACLES if with_obstacles else (), cell)
        m = scene.model
        assert [
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in scene.joint_ids
        ] == list(JOINT_NAMES)
        assert m.nu == 6
        assert np.allclose(m.actuator_ctrlrange[:, 1], robot.effort_max)
        assert m.opt.timestep == pytest.approx(ph.timestep_s)
        assert m.body_mass[scene.block_body] == pytest.approx(mass)
        assert len(scene.obstacle_geoms) == (3 if with_obstacles else 1)
        rec = simulate(scene, ph, hold, np.random.default_rng(0), hold_after_s=1.0 - ph.settle_s)
        assert rec.truth_t[-1] >= 1.0 - 2 * ph.timestep_s
        assert rec.extras["warnings"] == {}
        assert not rec.failed
        assert rec.collision is None
        assert rec.saturated_steps == 0
        assert np.all(np.isfinite(rec.joint_q))


def test_kinematics_match_pinocchio(params, robot):
    scene = build_scene(robot, _block(params, 1.5))
    data = scene.new_data()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[:6] = q
        mujoco.mj_kinematics(scene.model, data)
        pose = robot.tool_pose(q)
        b = scene.gripper_body
        assert np.allclose(data.xpos[b], pose.translation, atol=1e-9)
        assert np.allclose(data.xmat[b].reshape(3, 3), pose.rotation, atol=1e-9)


def test_arm_inertias_are_the_urdf_ones(params, robot):
    scene = build_scene(robot, _block(params, 1.3))
    masses = [robot.model.inertias[j].mass for j in range(1, 7)]
    bodies = [scene.model.jnt_bodyid[j] for j in scene.joint_ids]
    assert np.allclose(scene.model.body_mass[bodies], masses)


def test_bad_timestep_and_obstacle_rejected(params, robot, cell):
    with pytest.raises(ValueError, match="timestep_s"):
        build_scene(robot, _block(params, 1.3), (), cell, timestep_s=0.004)
    bad = Box("flat", np.zeros(3), np.array([0.1, 0.1, 0.1]))
    object.__setattr__(bad, "size", np.array([0.1, -0.1, 0.1]))
    with pytest.raises(ValueError, match="flat"):
        build_scene(robot, _block(params, 1.3), (bad,))
