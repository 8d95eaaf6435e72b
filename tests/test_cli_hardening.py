"""The ``gompst`` command under adversarial input (issue 20, classes 1–3 and 9).

Every bad command line ends with exit 2, a message on stderr naming the option (or file and key)
and the JSON line on stdout, before any work starts: the library functions that do the work are
replaced by ones that fail the test if called. Randomised values come from seeded Generators.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from gompst import cli
from gompst.cli import EXIT_BAD_INPUT, OPTION_RANGES, main
from gompst.config import REPO_ROOT
from gompst.planner.trajectory import Trajectory

PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml"
PARAMS = REPO_ROOT / "params.yaml"


class WorkStarted(Exception):
    """Raised by the stand-ins of the expensive functions: the command did not stop in time."""


@pytest.fixture
def no_work(monkeypatch):
    """Make planning, lifting and executing fail loudly: input checks must come first."""

    def refuse(*_args, **_kwargs):
        raise WorkStarted("the work started before the input was rejected")

    import gompst.cell.executor
    import gompst.cell.lift
    import gompst.planner

    monkeypatch.setattr(gompst.planner, "plan", refuse)  # as `gompst plan` imports it
    monkeypatch.setattr(gompst.cell.lift.LiftRunner, "run", refuse)
    monkeypatch.setattr(gompst.cell.executor, "execute", refuse)
    return refuse


def _run(capsys, argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    lines = out.out.strip().splitlines()
    assert lines, "no JSON line on stdout"
    payload = json.loads(lines[-1])
    assert "Traceback" not in out.err
    return code, payload, out.err


def _bad(capsys, argv, *words):
    code, payload, err = _run(capsys, argv)
    assert code == EXIT_BAD_INPUT, (argv, err)
    assert "error" in payload
    for word in words:
        assert word in err, (word, err)
        assert word in payload["error"], (word, payload)
    return payload, err


@pytest.fixture
def traj_file(tmp_path):
    from gompst.problem import load_problem

    q = np.tile(load_problem(PROBLEM).start_q, (6, 1))
    path = tmp_path / "t.npz"
    Trajectory(0.024, q, np.zeros_like(q), np.zeros_like(q)).save(path)
    return path


def _base(command: str, tmp_path: Path, traj: Path | None = None) -> list[str]:
    if command == "plan":
        return ["plan", "--problem", str(PROBLEM), "--planner", "gompfit-unimodal",
                "--out", str(tmp_path / "o.npz")]  # fmt: skip
    if command == "lift":
        return ["lift", "--mass", "1.5", "--angle-deg", "30", "--a-max", "4", "--j-max", "40"]
    return ["execute", "--traj", str(traj), "--problem", str(PROBLEM), "--mass", "1.3"]


#: (command, option, name in OPTION_RANGES)
NUMERIC_OPTIONS = [
    ("plan", "--mass", "mass"),
    ("plan", "--t-step", "t_step"),
    ("lift", "--mass", "mass"),
    ("lift", "--angle-deg", "angle_deg"),
    ("lift", "--a-max", "a_max"),
    ("lift", "--j-max", "j_max"),
    ("lift", "--seed", "seed"),
    ("execute", "--mass", "mass"),
    ("execute", "--trials", "trials"),
    ("execute", "--seed", "seed"),
]
SPECIALS = ["inf", "-inf", "nan", "NaN", "1e300", "-1e300", "", "abc", "0x10", "0_5", "١٫٥", "1,5"]


def _out_of_range_values(name: str, rng: np.random.Generator) -> list[str]:
    lo, hi, lo_open, _, _ = OPTION_RANGES[name]
    integer = name in ("seed", "trials")
    above = hi + max(1.0, abs(hi)) * rng.uniform(1e-3, 10.0)
    below = lo - max(1.0, abs(lo)) * rng.uniform(1e-3, 10.0)
    if integer:
        return [str(math.ceil(above)), str(math.floor(below))]
    return [str(v) for v in [above, below] + ([lo] if lo_open else [])]


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(("command", "option", "name"), NUMERIC_OPTIONS)
def test_bad_numbers_exit_2_naming_the_option(
    tmp_path, capsys, no_work, traj_file, command, option, name, seed
):
    rng = np.random.default_rng([20, seed, NUMERIC_OPTIONS.index((command, option, name))])
    values = _out_of_range_values(name, rng) + [
        str(v) for v in rng.choice(SPECIALS, size=4, replace=False)
    ]
    base = _base(command, tmp_path, traj_file)
    for value in values:
        argv = [*base, f"{option}={value}"]
        _bad(capsys, argv, f"argument {option}")


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize(("command", "option", "name"), NUMERIC_OPTIONS)
def test_in_range_numbers_are_accepted_by_the_parser(seed, command, option, name):
    rng = np.random.default_rng([21, seed])
    lo, hi, *_ = OPTION_RANGES[name]
    if name in ("seed", "trials"):
        value = str(int(rng.integers(int(lo), int(min(hi, 10**9)) + 1)))
    else:
        value = repr(float(rng.uniform(lo, hi)) or hi)
    args = cli.build_parser().parse_args(
        [*_base(command, Path("/tmp"), Path("t.npz")), option, value]
    )
    assert getattr(args, option.lstrip("-").replace("-", "_")) == pytest.approx(float(value))


def test_trials_has_a_stated_upper_bound(tmp_path, capsys, no_work, traj_file):
    _, err = _bad(capsys, [*_base("execute", tmp_path, traj_file), "--trials", "101"], "--trials")
    assert "[1, 100]" in err


def test_mass_range_is_the_cells():
    from gompst.cell.lift import A_MAX_RANGE, J_MAX_RANGE, MASS_RANGE_KG

    assert OPTION_RANGES["mass"][:2] == MASS_RANGE_KG
    assert OPTION_RANGES["a_max"][:2] == A_MAX_RANGE
    assert OPTION_RANGES["j_max"][:2] == J_MAX_RANGE


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--planner", "jgomp", "--d-safe", "0.5"], ["--d-safe", "jgomp"]),
        (["--planner", "gompfit-unimodal", "--d-safe", "0.5"], ["--d-safe", "gompfit-unimodal"]),
        (["--planner", "gompfit-multimodal", "--d-safe", "0.1"], ["--d-safe"]),
        (["--planner", "jgomp", "--model", "m.json"], ["--model", "jgomp"]),
        (["--planner", "gompst"], ["--model", "required"]),
    ],
)
def test_options_that_do_not_apply_to_the_preset_are_errors(
    tmp_path, capsys, no_work, extra, words
):
    argv = ["plan", "--problem", PROBLEM, "--out", tmp_path / "o.npz", *extra]
    _bad(capsys, argv, *words)


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["plan"],
        ["plan", "--problem", "p.yaml", "--planner", "rrt", "--out", "o.npz"],
        ["plan", "--problem", "p.yaml", "--planner", "jgomp"],
        ["lift", "--mass", "1"],
        ["execute", "--bogus", "1"],
        ["teleport"],
        ["lift", "--mass", "1.5", "--mass"],
    ],
)
def test_usage_errors_end_with_the_json_line(capsys, argv):
    code, payload, err = _run(capsys, argv)
    assert code == EXIT_BAD_INPUT
    assert payload["usage"] is True
    assert "usage:" in err


def test_help_still_exits_0(capsys):
    assert main(["plan", "--help"]) == 0
    assert "--problem" in capsys.readouterr().out


# ------------------------------------------------------------------------------ output paths
def _unwritable_cases(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    (tmp_path / "a_file").write_text("x")
    return {
        "directory": (tmp_path, "is a directory"),
        "missing parent": (tmp_path / "no" / "such" / "o.npz", "does not exist"),
        "parent is a file": (tmp_path / "a_file" / "o.npz", "not a folder"),
        "unwritable": (Path("/proc/gompst-test.npz"), "cannot write"),
    }


@pytest.mark.parametrize("case", ["directory", "missing parent", "parent is a file", "unwritable"])
def test_plan_output_path_checked_before_the_plan(tmp_path, capsys, no_work, case):
    out, words = _unwritable_cases(tmp_path)[case]
    argv = ["plan", "--problem", PROBLEM, "--planner", "jgomp", "--out", out]
    _bad(capsys, argv, "--out", words)


def test_empty_output_path_is_a_usage_error(capsys, no_work):
    _bad(capsys, ["plan", "--problem", PROBLEM, "--planner", "jgomp", "--out", ""], "--out")
    _bad(capsys, ["plan", "--problem", PROBLEM, "--planner", "jgomp", "--out", "  "], "--out")


@pytest.mark.parametrize("case", ["file", "missing parent", "unwritable"])
def test_lift_log_dir_checked_before_the_lift(tmp_path, capsys, no_work, case):
    (tmp_path / "a_file").write_text("x")
    log_dir = {
        "file": tmp_path / "a_file",
        "missing parent": tmp_path / "no" / "such",
        "unwritable": Path("/proc/gompst-logs"),
    }[case]
    _bad(capsys, [*_base("lift", tmp_path), "--log-dir", log_dir], "--log-dir")


# ------------------------------------------------------------------------- --video options
VIDEO_CASES = {
    "still without video": (["--still", "s.png"], "--still applies only with --video"),
    "not mp4": (["--video", "v.avi"], "must end in .mp4"),
    "missing folder": (["--video", "no/such/v.mp4"], "does not exist"),
    "still not png": (["--video", "v.mp4", "--still", "s.jpg"], "must end in .png"),
    "odd fps": (["--video", "v.mp4", "--fps", "0.5"], "--fps"),
    "tiny frame": (["--video", "v.mp4", "--width", "8"], "--width"),
    "slow motion nan": (["--video", "v.mp4", "--slow-motion", "nan"], "--slow-motion"),
}


@pytest.mark.parametrize("command", ["lift", "execute"])
@pytest.mark.parametrize("case", sorted(VIDEO_CASES))
def test_video_options_checked_before_the_work(
    tmp_path, capsys, no_work, traj_file, monkeypatch, command, case
):
    monkeypatch.chdir(tmp_path)
    extra, words = VIDEO_CASES[case]
    _bad(capsys, [*_base(command, tmp_path, traj_file), *extra], words)


def test_video_trial_beyond_the_trials_is_an_error(tmp_path, capsys, no_work, traj_file):
    argv = [*_base("execute", tmp_path, traj_file), "--trials", "2", "--video-trial", "2"]
    _bad(capsys, [*argv, "--video", str(tmp_path / "v.mp4")], "--video-trial must be in [0, 1]")
    _bad(capsys, [*argv[:-2], "--d-safe", "0.2"], "--d-safe applies only with --video")


# ------------------------------------------------------------------------------ --params files
def _leaves(tree, prefix=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, (*prefix, k))
    else:
        yield prefix, tree


def _set(tree, path, value):
    for key in path[:-1]:
        tree = tree[key]
    if value is _DELETE:
        del tree[path[-1]]
    else:
        tree[path[-1]] = value


_DELETE = object()
GROUPS = {"plan": ("robot", "gripper", "object", "planner"), "lift": ("robot", "gripper", "cells")}


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("command", ["plan", "lift"])
def test_params_missing_or_mistyped_key_names_file_and_key(
    tmp_path, capsys, no_work, command, seed
):
    rng = np.random.default_rng([22, seed, len(command)])
    raw = yaml.safe_load(PARAMS.read_text())
    headline = raw["experiment"]["regimes"][0]  # the cell a command uses by default
    leaves = [
        (p, v) for p, v in _leaves(raw)
        if p[0] in GROUPS[command] and v is not None and (p[0] != "cells" or p[1] == headline)
    ]  # fmt: skip
    path, value = leaves[int(rng.integers(len(leaves)))]
    mutation = ["delete", "retype"][seed % 2]
    if mutation == "delete":
        _set(raw, path, _DELETE)
    else:
        wrong = {str: 12.5, bool: "yes", list: "0.1 0.2", int: "fast", float: [1.0]}
        _set(raw, path, wrong.get(type(value), "x"))
    file = tmp_path / "params.yaml"
    file.write_text(yaml.safe_dump(raw))
    argv = [*_base(command, tmp_path), "--params", file]
    _bad(capsys, argv, str(file), ".".join(map(str, path)))


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("robot.control_period_s", 0.0),
        ("robot.control_period_s", -0.008),
        ("planner.t_step_s", 0),
        ("planner.t_step_s", -1),
        ("cells.paper.timestep_s", 0.0),
        ("cells.paper.control.command_period_s", -0.008),
        ("robot.velocity_limit_rad_s", [3.1, 3.1, 0.0, 3.1, 3.1, 3.1]),
        ("robot.control_period_s", float("inf")),
        ("gripper.mass_kg", float("nan")),
    ],
)
def test_params_zero_or_negative_period_names_the_key(tmp_path, capsys, no_work, key, value):
    raw = yaml.safe_load(PARAMS.read_text())
    _set(raw, tuple(key.split(".")), value)
    file = tmp_path / "p.yaml"
    file.write_text(yaml.safe_dump(raw))
    command = "lift" if key.startswith("cells") else "plan"
    _bad(capsys, [*_base(command, tmp_path), "--params", file], str(file), key)


def _wrong_kind_files(tmp_path: Path) -> dict[str, Path]:
    files = {
        "problem file": PROBLEM,
        "json card": tmp_path / "card.json",
        "binary": tmp_path / "blob.bin",
        "latin-1": tmp_path / "latin.yaml",
        "empty": tmp_path / "empty.yaml",
        "list": tmp_path / "list.yaml",
        "duplicate keys": tmp_path / "dup.yaml",
        "directory": tmp_path,
        "missing": tmp_path / "none.yaml",
        "yaml 1.1 bool": tmp_path / "bool.yaml",
    }
    files["json card"].write_text(json.dumps({"h": 6, "t_step_s": 0.024}))
    files["binary"].write_bytes(bytes(range(256)) * 4)
    text = PARAMS.read_text()
    files["latin-1"].write_bytes(text.replace("ur5", "ür5").encode("latin-1"))
    files["empty"].write_text("")
    files["list"].write_text("- 1\n- 2\n")
    files["duplicate keys"].write_text(text + "robot:\n  name: ur10\n")
    raw = yaml.safe_load(text)
    raw["planner"]["horizon_gallop"] = "PLACEHOLDER"
    files["yaml 1.1 bool"].write_text(yaml.safe_dump(raw).replace("PLACEHOLDER", "yes"))
    return files


@pytest.mark.parametrize(
    ("kind", "words"),
    [
        ("problem file", ["config group"]),
        ("json card", ["config group"]),
        ("binary", ["binary content"]),
        ("latin-1", ["not UTF-8"]),
        ("empty", ["mapping"]),
        ("list", ["mapping"]),
        ("duplicate keys", ["duplicate key 'robot'"]),
        ("directory", ["directory"]),
        ("missing", ["not found"]),
        ("yaml 1.1 bool", ["planner.horizon_gallop"]),
    ],
)
def test_params_file_of_the_wrong_kind(tmp_path, capsys, no_work, kind, words):
    file = _wrong_kind_files(tmp_path)[kind]
    _bad(capsys, [*_base("plan", tmp_path), "--params", file], str(file), *words)


# ------------------------------------------------------------------ execute vs the problem
def _traj(tmp_path: Path, q: np.ndarray, t_step: float = 0.024) -> Path:
    path = tmp_path / "traj.npz"
    Trajectory(t_step, q, np.zeros_like(q), np.zeros_like(q)).save(path)
    return path


@pytest.mark.parametrize("seed", range(4))
def test_execute_refuses_a_trajectory_for_another_start(tmp_path, capsys, no_work, seed):
    from gompst.problem import load_problem

    rng = np.random.default_rng([23, seed])
    q = np.tile(load_problem(PROBLEM).start_q, (8, 1))
    joint = int(rng.integers(6))
    q[:, joint] += rng.choice([-1, 1]) * rng.uniform(2e-3, 0.05)
    argv = ["execute", "--traj", _traj(tmp_path, q), "--problem", PROBLEM, "--mass", "1.3"]
    _bad(capsys, argv, "traj.npz", "field 'q'", "start_q", f"joint {joint}")


@pytest.mark.parametrize("t_step", [0.005, 0.0241, 0.012345, 0.0039])
def test_execute_refuses_a_t_step_off_the_control_period(tmp_path, capsys, no_work, t_step):
    from gompst.problem import load_problem

    q = np.tile(load_problem(PROBLEM).start_q, (8, 1))
    argv = ["execute", "--traj", _traj(tmp_path, q, t_step), "--problem", PROBLEM, "--mass", "1.3"]
    _bad(capsys, argv, "field 't_step'", "control period")


@pytest.mark.parametrize("seed", range(4))
def test_execute_refuses_a_step_faster_than_the_speed_limits(tmp_path, capsys, no_work, seed):
    from gompst.problem import load_problem

    rng = np.random.default_rng([24, seed])
    start = load_problem(PROBLEM).start_q
    q = np.tile(start, (10, 1))
    k, joint = int(rng.integers(1, 10)), int(rng.integers(6))
    q[k:, joint] += 0.024 * np.pi * rng.uniform(1.2, 3.0)  # a jump: qd stays zero in the file
    argv = ["execute", "--traj", _traj(tmp_path, q), "--problem", PROBLEM, "--mass", "1.3"]
    _bad(capsys, argv, "field 'q'", f"joint {joint}", f"waypoints {k - 1} and {k}")


def test_execute_accepts_a_planned_trajectory_shape(tmp_path, robot_model):
    """The check lets through what the planner writes: start at start_q, steps within limits."""
    from gompst.cell.commands import check_trajectory_for_problem
    from gompst.problem import load_problem

    problem = load_problem(PROBLEM)
    s = np.linspace(0.0, 1.0, 60)[:, None]
    goal = problem.start_q + 0.3
    q = problem.start_q + s * (goal - problem.start_q)
    check_trajectory_for_problem(
        Trajectory(0.024, q, np.zeros_like(q), np.zeros_like(q)), problem, robot_model, "t.npz"
    )


@pytest.fixture(scope="module")
def robot_model():
    from gompst.config import load_params
    from gompst.robot.model import load_robot_from_params

    return load_robot_from_params(load_params())


def _npz(path: Path, **arrays) -> Path:
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    return path


@pytest.mark.parametrize("case", ["inf t_step", "t_step array", "metadata list", "dup metadata",
                                  "too long", "oversized", "not a zip"])  # fmt: skip
def test_execute_refuses_malformed_trajectory_files(tmp_path, capsys, no_work, monkeypatch, case):
    from gompst.planner import trajectory
    from gompst.problem import load_problem

    q = np.tile(load_problem(PROBLEM).start_q, (8, 1))
    z = np.zeros_like(q)
    path = tmp_path / "traj.npz"
    words = ["traj.npz"]
    if case == "inf t_step":
        _npz(path, t_step=np.float64(np.inf), q=q, qd=z, qdd=z)
        words.append("t_step")
    elif case == "t_step array":
        _npz(path, t_step=np.array([0.024, 0.024]), q=q, qd=z, qdd=z)
    elif case == "metadata list":
        _npz(path, t_step=np.float64(0.024), q=q, qd=z, qdd=z, metadata=np.array("[1, 2]"))
        words.append("metadata")
    elif case == "dup metadata":
        _npz(path, t_step=np.float64(0.024), q=q, qd=z, qdd=z, metadata=np.array('{"a":1,"a":2}'))
        words.append("duplicate")
    elif case == "too long":
        long_q = np.tile(q[0], (3000, 1))
        Trajectory(0.024, long_q, np.zeros_like(long_q), np.zeros_like(long_q)).save(path)
        words.append("longer than")
    elif case == "oversized":
        Trajectory(0.024, q, z, z).save(path)
        monkeypatch.setattr(trajectory, "MAX_TRAJECTORY_BYTES", 100)
        words.append("cap")
    else:
        path.write_bytes(b"PK\x03\x04 not really a zip")
    argv = ["execute", "--traj", path, "--problem", PROBLEM, "--mass", "1.3"]
    _bad(capsys, argv, *words)


@pytest.mark.parametrize("option", ["--problem", "--params"])
def test_a_fifo_is_refused_not_read(tmp_path, capsys, no_work, option):
    """Reading a named pipe (or /dev/stdin) would block the command forever."""
    import os

    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    problem = fifo if option == "--problem" else PROBLEM
    argv = ["plan", "--problem", problem, "--planner", "jgomp", "--out", tmp_path / "o.npz"]
    if option == "--params":
        argv += ["--params", fifo]
    _bad(capsys, argv, str(fifo), "not a regular file")
