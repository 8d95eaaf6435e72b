"""Adversarial corpus: N malformed inputs across the ``gompst`` commands, params, problem, model
and raw-log files (the ten classes of issue 20), each run once and classified as

- ``clean``: exit 2/3 with the JSON line and a message naming what it should (option, file, key),
  or a named library error (``LogFormatError``, ``ModelFileError``, ``ProblemFileError``, …);
- ``accepted``: an input that must be accepted (a real RTDE recording, a BOM, a corrupt truth
  file, obstacles out of reach) was accepted;
- ``unclear``: rejected, but without the JSON line or without naming what is wrong;
- ``wrongly rejected``: an input that must be accepted was refused;
- ``traceback``: an exception other than the named ones (the CLI's "internal error" included);
- ``hang``: still running after ``--timeout`` seconds;
- ``silent``: a bad input accepted without a word.

    .venv/bin/python benchmarks/tools/adversarial.py            # the work tree
    .venv/bin/python benchmarks/tools/adversarial.py --base 0c5b285   # an older commit

``--base`` exports that commit (``git archive``) to a temporary folder and runs this same script
against its ``src`` (``PYTHONPATH``), so both sides face the same corpus. Cases are generated
from a fixed seed (``--seed``). Prints one line per case with ``--verbose``, then the counts per
class and in total, and a JSON summary as the last line (``--record FILE`` also writes it, with
every case's verdict, the command, machine and load: ``benchmarks/record.py``; with ``--base``
the child run against the old tree writes it). Runs in-process (the CLI through
``gompst.cli.main``), a few minutes; not one of ``make bench``'s scripts.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))
import record  # noqa: E402  (benchmarks/record.py)

#: Every verdict, in the order the README's table gives them.
VERDICTS = ("clean", "accepted", "unclear", "wrongly rejected", "traceback", "hang", "silent")
PROBLEM_NAME = "transport_0.9m.yaml"


@dataclass
class Case:
    """One adversarial input: ``run(tmp)`` returns an :class:`Outcome`; ``must_accept`` inputs
    are valid ones earlier versions refused or mishandled."""

    klass: int
    name: str
    run: Callable[[Path], Outcome]
    must_accept: bool = False


@dataclass
class Outcome:
    status: str  # accepted | rejected | unclear | traceback
    detail: str = ""


class Timeout(Exception):
    pass


@contextlib.contextmanager
def time_bound(seconds: float):
    def expire(*_):
        raise Timeout

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# ------------------------------------------------------------------------------ runners
def cli(argv: list, *words: str) -> Callable[[Path], Outcome]:
    """Run ``gompst argv`` (``{tmp}`` in an argument is replaced by the case's folder)."""

    def run(tmp: Path) -> Outcome:
        from gompst.cli import main

        args = [str(a).replace("{tmp}", str(tmp)) for a in argv]
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(args)
            except SystemExit as exc:  # older versions let argparse exit
                code = exc.code if isinstance(exc.code, int) else 2
        text = err.getvalue()
        lines = out.getvalue().strip().splitlines()
        try:
            payload = json.loads(lines[-1]) if lines else None
        except json.JSONDecodeError:
            payload = None
        if code == 1 or "Traceback" in text or "internal error" in text:
            return Outcome("traceback", text.strip().splitlines()[-1] if text.strip() else "")
        if code == 0:
            return Outcome("accepted", lines[-1][:120] if lines else "")
        named = all(w.replace("{tmp}", str(tmp)) in text for w in words)
        if code in (2, 3) and isinstance(payload, dict) and named:
            return Outcome("rejected", text.strip().splitlines()[-1][:160])
        return Outcome("unclear", f"exit {code}; {text.strip()[-160:]}")

    return run


def library(call: Callable[[Path], object], errors: tuple[str, ...], *words: str):
    """Run ``call(tmp)``; an exception whose class name is in ``errors`` (and whose message has
    ``words``) is a named rejection."""

    def run(tmp: Path) -> Outcome:
        try:
            call(tmp)
        except Exception as exc:
            message = str(exc)
            if not any(b.__name__ in errors for b in type(exc).__mro__):
                return Outcome("traceback", f"{type(exc).__name__}: {message[:140]}")
            if all(w.replace("{tmp}", str(tmp)) in message for w in words):
                return Outcome("rejected", message[:160])
            return Outcome("unclear", message[:160])
        return Outcome("accepted")

    return run


# --------------------------------------------------------------------------------- inputs
def params_tree() -> dict:
    return yaml.safe_load((REPO_ROOT / "params.yaml").read_text())


def problem_tree() -> dict:
    return yaml.safe_load((PROBLEMS / PROBLEM_NAME).read_text())


def write_yaml(path: Path, tree) -> Path:
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


def leaves(tree, prefix=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from leaves(v, (*prefix, k))
    else:
        yield prefix, tree


def set_path(tree, path, value=None, delete=False):
    node = tree
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return tree


def traj_file(tmp: Path, q=None, t_step=0.024) -> Path:
    from gompst.planner.trajectory import Trajectory

    start = np.asarray(problem_tree()["start_q"], dtype=float)
    if q is None:
        q = start + np.linspace(0.0, 0.05, 20)[:, None]
    path = tmp / "traj.npz"
    Trajectory(t_step, q, np.zeros_like(q), np.zeros_like(q)).save(path)
    return path


def raw_log(tmp: Path, seed: int = 3, t_fail: float | None = 0.7) -> Path:
    sys.path.insert(0, str(REPO / "tests" / "data"))
    from datasynth import make_log

    return make_log(tmp / "raw", "lift_0001", seed=seed, t_fail=t_fail)


def read_log(folder: Path):
    from gompst.data.rawlog import read_raw_log

    return read_raw_log(folder)


def model_files(tmp: Path) -> Path:
    import torch

    from gompst.learn.mlp import SuctionMLP
    from gompst.learn.modelfile import ModelCard, save_model

    net = SuctionMLP(6, (16, 16))
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(0.1 * torch.randn(p.shape, generator=gen))
    card = ModelCard(
        h=6,
        t_step_s=0.024,
        hidden_sizes=(16, 16),
        normalisation={"mean": [0.0] * 19, "std": [1.0] * 19},
        training_data_hash="corpus",
    )
    path = tmp / "model.pt"
    save_model(path, net, card)
    return path


def edit_card(path: Path, **changes) -> Path:
    card = path.with_suffix(".json")
    raw = json.loads(card.read_text())
    raw.update(changes)
    card.write_text(json.dumps(raw))
    return path


def csv_edit(path: Path, fn) -> None:
    lines = path.read_text().split("\n")
    header = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:-1]]
    fn(header, rows)
    path.write_text("\n".join([",".join(header), *(",".join(r) for r in rows)]) + "\n")


# ---------------------------------------------------------------------------------- corpus
def corpus(rng: np.random.Generator) -> list[Case]:
    cases: list[Case] = []
    P = str(PROBLEMS / PROBLEM_NAME)
    plan = ["plan", "--problem", P, "--planner", "gompfit-unimodal", "--out", "{tmp}/o.npz"]
    lift = ["lift", "--mass", "1.5", "--angle-deg", "30", "--a-max", "4", "--j-max", "40"]

    def execute(extra=()):
        return ["execute", "--traj", "{tmp}/traj.npz", "--problem", P, "--mass", "1.3", *extra]

    def with_traj(runner):
        def run(tmp):
            traj_file(tmp)
            return runner(tmp)

        return run

    # 1. numbers on the command line
    numbers = {
        ("plan", "--mass"): ["inf", "nan", "1e300", "-1", "0", "0_5", "١٫٥"],
        ("plan", "--t-step"): ["inf", "nan", "1e300", "0", "-0.024", "0.0241"],
        ("plan", "--d-safe"): ["inf", "nan", "1.5", "-0.1", "1"],
        ("lift", "--mass"): ["inf", "nan", "1e300", "-1", "0"],
        ("lift", "--angle-deg"): ["inf", "nan", "1e300", "-10", "95"],
        ("lift", "--a-max"): ["inf", "nan", "1e300", "0", "-4"],
        ("lift", "--j-max"): ["inf", "nan", "1e300", "0"],
        ("lift", "--seed"): ["-1", "1e3", "99999999999999999999999"],
        ("execute", "--mass"): ["inf", "nan", "1e300", "0"],
        ("execute", "--trials"): ["0", "-3", "1000000000"],
        ("execute", "--seed"): ["-5"],
    }
    for (command, option), values in numbers.items():
        for value in values:
            if command == "plan":
                argv = [*plan, f"{option}={value}"]
                if option == "--d-safe":
                    argv = [*plan[:4], "gompst", "--model", "{tmp}/model.pt", *plan[5:],
                            f"{option}={value}"]  # fmt: skip
                    run = cli(argv, option)

                    def with_model(tmp, run=run):
                        model_files(tmp)
                        return run(tmp)

                    cases.append(Case(1, f"{command} {option}={value}", with_model))
                    continue
                cases.append(Case(1, f"{command} {option}={value}", cli(argv, option)))
            elif command == "lift":
                argv = [*lift, f"{option}={value}"]
                cases.append(Case(1, f"{command} {option}={value}", cli(argv, option)))
            else:
                argv = execute([f"{option}={value}"])
                cases.append(Case(1, f"{command} {option}={value}", with_traj(cli(argv, option))))
    for planner in ("jgomp", "gompfit-unimodal", "gompfit-multimodal"):
        argv = [*plan[:4], planner, *plan[5:], "--d-safe", "0.5"]
        cases.append(Case(1, f"--d-safe with {planner}", cli(argv, "--d-safe")))
    cases.append(
        Case(1, "--model with jgomp", cli([*plan[:4], "jgomp", *plan[5:], "--model", P], "--model"))
    )
    for argv in (["plan"], ["lift", "--mass"], ["execute", "--nope"], ["frobnicate"], []):
        cases.append(Case(1, f"usage: {' '.join(argv) or '(none)'}", cli(argv, "usage")))

    # 2. output paths
    def setup_file(run):
        def go(tmp):
            (tmp / "f").write_text("x")
            return run(tmp)

        return go

    for label, out in (("a directory", "{tmp}"), ("missing parent", "{tmp}/no/o.npz"),
                       ("parent is a file", "{tmp}/f/o.npz"), ("unwritable", "/proc/o.npz"),
                       ("empty", "")):  # fmt: skip
        argv = [*plan[:4], "jgomp", "--out", out]
        cases.append(Case(2, f"--out {label}", setup_file(cli(argv, "--out"))))
    for label, log_dir in (("a file", "{tmp}/f"), ("missing parent", "{tmp}/no/logs"),
                           ("unwritable", "/proc/logs")):  # fmt: skip
        cases.append(Case(2, f"--log-dir {label}", setup_file(cli([*lift, "--log-dir", log_dir],
                                                                 "--log-dir"))))  # fmt: skip

    # 3. --params files
    tree = params_tree()
    groups = ("robot", "gripper", "object", "planner")
    candidates = [(p, v) for p, v in leaves(tree) if p[0] in groups and v is not None]
    for i in rng.choice(len(candidates), size=12, replace=False):
        path, value = candidates[int(i)]
        key = ".".join(map(str, path))

        def missing(tmp, path=path):
            f = write_yaml(tmp / "params.yaml", set_path(params_tree(), path, delete=True))
            return cli([*plan, "--params", f], str(f), ".".join(map(str, path)))(tmp)

        cases.append(Case(3, f"params missing {key}", missing))
    for i in rng.choice(len(candidates), size=12, replace=False):
        path, value = candidates[int(i)]
        key = ".".join(map(str, path))
        wrong = {str: 12.5, bool: "yes", list: "0.1 0.2", int: "fast", float: "fast"}
        bad_value = wrong.get(type(value), "x")

        def retyped(tmp, path=path, bad=bad_value):
            f = write_yaml(tmp / "params.yaml", set_path(params_tree(), path, bad))
            return cli([*plan, "--params", f], str(f), ".".join(map(str, path)))(tmp)

        cases.append(Case(3, f"params {key} of the wrong type", retyped))
    periods = (
        ("robot.control_period_s", 0.0),
        ("robot.control_period_s", -0.008),
        ("planner.t_step_s", 0.0),
        ("planner.t_step_s", -0.024),
        ("cells.paper.timestep_s", 0.0),
        ("cells.paper.control.command_period_s", 0.0),
    )
    for key, value in periods:
        argv = lift if key.startswith("cells") else plan

        def period(tmp, key=key, value=value, argv=argv):
            f = write_yaml(tmp / "params.yaml", set_path(params_tree(), key.split("."), value))
            return cli([*argv, "--params", f], str(f), key)(tmp)

        cases.append(Case(3, f"params {key}={value}", period))

    def wrong_kind(content: bytes, label: str):
        def go(tmp):
            f = tmp / "params.yaml"
            f.write_bytes(content)
            return cli([*plan, "--params", f], str(f))(tmp)

        return Case(3, f"params file: {label}", go)

    text = (REPO_ROOT / "params.yaml").read_text()
    cases += [
        wrong_kind(text.replace("ur5", "ür5").encode("latin-1"), "latin-1"),
        wrong_kind((PROBLEMS / PROBLEM_NAME).read_bytes(), "a problem file"),
        wrong_kind(b'{"h": 6}', "a JSON model card"),
        wrong_kind(bytes(range(256)) * 8, "binary"),
        wrong_kind(b"", "empty"),
        wrong_kind(b"- 1\n- 2\n", "a list"),
    ]

    # 4. strict YAML and JSON
    def problem_text(tmp: Path, text: str) -> Path:
        f = tmp / "problem.yaml"
        f.write_text(text)
        return f

    base_problem = (PROBLEMS / PROBLEM_NAME).read_text()
    dup_problem = base_problem + "name: duplicate\n"
    cases.append(Case(4, "problem with a duplicate key", lambda tmp: cli(
        [*plan[:2], problem_text(tmp, dup_problem), *plan[3:]], "duplicate")(tmp)))  # fmt: skip
    cases.append(Case(4, "params with a duplicate key", lambda tmp: cli(
        [*plan, "--params", problem_text(tmp, text + "planner:\n  t_step_s: 0.016\n")],
        "duplicate")(tmp)))  # fmt: skip
    sexagesimal = problem_tree()
    sexagesimal["notes"] = "PLACEHOLDER"
    sexa_text = yaml.safe_dump(sexagesimal, sort_keys=False)
    start = problem_tree()["start_q"]
    sexa_text = sexa_text.replace(f"- {start[0]}", "- 1:30", 1)
    cases.append(Case(4, "problem with sexagesimal 1:30", lambda tmp: cli(
        [*plan[:2], problem_text(tmp, sexa_text), *plan[3:]], "start_q")(tmp)))  # fmt: skip
    pose = problem_tree()
    pose["goal"] = {"type": "pose", "position": [0.45, 0.45, 0.05], "rpy": [3.14159, 0.0, 0.0],
                    "free_axis_rotation": "PLACEHOLDER"}  # fmt: skip
    yes_text = yaml.safe_dump(pose, sort_keys=False).replace("PLACEHOLDER", "yes")
    cases.append(Case(4, "problem with free_axis_rotation: yes", lambda tmp: cli(
        [*plan[:2], problem_text(tmp, yes_text), *plan[3:]], "free_axis")(tmp)))  # fmt: skip
    inf_text = base_problem.replace("density_kg_m3: 7850.0", "density_kg_m3: .inf")
    cases.append(Case(4, "problem with .inf density", lambda tmp: cli(
        [*plan[:2], problem_text(tmp, inf_text), *plan[3:]], "density")(tmp)))  # fmt: skip
    bomb = "name: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"k{i}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 9)}]\n" for i in range(8)
    )
    cases.append(Case(4, "problem: alias bomb", lambda tmp: cli(
        [*plan[:2], problem_text(tmp, bomb), *plan[3:]], "alias")(tmp)))  # fmt: skip

    def big_list(tmp):
        f = tmp / "problem.yaml"
        with f.open("w") as fh:
            fh.write("name: big\nobstacles: [")
            fh.write("0, " * (50 * 1024 * 1024 // 3))
            fh.write("0]\n")
        return cli([*plan[:2], f, *plan[3:]], "cap")(tmp)

    cases.append(Case(4, "problem: a 50 MB list", big_list))
    dup_meta = Case(
        4,
        "meta.json with a duplicate key",
        library(lambda tmp: read_log(_dup_meta(raw_log(tmp))), ("LogFormatError",), "duplicate"),
    )
    cases.append(dup_meta)
    cases.append(
        Case(
            4,
            "model card with a duplicate key",
            library(
                lambda tmp: _load_model(_dup_card(model_files(tmp))),
                ("ModelFileError",),
                "duplicate",
            ),
        )
    )

    # 5. problems: obstacles all out of reach plan like an empty list
    def far_obstacles(tmp):
        tree = problem_tree()
        tree["obstacles"] = [{"name": f"far{i}", "center": [30.0 + i, 0.0, 0.0],
                              "size": [1.0, 1.0, 1.0]} for i in range(3)]  # fmt: skip
        f = write_yaml(tmp / "problem.yaml", tree)
        return cli(["plan", "--problem", f, "--planner", "jgomp", "--out", tmp / "o.npz"])(tmp)

    cases.append(Case(5, "obstacles all out of reach", far_obstacles, must_accept=True))

    # 6. model files
    def model_case(label: str, mutate, *words):
        def call(tmp):
            _load_model(mutate(model_files(tmp)))

        return Case(6, f"model: {label}", library(call, ("ModelFileError",), *words))

    cases += [
        model_case("unknown card key", lambda p: edit_card(p, colour="red"), "colour"),
        model_case("frame 'world'", lambda p: edit_card(p, frame="world"), "frame"),
        model_case(
            "empty weights hash", lambda p: edit_card(p, weights_sha256=""), "weights_sha256"
        ),
        model_case("metrics not a mapping", lambda p: edit_card(p, metrics=[1]), "metrics"),
        model_case("h = 10**7", lambda p: edit_card(p, h=10**7), "'h'"),
        model_case("hidden 10**6 wide", lambda p: edit_card(p, hidden_sizes=[10**6]), "hidden"),
        model_case("NaN weights", _nan_weights, "NaN"),
        model_case("training not a mapping", lambda p: edit_card(p, training="adam"), "training"),
        model_case(
            "frame missing is fine, frame=1 is not", lambda p: edit_card(p, frame=1), "frame"
        ),
    ]

    # 7. raw logs
    def log_case(label: str, mutate, *words, must_accept=False):
        def call(tmp):
            folder = raw_log(tmp)
            mutate(folder)
            read_log(folder)

        return Case(7, f"raw log: {label}", library(call, ("LogFormatError",), *words),
                    must_accept)  # fmt: skip

    def cell(file: str, col: str, value: str):
        def go(folder):
            csv_edit(folder / file, lambda h, rows: rows[5].__setitem__(h.index(col), value))

        return go

    def scale(factor, offset=0.0):
        def go(folder):
            def fn(h, rows):
                j = h.index("p_kpa")
                for r in rows:
                    r[j] = repr(float(r[j]) * factor + offset)

            csv_edit(folder / "pressure.csv", fn)

        return go

    def bom(name):
        def go(folder):
            (folder / name).write_bytes(b"\xef\xbb\xbf" + (folder / name).read_bytes())

        return go

    def nul(folder):
        data = bytearray((folder / "joints.csv").read_bytes())
        data[40] = 0
        (folder / "joints.csv").write_bytes(bytes(data))

    def still(folder):
        def fn(h, rows):
            for r in rows:
                for i in range(6):
                    r[h.index(f"actual_q_{i}")] = rows[0][h.index(f"actual_q_{i}")]
                    r[h.index(f"actual_qd_{i}")] = "0.0"

        csv_edit(folder / "joints.csv", fn)

    def short(folder):
        for name in ("joints.csv", "pressure.csv"):
            csv_edit(folder / name, lambda h, rows: rows.__delitem__(slice(20, None)))
        meta = json.loads((folder / "meta.json").read_text())
        meta["t_motion_start_s"] = None
        (folder / "meta.json").write_text(json.dumps(meta))

    def huge(folder):
        with (folder / "joints.csv").open("r+b") as fh:
            fh.truncate(300 * 1024 * 1024)

    def truth(name, content: bytes):
        def go(folder):
            (folder / name).write_bytes(content)

        return go

    cases += [
        log_case("0_5 in a joint value", cell("joints.csv", "actual_q_2", "0_5"), "actual_q_2"),
        log_case("Arabic-Indic digits", cell("joints.csv", "actual_qd_1", "٠٫٥"), "actual_qd_1"),
        log_case("fullwidth digits in p_kpa", cell("pressure.csv", "p_kpa", "７１.０"), "p_kpa"),
        log_case("BOM on joints.csv", bom("joints.csv"), must_accept=True),
        log_case("BOM on meta.json", bom("meta.json"), must_accept=True),
        log_case("NUL byte", nul, "binary"),
        log_case("pressure in psi", scale(1 / 6.894757), "psi"),
        log_case("pressure in bar", scale(0.01), "bar"),
        log_case("pressure in Pa", scale(1000.0), "Pa"),
        log_case("pressure in hPa", scale(10.0), "hPa"),
        log_case("gauge pressure", scale(1.0, -101.325), "gauge"),
        log_case("robot never moves", still, "never moves"),
        log_case("shorter than a lift", short, "shorter"),
        log_case("300 MB joints.csv", huge, "cap"),
        log_case("corrupt truth.json", truth("truth.json", b"{not json"), must_accept=True),
        log_case("corrupt truth.npz", truth("truth.npz", b"PK\x03\x04garbage"), must_accept=True),
    ]

    def missing_root(tmp):
        from gompst.data.ingest import IngestConfig, ingest_directories

        try:  # typed settings, every value from conf/ (issue 18)
            from gompst.config import compose_params, settings

            cfg = settings(compose_params(), "ingest", IngestConfig, robot_name="ur5")
        except ImportError:  # an older --base: code defaults
            cfg = IngestConfig()
        ingest_directories([tmp / "nowhere"], None, cfg)

    cases.append(Case(7, "ingest: missing raw root",
                      library(missing_root, ("IngestInputError",), "nowhere")))  # fmt: skip

    # 8. real RTDE recordings
    def rtde(separator: str, dup: str | None):
        def call(tmp):
            sys.path.insert(0, str(REPO / "tests" / "data"))
            from rtde_recording import rtde_header, write_rtde_recording

            folder = raw_log(tmp)
            log = read_log(folder)
            header = rtde_header()
            if dup is not None:
                header[header.index("actual_TCP_force_0")] = dup
            write_rtde_recording(folder / "joints.csv", log.t_joint_s, log.q, log.qd,
                                 np.random.default_rng(0), separator, header)  # fmt: skip
            read_log(folder)

        label = f"{'space' if separator == ' ' else 'comma'}-separated 125-column RTDE"
        if dup is None:
            return Case(8, label, library(call, ("LogFormatError",)), must_accept=True)
        return Case(8, f"{label}, {dup} twice", library(call, ("LogFormatError",), dup))

    cases += [rtde(" ", None), rtde(",", None), rtde(" ", "actual_q_3"), rtde(",", "timestamp")]

    # 9. execute checks the trajectory against the problem
    start = np.asarray(problem_tree()["start_q"], dtype=float)

    def exec_case(label, q, t_step, *words):
        def go(tmp):
            traj_file(tmp, q, t_step)
            return cli(execute(), "traj.npz", *words)(tmp)

        return Case(9, f"execute: {label}", go)

    moved = np.tile(start, (10, 1))
    moved[:, 1] += 0.2
    jump = np.tile(start, (10, 1))
    jump[5:, 0] += 0.3
    cases += [
        exec_case("another start", moved, 0.024, "start_q"),
        exec_case("t_step off the control period", np.tile(start, (10, 1)), 0.005, "t_step"),
        exec_case("t_step 0.0241", np.tile(start, (10, 1)), 0.0241, "t_step"),
        exec_case("a step faster than the speed limit", jump, 0.024, "speed limit"),
    ]

    # 10. interrupted stages leave no litter
    def litter(tmp):
        code = (
            "import os, signal, sys\nfrom gompst.io import atomic_directory\n"
            "with atomic_directory(sys.argv[1]) as t:\n    os.kill(os.getpid(), signal.SIGKILL)\n"
        )
        subprocess.run([sys.executable, "-c", code, str(tmp / "raw")], check=False)
        from gompst.io import atomic_directory

        with atomic_directory(tmp / "raw") as t:
            (t / "x").write_text("ok")
        left = [p.name for p in tmp.iterdir() if p.name.startswith(".raw.")]
        if left:
            raise AssertionError(f"left behind: {left}")

    cases.append(Case(10, "temporaries of a killed collect", _litter_case(litter)))
    return cases


def _litter_case(fn):
    def run(tmp):
        try:
            fn(tmp)
        except AssertionError as exc:
            return Outcome("silent", str(exc))
        return Outcome("rejected", "no litter")

    return run


def _dup_meta(folder: Path) -> Path:
    text = (folder / "meta.json").read_text().rstrip().rstrip("}")
    (folder / "meta.json").write_text(text + ', "mass_kg": 9.0}\n')
    return folder


def _dup_card(path: Path) -> Path:
    card = path.with_suffix(".json")
    text = card.read_text().strip()
    card.write_text('{"h": 3, ' + text[1:])
    return path


def _load_model(path: Path):
    from gompst.learn.modelfile import load_model

    return load_model(path)


def _nan_weights(path: Path) -> Path:
    import hashlib

    import torch

    state = torch.load(path, weights_only=True)
    key = next(k for k in state if k.endswith("weight"))
    state[key].view(-1)[0] = float("nan")
    buf = io.BytesIO()
    torch.save(state, buf)
    path.write_bytes(buf.getvalue())
    return edit_card(path, weights_sha256=hashlib.sha256(buf.getvalue()).hexdigest())


def classify(case: Case, outcome: Outcome) -> str:
    if outcome.status == "traceback":
        return "traceback"
    if outcome.status == "hang":
        return "hang"
    if outcome.status == "silent":
        return "silent"
    if case.must_accept:
        return "accepted" if outcome.status == "accepted" else "wrongly rejected"
    return {"rejected": "clean", "unclear": "unclear", "accepted": "silent"}[outcome.status]


def run_corpus(seed: int, timeout: float, verbose: bool) -> dict:
    cases = corpus(np.random.default_rng(seed))
    results = []
    for case in cases:
        with tempfile.TemporaryDirectory() as name:
            tmp = Path(name)
            start = time.perf_counter()
            try:
                with time_bound(timeout):
                    outcome = case.run(tmp)
            except Timeout:
                outcome = Outcome("hang", f"> {timeout} s")
            except Exception as exc:  # the corpus's own set-up on an old version
                outcome = Outcome("traceback", f"{type(exc).__name__}: {str(exc)[:140]}")
            elapsed = time.perf_counter() - start
        verdict = classify(case, outcome)
        detail = outcome.detail.replace(str(tmp), "<tmp>")
        results.append({"class": case.klass, "case": case.name, "verdict": verdict,
                        "detail": detail, "s": round(elapsed, 2)})  # fmt: skip
        if verbose:
            print(f"{case.klass:>2} {verdict:<16} {elapsed:6.2f}s {case.name}: {outcome.detail}")
    return summarise(results)


def summarise(results: list[dict]) -> dict:
    """Counts per verdict (every verdict, zeros included) in total and per class, and the
    ``results`` (one per case: ``class``, ``case``, ``verdict``, ``detail``, ``s``)."""
    per_class: dict[int, Counter] = {}
    for r in results:
        per_class.setdefault(r["class"], Counter())[r["verdict"]] += 1
    total = Counter(r["verdict"] for r in results)
    return {
        "cases": len(results),
        "total": {v: total.get(v, 0) for v in VERDICTS},
        "per_class": {str(k): dict(v) for k, v in sorted(per_class.items())},
        "seconds": sum(r["s"] for r in results),
        "results": results,
    }


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", help="run against this commit instead of the work tree")
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds before 'hang'")
    ap.add_argument("--verbose", "-v", action="store_true")
    record.add_record_argument(ap, "adversarial")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    started = record.start()
    if args.base:
        with tempfile.TemporaryDirectory(prefix="gompst-base-") as tree:
            archive = subprocess.run(["git", "-C", str(REPO), "archive", args.base],
                                     check=True, capture_output=True).stdout  # fmt: skip
            subprocess.run(["tar", "-x", "-C", tree], input=archive, check=True)
            env = dict(
                os.environ,
                PYTHONPATH=str(Path(tree) / "src"),
                GOMPST_CORPUS_ROOT=tree,
                GOMPST_BASE_COMMIT=args.base,
            )
            rest = [a for a in (argv or sys.argv[1:]) if a != args.base and a != "--base"]
            return subprocess.run(
                [sys.executable, __file__, *rest], env=env, check=False
            ).returncode
    summary = run_corpus(args.seed, args.timeout, args.verbose)
    summary["tree"] = os.environ.get("GOMPST_BASE_COMMIT", "work tree")
    print(f"{summary['cases']} malformed or real-world inputs ({REPO_ROOT})")
    for klass, counts in summary["per_class"].items():
        print(f"  class {klass:>2}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    print("  total   : " + ", ".join(f"{k} {v}" for k, v in summary["total"].items()))
    out = record.write_record(args.record, summary, started)
    print(json.dumps({k: v for k, v in out.items() if k != "results"}, sort_keys=True))
    return 0


#: The tree whose code and configuration face the corpus (``--base`` sets it for the child).
REPO_ROOT = Path(os.environ.get("GOMPST_CORPUS_ROOT", REPO))
PROBLEMS = REPO_ROOT / "conf" / "problem" / "files"

if __name__ == "__main__":
    logging.disable(logging.CRITICAL)  # warnings of accepted inputs would drown the table
    sys.exit(main())
