"""The time-optimising SQP planner (GOMP-ST and its baselines): the public API.

``plan(PlanRequest, robot, PlannerSettings) -> PlanResult``; see :mod:`gompst.planner.session`.
The names are loaded on first use, so that importing a light submodule (e.g.
``gompst.planner.trajectory``) does not load the QP stack.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "PlanInputError": "gompst.planner.session",
    "PlanRequest": "gompst.planner.session",
    "PlanResult": "gompst.planner.session",
    "PlanSession": "gompst.planner.session",
    "PlanStats": "gompst.planner.session",
    "PlanStatus": "gompst.planner.session",
    "ResolvedRequest": "gompst.planner.session",
    "plan": "gompst.planner.session",
    "PlannerSettings": "gompst.planner.settings",
    "SQPSettings": "gompst.planner.sqp",
    "PRESETS": "gompst.planner.presets",
    "QPCache": "gompst.planner.qp",
    "Trajectory": "gompst.planner.trajectory",
    "TrajectoryFileError": "gompst.planner.trajectory",
}

__all__ = [
    "PRESETS",
    "PlanInputError",
    "PlanRequest",
    "PlanResult",
    "PlanSession",
    "PlanStats",
    "PlanStatus",
    "PlannerSettings",
    "QPCache",
    "ResolvedRequest",
    "SQPSettings",
    "Trajectory",
    "TrajectoryFileError",
    "plan",
]

if TYPE_CHECKING:
    from gompst.planner.presets import PRESETS
    from gompst.planner.qp import QPCache
    from gompst.planner.session import (
        PlanInputError,
        PlanRequest,
        PlanResult,
        PlanSession,
        PlanStats,
        PlanStatus,
        ResolvedRequest,
        plan,
    )
    from gompst.planner.settings import PlannerSettings
    from gompst.planner.sqp import SQPSettings
    from gompst.planner.trajectory import Trajectory, TrajectoryFileError


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gompst.planner' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
