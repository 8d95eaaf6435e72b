"""DVC stage `report`: Table 1, the figures and the metrics from the plans and trials tables.

    python stages/report.py

Reads params.yaml (experiment, planner.h, planner.d_safe, object.train_masses_kg, robot,
gripper, paths), ``{paths.plans}/{table,grid}.csv``, ``{paths.evaluation}/trials.csv``, the
example trajectories and the headline learned model. Writes into ``{paths.results}``:
``table1.md``, ``table1.tex``, ``table1.csv`` (long form), ``table1_vs_paper.md``,
``suction_grid.csv``,
``suction_grid.png``, ``success_vs_time.png``, ``example_boundary.png``, ``metrics.json`` and
``quoted.json`` (figures the READMEs quote that no table holds: trial outcomes, the learned
g_θ's peak along J-GOMP's plans).
"""

from __future__ import annotations

import gompst.pinned_kernels  # noqa: F401  (first: pins numpy's/torch's CPU kernels)

# isort: split
import argparse
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from gompst.config import HEADLINE, get, get_float, load_params, regimes
from gompst.experiments import figures
from gompst.experiments.cases import ExperimentCases, Variant, build_cases, model_path
from gompst.experiments.cell_targets import targets_markdown
from gompst.experiments.readme_figures import ResultFiles, fill_figures
from gompst.experiments.regime_map import regime_map_markdown
from gompst.experiments.report import (
    format_latex,
    format_markdown,
    format_vs_paper,
    metrics,
    peak_along,
    replace_block,
    stage_times_markdown,
    summarise,
    to_csv,
    trial_outcomes,
)
from gompst.io import atomic_write_json, atomic_write_text

logger = logging.getLogger("stages.report")


def example_curves(cfg, cases: ExperimentCases, plans: pd.DataFrame) -> list[figures.ExampleCurve]:
    """J-GOMP, multimodal GOMP-FIT, the multimodal up-over-down TOPP-RA baseline (when it is a
    column) and the headline GOMP-ST trajectories of the example problem and mass, with their
    specific force and the headline model's g_θ along them."""
    from gompst.constraints.learned import LearnedSuctionConstraint
    from gompst.planner.trajectory import Trajectory
    from gompst.robot.model import load_robot_from_params
    from gompst.robot.specific_force import specific_force

    problem = get(cfg, "experiment.example.problem", str)
    mass = get_float(cfg, "experiment.example.mass_kg", minimum=0.0)
    robot = load_robot_from_params(cfg)
    constraint = LearnedSuctionConstraint(
        robot,
        model_path(cfg, cases.headline),
        mass_kg=mass,
        d_safe=cases.headline.d_safe,
        t_step_s=get_float(cfg, "planner.t_step_s", minimum=0.0),
    )
    curves = []
    shown = [Variant("jgomp"), Variant("gompfit-multimodal")]
    shown += [v for v in cases.variants if v.method == "uod-toppra-multimodal"]
    for variant in (*shown, cases.headline):
        rows = plans[
            (plans["method"] == variant.method)
            & (plans["problem"] == problem)
            & plans["feasible"].astype(bool)
            & (plans["mass_kg"].isna() | np.isclose(plans["mass_kg"].fillna(-1), mass))
        ]
        if variant.method == "gompst":
            rows = rows[(rows["h"] == variant.h) & np.isclose(rows["d_safe"], variant.d_safe)]
        if rows.empty:
            logger.warning(
                "no feasible %s plan for the example %s @ %g kg", variant.label, problem, mass
            )
            continue
        traj = Trajectory.load(rows.iloc[0]["trajectory"])
        s = specific_force(robot, traj.q, traj.qd, traj.qdd)
        curves.append(
            figures.ExampleCurve(variant.label, traj.times_s, s, constraint.probabilities(s))
        )
    return curves


def quoted_figures(cfg, cases: ExperimentCases, plans: pd.DataFrame, trials: pd.DataFrame):
    """``quoted.json``: the trial outcomes, and the headline model's peak g_θ and the peak specific
    force ‖s‖ (tool frame, m/s²) along the plans of J-GOMP, multimodal GOMP-FIT and the headline
    GOMP-ST for every problem and mass (computed as the example curves are)."""
    from gompst.constraints.learned import LearnedSuctionConstraint
    from gompst.planner.trajectory import Trajectory
    from gompst.robot.model import load_robot_from_params
    from gompst.robot.specific_force import specific_force

    robot = load_robot_from_params(cfg)
    t_step = get_float(cfg, "planner.t_step_s", minimum=0.0)
    path = model_path(cfg, cases.headline)

    def probabilities(trajectory: str, mass_kg: float) -> np.ndarray:
        traj = Trajectory.load(trajectory)
        constraint = LearnedSuctionConstraint(
            robot, path, mass_kg=mass_kg, d_safe=cases.headline.d_safe, t_step_s=t_step
        )
        return constraint.probabilities(specific_force(robot, traj.q, traj.qd, traj.qdd))

    def specific_force_norm(trajectory: str, mass_kg: float) -> np.ndarray:
        traj = Trajectory.load(trajectory)
        return np.linalg.norm(specific_force(robot, traj.q, traj.qd, traj.qdd), axis=1)

    along = (Variant("jgomp"), Variant("gompfit-multimodal"), cases.headline)
    masses = cases.masses_kg
    return {
        "trials": trial_outcomes(trials),
        "g_theta_peak": {
            "model": cases.headline.label,
            "d_safe": cases.headline.d_safe,
            "along": {v.key: peak_along(plans, v, masses, probabilities) for v in along},
        },
        "specific_force_peak_m_s2": {
            v.key: peak_along(plans, v, masses, specific_force_norm) for v in along
        },
    }


def readme_blocks(cfg, stage_times: Path | None) -> dict[str, str]:
    """Every generated block the READMEs may hold, from the committed results of every regime:
    ``table1-<regime>``, ``vs-paper-<regime>``, ``cell-targets`` (target × regime),
    ``regime-map`` and ``stage-times``."""
    root = Path(get(cfg, "paths.results_root", str))
    blocks: dict[str, str] = {}
    targets = {}
    for regime in regimes(cfg):
        folder = root / regime
        blocks[f"table1-{regime}"] = (folder / "table1.md").read_text(encoding="utf-8")
        blocks[f"vs-paper-{regime}"] = (folder / "table1_vs_paper.md").read_text(encoding="utf-8")
        data = json.loads((folder / "cell" / "targets.json").read_text(encoding="utf-8"))
        targets[regime] = data["targets"]
    blocks["cell-targets"] = targets_markdown(targets)
    regime_map = root / "regime_map.csv"
    if regime_map.is_file():
        blocks["regime-map"] = regime_map_markdown(pd.read_csv(regime_map))
    if stage_times is not None:
        times = json.loads(stage_times.read_text(encoding="utf-8"))
        blocks["stage-times"] = stage_times_markdown(times)
    return blocks


def update_readme(readme: Path, blocks: dict[str, str], files: ResultFiles) -> list[str]:
    """Fill the generated blocks that ``readme`` has and rewrite its inline quoted figures from
    ``files`` (run by hand after a full `dvc repro`; a README is not a stage output, so its
    discussion stays hand-written). Returns the names of the blocks filled."""
    text = readme.read_text(encoding="utf-8")
    filled = [name for name in blocks if f"<!-- BEGIN {name} -->" in text]
    for name in filled:
        text = replace_block(text, name, blocks[name])
    text = fill_figures(text, files, str(readme))
    atomic_write_text(readme, text)
    return filled


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument(
        "--regime", default=HEADLINE, help="regime of experiment.regimes (default: headline)"
    )
    parser.add_argument(
        "--update-readme",
        type=Path,
        nargs="+",
        metavar="README",
        help="instead of the stage: fill the READMEs' generated blocks and quoted figures",
    )
    parser.add_argument("--stage-times", type=Path, help="with --update-readme: stage times JSON")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    cfg = load_params(args.params, regime=args.regime)
    if args.update_readme is not None:
        shared = load_params(args.params, regime=None)
        blocks = readme_blocks(shared, args.stage_times)
        files = ResultFiles(get(shared, "paths.results_root", str))
        for readme in args.update_readme:
            filled = update_readme(readme, blocks, files)
            logger.info("%s: filled %s and the quoted figures", readme, ", ".join(filled))
        return
    cases = build_cases(cfg)
    plans_dir = Path(get(cfg, "paths.plans", str))
    plans = pd.read_csv(plans_dir / "table.csv")
    grid = pd.read_csv(plans_dir / "grid.csv")
    trials = pd.read_csv(Path(get(cfg, "paths.evaluation", str)) / "trials.csv")
    train_masses = get(cfg, "object.train_masses_kg", list)
    out = Path(get(cfg, "paths.results", str))
    name = get(cfg, "experiment_name", str)

    table = summarise(cases, plans, trials)
    atomic_write_text(out / "table1.csv", to_csv(table))
    title = f"Table 1 in the virtual cell (experiment `{name}`, regime `{cfg.regime}`)"
    atomic_write_text(out / "table1.md", format_markdown(table, cases, train_masses, title))
    atomic_write_text(out / "table1.tex", format_latex(table, cases, train_masses))
    atomic_write_text(
        out / "table1_vs_paper.md",
        format_vs_paper(table, cases, f"Regime `{cfg.regime}` beside the paper's Table 1"),
    )
    result = metrics(table, cases, plans)
    result["experiment"] = name
    atomic_write_json(out / "metrics.json", result)
    atomic_write_json(out / "quoted.json", quoted_figures(cfg, cases, plans, trials))

    grid_cols = ["problem", "h", "d_safe", "mass_kg", "feasible", "motion_time_s", "status"]
    atomic_write_text(
        out / "suction_grid.csv",
        grid.loc[:, grid_cols].to_csv(index=False, float_format="%.6g", na_rep=""),
    )
    figures.suction_grid(grid, train_masses, out / "suction_grid.png")
    table["label"] = table["variant"].map(lambda v: v.label)
    figures.success_vs_time(table, out / "success_vs_time.png")
    curves = example_curves(cfg, cases, plans)
    figures.example_boundary(
        curves,
        cases.headline.d_safe,
        f"{get(cfg, 'experiment.example.problem', str)}, "
        f"{get_float(cfg, 'experiment.example.mass_kg'):g} kg: learned g_θ of "
        f"{cases.headline.label}",
        out / "example_boundary.png",
    )
    head = result["headline"]
    logger.info(
        "headline %s: success %s, motion time %s s, speedup %s",
        cases.headline.label,
        head["success_rate"],
        head["motion_time_s"],
        "n/a" if head["speedup_vs_multimodal"] is None else f"{head['speedup_vs_multimodal']:+.0%}",
    )


if __name__ == "__main__":
    main()
