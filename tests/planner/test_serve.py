"""``gompst serve`` and ``gompst plan --server``: the warm service answers what the command
prints, refuses bad requests with the command's error object and keeps serving, queues
concurrent clients, and finishes the plan in progress when told to stop."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml

from gompst.cli import EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_OK, main
from gompst.config import REPO_ROOT
from gompst.planner.trajectory import Trajectory

PAPER = REPO_ROOT / "conf" / "problem" / "files"
P09 = PAPER / "transport_0.9m.yaml"
P10 = PAPER / "transport_1.0m.yaml"  # J-GOMP plans it in ~0.2 s: the cheap request
STARTUP_TIMEOUT_S = 120.0


class Service:
    """A ``gompst serve --port 0`` subprocess and its URL (read from the ready line)."""

    def __init__(self, log_dir: Path) -> None:
        self.stderr = (log_dir / "serve.err").open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gompst", "serve", "--port", "0"],
            cwd=REPO_ROOT,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            text=True,
        )
        ready: list[dict] = []
        reader = threading.Thread(
            target=lambda: ready.append(json.loads(self.proc.stdout.readline()))
        )
        reader.start()
        reader.join(STARTUP_TIMEOUT_S)
        if not ready:
            self.proc.kill()
            raise RuntimeError(f"gompst serve did not start: {(log_dir / 'serve.err').read_text()}")
        assert ready[0]["ready"] is True
        self.url = ready[0]["url"]
        assert self.url.startswith("http://127.0.0.1:")

    def post(self, path: str, body: bytes | dict) -> tuple[int, dict]:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method="POST")
        try:
            with urllib.request.urlopen(req, timeout=120) as resp:
                return resp.status, json.loads(resp.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    def health(self) -> dict:
        with urllib.request.urlopen(self.url + "/health", timeout=30) as resp:
            return json.loads(resp.read())

    def finish(self, timeout: float = 60.0) -> tuple[int, list[str]]:
        """Wait for the process; its exit code and remaining stdout lines."""
        out, _ = self.proc.communicate(timeout=timeout)
        self.stderr.close()
        return self.proc.returncode, out.strip().splitlines()


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    svc = Service(tmp_path_factory.mktemp("serve"))
    yield svc
    if svc.proc.poll() is None:
        request = urllib.request.Request(svc.url + "/shutdown", method="POST")  # no body
        with urllib.request.urlopen(request, timeout=30) as resp:
            status, answer = resp.status, json.loads(resp.read())
        assert (status, answer) == (200, {"shutting_down": True})
        code, lines = svc.finish()
        assert code == 0
        final = json.loads(lines[-1])
        assert final["ready"] is False
        assert final["stopped_by"] == "POST /shutdown"


def _cli(capsys, *argv) -> tuple[int, dict]:
    code = main(["plan", *map(str, argv)])
    payload = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    return code, payload


def _fresh_cli(*argv) -> tuple[int, dict]:
    """``gompst plan`` in a fresh process: what the service's answers are compared with byte
    for byte. Not in this process, whose plans can differ from a fresh process's in the last
    bit after other plans (docs/reproducibility.md, in-process history), and whose CPU kernels
    are not pinned (``gompst`` pins them in a process of its own: gompst.kernels)."""
    proc = subprocess.run(
        [sys.executable, "-m", "gompst", "plan", *map(str, argv)],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    return proc.returncode, json.loads(proc.stdout.strip().splitlines()[-1])


def _arrays_equal(a: Path, b: Path) -> bool:
    ta, tb = Trajectory.load(a), Trajectory.load(b)
    return ta.t_step_s == tb.t_step_s and all(
        getattr(ta, k).tobytes() == getattr(tb, k).tobytes() for k in ("q", "qd", "qdd")
    )


@pytest.mark.parametrize("preset", ["jgomp", "gompst"])
def test_service_answers_what_the_command_prints(
    service, preset, loose_shear_model_path, tmp_path, capsys
):
    options = {"planner": preset}
    if preset == "gompst":
        options.update(model=str(loose_shear_model_path), mass=1.5, d_safe=0.5)
    argv = [
        word for key, value in options.items() for word in (f"--{key}".replace("_", "-"), value)
    ]
    code, cli = _fresh_cli("--problem", P09, "--out", tmp_path / "cli.npz", *argv)
    assert code == EXIT_OK, cli
    status, served = service.post(
        "/plan", {"problem": str(P09), "out": str(tmp_path / "served.npz"), **options}
    )
    assert status == 200
    assert set(served) == set(cli) | {"exit_code"}
    assert served["exit_code"] == code
    for key in set(cli) - {"compute_time_s", "out"}:
        assert served[key] == cli[key], key
    assert served["out"] == str(tmp_path / "served.npz")
    assert _arrays_equal(tmp_path / "cli.npz", tmp_path / "served.npz")


def _inline(**changes) -> dict:
    raw = yaml.safe_load(P10.read_text())
    raw.update(changes)
    return raw


BAD_REQUESTS = [
    (b"\xff\xfe\x00garbage", None, "UTF-8"),
    (b"plan please", None, "not valid JSON"),
    (b"[1, 2]", None, "JSON object"),
    (b'{"planner": "jgomp", "planner": "jgomp", "problem": "x"}', None, "duplicate"),
    ({"planner": "jgomp", "problem": str(P10), "speed": 3}, "speed", "unknown"),
    ({"problem": str(P10)}, "planner", "required"),
    ({"planner": "rrt", "problem": str(P10)}, "planner", "must be one of"),
    ({"planner": "jgomp", "problem": str(P10), "mass": "heavy"}, "mass", "number"),
    ({"planner": "jgomp", "problem": str(P10), "mass": 9.0}, "mass", "[0.05, 5] kg"),
    ({"planner": "jgomp", "problem": str(P10), "d_safe": 0.5}, "d_safe", "gompst preset only"),
    ({"planner": "jgomp", "problem": 42}, "problem", "path or a problem"),
    ({"planner": "jgomp", "problem": "no/such/problem.yaml"}, None, "no/such/problem.yaml"),
    ({"planner": "jgomp", "problem": _inline(start_q=[1, 2])}, "problem", "start_q"),
    ({"planner": "gompst", "problem": str(P10), "model": "/no/model.pt"}, None, "/no/model.pt"),
    ({"planner": "jgomp", "problem": str(P10), "out": "/no/such/dir/t.npz"}, "out", "does not"),
]


def test_bad_requests_get_the_error_object_and_the_service_keeps_serving(service):
    errors_before = service.health()["errors"]
    for body, field, words in BAD_REQUESTS:
        status, answer = service.post("/plan", body)
        assert status == 400, (body, answer)
        assert answer["exit_code"] == EXIT_BAD_INPUT
        assert words in answer["error"], (body, answer)
        if field is not None:
            assert f"'{field}'" in answer["error"]
            assert answer.get("field", field) == field
    # bytes that are not HTTP at all: http.server's own error, as the same JSON object
    with socket.create_connection(service.url.removeprefix("http://").split(":")) as sock:
        sock.sendall(b"\x00\x01 GARBAGE \xff\r\n\r\n")
        reply = sock.makefile("rb").read().decode("latin-1")
    # no HTTP version could be read: an HTTP/0.9 answer, the body alone
    assert json.loads(reply)["exit_code"] == EXIT_BAD_INPUT
    with socket.create_connection(service.url.removeprefix("http://").split(":")) as sock:
        sock.sendall(b"PLAN me please HTTP/1.0\r\n\r\n")
        reply = sock.makefile("rb").read().decode("latin-1")
    assert reply.startswith("HTTP/1.0 400")
    assert json.loads(reply.split("\r\n\r\n", 1)[1])["exit_code"] == EXIT_BAD_INPUT
    status, answer = service.post("/nowhere", b"{}")
    assert status == 404
    assert answer["exit_code"] == EXIT_BAD_INPUT
    health = service.health()
    assert health["ready"] is True
    assert health["errors"] == errors_before + len(BAD_REQUESTS) + 3
    status, answer = service.post("/plan", {"planner": "jgomp", "problem": _inline()})
    assert status == 200
    assert answer["feasible"] is True
    assert answer["exit_code"] == EXIT_OK


def test_six_concurrent_clients_are_all_answered(service):
    body = {"planner": "jgomp", "problem": str(P10)}
    status, alone = service.post("/plan", body)
    assert status == 200
    assert alone["feasible"]
    served_before = service.health()["served"]
    with ThreadPoolExecutor(6) as pool:
        answers = list(pool.map(lambda _: service.post("/plan", body), range(6)))
    for status, answer in answers:
        assert status == 200
        for key in ("horizon", "motion_time_s", "qp_solves", "iterations", "worst_violation"):
            assert answer[key] == alone[key], key
    health = service.health()
    assert health["served"] == served_before + 6
    assert health["queued"] == 0
    assert health["in_progress"] is False


def _collision_goal_problem(tmp_path: Path) -> Path:
    """The 0.9 m problem with a box over the goal: infeasible at once (goal in collision)."""
    raw = yaml.safe_load(P09.read_text())
    goal_tool = raw["metadata"]["goal_tool_position_m"]
    raw["obstacles"].append(
        {"name": "on_goal", "center": goal_tool, "size": [0.2, 0.2, 0.2], "yaw_rad": 0.0}
    )
    path = tmp_path / "goal_in_collision.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_plan_server_exit_codes_and_out(service, tmp_path, capsys, loose_shear_model_path):
    out = tmp_path / "remote.npz"
    code, payload = _cli(
        capsys, "--server", service.url, "--problem", P10, "--planner", "jgomp", "--out", out
    )
    assert code == EXIT_OK
    assert payload["exit_code"] == EXIT_OK
    assert payload["out"] == str(out)
    assert "trajectory_npz_b64" not in payload
    code_local, local = _fresh_cli(
        "--problem", P10, "--planner", "jgomp", "--out", tmp_path / "l.npz"
    )
    assert code_local == EXIT_OK
    assert set(payload) == set(local) | {"exit_code"}
    assert _arrays_equal(out, tmp_path / "l.npz")

    # bad input found by the service (the model file) and by the client (the problem file)
    code, payload = _cli(
        capsys, "--server", service.url, "--problem", P10, "--planner", "gompst",
        "--model", tmp_path / "missing.pt", "--mass", 1.5, "--out", tmp_path / "x.npz",
    )  # fmt: skip
    assert code == EXIT_BAD_INPUT
    assert "missing.pt" in payload["error"]
    code, payload = _cli(
        capsys, "--server", service.url, "--problem", tmp_path / "none.yaml",
        "--planner", "jgomp", "--out", tmp_path / "x.npz",
    )  # fmt: skip
    assert code == EXIT_BAD_INPUT
    assert "none.yaml" in payload["error"]
    assert not (tmp_path / "x.npz").exists()

    code, payload = _cli(
        capsys, "--server", service.url, "--problem", _collision_goal_problem(tmp_path),
        "--planner", "jgomp", "--out", tmp_path / "inf.npz",
    )  # fmt: skip
    assert code == EXIT_INFEASIBLE
    assert payload["feasible"] is False
    assert "goal" in payload["reason"]
    assert not (tmp_path / "inf.npz").exists()

    unreachable = "http://127.0.0.1:9"  # the discard port: nothing listens there
    code, payload = _cli(
        capsys, "--server", unreachable, "--problem", P10, "--planner", "jgomp", "--out", out
    )
    assert code == EXIT_BAD_INPUT
    assert unreachable in payload["error"]
    code, payload = _cli(
        capsys, "--server", "ftp://x", "--problem", P10, "--planner", "jgomp", "--out", out
    )
    assert code == EXIT_BAD_INPUT
    assert "--server" in payload["error"]


def test_plan_server_client_imports_no_planner_stack(service, tmp_path):
    script = (
        "import sys; from gompst.cli import main; "
        f"code = main(['plan', '--server', {service.url!r}, '--problem', {str(P10)!r}, "
        f"'--planner', 'jgomp', '--out', {str(tmp_path / 'c.npz')!r}]); "
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'torch', 'pinocchio', 'cvxpy', "
        "'coal', 'mujoco', 'scipy', 'omegaconf', 'numpy'}); print(heavy); sys.exit(code)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == EXIT_OK, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    assert Trajectory.load(tmp_path / "c.npz").horizon > 0


def test_sigterm_mid_request_delivers_the_plan_in_progress(tmp_path, loose_shear_model_path):
    svc = Service(tmp_path)
    out = tmp_path / "first.npz"
    first = {
        "problem": str(P09), "planner": "gompst", "model": str(loose_shear_model_path),
        "mass": 1.5, "out": str(out),
    }  # fmt: skip
    answers: dict[str, tuple[int, dict]] = {}

    def send(name: str, body: dict) -> None:
        answers[name] = svc.post("/plan", body)

    def wait_for(predicate) -> dict:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            health = svc.health()
            if predicate(health):
                return health
            time.sleep(0.01)
        raise AssertionError(f"service never reached the state: {health}")

    threads = [threading.Thread(target=send, args=("first", first))]
    threads[0].start()
    wait_for(lambda h: h["in_progress"])  # the first plan (torch and the model load) is running
    second = {"problem": str(P10), "planner": "jgomp", "out": str(tmp_path / "second.npz")}
    threads.append(threading.Thread(target=send, args=("second", second)))
    threads[1].start()
    health = wait_for(lambda h: h["queued"] == 1)
    assert health["in_progress"]
    assert not out.exists()
    os.kill(svc.proc.pid, signal.SIGTERM)
    for t in threads:
        t.join(120)
    status, answer = answers["first"]
    assert status == 200
    assert answer["feasible"] is True
    assert answer["out"] == str(out)
    assert Trajectory.load(out).horizon == answer["horizon"]
    status, answer = answers["second"]  # queued, not started: refused, not dropped
    assert status == 503
    assert answer["exit_code"] == EXIT_BAD_INPUT
    assert "shutting down" in answer["error"]
    code, lines = svc.finish()
    assert code == 0
    final = json.loads(lines[-1])
    assert final["stopped_by"] == "SIGTERM"
    assert final["served"] == 1
    assert not (tmp_path / "second.npz").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_internal_error_is_answered_and_the_service_keeps_serving(monkeypatch):
    """A plan that raises (a bug) gets the command's exit-1 object with HTTP 500; the next
    request is planned."""
    from gompst.planner import session
    from gompst.planner.commands import PlanResources
    from gompst.planner.service import PlanService

    service = PlanService(PlanResources.load())
    try:
        real = session.plan
        monkeypatch.setattr(session, "plan", lambda *a, **k: 1 / 0)
        body = json.dumps({"planner": "jgomp", "problem": str(P10)}).encode()
        status, answer = service.submit(body)
        assert status == 500
        assert answer["exit_code"] == 1
        assert answer["internal"] is True
        assert "ZeroDivisionError" in answer["error"]
        monkeypatch.setattr(session, "plan", real)
        status, answer = service.submit(body)
        assert status == 200
        assert answer["feasible"] is True
        assert service.health()["errors"] == 1
        assert service.health()["served"] == 1
    finally:
        service.close()
    status, answer = service.submit(body)
    assert status == 503


def test_model_cache_reloads_a_changed_file(tmp_path, shear_model_writer):
    from gompst.learn.modelfile import ModelFileError
    from gompst.planner.models import ModelCache

    path = tmp_path / "m" / "model.pt"
    shear_model_writer(path, h=6, t_step_s=0.024)
    cache = ModelCache()
    first = cache.learned(path)
    assert cache.learned(path) is first
    assert (cache.loads, cache.hits) == (1, 1)
    shear_model_writer(path, h=6, t_step_s=0.024, threshold_m_s2=5.0)
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # a coarse clock
    second = cache.learned(path)
    assert second is not first
    assert cache.loads == 2
    assert len(cache) == 1
    weights = [p.detach().numpy() for p in second.module.parameters()]
    assert not all(
        np.array_equal(a, b.detach().numpy())
        for a, b in zip(weights, first.module.parameters(), strict=True)
    )
    with pytest.raises(ModelFileError):
        cache.learned(tmp_path / "missing.pt")


def test_client_problem_cap_equals_the_problem_files():
    from gompst.planner.client import MAX_PROBLEM_BYTES
    from gompst.problem import MAX_PROBLEM_BYTES as PROBLEM_CAP

    assert MAX_PROBLEM_BYTES == PROBLEM_CAP
