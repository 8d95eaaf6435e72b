"""Planner presets: which suction constraint (if any) a method adds to J-GOMP.

- ``jgomp``: none (J-GOMP: limits, jerk, dynamics, collision only).
- ``gompfit-unimodal``: ``‖s_t‖ ≤ a_fail`` (GOMP-FIT with the unimodal analytic model).
- ``gompfit-multimodal``: ``‖s_t‖ ≤ p(θ_t)`` (GOMP-FIT, 4th-order polynomial of the load angle).
- ``gompst``: the learned ``g_θ(s_{t−h+1..t}; m) ≤ d_safe`` (GOMP-ST, ``h`` from the model card).
- ``uod-toppra``: not an SQP: the practitioner's up-over-down path timed by TOPP-RA under the joint
  limits (:mod:`gompst.planner.uod_toppra`); no suction constraint.
- ``uod-toppra-multimodal``: the same, TOPP-RA also under an inner polytope of the multimodal
  model; its final check applies ``‖s_t‖ ≤ p(θ_t)`` like ``gompfit-multimodal``.

The analytic models are read from the model files the ``analytic`` stage writes
(``{paths.analytic}/{unimodal,multimodal}.json``), the learned one from ``{paths.models}/h{h}/
model.pt`` with its JSON card; each preset's constraint class lives in ``gompst.constraints``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:  # annotations only: `gompst --help` and the --server client import PRESETS
    from gompst.constraints.analytic import AnalyticModels
    from gompst.constraints.base import TrajectoryConstraint
    from gompst.learn.modelfile import LoadedModel
    from gompst.robot.model import RobotModel

__all__ = [
    "ANALYTIC_PRESETS",
    "PRESETS",
    "UOD_PRESETS",
    "ModelSource",
    "PresetError",
    "suction_constraint",
]

PRESETS = (
    "jgomp",
    "gompfit-unimodal",
    "gompfit-multimodal",
    "gompst",
    "uod-toppra",
    "uod-toppra-multimodal",
)
#: Presets timed by TOPP-RA along the up-over-down path instead of the SQP.
UOD_PRESETS = ("uod-toppra", "uod-toppra-multimodal")
#: Presets with an analytic suction model, and which of its fits each uses.
ANALYTIC_PRESETS = {
    "gompfit-unimodal": "unimodal",
    "gompfit-multimodal": "multimodal",
    "uod-toppra-multimodal": "multimodal",
}


class PresetError(ValueError):
    """Bad preset name or preset inputs (missing model file, wrong t_step, bad d_safe …)."""


class ModelSource(Protocol):
    """Where :func:`suction_constraint` gets a model file's contents (e.g. the planning service's
    :class:`gompst.planner.models.ModelCache`, which keeps them loaded). Both methods take an
    existing file and raise what the loaders raise: ``ModelFileError`` (learned) or
    ``ValueError`` / ``KeyError`` naming the file (analytic). The returned objects are only read."""

    def learned(self, path: Path) -> LoadedModel:
        """The learned model of ``path`` (.pt and its JSON card), ``t_step`` not checked."""
        ...

    def analytic(self, path: Path) -> AnalyticModels:
        """The analytic models of ``path`` (.json)."""
        ...


def suction_constraint(
    preset: str,
    robot: RobotModel,
    *,
    mass_kg: float | None,
    model_path: Path | str | None,
    d_safe: float | None,
    t_step_s: float,
    datasheet=None,
    models: ModelSource | None = None,
) -> TrajectoryConstraint | None:
    """The preset's suction constraint, or None for ``jgomp`` and ``uod-toppra``.

    GOMP-FIT (and ``uod-toppra-multimodal``) without a model file: the analytic model is computed
    from ``datasheet`` (a :class:`gompst.constraints.multimodal_model.SuctionDatasheet`) when one
    is given. ``models``: where model files are read (None: loaded from disk on every call).
    Raises :class:`PresetError` naming the field for a bad preset, a missing / unreadable model
    file, a model trained for another ``t_step_s``, a missing mass, or ``d_safe`` outside [0, 1).
    """
    if preset not in PRESETS:
        raise PresetError(f"planner: unknown preset '{preset}' (choose from {', '.join(PRESETS)})")
    if preset in ("jgomp", "uod-toppra"):
        return None
    if mass_kg is None or not mass_kg > 0:
        raise PresetError(f"planner '{preset}' needs a positive mass_kg, got {mass_kg}")
    if preset == "gompst":
        from gompst.constraints.learned import LearnedSuctionConstraint
        from gompst.learn.modelfile import ModelFileError

        if model_path is None:
            raise PresetError("planner 'gompst' needs a learned model file (--model)")
        path = Path(model_path)
        if not path.is_file():
            raise PresetError(f"model file {path}: not found")
        if d_safe is None or not 0.0 <= d_safe < 1.0:
            raise PresetError(f"planner 'gompst': d_safe must be in [0, 1), got {d_safe}")
        try:
            # Linearised in logit space (same feasible set; no vanishing gradient where the
            # sigmoid saturates). d_safe = 0 has no finite logit and stays a probability bound.
            scale = "logit" if d_safe > 0.0 else "probability"
            # a loaded model: the constraint checks its t_step and works on its own copy
            model = path if models is None else models.learned(path)
            return LearnedSuctionConstraint(
                robot, model, mass_kg, d_safe, t_step_s=t_step_s, scale=scale
            )
        except ModelFileError as exc:
            raise PresetError(str(exc)) from exc
    from gompst.constraints import analytic

    kind = ANALYTIC_PRESETS[preset]
    if model_path is None:
        if datasheet is None:
            raise PresetError(f"planner '{preset}' needs an analytic model file (--model)")
        return _analytic_from_datasheet(robot, kind, datasheet, mass_kg)
    path = Path(model_path)
    if not path.is_file():
        raise PresetError(f"model file {path}: not found")
    try:
        fits = analytic.load_analytic_models(path) if models is None else models.analytic(path)
        return getattr(fits, kind)(robot, float(mass_kg))
    except (ValueError, KeyError) as exc:
        raise PresetError(f"model file {path}: {exc}") from exc


def _analytic_from_datasheet(robot: RobotModel, kind: str, datasheet, mass_kg: float):
    """GOMP-FIT's analytic model computed directly from the gripper datasheet (no model file)."""
    from gompst.constraints.analytic import MultimodalConstraint, UnimodalConstraint
    from gompst.constraints.multimodal_model import fit_multimodal

    if kind == "unimodal":
        return UnimodalConstraint(robot, datasheet.unimodal_a_fail(mass_kg))
    return MultimodalConstraint.from_fit(robot, fit_multimodal(datasheet, mass_kg))
