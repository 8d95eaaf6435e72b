"""Randomised robustness: seeded random start/goal pairs with random boxes.

Every result must be either a trajectory that passes the independent feasibility check (re-run
here with an *exact*, all-pairs collision model built separately from the planner's, on the 1 ms
resampling of the setpoint stream: the margin, less the check's 0.1 mm tolerance, holds between
the waypoints too) or a clear "infeasible" with a reason — never an exception, never NaN.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gompst.planner import PlanRequest, PlanStatus, plan
from gompst.planner.feasibility import check_feasibility
from gompst.problem import JointGoal, Problem
from gompst.robot.collision import Box, CollisionModel
from gompst.robot.model import BlockSpec

MARGIN = 0.01
STREAM_PERIOD_S = 0.001  # the independent check's resampling, finer than the 8 ms servo stream


def random_problem(robot, rng: np.random.Generator, max_boxes: int) -> Problem:
    """Random joint-space start/goal (reachable by construction) and up to ``max_boxes`` boxes
    near the tool's path, mostly below it (the motion must lift over them). Boxes are redrawn a
    few times to clear the start and goal (so most problems are solvable), except on one draw in
    five where whatever comes out is kept (start/goal in collision → infeasible)."""
    start = np.clip(robot.home_q + rng.uniform(-0.6, 0.6, 6), robot.q_min, robot.q_max)
    goal = np.clip(start + rng.uniform(-0.6, 0.6, 6), robot.q_min, robot.q_max)
    p0, p1 = robot.tool_pose(start).translation, robot.tool_pose(goal).translation
    keep_any = rng.uniform() < 0.2
    block = BlockSpec.steel(1.5, (0.1, 0.1), 7850.0)
    boxes = []
    for i in range(int(rng.integers(0, max_boxes + 1))):
        for _ in range(8):
            c = p0 + rng.uniform(0.3, 0.7) * (p1 - p0) + rng.normal(0, 0.05, 3)
            size = rng.uniform(0.04, 0.18, 3)
            c[2] = max(c[2] - 0.12, size[2] / 2)
            box = Box(f"box{i}", c, size, float(rng.uniform(-np.pi, np.pi)))
            model = CollisionModel.build(robot, block, [box])
            clear = (
                model.n_pairs == 0
                or min(model.distances(start).min(), model.distances(goal).min()) > 2 * MARGIN
            )
            if keep_any or clear:
                break
        boxes.append(box)
    return Problem("random", start, JointGoal(goal), tuple(boxes), (0.1, 0.1), 7850.0)


def _run(robot, planner_settings, qp_cache, seed, max_boxes, shear_model_path):
    """Plan one random problem (J-GOMP, every 4th GOMP-ST); check the result independently."""
    rng = np.random.default_rng(seed)
    problem = random_problem(robot, rng, max_boxes)
    use_gompst = seed % 4 == 3
    request = PlanRequest(
        problem,
        "gompst" if use_gompst else "jgomp",
        mass_kg=1.5,
        model_path=shear_model_path if use_gompst else None,
        d_safe=float(rng.uniform(0.2, 0.8)) if use_gompst else None,
    )
    settings = dataclasses.replace(
        planner_settings, collision_margin_m=MARGIN, max_motion_time_s=2.0
    )
    res = plan(request, robot, settings, cache=qp_cache)
    assert res.status in (PlanStatus.FEASIBLE, PlanStatus.INFEASIBLE)
    assert np.isfinite(res.compute_time_s)
    assert res.qp_solves >= 0
    if not res.feasible:
        assert res.trajectory is None
        assert res.reason, "an infeasible result must say why"
        return "infeasible"
    traj = res.trajectory
    for arr in (traj.q, traj.qd, traj.qdd):
        assert np.all(np.isfinite(arr))
    block = BlockSpec.steel(1.5, (0.1, 0.1), 7850.0)
    exact = None
    if problem.obstacles:
        model = CollisionModel.build(robot, block, list(problem.obstacles), broad_phase_m=np.inf)

        class _All:
            pair_names = model.pair_names

            @staticmethod
            def all_distances(q):
                return model.distances_batch(q)

        exact = _All()
    from gompst.constraints.learned import LearnedSuctionConstraint

    suction = []
    if use_gompst:
        suction = [LearnedSuctionConstraint(robot, shear_model_path, 1.5, request.d_safe)]
    rep = check_feasibility(
        traj.q,
        traj.qd,
        traj.qdd,
        traj.t_step_s,
        q_min=robot.q_min,
        q_max=robot.q_max,
        qd_max=robot.qd_max,
        qdd_max=robot.qdd_max,
        qddd_max=robot.qddd_max,
        start_q=problem.start_q,
        goal_q=problem.goal.q,
        collision=exact,
        margin_m=MARGIN,
        stream_period_s=STREAM_PERIOD_S,
        suction=suction,
    )
    assert rep.feasible, rep.reason
    assert rep.tolerances.get("collision", 1e-4) <= 1e-4  # margin − 0.1 mm at most
    if exact is not None:
        assert rep.clearance.period_s == STREAM_PERIOD_S
        assert rep.clearance.distance_m >= MARGIN - 1e-4
    return "feasible"


def test_200_random_problems(robot, planner_settings, qp_cache, loose_shear_model_path):
    outcomes = [
        _run(robot, planner_settings, qp_cache, seed, 1, loose_shear_model_path)
        for seed in range(200)
    ]
    # the generator must exercise both outcomes, mostly feasible ones
    assert outcomes.count("feasible") >= 100
    assert outcomes.count("infeasible") >= 1


@pytest.mark.slow
def test_1000_random_problems_with_more_boxes(
    robot, planner_settings, qp_cache, loose_shear_model_path
):
    outcomes = [
        _run(robot, planner_settings, qp_cache, seed, 3, loose_shear_model_path)
        for seed in range(1000, 2000)
    ]
    assert outcomes.count("feasible") >= 400
