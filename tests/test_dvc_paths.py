"""dvc.yaml spells each regime's folders with ${item}; conf/paths spells them with "{regime}".
Every output of every per-regime stage must lie in a folder of ``paths`` filled in for the
stage's own regime, and the shared stages' outputs in a shared folder, so the two never drift."""

from __future__ import annotations

from pathlib import Path

import pytest

from gompst.config import REPO_ROOT, compose_params, regime_view, regimes

SHARED = ("problems", "results_root", "regime_map")


def _stages():
    from dvc.repo import Repo

    with Repo(str(REPO_ROOT)) as repo:
        return [(s.addressing, [str(o.def_path) for o in s.outs]) for s in repo.index.stages]


def _inside(path: str, folders: list[str]) -> bool:
    p = Path(path)
    return any(p == Path(f) or Path(f) in p.parents for f in folders)


def test_every_stage_output_is_in_its_regimes_folders():
    raw = compose_params()
    names = regimes(raw)
    views = {name: regime_view(raw, name) for name in names}
    shared = [str(views[names[0]].paths[k]) for k in SHARED]
    stages = _stages()
    assert stages, "dvc.yaml has no stages"
    seen_regimes = set()
    for address, outs in stages:
        regime = address.split("@", 1)[1].split("-", 1)[0] if "@" in address else None
        if regime is None:
            for out in outs:
                assert _inside(out, shared), f"{address}: output {out} is not in a shared folder"
            continue
        assert regime in names, f"{address}: '{regime}' is not a regime of experiment.regimes"
        seen_regimes.add(regime)
        own = [str(v) for k, v in views[regime].paths.items() if k not in SHARED]
        for out in outs:
            assert _inside(out, own), f"{address}: output {out} is outside regime {regime}'s paths"
            for other in set(names) - {regime}:
                assert f"/{other}/" not in f"/{out}/", f"{address}: {out} names regime {other}"
    assert seen_regimes == set(names)


@pytest.mark.parametrize("regime", ["paper", "strong"])
def test_regime_view_fills_every_path_and_the_cell(regime):
    raw = compose_params()
    view = regime_view(raw, regime)
    assert view.regime == regime
    assert "cells" not in view
    assert view.cell == raw["cells"][regime]
    for key, value in view.paths.items():
        assert "{regime}" not in str(value), key
    assert view.paths.raw == f"data/{regime}/raw"
    assert list(view.ingest.raw_roots) == [f"data/{regime}/raw"]
