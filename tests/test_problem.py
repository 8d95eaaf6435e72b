"""Problem files: the committed paper problems, their generator, and load_problem validation."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from gompst.config import REPO_ROOT, compose_params, regime_view
from gompst.experiments.make_problems import generate_all
from gompst.problem import (
    JointGoal,
    PoseGoal,
    ProblemFileError,
    load_problem,
    load_problem_set,
    problem_from_dict,
    save_problem,
)
from gompst.robot.model import load_robot_from_params

SEPARATIONS = {"transport_0.8m": 0.8, "transport_0.9m": 0.9, "transport_1.0m": 1.0}


@pytest.fixture(scope="module")
def params():
    return regime_view(compose_params())


@pytest.fixture(scope="module")
def robot(params):
    return load_robot_from_params(params)


@pytest.fixture(scope="module")
def problems(params, robot):
    return load_problem_set(params, REPO_ROOT, robot)


@pytest.fixture
def valid_raw():
    path = REPO_ROOT / "conf/problem/files/transport_0.8m.yaml"
    return yaml.safe_load(path.read_text())


def test_paper_problems_geometry(problems, robot, params):
    assert [p.name for p in problems] == list(SEPARATIONS)
    margin = float(params.problem.generate.clearance_margin_m)
    data = robot.new_data()
    for problem in problems:
        goal_q = problem.goal_q(robot)
        assert robot.within_position_limits(problem.start_q)
        assert robot.within_position_limits(goal_q)
        start = robot.tool_pose(problem.start_q, data)
        goal = robot.tool_pose(goal_q, data)
        sep = np.linalg.norm(goal.translation[:2] - start.translation[:2])
        assert sep == pytest.approx(SEPARATIONS[problem.name], abs=1e-5)
        assert start.translation[2] == pytest.approx(goal.translation[2], abs=1e-6)
        # Top-down grasp at both ends.
        assert start.rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)
        assert goal.rotation[2, 2] == pytest.approx(-1.0, abs=1e-6)
        names = {o.name for o in problem.obstacles}
        assert names == {"table", "obstacle"}
        wall = next(o for o in problem.obstacles if o.name == "obstacle")
        # The wall stands between pick and place.
        assert start.translation[1] < wall.center[1] - wall.size[1] / 2
        assert goal.translation[1] > wall.center[1] + wall.size[1] / 2
        for mass in params.object.all_masses_kg:
            model = problem.collision_model(robot, float(mass), broad_phase_m=np.inf)
            for q in (problem.start_q, goal_q):
                value, pair = model.min_distance(q)
                assert value >= margin - 1e-9, (problem.name, mass, pair, value)
        # The straight joint-space line hits the wall: the motion must lift over it.
        model = problem.collision_model(robot, 2.2, broad_phase_m=np.inf)
        s = np.linspace(0, 1, 51)[:, None]
        line = problem.start_q + s * (goal_q - problem.start_q)
        d = model.distances_batch(line)
        wall_pairs = [i for i, n in enumerate(model.pair_names) if n.endswith("|obstacle")]
        assert d[:, wall_pairs].min() < 0.0


def test_committed_files_match_generator(params, problems):
    regenerated = generate_all(params)
    for committed, fresh in zip(problems, regenerated, strict=True):
        assert committed.name == fresh.name
        np.testing.assert_allclose(committed.start_q, fresh.start_q, atol=1e-9)
        np.testing.assert_allclose(committed.goal.q, fresh.goal.q, atol=1e-9)
        assert [o.to_dict() for o in committed.obstacles] == [o.to_dict() for o in fresh.obstacles]
        assert committed.metadata["ruckig_direct_duration_s"] == pytest.approx(
            fresh.metadata["ruckig_direct_duration_s"], abs=1e-3
        ), "conf/problem/files is stale: run python -m gompst.experiments.make_problems"


def test_ruckig_times_bracket_the_paper(problems):
    """Direct (obstacle ignored) < paper J-GOMP ≈ 1.36 s < via-with-stop, within a factor ~1.5."""
    for problem in problems:
        direct = problem.metadata["ruckig_direct_duration_s"]
        via = problem.metadata["ruckig_via_stop_duration_s"]
        assert 0.7 < direct < via < 2.0


def test_round_trip(tmp_path, problems):
    path = tmp_path / "p.yaml"
    save_problem(problems[1], path)
    again = load_problem(path)
    assert again == problems[1]
    assert again != problems[0]
    assert hash(again) == hash(problems[1])
    assert again.metadata == problems[1].metadata
    assert again.block(1.5).size_m[2] == pytest.approx(1.5 / (7850 * 0.01))


def test_pose_goal_solved_by_ik(robot, valid_raw, problems):
    goal_pose = robot.tool_pose(problems[0].goal_q(robot))
    raw = copy.deepcopy(valid_raw)
    raw["goal"] = {
        "type": "pose",
        "position": [float(v) for v in goal_pose.translation],
        "rpy": [float(v) for v in pin.rpy.matrixToRpy(goal_pose.rotation)],
        "free_axis_rotation": True,
    }
    problem = problem_from_dict(raw)
    assert isinstance(problem.goal, PoseGoal)
    q = problem.goal_q(robot)
    np.testing.assert_allclose(robot.tool_pose(q).translation, goal_pose.translation, atol=1e-6)
    assert isinstance(problem_from_dict(valid_raw).goal, JointGoal)


def _set(raw, keys, value):
    node = raw
    for k in keys[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value


_DELETE = object()

MALFORMED = [
    (("name",), _DELETE, "name"),
    (("name",), "", "name"),
    (("name",), 3, "name"),
    (("start_q",), _DELETE, "start_q"),
    (("start_q",), [0.0] * 5, "start_q"),
    (("start_q",), [0.0, 0.0, 0.0, "x", 0.0, 0.0], "start_q"),
    (("start_q",), [0.0, 0.0, 0.0, float("nan"), 0.0, 0.0], "start_q"),
    (("start_q",), [0.0, 0.0, 0.0, True, 0.0, 0.0], "start_q"),
    (("start_q",), [0.0, 0.0, 7.0, 0.0, 0.0, 0.0], "start_q[2]"),  # elbow limit is ±π
    (("goal",), _DELETE, "goal"),
    (("goal",), [1, 2], "goal"),
    (("goal", "type"), "cartesian", "goal.type"),
    (("goal", "q"), _DELETE, "goal.q"),
    (("goal", "q"), [0.0] * 7, "goal.q"),
    (("goal", "extra"), 1, "goal.extra"),
    (("obstacles",), {"a": 1}, "obstacles"),
    (("obstacles", 0, "size"), [1.0, -1.0, 1.0], "obstacles[0].size"),
    (("obstacles", 0, "center"), _DELETE, "obstacles[0].center"),
    (("obstacles", 1, "name"), "table", "obstacles[1].name"),
    (("obstacles", 1, "yaw_rad"), "north", "obstacles[1].yaw_rad"),
    (("obstacles", 0, "colour"), "red", "obstacles[0].colour"),
    (("object",), _DELETE, "object"),
    (("object", "footprint_m"), [0.1], "object.footprint_m"),
    (("object", "footprint_m"), [0.1, 0.0], "object.footprint_m"),
    (("object", "density_kg_m3"), -1.0, "object.density_kg_m3"),
    (("notes",), ["a"], "notes"),
    (("metadata",), [1, 2], "metadata"),
    (("schema_version",), 2, "schema_version"),
    (("surprise",), 1, "surprise"),
]


@pytest.mark.parametrize(("keys", "value", "field"), MALFORMED, ids=[m[2] for m in MALFORMED])
def test_malformed_files_name_file_and_field(tmp_path, robot, valid_raw, keys, value, field):
    raw = copy.deepcopy(valid_raw)
    _set(raw, list(keys), value)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ProblemFileError) as info:
        load_problem(path, robot)
    assert info.value.field == field
    assert str(path) in str(info.value)
    assert f"'{field}'" in str(info.value)


def test_pose_goal_fields_validated(tmp_path, valid_raw):
    raw = copy.deepcopy(valid_raw)
    raw["goal"] = {"type": "pose", "position": [0.4, 0.0], "rpy": [0, 0, 0]}
    with pytest.raises(ProblemFileError, match=r"goal\.position"):
        problem_from_dict(raw, tmp_path / "x.yaml")
    raw["goal"] = {
        "type": "pose",
        "position": [0.4, 0, 0.1],
        "rpy": [0, 0, 0],
        "free_axis_rotation": "yes",
    }
    with pytest.raises(ProblemFileError, match=r"goal\.free_axis_rotation"):
        problem_from_dict(raw, tmp_path / "x.yaml")


def test_missing_and_unparsable_files(tmp_path: Path):
    with pytest.raises(ProblemFileError, match="not found"):
        load_problem(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ProblemFileError, match="YAML"):
        load_problem(bad)
    bad.write_text("- a list\n")
    with pytest.raises(ProblemFileError, match="top level"):
        load_problem(bad)


def test_problems_stage_draws_png(tmp_path, robot, problems):
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "stage_problems", REPO_ROOT / "stages/problems.py"
    )
    stage = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(stage)
    out = tmp_path / "problems.png"
    stage.draw_problems(robot, problems, out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert 10_000 < len(data) < 300_000
