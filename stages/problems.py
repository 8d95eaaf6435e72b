"""DVC stage ``problems``: draw the paper's transport problems to ``results/problems/problems.png``.

Reads ``problem.names``, ``paths.problems`` and the robot/gripper groups of ``params.yaml``; loads
every problem file (validated against the robot's joint limits) and draws, per problem, a side
view (world y–z, the direction of transport) and a top view (world x–y): the obstacles, the arm
at the start and goal configurations (joint origins, the tool), the start and goal tool
positions and the straight line between them.
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import logging
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin
from matplotlib.patches import Polygon, Rectangle

from gompst.config import REPO_ROOT, get, load_params
from gompst.io import atomic_path
from gompst.problem import Problem, load_problem_set
from gompst.robot.model import RobotModel, load_robot_from_params

log = logging.getLogger("stages.problems")


def _arm_points(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """(8, 3) world positions: base, the six joint origins, the tool origin."""
    data = robot.new_data()
    pin.framesForwardKinematics(robot.model, data, q)
    pts = [np.zeros(3)] + [data.oMi[j].translation.copy() for j in range(1, robot.model.njoints)]
    pts.append(data.oMf[robot.tool_frame_id].translation.copy())
    return np.array(pts)


def draw_problems(robot: RobotModel, problems: list[Problem], path: Path) -> None:
    fig, axes = plt.subplots(2, len(problems), figsize=(4.2 * len(problems), 7.0), squeeze=False)
    for col, problem in enumerate(problems):
        side, top = axes[0, col], axes[1, col]
        goal_q = problem.goal_q(robot)
        for obs in problem.obstacles:
            colour = "#bdbdbd" if obs.name == "table" else "#e57373"
            corners = obs.corners()
            # Side view (y, z): the box's y-z extent.
            y0, y1 = corners[:, 1].min(), corners[:, 1].max()
            z0, z1 = corners[:, 2].min(), corners[:, 2].max()
            side.add_patch(
                Rectangle((y0, z0), y1 - y0, z1 - z0, color=colour, alpha=0.6, label=obs.name)
            )
            # Top view (x, y): the rotated footprint (bottom four corners, in order).
            base = corners[corners[:, 2] <= corners[:, 2].min() + 1e-9][[0, 1, 3, 2]]
            top.add_patch(
                Polygon(
                    base[:, :2],
                    closed=True,
                    color=colour,
                    alpha=0.6 if obs.name != "table" else 0.25,
                )
            )
        for q, colour, label in (
            (problem.start_q, "#1e88e5", "start"),
            (goal_q, "#43a047", "goal"),
        ):
            pts = _arm_points(robot, q)
            side.plot(pts[:, 1], pts[:, 2], "-o", color=colour, ms=3, lw=1.5, label=f"arm {label}")
            top.plot(pts[:, 0], pts[:, 1], "-o", color=colour, ms=3, lw=1.5)
            side.plot(pts[-1, 1], pts[-1, 2], "*", color=colour, ms=12)
            top.plot(pts[-1, 0], pts[-1, 1], "*", color=colour, ms=12)
        p0 = robot.tool_pose(problem.start_q).translation
        p1 = robot.tool_pose(goal_q).translation
        side.plot([p0[1], p1[1]], [p0[2], p1[2]], "k--", lw=1, label="straight line")
        top.plot([p0[0], p1[0]], [p0[1], p1[1]], "k--", lw=1)
        sep = float(np.linalg.norm(p1[:2] - p0[:2]))
        side.set_title(f"{problem.name}: side view (separation {sep:.2f} m)", fontsize=9)
        top.set_title("top view", fontsize=9)
        side.set_xlabel("world y [m]")
        side.set_ylabel("world z [m]")
        top.set_xlabel("world x [m]")
        top.set_ylabel("world y [m]")
        side.set_xlim(-0.75, 0.75)
        side.set_ylim(-0.12, 0.9)
        top.set_xlim(-0.3, 1.1)
        top.set_ylim(-0.75, 0.75)
        for ax in (side, top):
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
        if col == 0:
            side.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params(args.params)
    robot = load_robot_from_params(params)
    problems = load_problem_set(params, REPO_ROOT, robot)
    out = args.out or Path(get(params, "paths.results_root", str)) / "problems" / "problems.png"
    draw_problems(robot, problems, out)
    log.info("wrote %s", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
