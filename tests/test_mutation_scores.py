"""The mutation-score tool (``benchmarks/tools/mutation_scores.py``): tallies and the page."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "mutation_scores", ROOT / "benchmarks" / "tools" / "mutation_scores.py"
)
scores = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("mutation_scores", scores)  # dataclasses look their module up there
_spec.loader.exec_module(scores)

RESULTS = """\
    gompst.data.augment.x_augment__mutmut_1: killed
    gompst.data.augment.x_augment__mutmut_2: timeout
    gompst.data.augment.x_augment__mutmut_3: survived
    gompst.data.augment.x_augment__mutmut_4: survived
    gompst.data.augment.xǁAugmentConfigǁ__post_init____mutmut_1: no tests
    gompst.data.augment.xǁAugmentConfigǁ__post_init____mutmut_2: killed
    gompst.planner.qp.xǁQPCacheǁget__mutmut_1: killed
    gompst.planner.qp.xǁQPCacheǁget__mutmut_2: not checked
some other line
"""


def test_module_names_drop_the_mangled_function():
    assert scores.module_of("gompst.data.augment.x_augment__mutmut_3") == "gompst.data.augment"
    assert scores.module_of("gompst.planner.qp.xǁQPCacheǁget__mutmut_2") == "gompst.planner.qp"


def test_tally_counts_scores_and_open_survivors():
    equivalent = {"gompst.data.augment.x_augment__mutmut_4": "same array"}
    t = scores.tally(RESULTS, equivalent)
    aug = t.counts["gompst.data.augment"]
    assert aug == {
        "mutants": 6,
        "killed": 3,
        "survived": 2,
        "equivalent": 1,
        "no tests": 1,
        "not run": 0,
    }
    # 3 killed of 6 − 1 equivalent: an unreached mutant counts against the score
    assert t.score("gompst.data.augment") == pytest.approx(60.0)
    assert t.score("gompst.planner.qp") is None  # one mutant not run yet
    assert t.open_survivors == [
        "gompst.data.augment.x_augment__mutmut_3",
        "gompst.data.augment.xǁAugmentConfigǁ__post_init____mutmut_1",
    ]
    assert t.equivalent_used == equivalent
    page = scores.markdown(t, "the command")
    assert "| `gompst.data.augment` | 6 | 3 | 2 | 1 | 1 | 0 | **60.0 %** |" in page
    assert "| `gompst.planner.qp` | 2 | 1 | 0 | 0 | 0 | 1 | **n/a** |" in page
    assert "| `gompst.data.augment.x_augment__mutmut_4` | same array |" in page


def test_equivalent_file_entries_need_a_reason(tmp_path):
    path = tmp_path / "eq.txt"
    path.write_text("# comment\n\ngompst.a.x_f__mutmut_1 why it is equivalent\n", encoding="utf-8")
    assert scores.read_equivalent(path) == {"gompst.a.x_f__mutmut_1": "why it is equivalent"}
    path.write_text("gompst.a.x_f__mutmut_1\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"eq\.txt:1: 'gompst\.a\.x_f__mutmut_1' has no reason"):
        scores.read_equivalent(path)
    assert scores.read_equivalent(tmp_path / "missing.txt") == {}


def test_the_committed_equivalents_file_parses():
    assert all(scores.read_equivalent(ROOT / "docs" / "mutation-equivalent.txt").values())
