"""The collision margin holds on the setpoint stream the robot is sent, not only at waypoints.

Every feasible plan is resampled at 1 ms with the cell executor's own ``resample`` and measured
with a collision model built here with every pair exact (``broad_phase_m=inf``), independent of
the planner's: it must keep ``collision_margin_m`` less 0.1 mm. The 200 seeded random problems
of ``test_random_problems`` check the same on the default run; here the Table 1 workload (every
plan of the paper's Table 1 as the ``plan`` stage defines it), marked slow (75 plans, minutes on
the shared 2-core machine), with stand-in constraint models so it runs without the pipeline's
outputs: the synthetic shear network of ``conftest`` for each GOMP-ST history length and a
binding analytic model file for GOMP-FIT.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from gompst.cell.executor import resample
from gompst.config import REPO_ROOT, load_params, settings
from gompst.constraints.multimodal_model import SuctionDatasheet, fit_multimodal
from gompst.experiments.cases import build_cases, problem_path
from gompst.planner import PlanRequest, plan
from gompst.problem import load_problem
from gompst.robot.collision import CollisionModel
from gompst.robot.model import GripperSpec, ObjectSettings

TOLERANCE_M = 1e-4


def stream_clearance(robot, problem, mass_kg, traj, period_s=0.001) -> float:
    """Smallest distance (m) of every pair over the executor's resampling of ``traj``."""
    if not problem.obstacles:
        return float("inf")
    block = problem.block(mass_kg) if mass_kg is not None else None
    model = CollisionModel.build(robot, block, list(problem.obstacles), broad_phase_m=np.inf)
    if model.n_pairs == 0:
        return float("inf")
    return float(model.distances_batch(resample(traj, period_s).q).min())


@pytest.fixture(scope="module")
def stand_in_models(tmp_path_factory, params, shear_model_writer):
    root = tmp_path_factory.mktemp("table1_models")
    for h in (1, 6):
        shear_model_writer(root / f"h{h}" / "model.pt", h=h, t_step_s=0.024, threshold_m_s2=5.0)
    sheet = SuctionDatasheet.from_settings(
        settings(params, "gripper", GripperSpec), settings(params, "object", ObjectSettings)
    )
    entries = []
    for mass in (1.3, 1.5, 1.6, 1.7):
        entry = fit_multimodal(sheet, mass).to_json()
        entry["a_fail_unimodal_m_s2"] = 14.0  # binding (J-GOMP reaches 16-22 m/s² here)
        entries.append(entry)
    analytic = root / "analytic.json"
    analytic.write_text(json.dumps({"source": {"test": True}, "masses": entries}))
    return root, analytic


@pytest.mark.slow
def test_table1_workload_keeps_the_margin_on_the_1ms_stream(
    robot, planner_settings, qp_cache, stand_in_models
):
    cfg = load_params(REPO_ROOT / "params.yaml", regime="paper")
    experiment = build_cases(cfg)
    models, analytic = stand_in_models
    margin = planner_settings.collision_margin_m
    problems = {}
    checked = []
    for case in experiment.table_plans:
        v = case.variant
        if case.problem not in problems:
            problems[case.problem] = load_problem(problem_path(cfg, case.problem))
        problem = problems[case.problem]
        model = None
        if v.method == "gompst":
            model = models / f"h{v.h}" / "model.pt"
        elif v.method.startswith("gompfit"):
            model = analytic
        mass = case.mass_kg if case.mass_kg is not None else max(experiment.masses_kg)
        req = PlanRequest(problem, v.method, mass_kg=mass, model_path=model, d_safe=v.d_safe)
        res = plan(req, robot, planner_settings, cache=qp_cache)
        assert res.feasible, f"{case.plan_id}: {res.reason}"
        assert res.report.clearance.period_s == 0.001
        d = stream_clearance(robot, problem, mass, res.trajectory)
        assert d >= margin - TOLERANCE_M, f"{case.plan_id}: {d * 1e3:.2f} mm on the 1 ms stream"
        checked.append(d)
    assert len(checked) == len(experiment.table_plans) >= 75
