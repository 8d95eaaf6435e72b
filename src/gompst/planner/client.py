"""``gompst plan --server URL``: the plan made by a running ``gompst serve`` (docs/serve.md).

The client reads the problem file itself and sends it inline (the service may run on another
machine, or in another working directory); a relative ``--model`` is made absolute against the
client's working directory and names a file on the service's machine. It asks for the
trajectory in the answer (``return_trajectory``) and writes ``--out`` itself, atomically, so
``--out`` means what it means without ``--server``. Output: the service's JSON object (the
payload of ``gompst plan`` plus ``exit_code``; ``out`` is the file this client wrote); the exit
code is the service's. A service that cannot be reached, or answers something that is not its
protocol, is exit 2 naming the URL.

This path imports neither the planner nor torch, pinocchio or cvxpy: a request costs the
interpreter's start, the HTTP round trip and the plan on the warm service.
"""

from __future__ import annotations

import argparse
import base64
import binascii
import json
import os
import sys
import urllib.error
import urllib.parse
import urllib.request
from http.client import HTTPException
from typing import Any

from gompst.cli import (
    EXIT_BAD_INPUT,
    EXIT_INFEASIBLE,
    EXIT_INTERNAL_ERROR,
    EXIT_OK,
    BadInput,
    CommandResult,
    check_output_file,
)
from gompst.planner.commands import check_preset_options

__all__ = ["MAX_PROBLEM_BYTES", "REQUEST_TIMEOUT_S", "plan_remote", "post_json"]

#: Size cap of the problem file read by the client: ``gompst.problem.MAX_PROBLEM_BYTES`` (kept
#: equal by a test; not imported, because ``gompst.problem`` loads pinocchio).
MAX_PROBLEM_BYTES = 1024 * 1024
#: How long the client waits for an answer [s]: a plan queued behind others waits its turn.
REQUEST_TIMEOUT_S = 600.0


def _base_url(text: str) -> str:
    parts = urllib.parse.urlsplit(text.strip())
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise BadInput(f"--server {text}: must be an http:// URL such as http://127.0.0.1:8765")
    return urllib.parse.urlunsplit((parts.scheme, parts.netloc, parts.path.rstrip("/"), "", ""))


def post_json(
    url: str, body: dict[str, Any], timeout_s: float = REQUEST_TIMEOUT_S
) -> tuple[int, dict[str, Any]]:
    """POST ``body`` as JSON to ``url``; the HTTP status and the JSON object answered (4xx and
    5xx answers included). Raises :class:`BadInput` naming ``url`` when there is no answer or
    it is not a JSON object."""
    data = json.dumps(body).encode()
    request = urllib.request.Request(
        url, data=data, method="POST", headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(request, timeout=timeout_s) as response:
            status, raw = response.status, response.read()
    except urllib.error.HTTPError as exc:  # an answer all the same: the service's error object
        status, raw = exc.code, exc.read()
    except urllib.error.URLError as exc:
        reason = getattr(exc.reason, "strerror", None) or exc.reason
        raise BadInput(f"--server {url}: cannot connect ({reason})") from None
    except TimeoutError:
        raise BadInput(f"--server {url}: no answer within {timeout_s:g} s") from None
    except (OSError, HTTPException) as exc:
        raise BadInput(f"--server {url}: connection failed ({type(exc).__name__}: {exc})") from None
    try:
        payload = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise BadInput(f"--server {url}: HTTP {status} answer is not JSON") from None
    if not isinstance(payload, dict):
        raise BadInput(f"--server {url}: HTTP {status} answer is not a JSON object")
    return status, payload


def _read_problem(path) -> Any:
    from gompst.inputfiles import InputFileError, load_yaml_file

    if not path.exists():
        raise BadInput(f"problem file {path}: field '<file>': problem file not found")
    try:
        return load_yaml_file(path, MAX_PROBLEM_BYTES)
    except InputFileError as exc:
        raise BadInput(f"problem file {path}: field '<file>': {exc.reason}") from None


def plan_remote(args: argparse.Namespace) -> CommandResult:
    """``gompst plan`` with ``--server`` (see the module docstring)."""
    from gompst.io import atomic_write_bytes

    url = _base_url(args.server) + "/plan"
    if args.params is not None:
        raise BadInput("--params does not apply with --server (the service plans with its own)")
    if args.warm_start is not None:
        raise BadInput(
            "--warm-start does not apply with --server (start the service with gompst serve "
            "--warm-start)"
        )
    check_preset_options(args.planner, args.model, args.d_safe)
    check_output_file(args.out, "--out")
    body = {
        "problem": _read_problem(args.problem),
        "problem_source": str(args.problem),
        "planner": args.planner,
        "model": None if args.model is None else os.path.abspath(args.model),
        "mass": args.mass,
        "d_safe": args.d_safe,
        "t_step": args.t_step,
        "return_trajectory": True,
    }
    _, payload = post_json(url, {k: v for k, v in body.items() if v is not None})
    exit_code = payload.get("exit_code")
    if exit_code not in (EXIT_OK, EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_INTERNAL_ERROR):
        raise BadInput(f"--server {url}: not an answer of gompst serve (no valid exit_code)")
    npz = payload.pop("trajectory_npz_b64", None)
    if exit_code == EXIT_OK:
        if not isinstance(npz, str):
            raise BadInput(f"--server {url}: a feasible answer without the trajectory")
        try:
            data = base64.b64decode(npz, validate=True)
        except (binascii.Error, ValueError):
            raise BadInput(f"--server {url}: the trajectory in the answer is not base64") from None
        try:
            atomic_write_bytes(args.out, data)
        except OSError as exc:  # checked before the request; the folder can vanish meanwhile
            raise BadInput(f"--out {args.out}: cannot write ({exc.strerror or exc})") from None
        payload["out"] = str(args.out)
    elif "error" in payload:
        # the command's contract: the message on stderr, the JSON object on stdout
        print(f"gompst plan: error: {payload['error']} (from {url})", file=sys.stderr)
    return CommandResult(payload, exit_code)
