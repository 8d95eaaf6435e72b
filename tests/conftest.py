"""Suite-wide set-up: MuJoCo's GL platform must be chosen before anything imports ``mujoco``
(the render tests draw offscreen; see ``gompst.gl``); mutation runs leave out the tests marked
``not_per_mutant``."""

import os

import tqdm

from gompst.gl import prefer_headless_gl

prefer_headless_gl()

# No tqdm monitor thread in a test process: tqdm starts one with its first bar, even a disabled
# one, and a process that forks while that thread holds tqdm's lock leaves the child deadlocked
# (mutmut forks a worker per mutant from the process that collected the tests' coverage).
tqdm.tqdm.monitor_interval = 0


def pytest_collection_modifyitems(config, items):
    """Under mutmut (``make mutation``; it sets ``MUTANT_UNDER_TEST`` for its stats, listing and
    mutant runs) the tests marked ``not_per_mutant`` are deselected: whole-planner comparisons
    of 15–30 s each that every mutant of the QP assembly or the feasibility check would pay
    (docs/testing.md). They run in every ordinary test run."""
    if not os.environ.get("MUTANT_UNDER_TEST"):
        return
    kept = [item for item in items if item.get_closest_marker("not_per_mutant") is None]
    if len(kept) != len(items):
        config.hook.pytest_deselected(items=[i for i in items if i not in kept])
        items[:] = kept
