"""The virtual cell as the lift of the data collection (:mod:`gompst.data.collect`).

:class:`CellLift` is a :data:`gompst.data.collect.LiftFunction`: it runs one lift in the cell
(:class:`gompst.cell.lift.LiftRunner`), writes its raw log and judges it from the logged pressure
with the ``label.detector`` rule, as on hardware. It holds the plain composed parameters and
builds its runner on first use, so it pickles into spawned worker processes cheaply; the
runner's caches (scenes per mass, IK paths per angle) are deterministic, so results do not
depend on which process ran which lift.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gompst.data.collect import LiftOutcome, judge_log

__all__ = ["CellLift"]


class CellLift:
    """``CellLift(params)(mass_kg, grasp_angle_deg, a_max, j_max, seed, raw_root) ->
    LiftOutcome``; ``params``: the composed parameters as a plain mapping (groups ``cell``,
    ``robot``, ``gripper``, ``object``, ``label.detector``)."""

    def __init__(self, params: dict[str, Any]) -> None:
        self.params = params
        self._runner = None
        self._detector = None

    def __getstate__(self) -> dict[str, Any]:
        return {"params": self.params}  # the runner is rebuilt in the receiving process

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["params"])

    def _setup(self) -> None:
        from omegaconf import OmegaConf

        from gompst.cell.lift import LiftRunner
        from gompst.config import settings
        from gompst.data.label import LossDetector
        from gompst.robot.model import load_robot_from_params

        cfg = OmegaConf.create(self.params)
        self._runner = LiftRunner.from_params(load_robot_from_params(cfg), cfg)
        self._detector = settings(cfg, "label.detector", LossDetector)

    def __call__(
        self,
        mass_kg: float,
        grasp_angle_deg: float,
        a_max: float,
        j_max: float,
        seed: int,
        raw_root: Path,
    ) -> LiftOutcome:
        from gompst.cell.lift import LiftRequest
        from gompst.data.rawlog import LogFormatError, read_raw_log

        if self._runner is None:
            self._setup()
        request = LiftRequest(
            mass_kg=mass_kg, grasp_angle_deg=grasp_angle_deg, a_max=a_max, j_max=j_max, seed=seed
        )
        result = self._runner.run(request, log_dir=raw_root)
        return judge_log(Path(result.log_dir), self._detector, result, read_raw_log, LogFormatError)
