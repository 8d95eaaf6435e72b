"""Figures quoted in the READMEs: every inline figure equals what its committed source gives."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gompst.experiments.readme_figures import (
    FigureError,
    ResultFiles,
    fill_figures,
    format_value,
    quoted_figures,
    stale_figures,
)

ROOT = Path(__file__).resolve().parents[1]
READMES = sorted(
    [*ROOT.glob("results/**/README.md"), ROOT / "README.md", ROOT / "benchmarks" / "README.md"]
)


@pytest.mark.parametrize("readme", READMES, ids=lambda p: str(p.relative_to(ROOT)))
def test_committed_readmes_quote_their_results(readme):
    text = readme.read_text(encoding="utf-8")
    stale = stale_figures(text, ResultFiles(ROOT / "results"), str(readme.relative_to(ROOT)))
    assert stale == [], "\n".join(stale)
    # an unterminated or malformed marker would be silently left as text
    assert text.count("<!-- fig ") == len(quoted_figures(text)) == text.count("<!-- /fig -->")


def test_results_readme_quotes_its_findings_from_files():
    """The discussion of both regimes' tables is generated, not typed: guard against its
    figures being turned back into plain text."""
    text = (ROOT / "results" / "README.md").read_text(encoding="utf-8")
    sources = {f.source.split(":")[1] for f in quoted_figures(text)}
    for file in ("paper/table1.csv", "strong/table1.csv", "paper/quoted.json", "regime_map.csv"):
        assert file in sources


@pytest.fixture
def files(tmp_path):
    results = tmp_path / "results"  # the repository: tmp_path
    (results / "a").mkdir(parents=True)
    (results / "a" / "m.json").write_text(
        json.dumps(
            {
                "x": {"1.3": 0.1337, "key with space": 7, "list": [3.0, 1.0, 2.0]},
                "runs": [{"m": 1.3, "a": 0.0, "v": 5}, {"m": 1.3, "a": 90.0, "v": 6}],
                "nested": [{"t": [3.0, None], "ok": True}, {"t": [1.0, 2.0], "ok": True}],
            }
        )
    )
    (tmp_path / "p.yaml").write_text(
        "cells:\n  paper:\n    mu: {nominal: 0.6}\n  strong:\n    mu: {nominal: 0.5}\n"
        "limits: [150.0, 150.0, 150.0, 28.0]\n"
    )
    (results / "t.csv").write_text(
        "method,h,mass_kg,rate\njgomp,,1.3,0.25\ngompst,6,1.3,0.5\ngompst,6,1.50,0.75\n"
        "learned h=6,6,2.0,0.125\n"
    )
    return ResultFiles(results)


def test_json_sources(files):
    assert files.value("json:a/m.json:x/1.3") == 0.1337
    assert files.value("json:a/m.json:x/key%20with%20space") == 7
    assert files.value("json:a/m.json:x/list/1") == 1.0
    assert files.value("json[min]:a/m.json:x/list") == 1.0
    assert files.value("json[sum]:a/m.json:x/list") == 6.0
    assert files.value("json:a/m.json:runs/[m=1.3,a=90]/v") == 6


def test_every_element_of_a_list(files):
    assert files.value("json[sum]:a/m.json:runs/*/v") == 11
    assert files.value("json[count]:a/m.json:runs/[*a=90]") == 1
    assert files.value("json[max]:a/m.json:runs/[*m=1.3,a<90]/v") == 5
    assert files.value("json[count]:a/m.json:runs/[*v>=5]") == 2
    assert files.value("json[count]:a/m.json:runs/[*v>5]") == 1
    assert files.value("json[min]:a/m.json:nested/*/t") == 1.0  # flattened, None skipped
    assert files.value("json[count]:a/m.json:nested/*/t") == 3
    assert files.value("json[sum]:a/m.json:nested/*/ok") == 2  # true ones
    assert files.value("json[count]:a/m.json:nested/[*t>0]") == 0  # a list is no number
    assert files.value("json[max]:a/m.json:x/*") == 7  # every value of an object, flattened


def test_yaml_sources_read_the_repository(files, tmp_path):
    assert files.value("yaml:p.yaml:cells/paper/mu/nominal") == 0.6
    assert files.value("yaml[max]:p.yaml:cells/*/mu/nominal") == 0.6
    assert files.value("yaml:p.yaml:limits/3") == 28.0
    elsewhere = ResultFiles(tmp_path / "results", repo_root=tmp_path / "results" / "a")
    with pytest.raises(FigureError, match="no file"):
        elsewhere.value("yaml:p.yaml:limits/3")


def test_the_committed_parameters_are_readable():
    files = ResultFiles(ROOT / "results")
    assert files.value("yaml:params.yaml:cells/strong/gravity_m_s2") == 9.81


def test_csv_sources(files):
    assert files.value("csv:t.csv:method=jgomp,h=:rate") == 0.25
    assert files.value("csv:t.csv:method=gompst,mass_kg=1.5:rate") == 0.75  # 1.50 == 1.5
    assert files.value("csv[max]:t.csv:method=gompst:rate") == 0.75
    assert files.value("csv[count]:t.csv::rate") == 4
    assert files.value("csv:t.csv:method=learned%20h=6:rate") == 0.125
    assert files.value("csv[count]:t.csv:method=nobody,h=6:rate") == 0
    assert files.value("csv[mean]:t.csv:mass_kg=1.3:rate") == pytest.approx(0.375)


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("json:a/none.json:x", "no file"),
        ("json:a/m.json:x/1.4", "no key x/1.4"),
        ("json:a/m.json:x/list/3", "no key x/list/3"),
        ("json[min]:a/m.json:x/1.3", "not a non-empty list"),
        ("json:a/m.json:runs/[m=1.3]/v", "2 elements match '[m=1.3]'"),
        ("json:a/m.json:runs/[m]/v", "bad element filter"),
        ("csv:t.csv:method=gompst:rate", "2 rows of t.csv match"),
        ("csv:t.csv:method=none:rate", "0 rows"),
        ("csv[max]:t.csv:method=none:rate", "no row of t.csv matches"),
        ("csv:t.csv:colour=red:rate", "bad filter 'colour=red'"),
        ("csv:t.csv::speed", "no column 'speed'"),
        ("csv[median]:t.csv::rate", "unknown aggregate 'median'"),
        ("xml:t.csv:x", "expected 'json…:…', 'yaml…:…' or 'csv…:…'"),
        ("json:a/m.json:runs/*/v", "'*' gives a list, name an aggregate"),
        ("json[max]:a/m.json:runs/[*]", "'max' needs numbers"),
        ("json[max]:a/m.json:runs/[*m>x]/v", "bad element filter"),
        ("json[max]:a/m.json:runs/[*m=2]/v", "is not a non-empty list"),
        ("json[count]:a/m.json:runs/*/w", "has no key runs/*/w"),
        ("yaml:p.yaml:cells/none", "has no key cells/none"),
        ("yaml:none.yaml:x", "no file"),
        ("csv:t.csv:rate", "expected csv:<file>:<filters>:<column>"),
    ],
)
def test_bad_sources_say_what_is_wrong(files, source, message):
    with pytest.raises(FigureError, match="source '") as info:
        files.value(source)
    assert message in str(info.value)


def test_formats():
    assert format_value(0.1337, "%.1f") == "13.4"
    assert format_value(0.5, ".3f") == "0.500"
    assert format_value(12, "d") == "12"
    assert format_value(2418, ",d") == "2,418"
    assert format_value(0.00609, "x1000:.1f") == "6.1"
    assert format_value(None, ".3f") == "n/a"
    assert format_value(float("nan"), "%.1f") == "n/a"


def test_fill_rewrites_values_and_names_the_line(files):
    text = (
        "intro\n"
        "rate <!-- fig csv:t.csv:method=jgomp:rate %.0f -->99<!-- /fig --> %, and "
        "<!-- fig json:a/m.json:x/1.3 .2f -->0.00<!-- /fig -->\n"
    )
    stale = stale_figures(text, files, "R.md")
    assert len(stale) == 2
    assert stale[0].startswith(
        "R.md:2: csv:t.csv:method=jgomp:rate reads '99', the results give '25'"
    )
    filled = fill_figures(text, files, "R.md")
    assert "-->25<!-- /fig --> %" in filled
    assert "-->0.13<!-- /fig -->" in filled
    assert stale_figures(filled, files) == []
    assert fill_figures(filled, files) == filled
    with pytest.raises(FigureError, match=r"^R\.md:1: source 'json:a/m.json:nope'"):
        fill_figures("<!-- fig json:a/m.json:nope .1f -->1<!-- /fig -->", files, "R.md")


def test_count_counts_rows_of_a_text_column(files):
    assert files.value("csv[count]:t.csv:method=gompst:method") == 2
