"""Generate the paper's transport problems into ``conf/problem/files/transport_<sep>m.yaml``.

``python -m gompst.experiments.make_problems [--params params.yaml] [--out-dir DIR]``

For each separation ``sep`` in ``problem.generate.separations_m``:

1. pick at ``(pick_x, −sep/2)`` and place at ``(pick_x, +sep/2)`` on the table (world frame),
   tool top-down (tool z = world −z), the cup-lip plane ``lift_clearance_m`` above the tallest
   block of ``object.all_masses_kg`` (so every block's bottom clears the table by at least that);
2. start and goal joint configurations by IK with free rotation about the suction axis, seeded
   from ``robot.home_q`` turned towards the target (same elbow-up, wrist-down branch);
3. checks, raising :class:`InfeasibleProblem` on failure: joint limits, and every
   (link | gripper | block) × obstacle signed distance ≥ ``clearance_margin_m`` at start and goal
   for every mass (exact coal distances);
4. metadata for the record: tool positions, the clearances, the straight joint-space line's
   minimum distance (negative: the obstacle is in the way, the motion must lift), and Ruckig
   time-optimal joint-space durations with the robot's limits — direct (start → goal, obstacle
   ignored: a lower bound for J-GOMP) and through a via configuration above the obstacle with a
   stop there (an upper bound of a collision-free J-GOMP-like motion).
"""

from __future__ import annotations

import argparse
import itertools
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from gompst.config import REPO_ROOT, get, get_float, load_params
from gompst.problem import JointGoal, Problem, save_problem
from gompst.robot.collision import Box, CollisionModel
from gompst.robot.ik import solve_ik_or_raise
from gompst.robot.model import BlockSpec, RobotModel, load_robot_from_params

LOG = logging.getLogger(__name__)

#: Tool orientation of a top-down grasp: tool z along world −z (a half turn about world x).
TOP_DOWN = np.diag([1.0, -1.0, -1.0])


class InfeasibleProblem(RuntimeError):
    """A generated problem violates a requirement (reach, limits, clearance)."""


def problem_name(separation_m: float) -> str:
    return f"transport_{separation_m:.1f}m"


def _seed_towards(robot: RobotModel, xy: np.ndarray) -> np.ndarray:
    """``home_q`` with the shoulder pan turned so the home tool position points towards ``xy``."""
    home_xy = robot.tool_pose(robot.home_q).translation[:2]
    seed = robot.home_q.copy()
    seed[0] += np.arctan2(xy[1], xy[0]) - np.arctan2(home_xy[1], home_xy[0])
    return seed


def _ik_top_down(robot: RobotModel, position: np.ndarray, seed: np.ndarray) -> np.ndarray:
    target = pin.SE3(TOP_DOWN, np.asarray(position, dtype=float))
    return solve_ik_or_raise(robot, target, seed, free_axis_rotation=True, restarts=0)


def ruckig_duration(robot: RobotModel, waypoints: Sequence[np.ndarray]) -> float:
    """Sum of time-optimal rest-to-rest Ruckig durations (s) through joint ``waypoints`` (6,)
    with the robot's velocity, acceleration and jerk limits (stopping at each waypoint)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    total = 0.0
    otg = Ruckig(robot.nq)
    for a, b in itertools.pairwise(waypoints):
        inp = InputParameter(robot.nq)
        inp.current_position = [float(v) for v in a]
        inp.target_position = [float(v) for v in b]
        inp.max_velocity = [float(v) for v in robot.qd_max]
        inp.max_acceleration = [float(v) for v in robot.qdd_max]
        inp.max_jerk = [float(v) for v in robot.qddd_max]
        traj = Trajectory(robot.nq)
        result = otg.calculate(inp, traj)
        if result not in (Result.Working, Result.Finished):
            raise InfeasibleProblem(f"Ruckig failed ({result}) from {a} to {b}")
        total += traj.duration
    return float(total)


def _min_clearance(models: dict[float, CollisionModel], q: np.ndarray) -> tuple[float, str, float]:
    worst = (np.inf, "", 0.0)
    for mass, model in models.items():
        value, pair = model.min_distance(q)
        if value < worst[0]:
            worst = (value, pair, mass)
    return worst


def generate_problem(robot: RobotModel, gen: Any, object_cfg: Any, separation_m: float) -> Problem:
    """One transport problem of horizontal pick–place separation ``separation_m`` (m)."""
    x = float(gen.pick_x_m)
    notes = (
        f"Paper Sec. 5 transport, {separation_m:.1f} m horizontal separation between pick and "
        "place, "
        f"lifting over a {float(gen.obstacle.size[2]):.2f} m high wall; top-down suction grasp, "
        f"block bottom {gen.lift_clearance_m} m above the table at start and goal (tallest block)."
    )
    return transport_problem(
        robot,
        gen,
        object_cfg,
        (x, -separation_m / 2.0),
        (x, separation_m / 2.0),
        problem_name(separation_m),
        notes,
        {"separation_m": float(separation_m)},
    )


def transport_problem(
    robot: RobotModel,
    gen: Any,
    object_cfg: Any,
    pick_xy: Sequence[float],
    place_xy: Sequence[float],
    name: str,
    notes: str,
    extra_metadata: dict[str, Any] | None = None,
) -> Problem:
    """A transport problem of the paper's cell (``gen``: the ``problem.generate`` group — table,
    wall, clearances) from the tool position ``pick_xy`` to ``place_xy`` (world x, y in m, top-down
    grasp at the lift height). Raises :class:`InfeasibleProblem` when a configuration is outside
    the joint limits, the two IK solutions lie on different branches, or the arm, gripper or a
    block of ``object.all_masses_kg`` comes closer than ``gen.clearance_margin_m`` to an obstacle
    at the start or the goal."""
    table = Box("table", list(gen.table.center), list(gen.table.size))
    ocx, ocy = (float(v) for v in gen.obstacle.center_xy)
    osx, osy, osz = (float(v) for v in gen.obstacle.size)
    obstacle = Box("obstacle", [ocx, ocy, table.top_z + osz / 2.0], [osx, osy, osz])
    obstacles = [table, obstacle]
    footprint = tuple(float(v) for v in object_cfg.footprint_m)
    density = float(object_cfg.density_kg_m3)
    masses = sorted({float(m) for m in object_cfg.all_masses_kg})
    blocks = {m: BlockSpec.steel(m, footprint, density) for m in masses}
    h_max = max(b.size_m[2] for b in blocks.values())
    z_tool = table.top_z + h_max + float(gen.lift_clearance_m)
    pick = np.array([float(pick_xy[0]), float(pick_xy[1]), z_tool])
    place = np.array([float(place_xy[0]), float(place_xy[1]), z_tool])

    start_q = _ik_top_down(robot, pick, _seed_towards(robot, pick[:2]))
    goal_q = _ik_top_down(robot, place, _seed_towards(robot, place[:2]))
    for label, q in (("start", start_q), ("goal", goal_q)):
        if not robot.within_position_limits(q):
            raise InfeasibleProblem(f"{name}: {label} configuration {q} outside the joint limits")
    if np.sign(start_q[2]) != np.sign(goal_q[2]) or np.sign(start_q[4]) != np.sign(goal_q[4]):
        raise InfeasibleProblem(f"{name}: start and goal IK on different branches")

    models = {
        m: CollisionModel.build(robot, b, obstacles, broad_phase_m=np.inf)
        for m, b in blocks.items()
    }
    margin = float(gen.clearance_margin_m)
    clearances = {}
    for label, q in (("start", start_q), ("goal", goal_q)):
        value, pair, mass = _min_clearance(models, q)
        if value < margin:
            raise InfeasibleProblem(
                f"{name}: {label} clearance {value:.4f} m ({pair}, {mass} kg) < {margin} m"
            )
        clearances[label] = (value, pair)

    # The obstacle is in the way of the direct joint-space motion.
    s = np.linspace(0.0, 1.0, 101)[:, None]
    line = start_q + s * (goal_q - start_q)
    line_min = float(np.min(models[masses[-1]].distances_batch(line)))

    # Via configuration: tool above the obstacle's middle on the pick/place radius.
    radius = float(np.hypot(pick[0], pick[1]))
    via_pos = np.array([radius, 0.0, obstacle.top_z + float(gen.via_clearance_m) + h_max])
    via_q = _ik_top_down(robot, via_pos, 0.5 * (start_q + goal_q))
    via_min, _via_pair, _ = _min_clearance(models, via_q)

    metadata = {
        "generated_by": "python -m gompst.experiments.make_problems",
        **(extra_metadata or {}),
        "start_tool_position_m": pick.tolist(),
        "goal_tool_position_m": place.tolist(),
        "tool_orientation": "top-down (tool z = world -z), free yaw from IK",
        "masses_checked_kg": masses,
        "start_min_clearance_m": round(clearances["start"][0], 6),
        "start_min_clearance_pair": clearances["start"][1],
        "goal_min_clearance_m": round(clearances["goal"][0], 6),
        "goal_min_clearance_pair": clearances["goal"][1],
        "straight_joint_line_min_distance_m": round(line_min, 6),
        "via_q": [round(float(v), 10) for v in via_q],
        "via_min_clearance_m": round(via_min, 6),
        "ruckig_direct_duration_s": round(ruckig_duration(robot, [start_q, goal_q]), 4),
        "ruckig_via_stop_duration_s": round(ruckig_duration(robot, [start_q, via_q, goal_q]), 4),
    }
    LOG.info("%s: clearances %s, line min %.3f m", name, clearances, line_min)
    return Problem(
        name=name,
        start_q=np.round(start_q, 10),
        goal=JointGoal(np.round(goal_q, 10)),
        obstacles=tuple(obstacles),
        footprint_m=footprint,
        density_kg_m3=density,
        notes=notes,
        metadata=metadata,
    )


def generate_all(params: Any) -> list[Problem]:
    robot = load_robot_from_params(params)
    gen = get(params, "problem.generate", dict)
    from omegaconf import OmegaConf

    gen = OmegaConf.create(gen)
    get_float(params, "problem.generate.pick_x_m")
    return [generate_problem(robot, gen, params.object, float(sep)) for sep in gen.separations_m]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=REPO_ROOT / "params.yaml")
    parser.add_argument("--out-dir", type=Path, default=None, help="default: paths.problems")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params)
    out_dir = args.out_dir or REPO_ROOT / str(get(params, "paths.problems", str))
    for problem in generate_all(params):
        path = out_dir / f"{problem.name}.yaml"
        save_problem(problem, path)
        LOG.info("wrote %s", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
