"""Torque-derived UR5 joint acceleration capacities with the gripper and the heaviest block.

``python benchmarks/robot_limits.py`` prints, for representative configurations (home, and the
start / via / goal configurations of the paper's transport problems), the largest acceleration of
each joint alone that keeps every joint torque within the UR5 effort limits (150/150/150/28/28/28
N·m) at rest, ``a_i = min_j (τ_max,j − |g_j(q)|) / |M_ji(q)|``, and the uniform fraction α of
those capacities that all joints can use *simultaneously* with the worst signs,
``α = min_j (τ_max,j − |g_j|) / Σ_i |M_ji| a_i``. M is pinocchio's CRBA mass matrix and g the RNEA
gravity torques of the URDF's link inertias plus the payload (gripper + 2.2 kg block as boxes at
the tool). Used by docs/robot-limits.md.
"""

from __future__ import annotations

import itertools
import json
import sys

import numpy as np
import pinocchio as pin
from omegaconf import OmegaConf

from gompst.config import REPO_ROOT, compose_params
from gompst.problem import load_problem_set
from gompst.robot.model import BlockSpec, load_robot_from_params


def payload_model(robot, block: BlockSpec) -> pin.Model:
    """Copy of the robot model with the gripper and ``block`` added to the last link."""
    model = pin.Model(robot.model)
    grip = robot.gripper
    flange = robot.model.frames[robot.flange_frame_id].placement
    z_grip = grip.plate_offset_m + grip.plate_thickness_m / 2.0
    gripper = pin.Inertia.FromBox(
        grip.mass_kg, grip.plate_size_m, grip.plate_size_m, grip.plate_thickness_m
    )
    z_block = grip.tool_offset_m + float(block.centre_in_tool[2])
    blk = pin.Inertia.FromBox(block.mass_kg, *block.size_m)
    joint = robot.model.frames[robot.flange_frame_id].parentJoint
    for inertia, z in ((gripper, z_grip), (blk, z_block)):
        place = flange * pin.SE3(np.eye(3), np.array([0.0, 0.0, z]))
        model.inertias[joint] = model.inertias[joint] + place.act(inertia)
    return model


def capacities(model: pin.Model, q: np.ndarray, tau_max: np.ndarray) -> tuple[np.ndarray, float]:
    data = model.createData()
    g = pin.rnea(model, data, q, np.zeros(6), np.zeros(6)).copy()
    mass = pin.crba(model, data, q).copy()
    mass = np.triu(mass) + np.triu(mass, 1).T
    spare = tau_max - np.abs(g)
    single = np.array([np.min(spare / np.maximum(np.abs(mass[:, i]), 1e-12)) for i in range(6)])
    alpha = float(np.min(spare / (np.abs(mass) @ single)))
    return single, alpha


def ruckig_torque_check(robot, model: pin.Model, waypoints: list[np.ndarray], dt: float = 0.008):
    """Peak |τ_j| / τ_max,j (6,) along the rest-to-rest Ruckig motions through ``waypoints``
    (RNEA with the payload), and the total duration (s)."""
    from ruckig import InputParameter, Ruckig, Trajectory

    data = model.createData()
    peak = np.zeros(6)
    total = 0.0
    for a, b in itertools.pairwise(waypoints):
        inp = InputParameter(6)
        inp.current_position, inp.target_position = list(a), list(b)
        inp.max_velocity = list(robot.qd_max)
        inp.max_acceleration = list(robot.qdd_max)
        inp.max_jerk = list(robot.qddd_max)
        traj = Trajectory(6)
        Ruckig(6).calculate(inp, traj)
        total += traj.duration
        for t in np.arange(0.0, traj.duration + dt, dt):
            q, qd, qdd = (np.asarray(x) for x in traj.at_time(min(t, traj.duration)))
            tau = pin.rnea(model, data, q, qd, qdd)
            peak = np.maximum(peak, np.abs(tau) / robot.effort_max)
    return peak, total


def main() -> int:
    params = OmegaConf.create(compose_params())
    robot = load_robot_from_params(params)
    block = BlockSpec.steel(
        max(params.object.all_masses_kg),
        tuple(params.object.footprint_m),
        params.object.density_kg_m3,
    )
    model = payload_model(robot, block)
    poses = {"home": robot.home_q}
    for problem in load_problem_set(params, REPO_ROOT):
        poses[f"{problem.name}:start"] = problem.start_q
        poses[f"{problem.name}:via"] = np.asarray(problem.metadata["via_q"])
        poses[f"{problem.name}:goal"] = problem.goal_q(robot)
    rows = {}
    for name, q in poses.items():
        single, alpha = capacities(model, q, robot.effort_max)
        rows[name] = {"single_joint_rad_s2": np.round(single, 2).tolist(), "alpha": round(alpha, 3)}
    checks = {}
    for problem in load_problem_set(params, REPO_ROOT):
        via = np.asarray(problem.metadata["via_q"])
        goal = problem.goal_q(robot)
        direct, t_direct = ruckig_torque_check(robot, model, [problem.start_q, goal])
        lifted, t_via = ruckig_torque_check(robot, model, [problem.start_q, via, goal])
        checks[problem.name] = {
            "direct_duration_s": round(t_direct, 3),
            "via_stop_duration_s": round(t_via, 3),
            "peak_torque_fraction_direct": np.round(direct, 3).tolist(),
            "peak_torque_fraction_via": np.round(lifted, 3).tolist(),
        }
    singles = np.array([r["single_joint_rad_s2"] for r in rows.values()])
    summary = {
        "payload_kg": robot.gripper.mass_kg + block.mass_kg,
        "min_single_joint_rad_s2": singles.min(axis=0).tolist(),
        "min_alpha": min(r["alpha"] for r in rows.values()),
        "limits": {
            "acceleration_rad_s2": robot.qdd_max.tolist(),
            "jerk_rad_s3": robot.qddd_max.tolist(),
        },
        "ruckig_checks": checks,
        "poses": rows,
    }
    json.dump(summary, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
