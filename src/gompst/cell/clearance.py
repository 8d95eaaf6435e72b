"""Clearance of an executed trial: the smallest distance between the executed bodies and the
obstacles.

The planner keeps ``collision_margin_m`` between its *model* of the robot and the obstacles on the
setpoint stream; the cell's servo tracks that stream with an error and the held block may slip
in the cups. Here the same collision geometry (:mod:`gompst.robot.collision`: link hulls, gripper
boxes, the block) is placed where the simulation actually put it, every physics step: the arm and
gripper at the simulated joint positions, the block at its simulated pose while it is held (after
the grasp is lost it is no longer the planner's business where it falls). Every distance is exact
(no broad-phase bound), so the trial's clearance compares directly with the plan's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import coal
import mujoco
import numpy as np

from gompst.cell.scene import CellScene
from gompst.cell.simulate import StepObserver
from gompst.cell.suction import SuctionState
from gompst.robot.collision import Box, CollisionModel
from gompst.robot.model import RobotModel

__all__ = ["Clearance", "ClearanceMeter", "StepRecorder"]


@dataclass(frozen=True)
class Clearance:
    """Smallest signed distance (m, negative: penetration) over a trial, when (``time_s``, s from
    the start of the run) and between which ``body`` and ``obstacle``."""

    distance_m: float
    time_s: float
    body: str
    obstacle: str


class StepRecorder:
    """A :data:`~gompst.cell.simulate.StepObserver` that keeps every physics step's arm joint
    positions and block pose (then calls ``chained``, if given)."""

    def __init__(self, scene: CellScene, chained: StepObserver | None = None) -> None:
        self._qpos = np.asarray(scene.qpos_ids, dtype=int)
        self._block = int(scene.block_body)
        self._chained = chained
        self.t: list[float] = []
        self.q: list[np.ndarray] = []
        self.block_pos: list[np.ndarray] = []
        self.block_rot: list[np.ndarray] = []

    def __call__(self, t: float, data: mujoco.MjData, state: SuctionState) -> None:
        self.t.append(float(t))
        self.q.append(data.qpos[self._qpos].copy())
        self.block_pos.append(data.xpos[self._block].copy())
        self.block_rot.append(data.xmat[self._block].reshape(3, 3).copy())
        if self._chained is not None:
            self._chained(t, data, state)


class ClearanceMeter:
    """Measures :class:`Clearance` of recorded trials for one robot, block size and obstacle set
    (the obstacles: :class:`~gompst.robot.collision.Box` or anything with ``name, center, size,
    yaw_rad``). ``None`` without obstacles."""

    def __init__(
        self, robot: RobotModel, block_size_m: Sequence[float], obstacles: Sequence[Any]
    ) -> None:
        boxes = [
            o if isinstance(o, Box) else Box(o.name, o.center, o.size, o.yaw_rad) for o in obstacles
        ]
        self.obstacles = tuple(boxes)
        # arm and gripper only: the block is measured at its own simulated pose
        self.arm = CollisionModel.build(robot, None, boxes, broad_phase_m=np.inf)
        self._block = coal.Box(*np.asarray(block_size_m, dtype=float))
        self._obstacle_geoms = [coal.Box(*b.size) for b in boxes]
        self._obstacle_tfs = [coal.Transform3s(b.rotation, b.center.copy()) for b in boxes]

    def measure(self, rec: StepRecorder, block_until_s: float | None) -> Clearance | None:
        """Clearance over the recorded steps; the block counts at steps up to
        ``block_until_s`` (None: all of them)."""
        if not self.obstacles or not rec.t:
            return None
        t = np.asarray(rec.t)
        best = Clearance(float("inf"), 0.0, "", "")
        if self.arm.n_pairs:
            # nearest=1: the smallest distance of each step is exact, the others bounds above it
            d = self.arm.distances_batch(np.asarray(rec.q), nearest=1)
            k, p = np.unravel_index(int(np.argmin(d)), d.shape)
            body, obstacle = self.arm.pair_names[p].split("|", 1)
            best = Clearance(float(d[k, p]), float(t[k]), body, obstacle)
        held = np.flatnonzero(t <= (np.inf if block_until_s is None else block_until_s))
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        for k in held.tolist():
            tf = coal.Transform3s(rec.block_rot[k], rec.block_pos[k])
            for box, geom, otf in zip(
                self.obstacles, self._obstacle_geoms, self._obstacle_tfs, strict=True
            ):
                res.clear()
                d = coal.distance(self._block, tf, geom, otf, req, res)
                if d < best.distance_m:
                    best = Clearance(float(d), float(t[k]), "block", box.name)
        return best
