"""A tool-pose goal with free rotation about the suction axis (IK before planning)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from gompst.config import REPO_ROOT
from gompst.planner import PlanRequest, plan
from gompst.problem import PoseGoal, load_problem


def test_pose_goal_reached_with_free_yaw(robot, planner_settings, qp_cache):
    base = load_problem(REPO_ROOT / "conf/problem/files/transport_0.9m.yaml")
    target = robot.tool_pose(base.goal.q)
    # same position and tool z, a different yaw about tool z: still the same goal for suction
    rotated = target.rotation @ pin.utils.rotate("z", 0.7)
    goal = PoseGoal(target.translation, pin.rpy.matrixToRpy(rotated), free_axis_rotation=True)
    problem = type(base)(
        name="pose_goal",
        start_q=base.start_q,
        goal=goal,
        obstacles=base.obstacles,
        footprint_m=base.footprint_m,
    )
    res = plan(PlanRequest(problem, "jgomp", mass_kg=1.5), robot, planner_settings, cache=qp_cache)
    assert res.feasible, res.reason
    reached = robot.tool_pose(res.trajectory.q[-1])
    np.testing.assert_allclose(reached.translation, target.translation, atol=1e-5)
    z_reached, z_target = reached.rotation[:, 2], target.rotation[:, 2]
    assert float(np.dot(z_reached, z_target)) > 1 - 1e-8
    np.testing.assert_allclose(res.trajectory.qd[-1], 0.0, atol=1e-6)
