"""Seeded property-based fuzzing of the input boundaries (issue 20).

- ``gompst plan | lift | execute`` with generated arguments and mutated problem, params and
  trajectory files: every run ends with exit 0, 2 or 3, a JSON last line, no traceback and no
  "internal error" on stderr, within :data:`TIME_BOUND_S`.
- mutated raw-log folders: :func:`read_raw_log` returns or raises :class:`LogFormatError`, and
  ingestion never records an ``unexpected_error``.
- mutated model cards and weights: :func:`load_model` returns or raises :class:`ModelFileError`.

A bounded number of examples runs in CI; ``pytest -m slow tests/test_fuzz.py`` runs
:data:`SLOW_EXAMPLES` per property and, with ``GOMPST_FUZZ_REPORT=path.json``, writes the counts
of outcomes there. Hypothesis runs derandomised (fixed seed): the same examples every time.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gompst.config import REPO_ROOT

CI_EXAMPLES = 25
SLOW_EXAMPLES = 400
TIME_BOUND_S = 90.0
PROBLEM = REPO_ROOT / "conf" / "problem" / "files" / "transport_0.9m.yaml"
PARAMS = REPO_ROOT / "params.yaml"
OUTCOMES: dict[str, Counter] = {}

COMMON = {
    "deadline": None,
    "derandomize": True,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    "database": None,
}


@contextlib.contextmanager
def time_bound(seconds: float):
    """Interrupt a run that does not end (a hang) instead of blocking the test suite."""

    def expire(*_):
        raise TimeoutError(f"run exceeded {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# --------------------------------------------------------------------------- value strategies
UNICODE_DIGITS = "0123456789.eE+-_ ١٢٣٫０１２"
numbers_text = st.one_of(
    st.floats().map(repr),
    st.floats(min_value=-10, max_value=10).map(lambda x: f"{x:.4g}"),
    st.integers(min_value=-(10**25), max_value=10**25).map(str),
    st.text(alphabet=UNICODE_DIGITS, max_size=8),
    st.sampled_from(["inf", "nan", "-0", "1e300", "", " ", "0x1f", "1_5", "--1", "0.024"]),
)
junk_values = st.one_of(
    st.none(),
    st.booleans(),
    st.floats(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.text(max_size=12),
    st.lists(st.floats(allow_nan=False, width=32), max_size=8),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=3),
)


def _leaf_paths(tree, prefix=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaf_paths(v, (*prefix, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _leaf_paths(v, (*prefix, i))
    yield prefix


def _apply(tree, path, value, delete):
    if not path:
        return value
    node = tree
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return tree


@st.composite
def mutated_text(draw, text: str, structured: bool = True):
    """``text`` (YAML or JSON) after a few structural edits (delete/replace a value anywhere)
    and/or byte-level damage (truncate, insert, duplicate a line, flip bytes)."""
    kind = draw(st.sampled_from(["structure", "bytes", "both"] if structured else ["bytes"]))
    if kind in ("structure", "both"):
        tree = yaml.safe_load(text)
        for _ in range(draw(st.integers(1, 3))):
            paths = list(_leaf_paths(tree))
            path = paths[draw(st.integers(0, len(paths) - 1))]
            delete = bool(path) and draw(st.booleans())
            tree = _apply(tree, path, draw(junk_values), delete)
        json_like = text.lstrip().startswith("{")
        text = json.dumps(tree) if json_like else yaml.safe_dump(tree, sort_keys=False)
    data = text.encode("utf-8")
    return draw(damaged(data)) if kind in ("bytes", "both") else data


@st.composite
def damaged(draw, raw: bytes):
    """``raw`` after 1–3 byte-level edits: truncate, insert, flip, duplicate a line, a BOM, NUL."""
    data = bytearray(raw)
    for _ in range(draw(st.integers(1, 3))):
        if not data:
            break
        op = draw(st.sampled_from(["truncate", "insert", "flip", "dupline", "bom", "nul"]))
        pos = draw(st.integers(0, len(data) - 1))
        if op == "truncate":
            del data[pos:]
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif op == "flip":
            data[pos] ^= draw(st.integers(1, 255))
        elif op == "dupline":
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
            data = bytearray(b"\n".join(lines))
        elif op == "bom":
            data[0:0] = b"\xef\xbb\xbf"
        else:
            data[pos:pos] = b"\x00"
    return bytes(data)


# ------------------------------------------------------------------------------- commands
def _file_choice(draw, tmp: Path, name: str, base: Path, extra: dict[str, Path], bad: bool) -> str:
    if not bad:
        return str(base)
    choice = draw(st.sampled_from(["mutated", "mutated", *extra]))
    if choice == "mutated":
        path = tmp / name
        raw = base.read_bytes()
        binary = base.suffix == ".npz"
        path.write_bytes(draw(damaged(raw) if binary else mutated_text(raw.decode("utf-8"))))
        return str(path)
    return str(extra[choice])


#: What a generated command line gets wrong: nothing, one thing (single-fault injection, so
#: the run gets past every other check) or everything it can.
FAULTS = ("none", "params", "problem", "number", "out", "traj", "extra", "preset", "all")


@st.composite
def command_lines(draw, tmp: Path, traj: Path) -> list[str]:
    (tmp / "dir").mkdir(exist_ok=True)
    (tmp / "binary").write_bytes(bytes(range(256)))
    bad_paths = {"missing": tmp / "none", "dir": tmp / "dir", "binary": tmp / "binary"}
    command = draw(st.sampled_from(["plan", "lift", "execute"]))
    fault = draw(st.sampled_from(FAULTS))
    numeric = ["--mass", "--t-step", "--angle-deg", "--a-max", "--j-max", "--seed", "--trials"]
    bad_number = draw(st.sampled_from(numeric)) if fault == "number" else None

    def faulty(part: str) -> bool:
        return fault in (part, "all")

    argv = [command]

    def number(option: str, valid: st.SearchStrategy, required: bool = False) -> None:
        if fault == "all" or option == bad_number:
            argv.append(f"{option}={draw(numbers_text)}")
        elif required or draw(st.booleans()):
            argv.append(f"{option}={draw(valid)!r}")

    if faulty("params") or draw(st.integers(0, 3)) == 0:
        argv += ["--params", _file_choice(draw, tmp, "p.yaml", PARAMS, bad_paths, faulty("params"))]
    if command == "plan":
        argv += [
            "--problem",
            _file_choice(draw, tmp, "pr.yaml", PROBLEM, bad_paths, faulty("problem")),
        ]
        planner = draw(st.sampled_from(["jgomp", "gompfit-unimodal", "gompfit-multimodal"]))
        if faulty("preset"):
            planner = draw(st.sampled_from(["gompst", "rrt", "", "JGOMP"]))
            if draw(st.booleans()):
                argv.append(f"--d-safe={draw(st.floats(0.0, 0.99))!r}")
        argv += ["--planner", planner]
        number("--mass", st.floats(1.3, 2.2))
        number("--t-step", st.sampled_from([0.016, 0.024, 0.032]))
        out = tmp / "o.npz"
        if faulty("out"):
            out = draw(st.sampled_from([tmp / "dir", tmp / "none" / "o.npz", "", tmp / "binary/x"]))
        argv += ["--out", str(out)]
    elif command == "lift":
        number("--mass", st.floats(0.5, 3.0), required=True)
        number("--angle-deg", st.floats(0.0, 90.0), required=True)
        number("--a-max", st.floats(1.0, 20.0), required=True)
        number("--j-max", st.floats(20.0, 400.0), required=True)
        number("--seed", st.integers(0, 1000))
        if faulty("out") or draw(st.booleans()):
            argv += ["--log-dir", str(tmp / "binary" if faulty("out") else tmp / "logs")]
    else:
        argv += ["--traj", _file_choice(draw, tmp, "t.npz", traj, bad_paths, faulty("traj"))]
        argv += [
            "--problem",
            _file_choice(draw, tmp, "pr.yaml", PROBLEM, bad_paths, faulty("problem")),
        ]
        number("--mass", st.floats(0.5, 3.0), required=True)
        number("--trials", st.integers(1, 2))
        number("--seed", st.integers(0, 1000))
    if faulty("extra"):
        argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from(["--bogus", "-x", "--"])))
    return argv


def _trajectory(tmp: Path) -> Path:
    from gompst.planner.trajectory import Trajectory
    from gompst.problem import load_problem

    start = load_problem(PROBLEM).start_q
    q = start + np.linspace(0.0, 0.05, 20)[:, None]
    path = tmp / "base_traj.npz"
    Trajectory(0.024, q, np.gradient(q, 0.024, axis=0), np.zeros_like(q)).save(path)
    return path


def _check_command(data, capsys, counts: Counter) -> None:
    from gompst.cli import main

    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        argv = data.draw(command_lines(tmp, _trajectory(tmp)))
        capsys.readouterr()
        start = time.perf_counter()
        with time_bound(TIME_BOUND_S):
            code = main(argv)
        elapsed = time.perf_counter() - start
        out = capsys.readouterr()
    lines = out.out.strip().splitlines()
    assert lines, f"no stdout for {argv}"
    payload = json.loads(lines[-1])
    assert isinstance(payload, dict)
    assert code in (0, 2, 3), (argv, out.err)
    assert "Traceback" not in out.err, (argv, out.err)
    assert "internal error" not in out.err, (argv, out.err)
    assert elapsed < TIME_BOUND_S
    if code == 2:
        assert payload.get("error"), argv
    counts[f"{argv[0]} exit {code}"] += 1


@settings(max_examples=CI_EXAMPLES, **COMMON)
@given(data=st.data())
def test_fuzz_commands(data, capsys):
    _check_command(data, capsys, OUTCOMES.setdefault("commands (CI)", Counter()))


@pytest.mark.slow
@settings(max_examples=SLOW_EXAMPLES, **COMMON)
@given(data=st.data())
def test_fuzz_commands_long(data, capsys):
    _check_command(data, capsys, OUTCOMES.setdefault("commands", Counter()))


# -------------------------------------------------------------------------------- raw logs
@pytest.fixture(scope="module")
def base_log(tmp_path_factory):
    import sys

    sys.path.insert(0, str(REPO_ROOT / "tests" / "data"))
    from datasynth import make_log

    return make_log(tmp_path_factory.mktemp("fuzzlog"), "lift_0001", seed=3, t_fail=0.7)


@pytest.fixture(scope="module")
def robot_model():
    from gompst.config import load_params
    from gompst.robot.model import load_robot_from_params

    return load_robot_from_params(load_params())


@st.composite
def csv_edits(draw, text: str) -> bytes:
    """Cell-level edits of a CSV (a value replaced by numeric-looking junk, a row dropped or
    repeated, a column renamed) on top of optional byte damage."""
    lines = text.split("\n")
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["cell", "cell", "droprow", "duprow", "rename", "scale"]))
        i = draw(st.integers(1, max(1, len(lines) - 2)))
        fields = lines[i].split(",")
        if op == "cell":
            fields[draw(st.integers(0, len(fields) - 1))] = draw(numbers_text).replace(",", "")
            lines[i] = ",".join(fields)
        elif op == "droprow" and len(lines) > 3:
            del lines[i]
        elif op == "duprow":
            lines.insert(i, lines[i])
        elif op == "rename":
            header = lines[0].split(",")
            header[draw(st.integers(0, len(header) - 1))] = draw(
                st.sampled_from(["actual_q_0", "timestamp", "p_kpa", "x", ""])
            )
            lines[0] = ",".join(header)
        elif op == "scale":
            factor = draw(st.sampled_from([1e-3, 0.01, 0.145, 6.9, 1000.0, -1.0]))
            j = draw(st.integers(0, len(fields) - 1))
            for r in range(1, len(lines) - 1):
                row = lines[r].split(",")
                with contextlib.suppress(ValueError, IndexError):
                    row[j] = repr(float(row[j]) * factor)
                lines[r] = ",".join(row)
    text = "\n".join(lines)
    if draw(st.integers(0, 3)) == 0:
        return draw(mutated_text(text, structured=False))
    return text.encode("utf-8")


def _check_rawlog(data, base_log: Path, robot, counts: Counter) -> None:
    from datasynth import INGEST  # on sys.path: the base_log fixture put tests/data there

    from gompst.data.ingest import ingest_directories
    from gompst.data.rawlog import LogFormatError, read_raw_log

    with tempfile.TemporaryDirectory() as name:
        root = Path(name)
        folder = root / base_log.name
        shutil.copytree(base_log, folder)
        targets = data.draw(
            st.lists(st.sampled_from(["joints.csv", "pressure.csv", "meta.json", "truth.json",
                                      "truth.npz"]), min_size=1, max_size=3, unique=True)
        )  # fmt: skip
        for target in targets:
            path = folder / target
            if target.endswith(".csv"):
                path.write_bytes(data.draw(csv_edits(path.read_text())))
            elif target == "truth.npz":
                raw = bytearray(path.read_bytes())
                cut = data.draw(st.integers(0, len(raw)))
                path.write_bytes(bytes(raw[:cut]) + data.draw(st.binary(max_size=16)))
            else:
                path.write_bytes(data.draw(mutated_text(path.read_text())))
        with time_bound(TIME_BOUND_S):
            error: LogFormatError | None = None
            try:
                read_raw_log(folder)
            except LogFormatError as exc:
                error = exc
            result = ingest_directories([root], robot, INGEST)
    if error is not None:
        assert str(folder) in error.file
    outcome = "accepted" if error is None else f"rejected {error.kind}"
    assert "unexpected_error" not in set(result.rejected["kind"]), result.rejected.to_dict()
    counts[outcome] += 1


@settings(max_examples=CI_EXAMPLES, **COMMON)
@given(data=st.data())
def test_fuzz_raw_logs(data, base_log, robot_model):
    _check_rawlog(data, base_log, robot_model, OUTCOMES.setdefault("raw logs (CI)", Counter()))


@pytest.mark.slow
@settings(max_examples=SLOW_EXAMPLES, **COMMON)
@given(data=st.data())
def test_fuzz_raw_logs_long(data, base_log, robot_model):
    _check_rawlog(data, base_log, robot_model, OUTCOMES.setdefault("raw logs", Counter()))


# ------------------------------------------------------------------------------ model files
@pytest.fixture(scope="module")
def base_model(tmp_path_factory):
    import torch

    from gompst.learn.mlp import SuctionMLP
    from gompst.learn.modelfile import ModelCard, save_model

    net = SuctionMLP(3, (8,))
    gen = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen))
    card = ModelCard(
        h=3,
        t_step_s=0.024,
        hidden_sizes=(8,),
        normalisation={"mean": [0.0] * 10, "std": [1.0] * 10},
        training_data_hash="fuzz",
        metrics={"roc_auc": 0.5},
    )
    path = tmp_path_factory.mktemp("fuzzmodel") / "model.pt"
    save_model(path, net, card)
    return path


def _check_model(data, base_model: Path, counts: Counter) -> None:
    from gompst.learn.modelfile import ModelFileError, load_model

    with tempfile.TemporaryDirectory() as name:
        path = Path(name) / "model.pt"
        shutil.copy(base_model, path)
        shutil.copy(base_model.with_suffix(".json"), path.with_suffix(".json"))
        if data.draw(st.booleans()):
            card = path.with_suffix(".json")
            card.write_bytes(data.draw(mutated_text(card.read_text())))
        else:
            raw = bytearray(path.read_bytes())
            for _ in range(data.draw(st.integers(1, 3))):
                pos = data.draw(st.integers(0, len(raw) - 1))
                raw[pos] ^= data.draw(st.integers(1, 255))
            path.write_bytes(bytes(raw))
        with time_bound(TIME_BOUND_S):
            error: ModelFileError | None = None
            try:
                load_model(path)
            except ModelFileError as exc:
                error = exc
    if error is not None:
        assert str(path.parent) in str(error)
    counts["accepted" if error is None else "rejected"] += 1


@settings(max_examples=CI_EXAMPLES, **COMMON)
@given(data=st.data())
def test_fuzz_model_files(data, base_model):
    _check_model(data, base_model, OUTCOMES.setdefault("model files (CI)", Counter()))


@pytest.mark.slow
@settings(max_examples=SLOW_EXAMPLES, **COMMON)
@given(data=st.data())
def test_fuzz_model_files_long(data, base_model):
    _check_model(data, base_model, OUTCOMES.setdefault("model files", Counter()))


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    target = os.environ.get("GOMPST_FUZZ_REPORT")
    if target and OUTCOMES:
        Path(target).write_text(
            json.dumps({k: dict(sorted(v.items())) for k, v in OUTCOMES.items()}, indent=1) + "\n"
        )
