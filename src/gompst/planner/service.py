"""The warm planning service behind ``gompst serve``: plan requests over local HTTP.

A :class:`PlanService` holds one :class:`gompst.planner.commands.PlanResources` (params, robot,
compiled QPs, loaded suction models) for its lifetime and plans one request at a time on one
worker thread: planning is CPU-bound and the compiled QPs carry solver state, so concurrent
requests wait in a FIFO queue (none is dropped). :class:`PlanServer` is the HTTP front
(stdlib ``ThreadingHTTPServer``: one thread per connection parses and waits, the worker plans).

Protocol (docs/serve.md):

- ``POST /plan``: a JSON object with ``gompst plan``'s options — ``problem`` (a path, or an
  inline problem in the problem-file schema), ``planner``, ``model``, ``mass``, ``d_safe``,
  ``t_step``, ``out`` — and optionally ``problem_source`` (the name used for the inline problem
  in messages) and ``return_trajectory`` (true: the ``.npz`` in the answer as base64 under
  ``trajectory_npz_b64``). The answer is ``gompst plan``'s JSON object plus ``exit_code``: HTTP
  200 for exit 0 (feasible) and exit 3 (infeasible: a valid answer, ``feasible`` false), 400 for
  exit 2 (bad input, ``{"error": ..., "exit_code": 2}`` naming the field), 500 for exit 1 (an
  internal error: a bug), 503 while shutting down (exit 2: the plan was not made).
- ``GET /health``: ``ready``, counters (``served``, ``errors``, ``qps_compiled``, …).
- ``POST /shutdown``: stop as on SIGTERM.

Shutdown (:meth:`PlanServer.stop`): stop accepting connections, let the worker finish the plan
in progress (its ``out`` file is written atomically, its answer sent), answer requests still
queued with 503, wait for every connection thread, close.
"""

from __future__ import annotations

import base64
import contextlib
import json
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from gompst.cli import (
    EXIT_BAD_INPUT,
    EXIT_INFEASIBLE,
    EXIT_INTERNAL_ERROR,
    EXIT_OK,
    BadInput,
    check_output_file,
    load_problem_or_bad_input,
    option_range_error,
)
from gompst.planner.commands import (
    PlanOptions,
    PlanResources,
    check_preset_options,
    plan_options,
)

log = logging.getLogger(__name__)

__all__ = [
    "HTTP_STATUS",
    "MAX_REQUEST_BYTES",
    "REQUEST_FIELDS",
    "PlanServer",
    "PlanService",
    "parse_plan_request",
]

#: Request fields: ``gompst plan``'s options, and two the ``--server`` client uses.
REQUEST_FIELDS = (
    "problem",
    "planner",
    "model",
    "mass",
    "d_safe",
    "t_step",
    "out",
    "problem_source",
    "return_trajectory",
)
#: HTTP status of each exit code of the answer.
HTTP_STATUS = {
    EXIT_OK: HTTPStatus.OK,
    EXIT_INFEASIBLE: HTTPStatus.OK,
    EXIT_BAD_INPUT: HTTPStatus.BAD_REQUEST,
    EXIT_INTERNAL_ERROR: HTTPStatus.INTERNAL_SERVER_ERROR,
}
#: Size cap of a request body [bytes]: an inline problem is capped at 1 MiB like a file.
MAX_REQUEST_BYTES = 2 * 1024 * 1024


def _field(name: str) -> str:
    return f"request field '{name}'"


class RequestError(BadInput):
    """A bad request field: the message names it, ``field`` holds it (None: the whole body)."""

    def __init__(self, message: str, field_name: str | None = None) -> None:
        super().__init__(message)
        self.field = field_name


@dataclass(frozen=True)
class PlanJobRequest:
    """A parsed ``POST /plan``: the plan's options and whether to return the trajectory."""

    options: PlanOptions
    return_trajectory: bool = False


def _optional_path(raw: dict, name: str) -> Path | None:
    value = raw.get(name)
    if value is None:
        return None
    if not isinstance(value, str) or not value.strip() or "\x00" in value:
        raise RequestError(f"{_field(name)} must be a non-empty path string, got {value!r}", name)
    return Path(value)


def _optional_number(raw: dict, name: str) -> float | None:
    value = raw.get(name)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RequestError(
            f"{_field(name)} must be a number, got {type(value).__name__} {value!r}", name
        )
    why = option_range_error(name, float(value))
    if why is not None:
        raise RequestError(f"{_field(name)} {why}", name)
    return float(value)


def parse_plan_request(body: bytes) -> PlanJobRequest:
    """Parse and check a ``POST /plan`` body (UTF-8 JSON object, fields :data:`REQUEST_FIELDS`)
    as ``gompst plan`` checks its command line: types, ranges (:data:`gompst.cli.
    OPTION_RANGES`), preset options, the problem (file or inline) and the ``out`` path. Raises
    :class:`RequestError` naming the field."""
    from gompst.inputfiles import InputFileError, load_json_text
    from gompst.planner.presets import PRESETS

    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RequestError(f"request body: not UTF-8 text ({exc.reason} at {exc.start})") from None
    try:
        raw = load_json_text(text, "request body")
    except InputFileError as exc:
        raise RequestError(str(exc)) from None
    if not isinstance(raw, dict):
        raise RequestError(f"request body: must be a JSON object, got {type(raw).__name__}")
    unknown = [k for k in raw if k not in REQUEST_FIELDS]
    if unknown:
        raise RequestError(
            f"{_field(unknown[0])} is unknown (allowed: {', '.join(REQUEST_FIELDS)})", unknown[0]
        )
    planner = raw.get("planner")
    if planner is None:
        raise RequestError(f"{_field('planner')} is required", "planner")
    if planner not in PRESETS:
        raise RequestError(
            f"{_field('planner')} must be one of {', '.join(PRESETS)}, got {planner!r}", "planner"
        )
    model = _optional_path(raw, "model")
    out = _optional_path(raw, "out")
    mass, d_safe, t_step = (_optional_number(raw, k) for k in ("mass", "d_safe", "t_step"))
    source = raw.get("problem_source")
    if source is not None and not isinstance(source, str):
        raise RequestError(f"{_field('problem_source')} must be a string", "problem_source")
    back = raw.get("return_trajectory", False)
    if not isinstance(back, bool):
        raise RequestError(
            f"{_field('return_trajectory')} must be true or false", "return_trajectory"
        )
    check_preset_options(planner, model, d_safe, spell=_field)
    if out is not None:
        check_output_file(out, _field("out"))
    problem = _problem(raw.get("problem"), source)
    return PlanJobRequest(PlanOptions(problem, planner, model, mass, d_safe, t_step, out), back)


def _problem(value: Any, source: str | None):
    """The request's problem: a path read on this side, or an inline problem mapping."""
    from gompst.problem import ProblemFileError, problem_from_dict

    if value is None:
        raise RequestError(f"{_field('problem')} is required (a path or a problem)", "problem")
    if isinstance(value, str):
        if not value.strip() or "\x00" in value:
            raise RequestError(f"{_field('problem')} must be a non-empty path", "problem")
        return load_problem_or_bad_input(value)
    if not isinstance(value, dict):
        raise RequestError(
            f"{_field('problem')} must be a path or a problem mapping, got {type(value).__name__}",
            "problem",
        )
    name = source if source else "<request field 'problem'>"
    try:
        return problem_from_dict(value, name)
    except (ProblemFileError, ValueError, KeyError, TypeError) as exc:
        message = str(exc)
        raise RequestError(
            f"problem file {message}" if message.startswith(name) else f"problem {name}: {message}",
            "problem",
        ) from None


def error_payload(message: str, exit_code: int = EXIT_BAD_INPUT, **extra: Any) -> dict[str, Any]:
    """The service's error object: ``error`` (the message) and ``exit_code`` (+ ``extra``)."""
    return {"error": message, "exit_code": exit_code, **extra}


@dataclass
class _Job:
    body: bytes
    done: threading.Event = field(default_factory=threading.Event)
    status: int = HTTPStatus.INTERNAL_SERVER_ERROR
    payload: dict[str, Any] = field(default_factory=dict)

    def answer(self, status: int, payload: dict[str, Any]) -> None:
        self.status, self.payload = int(status), payload
        self.done.set()


_STOP = object()


class PlanService:
    """Plans requests on one worker thread with ``resources`` (a
    :class:`gompst.planner.commands.PlanResources`, owned from now on). :meth:`submit` is
    thread-safe and blocks until the answer; :meth:`close` finishes the plan in progress and
    refuses the rest."""

    def __init__(self, resources: PlanResources) -> None:
        self.resources = resources
        self._queue: queue.Queue = queue.Queue()
        self._lock = threading.Lock()  # the counters and the closing flag
        self._closing = False
        self._busy = False
        self._counts = {"served": 0, "feasible": 0, "infeasible": 0, "errors": 0}
        self._started = time.time()
        self._worker = threading.Thread(target=self._work, name="gompst-plan-worker", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ requests
    def submit(self, body: bytes) -> tuple[int, dict[str, Any]]:
        """The HTTP status and JSON answer of one ``POST /plan`` body (see the module text)."""
        job = _Job(body)
        with self._lock:
            closing = self._closing
            if not closing:
                self._queue.put(job)
        if closing:
            return self._refuse(job)
        job.done.wait()
        return job.status, job.payload

    def count_error(self) -> None:
        """Count an error answered outside :meth:`submit` (a malformed HTTP request)."""
        with self._lock:
            self._counts["errors"] += 1

    def health(self) -> dict[str, Any]:
        """Readiness and counters: requests ``served`` (answered with a plan, feasible or not)
        and ``errors``; QPs compiled and cached; model files loaded; the queue."""
        res = self.resources
        with self._lock:
            counts = dict(self._counts)
            ready = not self._closing
            busy = self._busy
        return {
            "ready": ready,
            **counts,
            "in_progress": busy,
            "queued": self._queue.qsize(),
            "qps_compiled": res.qp_cache.compiles,
            "qps_cached": len(res.qp_cache),
            "models_loaded": res.models.loads,
            "model_cache_hits": res.models.hits,
            "uptime_s": round(time.time() - self._started, 3),
            "pid": os.getpid(),
        }

    def close(self) -> None:
        """Refuse new requests, finish the one in progress, answer the queued ones with 503 and
        stop the worker. Idempotent."""
        with self._lock:
            self._closing = True
        self._queue.put(_STOP)
        self._worker.join()

    # ------------------------------------------------------------------ the worker
    def _refuse(self, job: _Job) -> tuple[int, dict[str, Any]]:
        self.count_error()
        job.answer(
            HTTPStatus.SERVICE_UNAVAILABLE,
            error_payload("the service is shutting down: the request was not planned"),
        )
        return job.status, job.payload

    def _work(self) -> None:
        while True:
            job = self._queue.get()
            if job is _STOP:
                break
            with self._lock:
                closing = self._closing
                self._busy = not closing
            if closing:  # queued before the shutdown, not started: not planned
                self._refuse(job)
                continue
            try:
                status, payload = self._plan(job.body)
            finally:
                with self._lock:
                    self._busy = False
            with self._lock:
                if "feasible" in payload:
                    self._counts["served"] += 1
                    self._counts["feasible" if payload["feasible"] else "infeasible"] += 1
                else:
                    self._counts["errors"] += 1
            job.answer(status, payload)
        while True:  # nothing is queued once closing is set; answer a straggler all the same
            try:
                job = self._queue.get_nowait()
            except queue.Empty:
                return
            if job is not _STOP:
                self._refuse(job)

    def _plan(self, body: bytes) -> tuple[int, dict[str, Any]]:
        from gompst.config import ConfigError

        try:
            request = parse_plan_request(body)
            outcome = plan_options(request.options, self.resources)
        except RequestError as exc:
            return HTTPStatus.BAD_REQUEST, error_payload(str(exc), **_field_key(exc))
        except (BadInput, ConfigError) as exc:
            return HTTPStatus.BAD_REQUEST, error_payload(str(exc))
        except Exception as exc:  # a bug: answered like the command's exit 1, and keep serving
            log.exception("internal error planning a request")
            message = f"internal error {type(exc).__name__}: {exc}"
            return HTTPStatus.INTERNAL_SERVER_ERROR, error_payload(
                message, EXIT_INTERNAL_ERROR, internal=True
            )
        payload = {**outcome.result.payload, "exit_code": outcome.result.exit_code}
        if request.return_trajectory and outcome.trajectory is not None:
            payload["trajectory_npz_b64"] = base64.b64encode(outcome.trajectory.to_bytes()).decode()
        return HTTP_STATUS[outcome.result.exit_code], payload


def _field_key(exc: RequestError) -> dict[str, Any]:
    return {} if exc.field is None else {"field": exc.field}


class _Handler(BaseHTTPRequestHandler):
    server: PlanServer
    # HTTP/1.0 (http.server's default): one request per connection, so no idle keep-alive
    # connection can hold up the shutdown; a client that stalls mid-request times out.
    timeout = 30.0

    def do_GET(self) -> None:
        if self.path.split("?", 1)[0] == "/health":
            self._send(HTTPStatus.OK, self.server.service.health())
        else:
            self._not_found()

    def do_POST(self) -> None:
        path = self.path.split("?", 1)[0]
        if path not in ("/plan", "/shutdown"):
            self._not_found()
            return
        if path == "/shutdown":  # no body needed (`curl -X POST` sends no Content-Length)
            self._send(HTTPStatus.OK, {"shutting_down": True})
            self.server.stop_requested.set()
            return
        body = self._body()
        if body is None:
            return
        status, payload = self.server.service.submit(body)
        self._send(status, payload)

    def _body(self) -> bytes | None:
        length = self.headers.get("Content-Length")
        if length is None or not length.strip().isdigit():
            self._error(HTTPStatus.LENGTH_REQUIRED, "request needs a Content-Length header")
            return None
        size = int(length)
        if size > MAX_REQUEST_BYTES:
            self._error(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                f"request body of {size} bytes exceeds the {MAX_REQUEST_BYTES}-byte cap",
            )
            return None
        return self.rfile.read(size)

    def _not_found(self) -> None:
        self._error(
            HTTPStatus.NOT_FOUND,
            f"no such endpoint {self.command} {self.path} (POST /plan, GET /health, "
            "POST /shutdown)",
        )

    def _error(self, status: int, message: str) -> None:
        self.server.service.count_error()
        self.close_connection = True
        self._send(status, error_payload(message))

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """http.server's own errors (a malformed request line, an unsupported method) as the
        service's JSON error object instead of an HTML page."""
        self.server.service.count_error()
        self.close_connection = True
        text = message or HTTPStatus(code).phrase
        with contextlib.suppress(OSError):  # the client may be gone already
            self._send(code, error_payload(f"bad HTTP request: {text}"))

    def _send(self, status: int, payload: dict[str, Any]) -> None:
        data = (json.dumps(payload, sort_keys=True) + "\n").encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, format: str, *args: Any) -> None:
        log.info("%s %s", self.address_string(), format % args)


class PlanServer(ThreadingHTTPServer):
    """The HTTP front of ``service`` on ``host:port`` (0: a free port; :attr:`url` says which).
    :meth:`serve_forever` answers until :attr:`stop_requested` is set and :meth:`stop` runs."""

    daemon_threads = False  # server_close() waits for every connection's answer
    block_on_close = True
    request_queue_size = 64  # the listen backlog: bursts of clients wait instead of failing

    def __init__(self, service: PlanService, host: str = "127.0.0.1", port: int = 0) -> None:
        self.service = service
        self.stop_requested = threading.Event()
        super().__init__((host, port), _Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}"

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A connection that failed outside the planner (a client gone or stalled): logged,
        not printed; the service keeps serving."""
        self.service.count_error()
        log.warning("connection from %s failed", client_address, exc_info=True)

    def stop(self) -> None:
        """Stop accepting, finish the plan in progress and answer every open request (queued
        ones with 503), then close the socket. Call from another thread than
        :meth:`serve_forever`'s."""
        self.stop_requested.set()
        self.shutdown()  # the accept loop ends; connection threads keep running
        self.service.close()
        self.server_close()  # joins the connection threads: every answer is sent
