"""The UR arm in the pipeline's stages: the collection's lift and the evaluation's executor.

``experiment.cell_backend: ur`` makes the ``collect`` stage use :class:`URLift` instead of
:class:`gompst.cell.collection.CellLift` and the ``evaluate`` stage :func:`execute_on_ur` instead
of :func:`gompst.cell.executor.execute`. Both open the arm of ``hardware.robot_ip``
(``simulated``: the simulated UR over the regime's nominal cell) and run one lift or trajectory
at a time: there is one arm, so the stages must run with one worker.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gompst.data.collect import LiftOutcome, judge_log

BACKENDS = ("virtual", "ur")


def cell_backend(params: Any) -> str:
    """``experiment.cell_backend`` checked (``ConfigError`` naming the key)."""
    from gompst.config import ConfigError, get

    value = get(params, "experiment.cell_backend", str)
    if value not in BACKENDS:
        raise ConfigError(
            f"config key 'experiment.cell_backend' must be one of {list(BACKENDS)}, got {value!r}"
        )
    return value


class URLift:
    """``URLift(params)(mass_kg, grasp_angle_deg, a_max, j_max, seed, raw_root) -> LiftOutcome``
    on the arm; judged from its raw log's pressure like :class:`CellLift`."""

    def __init__(self, params: dict[str, Any]) -> None:
        from omegaconf import OmegaConf

        from gompst.cell.lift import LiftRunner
        from gompst.config import settings
        from gompst.data.label import LossDetector
        from gompst.hardware.session import hardware_settings
        from gompst.robot.model import load_robot_from_params

        self.cfg = OmegaConf.create(params)
        self.robot = load_robot_from_params(self.cfg)
        self.runner = LiftRunner.from_params(self.robot, self.cfg)
        self.settings = hardware_settings(self.cfg)
        self.detector = settings(self.cfg, "label.detector", LossDetector)
        self._open = None

    def _cell(self, request: Any) -> Any:
        from gompst.hardware.session import SIMULATED, open_ur_cell

        start = self.runner.setpoints(request, self.settings.period_s).q[0]
        if self.settings.robot_ip == SIMULATED or self._open is None:
            if self._open is not None:
                self._open.close()
            self._open = open_ur_cell(
                self.cfg,
                self.robot,
                self.settings,
                scene=self.runner.scene(request.mass_kg),
                start_q=start,
                seed=request.seed,
            )
        return self._open.cell

    def close(self) -> None:
        if self._open is not None:
            self._open.close()
            self._open = None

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
        from gompst.hardware.runs import run_lift

        request = LiftRequest(mass_kg, grasp_angle_deg, a_max, j_max, seed)
        result = run_lift(
            self._cell(request), self.runner, request, Path(raw_root), move_to_start=True
        )
        return judge_log(Path(result.log_dir), self.detector, None, read_raw_log, LogFormatError)


def execute_on_ur(
    traj: Any,
    robot: Any,
    params: Any,
    mass_kg: float,
    trials: int,
    seed: int = 0,
    problem: Any = None,
    log_dir: Path | None = None,
) -> list[Any]:
    """:func:`gompst.cell.executor.execute`'s contract on the arm (``seed`` seeds only the
    simulated UR's sensor noise): ``trials`` executions, moveJ to the start between them."""
    from gompst.cell.params import CellParams
    from gompst.cell.scene import build_scene
    from gompst.hardware.runs import run_execution
    from gompst.hardware.session import hardware_settings, open_ur_cell
    from gompst.robot.model import BlockSpec

    settings = hardware_settings(params)
    cell_params = CellParams.from_config(params["cell"])
    block = BlockSpec.steel(mass_kg, problem.footprint_m, problem.density_kg_m3)
    scene = build_scene(robot, block, problem.obstacles, cell_params)
    opened = open_ur_cell(params, robot, settings, scene=scene, start_q=traj.q[0], seed=seed)
    try:
        results, _ = run_execution(
            opened.cell,
            traj,
            mass_kg,
            trials,
            cell_params.execute_hold_s,
            log_dir,
            robot_name=str(params["robot"].get("name", "ur5")),
            move_to_start=True,
        )
    finally:
        opened.close()
    return results
