"""Problem files under adversarial input (issue 20, classes 4 and 5): read as YAML 1.2 with
duplicate keys refused, no YAML 1.1 surprises, bounded size; obstacles all out of reach plan
like an empty obstacle list. Seeded."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml

from gompst.config import REPO_ROOT
from gompst.problem import ProblemFileError, load_problem

PAPER = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml"


def _raw():
    return yaml.safe_load(PAPER.read_text())


def _refused(path, field):
    with pytest.raises(ProblemFileError) as info:
        load_problem(path)
    assert str(path) in str(info.value)
    assert field in str(info.value)
    return info.value


@pytest.mark.parametrize("seed", range(8))
def test_a_duplicate_key_anywhere_is_an_error(tmp_path, seed):
    rng = np.random.default_rng([50, seed])
    lines = PAPER.read_text().splitlines()
    keyed = [i for i, ln in enumerate(lines) if ":" in ln and not ln.lstrip().startswith("-")]
    i = int(rng.choice(keyed))
    key = lines[i].split(":")[0]
    indent = key[: len(key) - len(key.lstrip())]
    # repeat the key at the end of its block (same indentation, before the next shallower line)
    j = i + 1
    while j < len(lines) and _inside_block(lines[j], len(indent)):
        j += 1
    lines.insert(j, f"{key}: 1")
    path = tmp_path / "dup.yaml"
    path.write_text("\n".join(lines) + "\n")
    _refused(path, f"duplicate key '{key.strip()}'")


def _inside_block(line: str, indent: int) -> bool:
    """True while ``line`` still belongs to the block of a key indented by ``indent``."""
    depth = len(line) - len(line.lstrip())
    return not line.strip() or depth > indent or (depth == indent and line.lstrip()[:1] == "-")


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda t: t.replace("- 0.0\n", "- 1:30\n", 1), "start_q"),
        (lambda t: t.replace("free_axis_rotation: true", "free_axis_rotation: yes"), "free_axis"),
        (lambda t: t.replace("density_kg_m3: 7850.0", "density_kg_m3: .inf"), "density"),
        (lambda t: t.replace("density_kg_m3: 7850.0", "density_kg_m3: .nan"), "density"),
        (lambda t: t.replace("yaw_rad: 0.0", "yaw_rad: -.inf", 1), "yaw_rad"),
    ],
)
def test_yaml_1_1_surprises_are_rejected(tmp_path, edit, field):
    raw = _raw()
    raw["goal"] = {"type": "pose", "position": [0.45, 0.45, 0.05], "rpy": [np.pi, 0.0, 0.0],
                   "free_axis_rotation": True}  # fmt: skip
    raw["obstacles"][0]["yaw_rad"] = 0.0
    raw["start_q"][0] = 0.0
    text = edit(yaml.safe_dump(raw, sort_keys=False))
    path = tmp_path / "p.yaml"
    path.write_text(text)
    _refused(path, field)


@pytest.mark.parametrize("seed", range(6))
def test_non_finite_numbers_where_finite_ones_are_needed(tmp_path, seed):
    rng = np.random.default_rng([51, seed])
    raw = _raw()
    where = [("start_q", int(rng.integers(6))), ("goal", "q", int(rng.integers(6))),
             ("obstacles", 0, "center", int(rng.integers(3))),
             ("obstacles", 0, "size", int(rng.integers(3))),
             ("object", "footprint_m", int(rng.integers(2)))]  # fmt: skip
    path_ = where[seed % len(where)]
    node = raw
    for key in path_[:-1]:
        node = node[key]
    node[path_[-1]] = "PLACEHOLDER"
    text = yaml.safe_dump(raw, sort_keys=False).replace(
        "PLACEHOLDER", str(rng.choice([".inf", "-.inf", ".nan", ".NaN", ".Inf"]))
    )
    path = tmp_path / "p.yaml"
    path.write_text(text)
    name = str(path_[-2] if isinstance(path_[-1], int) else path_[-1])
    _refused(path, name)


def test_alias_bomb_and_huge_lists_are_refused_quickly(tmp_path):
    bomb = "name: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"k{i}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 9)}]\n" for i in range(8)
    )
    path = tmp_path / "bomb.yaml"
    path.write_text(bomb)
    big = tmp_path / "big.yaml"
    with big.open("w") as fh:
        fh.write("name: big\nobstacles: [" + "0, " * (50 * 1024 * 1024 // 3) + "0]\n")
    for file, words in ((path, "alias"), (big, "cap")):
        start = time.perf_counter()
        _refused(file, words)
        assert time.perf_counter() - start < 0.5


def test_committed_problems_still_load():
    for path in sorted(PAPER.parent.glob("*.yaml")):
        assert load_problem(path).name == path.stem


# ----------------------------------------------------------------- class 5: out of reach
@pytest.fixture(scope="module")
def planning():
    from gompst.config import load_params, settings
    from gompst.planner import PlannerSettings
    from gompst.robot.model import load_robot_from_params

    params = load_params()
    return load_robot_from_params(params), settings(params, "planner", PlannerSettings)


@pytest.mark.parametrize("seed", range(2))
def test_obstacles_all_out_of_reach_plan_like_none(tmp_path, planning, seed):
    from gompst.planner import PlanRequest, plan
    from gompst.problem import problem_from_dict

    robot, planner = planning
    rng = np.random.default_rng([52, seed])
    raw = _raw()
    raw["obstacles"] = []
    free = plan(PlanRequest(problem_from_dict(raw), "jgomp"), robot, planner)
    far = []
    for i in range(int(rng.integers(1, 4))):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        center = direction * rng.uniform(5.0, 50.0)
        far.append({"name": f"far{i}", "center": [float(v) for v in center],
                    "size": [float(v) for v in rng.uniform(0.1, 2.0, 3)]})  # fmt: skip
    raw["obstacles"] = far
    result = plan(PlanRequest(problem_from_dict(raw), "jgomp"), robot, planner)
    assert result.feasible
    assert free.feasible
    assert result.horizon == free.horizon
    np.testing.assert_allclose(result.trajectory.q, free.trajectory.q, atol=1e-9)
