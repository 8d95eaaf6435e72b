"""CVXPY, imported without loading ``scipy.stats``: ``from gompst.planner.cvx import cp``.

``import cvxpy`` (1.9) imports ``scipy.stats`` for one function, ``entropy``, used by the
quantum relative entropy atoms (``cvxpy.atoms.quantum_rel_entr``) that the planner never builds;
``scipy.stats`` is ~0.3 s of a fresh ``gompst plan``'s ~1.2 s of imports (benchmarks/README.md).
While cvxpy is imported here, ``sys.modules["scipy.stats"]`` is a placeholder whose ``entropy``
calls the real function (loading ``scipy.stats`` then) and whose every other attribute loads
the real module; the placeholder is removed right after, so any later ``import scipy.stats``
gets the real module. Nothing is replaced when cvxpy or ``scipy.stats`` is already loaded. The
planner's numbers do not depend on it: the compiled problems are the same objects either way
(tests/planner/test_cold_start.py).
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

__all__ = ["cp"]

_STATS = "scipy.stats"


class _Placeholder(types.ModuleType):
    """``scipy.stats`` while cvxpy imports: any attribute but ``entropy`` loads the real one."""

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):  # the import system probes __path__ etc.: not a use
            raise AttributeError(name)
        return getattr(_real_stats(), name)


def _real_stats() -> types.ModuleType:
    if isinstance(sys.modules.get(_STATS), _Placeholder):
        del sys.modules[_STATS]
    return importlib.import_module(_STATS)


def _entropy(*args: Any, **kwargs: Any) -> Any:
    """``scipy.stats.entropy``, imported on the first call."""
    return _real_stats().entropy(*args, **kwargs)


def _import_cvxpy() -> types.ModuleType:
    if "cvxpy" in sys.modules or _STATS in sys.modules:
        return importlib.import_module("cvxpy")
    placeholder = _Placeholder(_STATS, "scipy.stats, loaded on first use (gompst.planner.cvx)")
    placeholder.entropy = _entropy
    sys.modules[_STATS] = placeholder
    try:
        return importlib.import_module("cvxpy")
    finally:
        if sys.modules.get(_STATS) is placeholder:
            del sys.modules[_STATS]


cp = _import_cvxpy()
