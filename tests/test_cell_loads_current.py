"""``results/cell/loads.json`` is current: no stage writes it (``benchmarks/tools/cell_loads.py``
does), but results/cell/README.md quotes it, so its sections that are cheap to recompute are
recomputed here from the committed ``params.yaml`` and calibration files and compared value for
value. A change of parameters, planner or calibration that moves a quoted figure fails here until
the tool is run again. (The two simulation sections, ``pure_coulomb_targets`` and
``unsaturated_fastest_lift``, take minutes and are not rechecked.)"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LOADS = ROOT / "results" / "cell" / "loads.json"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location(
        "cell_loads", ROOT / "benchmarks" / "tools" / "cell_loads.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("cell_loads", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def committed():
    return json.loads(LOADS.read_text(encoding="utf-8"))


def _differences(expected, actual, path=""):
    """Paths at which two JSON trees differ (floats compared exactly: the file is rounded)."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        out = [f"{path}/{k}: missing in the recomputation" for k in expected.keys() - actual]
        out += [f"{path}/{k}: not in the file" for k in actual.keys() - expected]
        for key in expected.keys() & actual.keys():
            out += _differences(expected[key], actual[key], f"{path}/{key}")
        return out
    if expected != actual:
        return [f"{path}: file {expected!r}, recomputed {actual!r}"]
    return []


@pytest.mark.parametrize("regime", ["paper", "strong"])
def test_static_budget_is_current(tool, committed, regime):
    recomputed = json.loads(json.dumps(tool.static_budget(regime)))
    diffs = _differences(committed["static_budget"][regime], recomputed)
    assert not diffs, "run `python benchmarks/tools/cell_loads.py`:\n" + "\n".join(diffs)


def test_jgomp_loads_and_coulomb_window_are_current(tool, committed):
    params = tool.load_params(ROOT / "params.yaml", regime="paper")
    recomputed = json.loads(json.dumps(tool.loads(params, tool.jgomp_plans(params))))
    expected = {k: committed[k] for k in ("mu", "jgomp", "coulomb_window")}
    diffs = _differences(expected, recomputed)
    assert not diffs, "run `python benchmarks/tools/cell_loads.py`:\n" + "\n".join(diffs)


def test_the_comparison_names_what_differs():
    diffs = _differences({"a": {"b": 1.0, "c": 2}}, {"a": {"b": 1.5, "d": 2}})
    assert sorted(diffs) == [
        "/a/b: file 1.0, recomputed 1.5",
        "/a/c: missing in the recomputation",
        "/a/d: not in the file",
    ]
