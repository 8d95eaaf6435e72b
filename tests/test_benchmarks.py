"""The benchmark scripts' command lines and ``--record`` files, without timing anything.

Every script parses ``--help`` and offers ``--record``; its summary function, fed measurements
of the shape its ``main`` collects, and ``benchmarks/record.py`` write a JSON in which every
figure ``benchmarks/README.md`` quotes from that script's files exists and formats (the
committed files' values are checked by ``tests/test_readme_figures.py``).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from gompst.experiments.readme_figures import ResultFiles, format_value, quoted_figures
from gompst.planner.presets import PRESETS, UOD_PRESETS

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
#: script -> the files of results/benchmarks/ it writes (as benchmarks/README.md names them)
SCRIPTS = {
    "kinematics.py": ["kinematics"],
    "cell.py": ["cell"],
    "planner_table.py": ["planner_table", "planner_table_paper", "planner_table_strong"],
    "planner.py": ["planner"],
    "planner_grid.py": ["planner_grid"],
    "cold_start.py": ["cold_start"],
    "warm_start.py": ["warm_start_paper", "warm_start_strong"],
    "learned_constraint.py": ["learned_constraint"],
    "tools/adversarial.py": ["adversarial"],
    "scaling.py": ["scaling"],
}


def load(script: str):
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))  # as when the script runs: `import record`
    name = "bench_" + script.replace("/", "_").removesuffix(".py")
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def readme_sources(name: str) -> list[tuple[str, str]]:
    text = (BENCHMARKS / "README.md").read_text(encoding="utf-8")
    return [
        (f.source, f.format)
        for f in quoted_figures(text)
        if f.source.split(":", 1)[1].startswith(f"benchmarks/{name}.json:")
    ]


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_help_parses_and_offers_record(script, capsys):
    module = load(script)
    with pytest.raises(SystemExit) as info:
        module.parser().parse_args(["--help"])
    assert info.value.code == 0
    assert "--record FILE" in capsys.readouterr().out
    assert module.parser().parse_args(["--record", "x.json"]).record == Path("x.json")


def test_every_benchmark_script_is_covered():
    scripts = {p.name for p in BENCHMARKS.glob("*.py")} - {"record.py", "robot_limits.py"}
    assert scripts <= set(SCRIPTS)


def test_the_record_has_command_machine_date_and_load(tmp_path):
    record = load("record.py")
    run = record.start()
    out = record.write_record(
        tmp_path / "r.json", {"x": 1.0}, run, [str(BENCHMARKS / "cell.py"), "--lifts", "2"]
    )
    assert json.loads((tmp_path / "r.json").read_text()) == out
    assert out["x"] == 1.0
    assert out["command"] == "python benchmarks/cell.py --lifts 2"
    assert {"cpu_model", "cores", "python", "libraries"} <= set(out["machine"])
    assert out["machine"]["libraries"]["numpy"]
    assert set(out["date"]) == {"started", "finished"}
    assert len(out["load_average"]["before"]) == len(out["load_average"]["after"]) == 3


# Fake measurements, shaped as each script's main collects them.


def _kinematics(m):
    samples = {name: [1e-3, 2e-3, 3e-3] for name in m.TIMED}
    return m.summarise(
        samples, waypoints=100, repeats=3, pairs=19, broad_phase_m=0.1, exact_fraction=0.28
    )


def _cell(m):
    single = {
        "request": {"mass_kg": 1.5, "grasp_angle_deg": 0.0, "a_max": 1.2, "j_max": 12.0},
        "hold_s": 0.6,
        "repeats": 3,
        "sim_s": 1.96,
        "timestep_s": 0.001,
        "wall_s": 0.2,
        "cpu_s": 0.19,
    }
    batch = {
        "lifts": 24,
        "failed": 20,
        "sim_s": 30.0,
        "wall_s": 4.0,
        "cpu_s": 3.5,
        "masses_kg": [1.3, 2.0],
        "angles_deg": [0.0, 90.0],
        "a_max_range": [3, 30],
        "j_max_values": [50.0, 2000.0],
    }
    return m.summarise(single, batch)


def _table_rows(m, slower: float = 1.0, longer: str | None = None) -> list[dict]:
    from gompst.config import REPO_ROOT, load_params
    from gompst.experiments.cases import build_cases

    rows = []
    for i, case in enumerate(build_cases(load_params(REPO_ROOT / "params.yaml")).table_plans):
        uod = case.variant.method.startswith("uod")
        rows.append(
            {
                "method": case.variant.method,
                "column": case.variant.label,
                "case": case.plan_id,
                "feasible": True,
                "compute_s": slower * (0.1 + 0.03 * i),
                "qp_solves": 0 if uod else 6 + i % 7,
                "motion_s": 1.008 + (0.024 if case.plan_id == longer else 0.0),
                "warm_used": True,
                "clearance_1ms_m": 0.01,
                "peak_jerk": 1.0,
                "raw_peak_jerk": 4.1 if uod else None,
            }
        )
    return rows


def _planner_table(m):
    cold = _table_rows(m)
    gompst = next(r["case"] for r in cold if r["method"] == "gompst")
    runs = {
        "waypoints": _table_rows(m, 0.9),
        "configured": cold,
        "warm": _table_rows(m, 0.5, longer=gompst),
    }
    summary = m.summarise(runs, 1, 1.0)
    summary["regime"] = "paper"
    summary["passes"] = [
        {"run": run, "pass": k, "plans": 90, "wall_s": 60.0}
        for run in ("waypoints only", "stream every 1 ms", "stream every 1 ms, learned warm start")
        for k in (0, 1)
    ]
    return summary


def _planner(m):
    summary: dict = {
        "presets": {},
        "gompst_model": "x",
        "analytic_model": "y",
        "repeats": 2,
        "mass_kg": 1.5,
        "d_safe": [0.5, 0.05],
        "regime": "headline",
    }
    for label, preset, _ in m.runs(list(PRESETS), [0.5, 0.05]):
        timings = (
            {} if preset in UOD_PRESETS else {"qp_s": 0.1, "linearise_s": 0.05, "compile_s": 0.0}
        )
        rows = [
            {
                "problem": p,
                "feasible": True,
                "motion_time_s": 1.0,
                "compute_s": 0.2 + 0.01 * k,
                "qp_solves": 0 if preset in UOD_PRESETS else 6,
                **timings,
            }
            for k, p in enumerate(m.PROBLEMS * 2)
        ]
        summary["presets"][label] = m.summarise(rows, 1.5)
    return summary


def _planner_grid(m):
    cases = [
        {
            "d_safe": d,
            "mass_kg": mass,
            "feasible": mass < 2.2,
            "qp_solves": 20,
            "motion_time_s": 1.0 if mass < 2.2 else None,
            "compute_s": 0.5,
        }
        for d in (0.05, 0.25, 0.55, 0.75)
        for mass in (1.3, 1.5, 1.7, 1.9, 2.0, 2.1, 2.2)
    ]
    return m.summarise(cases, 30.0)


def _cold_start(m):
    import re

    phases = {name: 0.1 for name in re.findall(r'mark\("([^"]+)"\)', m.PHASES)}  # its phases
    timings = {"compile_s": 0.1, "linearise_s": 0.1, "qp_s": 0.1}
    report = {"phases": phases, "timings": timings, "compute_time_s": 0.5, "feasible": True}
    return m.summarise(
        {
            "problem": "transport_0.9m.yaml",
            "runs": 2,
            "model": "x",
            "bare": [0.02, 0.03],
            "fresh": {p: [1.0, 1.1] for p in m.PRESETS},
            "imports": {p: [{"module": "torch", "depth": 0, "ms": 800.0}] for p in m.PRESETS},
            "first_plan": dict.fromkeys(m.PRESETS, report),
            "server": {
                p: {"first": 0.5, "walls": [0.3, 0.4], "computes": [0.2, 0.3]} for p in m.PRESETS
            },
            "warm_start": "w.pt",
            "health": {"served": 12, "errors": 0, "qps_compiled": 4, "other": 1},
        }
    )


def _warm_start(m):
    def rows(scale):
        return [
            {
                "feasible": True,
                "compute_s": scale * (0.2 + 0.01 * k),
                "qp_solves": 10,
                "motion_s": 1.0,
                "used": True,
            }
            for k in range(40)
        ]

    results = {s: {"cold": rows(1.0), "warm": rows(0.5)} for s in ("held_back", "training")}
    return {"model": "w.pt", **m.summarise(results, 1.0), "lengthened_or_lost": []}


def _learned_constraint(m):
    names = ["specific_force_jacobian", "unimodal", "multimodal"]
    for h, hidden in m.NETWORKS:
        names += [m.network_key(h, hidden), m.network_key(h, hidden) + "_network_only"]
    samples = {name: [1.0, 2.0, 3.0] for name in names}
    return m.summarise({"waypoints": 100, "torch_threads": 1, "repeats": 3}, samples)


def _adversarial(m):
    results = [
        {
            "class": 1 + k % 10,
            "case": f"c{k}",
            "verdict": "clean" if k % 9 else "accepted",
            "detail": "",
            "s": 0.1,
        }
        for k in range(146)
    ]
    return {**m.summarise(results), "tree": "work tree"}


def _scaling(m):
    run = {"collect_s": 30.0, "evaluate_s": 9.0, "lifts": 42, "trials": 45}
    names = ("local, 1 worker", "local, 2 workers", "ray, 2 nodes x 1 CPU")
    return m.summarise({name: [run, run] for name in names}, 2)


FAKES = {
    "kinematics.py": _kinematics,
    "cell.py": _cell,
    "planner_table.py": _planner_table,
    "planner.py": _planner,
    "planner_grid.py": _planner_grid,
    "cold_start.py": _cold_start,
    "warm_start.py": _warm_start,
    "learned_constraint.py": _learned_constraint,
    "tools/adversarial.py": _adversarial,
    "scaling.py": _scaling,
}


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_record_holds_every_figure_the_readme_quotes(script, tmp_path):
    module, record = load(script), load("record.py")
    summary = FAKES[script](module)
    out = tmp_path / "results" / "benchmarks"
    for name in SCRIPTS[script]:
        record.write_record(out / f"{name}.json", summary, record.start(), [script])
    files = ResultFiles(tmp_path / "results")
    quoted = [s for name in SCRIPTS[script] for s in readme_sources(name)]
    assert quoted, f"benchmarks/README.md quotes nothing of {script}"
    for source, fmt in quoted:
        format_value(files.value(source), fmt)  # raises naming the missing key


def test_readme_commands_are_the_recorded_ones():
    """The command a section shows is the one its JSON was recorded with (newer records)."""
    text = " ".join((BENCHMARKS / "README.md").read_text(encoding="utf-8").split())
    for path in sorted((ROOT / "results" / "benchmarks").glob("*.json")):
        data = json.loads(path.read_text(encoding="utf-8"))
        if isinstance(data.get("load_average"), dict):  # written by benchmarks/record.py
            assert f"`{data['command']}`" in text, f"{path.name}: {data['command']}"
