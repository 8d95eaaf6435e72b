"""Calibration targets R1-R3: task list, summary and table on synthetic runs."""

from __future__ import annotations

from gompst.config import compose_params, regime_view
from gompst.experiments.cell_targets import (
    TargetSettings,
    summarise_targets,
    target_tasks,
    targets_markdown,
)


def _settings() -> TargetSettings:
    return TargetSettings.from_config(regime_view(compose_params(), "paper"))


def test_settings_and_tasks_cover_every_run():
    s = _settings()
    assert s.slow_ratios == {1.3: 1.70, 1.5: 2.09, 1.6: 2.09, 1.7: 3.29}
    tasks = target_tasks(["a", "b"], s)
    holds = [t for t in tasks if t.kind == "hold"]
    moves = [t for t in tasks if t.kind == "transport"]
    assert len(holds) == len(s.hold_masses_kg) * s.randomised_cells
    assert len(moves) == 2 * len(s.slow_ratios) * 2 * s.trials
    assert {t.factor for t in moves if t.mass_kg == 1.7} == {1.0, 3.29}


def test_summary_thresholds_are_per_mass_and_errors_never_pass():
    s = _settings()
    rows = []
    for m in s.hold_masses_kg:
        rows += [{"kind": "hold", "problem": "", "mass_kg": m, "factor": 1.0, "trial": k,
                  "outcome": "held"} for k in range(s.randomised_cells)]  # fmt: skip
    for m, r in s.slow_ratios.items():
        for k in range(10):
            fast = "dropped" if k < 8 else "held"  # 80 %: exactly at the R2 threshold
            slow = "held" if k < 9 else "dropped"  # 90 %: exactly at the R3 threshold
            rows.append({"kind": "transport", "problem": "p", "mass_kg": m, "factor": 1.0,
                         "trial": k, "outcome": fast})  # fmt: skip
            rows.append({"kind": "transport", "problem": "p", "mass_kg": m, "factor": r,
                         "trial": k, "outcome": slow})  # fmt: skip
    summary = summarise_targets(rows, s)
    assert all(summary[name]["met"] for name in ("R1", "R2", "R3"))
    rows[0]["outcome"] = "error"  # an errored run is no evidence
    assert not summarise_targets(rows, s)["R1"]["met"]
    rows[0]["outcome"] = "dropped"
    summary = summarise_targets(rows, s)
    assert not summary["R1"]["met"]
    md = targets_markdown({"paper": summary, "strong": summary})
    assert md.count("**missed**") == 2
    assert "1.7 kg ×3.29: 9/10" in md
