"""The learned warm start: the guess it builds, its files, where it applies, and what it may not
change — on held-back requests a warm-started plan is never longer than the cold one, and every
feasible answer passes the independent check.

The end-to-end tests train a small warm start in the test (seeded) on plans of the synthetic shear
model (``conftest.shear_network``), drawn by the pipeline's own request generator."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from gompst.config import compose_params, regime_view, settings
from gompst.experiments.warmstart_data import (
    WarmStartDataSettings,
    draw_requests,
    plan_requests,
    write_dataset,
)
from gompst.learn.modelfile import ModelFileError
from gompst.learn.warmstart import (
    WarmStartCard,
    WarmStartNet,
    environment_digest,
    line_profile,
    load_warm_start,
    path_knots,
    request_inputs,
    save_warm_start,
)
from gompst.learn.warmstart_train import WarmStartTrainConfig, train_warm_start
from gompst.planner import PlanRequest, plan
from gompst.planner.feasibility import check_feasibility
from gompst.planner.horizon import ruckig_horizon, ruckig_time_optimal
from gompst.planner.session import collision_constraint, preset_suction_constraint
from gompst.planner.warmstart import LearnedWarmStart, model_weights_sha256
from gompst.problem import load_problem_set, problem_from_dict

DT = 0.024


@pytest.fixture(scope="module")
def cfg_factory(tmp_path_factory, shear_model_writer):
    """``make(problems, held_back, paper_requests)``: the paper regime's parameters with the
    models folder pointing at synthetic shear models h1 and h6 (3 m/s²: the row binds on most
    requests) and a small request set."""
    models = tmp_path_factory.mktemp("ws_models")
    for h in (1, 6):
        shear_model_writer(models / f"h{h}" / "model.pt", h=h, t_step_s=DT, threshold_m_s2=3.0)

    def make(problems: int, held_back: int, paper_requests: int):
        raw = OmegaConf.to_container(regime_view(compose_params(), "paper"), resolve=True)
        raw["paths"]["models"] = str(models)
        raw["warmstart"]["data"].update(
            problems=problems, held_back=held_back, paper_requests=paper_requests
        )
        return OmegaConf.create(raw)

    return make


def test_request_distribution_is_seeded_and_covers_the_paper_problems(cfg_factory, robot):
    cfg = cfg_factory(problems=6, held_back=2, paper_requests=3)
    data = settings(cfg, "warmstart.data", WarmStartDataSettings)
    paper = load_problem_set(cfg, robot=robot)
    first = draw_requests(cfg, robot, data, paper)
    again = draw_requests(cfg, robot, data, paper)
    assert [r.problem for r in first] == [r.problem for r in again]
    assert [r.split for r in first] == ["held_back"] * 2 + ["train"] * 7
    assert [r.origin for r in first[6:]] == [p.name for p in paper]
    # the paper's pick and place positions lie inside the drawn rectangles ...
    for problem in paper:
        for key, (xs, ys) in (
            ("start_tool_position_m", (data.pick_x_m, data.pick_y_m)),
            ("goal_tool_position_m", (data.place_x_m, data.place_y_m)),
        ):
            x, y = problem.metadata[key][:2]
            assert xs[0] <= x <= xs[1], (problem.name, key)
            assert ys[0] <= y <= ys[1], (problem.name, key)
    # ... and every drawn problem is in the paper's cell
    digest = environment_digest(paper[0].obstacles)
    for r in first:
        assert environment_digest(problem_from_dict(r.problem).obstacles) == digest
        assert data.d_safe[0] <= r.d_safe <= data.d_safe[1]
        assert data.mass_kg[0] <= r.mass_kg <= data.mass_kg[1]
        assert r.h in data.h_values
    other = dataclasses.replace(data, seed=data.seed + 1)
    assert draw_requests(cfg, robot, other, paper)[0].problem != first[0].problem


def test_path_knots_and_guess_reproduce_a_trajectory(robot):
    """Knots taken from a smooth trajectory and turned back into a guess at the same horizon
    give the trajectory back (to interpolation error), rest at both ends, and q̇, q̈ that are the
    time derivatives of q (central differences)."""
    rng = np.random.default_rng(3)
    start, goal = robot.home_q, robot.home_q + rng.uniform(-0.5, 0.5, 6)
    horizon, knots = 50, 24
    tau = np.arange(horizon + 1) / horizon
    bump = np.sin(np.pi * tau)[:, None] ** 2 * np.array([0.1, -0.2, 0.15, 0.0, 0.05, -0.1])
    q = start + line_profile(tau)[0][:, None] * (goal - start) + bump
    offsets = path_knots(q, horizon, knots)
    net = constant_output(WarmStartNet(1, knots, (4,)), offsets, math.log(horizon / 40))
    guess = _warm_start_of(net, knots).guess(start, goal, 1.5, 0.5, 0, 40, DT, 200)
    assert guess.horizon == horizon
    x = guess.x
    assert np.allclose(x[0, 0:6], start)
    assert np.allclose(x[-1, 0:6], goal)
    assert np.allclose(x[0, 6:12], 0.0)
    assert np.allclose(x[-1, 6:], 0.0)
    assert np.max(np.abs(x[:, 0:6] - q)) < 2e-3
    fd_qd = (x[2:, 0:6] - x[:-2, 0:6]) / (2 * DT)
    fd_qdd = (x[2:, 6:12] - x[:-2, 6:12]) / (2 * DT)
    scale_qd, scale_qdd = np.abs(x[:, 6:12]).max(), np.abs(x[:, 12:18]).max()
    assert np.max(np.abs(fd_qd - x[1:-1, 6:12])) < 0.02 * scale_qd
    assert np.max(np.abs(fd_qdd[1:-1] - x[2:-2, 12:18])) < 0.05 * scale_qdd


def constant_output(net: WarmStartNet, offsets: np.ndarray, log_ratio: float) -> WarmStartNet:
    """``net`` with zero weights and the output bias set to the wanted physical output (identity
    normalisation): it predicts ``log_ratio`` and the path ``offsets`` for every request."""
    import torch

    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.net[-1].bias.copy_(torch.as_tensor(np.concatenate([[log_ratio], offsets.ravel()])))
    return net


def _warm_start_of(net: WarmStartNet, knots: int) -> LearnedWarmStart:
    from gompst.learn.warmstart import LoadedWarmStart

    card = _card(net, knots)
    return LearnedWarmStart(LoadedWarmStart(net.double().eval(), card, "in-memory"))


def _card(net: WarmStartNet, knots: int, models=None) -> WarmStartCard:
    n_models = net.n_models
    return WarmStartCard(
        t_step_s=DT,
        knots=knots,
        hidden_sizes=net.hidden_sizes,
        models=tuple(models or [{"h": 6, "weights_sha256": "0" * 64}] * n_models),
        environment_sha256="e" * 64,
        horizon_offset_steps=0.0,
        normalisation={
            "input_mean": [0.0] * net.n_inputs,
            "input_std": [1.0] * net.n_inputs,
            "output_mean": [0.0] * net.n_outputs,
            "output_std": [1.0] * net.n_outputs,
        },
        training_data_hash="test",
    )


def test_model_files_round_trip_and_bad_files_name_the_problem(tmp_path, shear_model_path):
    net = WarmStartNet(2, 5, (8, 8))
    sha = model_weights_sha256(shear_model_path)
    card = _card(net, 5, [{"h": 1, "weights_sha256": "1" * 64}, {"h": 6, "weights_sha256": sha}])
    path = tmp_path / "ws" / "model.pt"
    written = save_warm_start(path, net, card)
    loaded = load_warm_start(path)
    assert loaded.card == written
    assert loaded.card.model_index(sha) == 1
    x = np.random.default_rng(0).normal(size=(3, net.n_inputs))
    import torch

    with torch.no_grad():
        a = net.double()(torch.as_tensor(x)).numpy()
        b = loaded.module(torch.as_tensor(x)).numpy()
    assert np.allclose(a, b, rtol=1e-6, atol=1e-6)
    # truncated weights
    payload = path.read_bytes()
    path.write_bytes(payload[: len(payload) // 2])
    with pytest.raises(ModelFileError, match="weights_sha256"):
        load_warm_start(path)
    path.write_bytes(payload)
    # a card field of the wrong type / an unknown field / a suction model's card
    card_file = path.with_suffix(".json")
    good = json.loads(card_file.read_text())
    for edit, match in (
        ({"knots": "five"}, "'knots'"),
        ({"surprise": 1}, "unknown card field"),
        ({"input_definition": "specific_force_tool_window_oldest_first+mass_kg"}, "warm-start"),
        ({"models": [{"h": 1}]}, r"models\[0\]"),
    ):
        card_file.write_text(json.dumps({**good, **edit}))
        with pytest.raises(ModelFileError, match=match):
            load_warm_start(path)
    card_file.unlink()
    with pytest.raises(ModelFileError, match="not found"):
        load_warm_start(path)


def test_warm_start_applies_only_to_what_it_was_trained_for(tmp_path, robot, shear_model_path):
    problem = load_problem_set(regime_view(compose_params(), "paper"), robot=robot)[0]
    net = WarmStartNet(1, 4, (4,))
    card = dataclasses.replace(
        _card(net, 4, [{"h": 6, "weights_sha256": model_weights_sha256(shear_model_path)}]),
        environment_sha256=environment_digest(problem.obstacles),
    )
    save_warm_start(tmp_path / "ws.pt", net, card)
    ws = LearnedWarmStart.load(tmp_path / "ws.pt")
    obstacles = problem.obstacles
    assert ws.not_applicable("gompst", shear_model_path, obstacles, DT) == ("", 0)
    assert "jgomp" in ws.not_applicable("jgomp", None, obstacles, DT)[0]
    assert "t_step" in ws.not_applicable("gompst", shear_model_path, obstacles, 0.032)[0]
    assert "another cell" in ws.not_applicable("gompst", shear_model_path, obstacles[:1], DT)[0]
    other = tmp_path / "other" / "model.pt"
    from gompst.learn.mlp import SuctionMLP
    from gompst.learn.modelfile import ModelCard, save_model

    save_model(
        other,
        SuctionMLP(6, (8,)),
        ModelCard(6, DT, (8,), {"mean": [0.0] * 19, "std": [1.0] * 19}, "other"),
    )
    assert "not trained for" in ws.not_applicable("gompst", other, obstacles, DT)[0]


@pytest.fixture(scope="module")
def trained(cfg_factory, robot, tmp_path_factory):
    """A warm start trained on 16 training plans (workers = 1), and the held-back requests."""
    cfg = cfg_factory(problems=16, held_back=4, paper_requests=3)
    data = settings(cfg, "warmstart.data", WarmStartDataSettings)
    requests = draw_requests(cfg, robot, data, load_problem_set(cfg, robot=robot))
    rows = plan_requests(requests, cfg, workers=1)
    out = tmp_path_factory.mktemp("ws_data")
    write_dataset(rows, out / "plans.npz", out / "plans.csv")
    train = [r for r in rows if r["feasible"] and r["split"] == "train"]
    assert len(train) >= 12, [r["reason"] for r in rows if not r["feasible"]]
    net_cfg = dataclasses.replace(
        settings(cfg, "warmstart.net", WarmStartTrainConfig),
        knots=8,
        hidden_sizes=(32, 32),
        epochs=400,
    )
    h0 = np.array(
        [
            ruckig_horizon(
                ruckig_time_optimal(
                    r["start_q"], r["goal_q"], robot.qd_max, robot.qdd_max, robot.qddd_max
                ),
                DT,
            )
            for r in train
        ]
    )
    horizon = np.array([r["horizon"] for r in train])
    index = np.array([list(data.h_values).index(r["h"]) for r in train])
    inputs = request_inputs(
        np.stack([r["start_q"] for r in train]),
        np.stack([r["goal_q"] for r in train]),
        np.array([r["mass_kg"] for r in train]),
        np.array([r["d_safe"] for r in train]),
        index,
        len(data.h_values),
    )
    knots = np.stack([path_knots(r["q"], r["horizon"], 8) for r in train])
    fit = train_warm_start(
        inputs, np.log(horizon / h0), knots, h0, horizon, len(data.h_values), net_cfg
    )
    paper = load_problem_set(cfg, robot=robot)
    module = fit.module
    card = WarmStartCard(
        t_step_s=DT,
        knots=8,
        hidden_sizes=(32, 32),
        models=tuple(
            {"h": h, "weights_sha256": model_weights_sha256(cfg.paths.models + f"/h{h}/model.pt")}
            for h in data.h_values
        ),
        environment_sha256=environment_digest(paper[0].obstacles),
        horizon_offset_steps=fit.horizon_offset_steps,
        normalisation={
            k: getattr(module, k).tolist()
            for k in ("input_mean", "input_std", "output_mean", "output_std")
        },
        training_data_hash="test",
    )
    save_warm_start(out / "model.pt", module, card)
    held = [(req, row) for req, row in zip(requests, rows, strict=True) if req.split == "held_back"]
    return cfg, LearnedWarmStart.load(out / "model.pt"), held


def resolved(request: PlanRequest) -> PlanRequest:
    return dataclasses.replace(request, t_step_s=DT)


def test_warm_start_never_lengthens_a_plan_nor_reports_an_infeasible_one(
    trained, robot, planner_settings, qp_cache
):
    """On every held-back request: the warm-started plan's motion time is at most the cold
    plan's, its horizon one below was tried and failed (the search still proves it), and the
    trajectory passes the feasibility check re-run here with the plan's own constraints."""
    cfg, warm_start, held = trained
    assert held
    used = 0
    for req, cold_row in held:
        request = PlanRequest(
            problem_from_dict(req.problem),
            "gompst",
            mass_kg=req.mass_kg,
            model_path=f"{cfg.paths.models}/h{req.h}/model.pt",
            d_safe=req.d_safe,
        )
        warm = plan(request, robot, planner_settings, cache=qp_cache, warm_start=warm_start)
        use = warm.warm_start
        assert use is not None
        assert use.used, use  # the held-back requests are in the cell and models it was trained for
        used += use.used
        assert warm.feasible == cold_row["feasible"], (req.index, warm.reason)
        if not warm.feasible:
            continue
        assert warm.motion_time_s <= cold_row["motion_time_s"] + 1e-9, req.index
        below = warm.tried_horizons.get(warm.horizon - 1)
        assert below is not None, warm.tried_horizons
        assert below != "feasible", warm.tried_horizons
        traj = warm.trajectory
        mass = req.mass_kg
        report = check_feasibility(
            traj.q,
            traj.qd,
            traj.qdd,
            DT,
            q_min=robot.q_min,
            q_max=robot.q_max,
            qd_max=robot.qd_max,
            qdd_max=robot.qdd_max,
            qddd_max=robot.qddd_max,
            start_q=request.problem.start_q,
            goal_q=request.problem.goal.q,
            collision=collision_constraint(request.problem, robot, mass, planner_settings, DT),
            margin_m=planner_settings.collision_margin_m,
            stream_period_s=planner_settings.collision_check_period_s,
            suction=[preset_suction_constraint(resolved(request), robot, DT)],
        )
        assert report.feasible, report.reason
        assert traj.metadata["warm_start"] == use.to_json()
    assert used >= 1, "no held-back request was warm-started: the test would check nothing"


def test_gompst_plan_warm_start_option(trained, tmp_path, capsys):
    """``gompst plan --warm-start``: the payload says the warm start was used and its guess; a
    corrupt file is exit 2 naming it; with ``--server`` the option is refused."""
    from gompst.cli import EXIT_BAD_INPUT, EXIT_OK, main
    from gompst.config import REPO_ROOT

    cfg, warm_start, _ = trained
    problem = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml"
    common = [
        "plan", "--problem", str(problem), "--planner", "gompst",
        "--model", f"{cfg.paths.models}/h6/model.pt", "--mass", "1.5", "--d-safe", "0.5",
    ]  # fmt: skip

    def run(*extra):
        code = main([*common, *map(str, extra)])
        out = capsys.readouterr()
        return code, json.loads(out.out.strip().splitlines()[-1]), out.err

    code, payload, _ = run("--warm-start", warm_start.path, "--out", tmp_path / "t.npz")
    assert code == EXIT_OK
    assert payload["warm_start"]["used"] is True
    assert payload["warm_start"]["predicted_horizon"] >= payload["horizon"] - 3
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"not a model")
    broken.with_suffix(".json").write_text(warm_start.path.with_suffix(".json").read_text())
    code, _, err = run("--warm-start", broken, "--out", tmp_path / "u.npz")
    assert code == EXIT_BAD_INPUT
    assert "broken.pt" in err
    assert "weights_sha256" in err
    code, _, err = run("--warm-start", warm_start.path, "--server", "http://127.0.0.1:9", "--out",
                  tmp_path / "v.npz")  # fmt: skip
    assert code == EXIT_BAD_INPUT
    assert "--warm-start does not apply with --server" in err
