"""The Ray backend of :func:`gompst.parallel.run_chunks` (``experiment.backend: ray``).

Before any case runs, :func:`connect` reaches the cluster of ``ray.address`` and
:func:`check_cluster` asks every node for its ``gompst`` and ``ray`` versions and whether it sees
the working directory and the batch's folders (the nodes must share the filesystem the
pipeline's data lives on, at the same path: DVC tracks the outputs where the driver sees them).
Then :func:`run_on_ray` starts one actor per worker (one CPU each); every actor builds the job's
state once (``BatchJob.setup``: robot model, compiled QPs, MuJoCo scenes) and is handed one case
at a time. A finished case's rows are back on the driver as soon as it finishes; a worker that
dies costs only the case it was running, which is re-run on a fresh actor up to
``ray.max_retries`` times and then becomes an error row (``on_chunk_error``); nothing is dropped.
``ray`` is imported only here and only when the backend is used (the optional extra
``gompst[ray]``).
"""

from __future__ import annotations

import logging
import os
import socket
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from gompst.parallel import BatchJob, RaySettings, Row, limit_threads

logger = logging.getLogger(__name__)

T = TypeVar("T")
#: seconds to wait for a worker to start (imports, per-worker state) before the batch gives up on it
ACTOR_START_TIMEOUT_S = 600.0
#: seconds a node may take to answer the version probe
PROBE_TIMEOUT_S = 120.0


class ClusterError(RuntimeError):
    """The Ray cluster cannot run the batch (unreachable, wrong versions, no shared folders)."""


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ClusterError(
            "config key 'experiment.backend' is 'ray' but the ray package is not installed "
            "(pip install -e '.[ray]')"
        ) from None
    return ray


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Raise :class:`ClusterError` naming ``ray.address`` unless ``host:port`` accepts a TCP
    connection (``auto`` is left to ``ray.init``)."""
    if address == "auto":
        return
    host, _, port = address.rpartition(":")
    try:
        port_number = int(port)
    except ValueError:
        raise ClusterError(f"config key 'ray.address': {address!r} is not host:port") from None
    try:
        with socket.create_connection((host, port_number), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ClusterError(
            f"config key 'ray.address': no Ray head answers at {address} ({exc}); start one "
            "with `ray start --head` or point ray.address at a running head node"
        ) from None


def connect(settings: RaySettings) -> bool:
    """Connect this process to the cluster of ``settings.address`` (unless it already is, e.g.
    to a ``ray.init(num_cpus=...)`` of its own); returns whether it connected here (the caller
    then disconnects). Raises :class:`ClusterError` naming ``ray.address``."""
    ray = _ray()
    check_reachable(settings.address)
    if ray.is_initialized():
        return False
    try:
        ray.init(
            address=settings.address,
            runtime_env=settings.runtime_env or None,
            logging_level=logging.WARNING,
        )
    except (ConnectionError, RuntimeError) as exc:  # no cluster found / version mismatch
        raise ClusterError(f"config key 'ray.address' ({settings.address!r}): {exc}") from None
    return True


@dataclass(frozen=True)
class NodeReport:
    """What one node answered: its address, package versions (None: not installed) and the
    folders it does not see."""

    address: str
    versions: dict[str, str | None]
    missing_paths: tuple[str, ...]


def node_reports(paths: Sequence[str]) -> list[NodeReport]:
    """Probe every alive node with CPUs: ``gompst``/``ray`` versions and which of ``paths`` it
    does not see. The probes are standard-library functions (pickled by reference to the
    standard library), so a node without gompst answers instead of failing to unpickle."""
    import importlib.metadata

    ray = _ray()
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    version = ray.remote(num_cpus=0)(importlib.metadata.version)
    isdir = ray.remote(num_cpus=0)(os.path.isdir)
    nodes = [n for n in ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) > 0]
    if not nodes:
        raise ClusterError("config key 'ray.address': the Ray cluster has no node with a CPU")
    reports = []
    for node in nodes:
        on_node = {"scheduling_strategy": NodeAffinitySchedulingStrategy(node["NodeID"], False)}
        v_refs = {pkg: version.options(**on_node).remote(pkg) for pkg in ("gompst", "ray")}
        p_refs = {path: isdir.options(**on_node).remote(path) for path in paths}
        versions: dict[str, str | None] = {}
        for pkg, ref in v_refs.items():
            try:
                versions[pkg] = ray.get(ref, timeout=PROBE_TIMEOUT_S)
            except ray.exceptions.RayTaskError:  # PackageNotFoundError on the node
                versions[pkg] = None
        missing = tuple(p for p, ref in p_refs.items() if not ray.get(ref, timeout=PROBE_TIMEOUT_S))
        address = node.get("NodeManagerAddress", node["NodeID"])
        reports.append(NodeReport(address, versions, missing))
    return reports


def cluster_problems(reports: Sequence[NodeReport], expected: dict[str, str]) -> list[str]:
    """What keeps the nodes of ``reports`` from running this driver's batch (empty: nothing):
    a package version other than ``expected`` (e.g. ``{"gompst": "0.1.0", "ray": "2.61.0"}``)
    or a folder the node does not see."""
    problems = []
    for report in reports:
        for pkg, want in expected.items():
            got = report.versions.get(pkg)
            if got != want:
                found = "is not installed" if got is None else f"is {got}"
                problems.append(f"node {report.address}: {pkg} {found}, this driver has {want}")
        for path in report.missing_paths:
            problems.append(
                f"node {report.address}: does not see {path} (the nodes need the project's "
                "data on a shared filesystem at the same path)"
            )
    return problems


def check_cluster(paths: Sequence[str]) -> None:
    """Raise :class:`ClusterError` listing every node that lacks this driver's ``gompst`` /
    ``ray`` version or one of ``paths`` (absolute folders)."""
    import gompst

    ray = _ray()
    expected = {"gompst": gompst.__version__, "ray": ray.__version__}
    problems = cluster_problems(node_reports(paths), expected)
    if problems:
        raise ClusterError(
            "the Ray cluster cannot run this batch (docs/scaling.md: install the pinned package "
            "on every node or set ray.runtime_env):\n  " + "\n  ".join(problems)
        )


class CaseWorker:
    """A Ray actor's body: works in the driver's directory with one torch thread, builds the
    job's state once (:meth:`ready`) and runs cases with it (:meth:`run`)."""

    def __init__(self, job: BatchJob[Any], context: Any, cwd: str) -> None:
        os.chdir(cwd)  # the job's relative paths (conf/, data/) are the driver's
        limit_threads(1)
        self._job = job
        self._context = context
        self._state: Any = None

    def ready(self) -> int:
        """Build the per-worker state; returns this worker's process id."""
        self._state = self._job.setup(self._context)
        return os.getpid()

    def run(self, cases: list[Any]) -> list[Row]:
        return self._job.run(self._state, cases)


def run_on_ray(
    job: BatchJob[T],
    context: Any,
    items: list[T],
    settings: RaySettings,
    desc: str,
    on_chunk_error: Callable[[list[T], BaseException], list[Row]] | None,
    shared_paths: Sequence[str] = (),
    progress: bool = True,
) -> list[Row]:
    """Run ``job`` over ``items`` on the cluster of ``settings`` (module docstring); rows in
    completion order. Raises :class:`ClusterError` before any case runs when the cluster is
    unreachable or unfit, and when every worker is gone with cases left and no
    ``on_chunk_error`` to report them."""
    ray = _ray()
    started_here = connect(settings)
    try:
        cwd = os.getcwd()
        check_cluster([cwd, *(_existing_ancestor(p) for p in shared_paths)])
        dispatch = _Dispatch(ray, job, context, items, settings, desc, on_chunk_error, cwd)
        return dispatch.run(progress)
    finally:
        if started_here:
            ray.shutdown()


def _existing_ancestor(path: str) -> str:
    """``path`` made absolute, or its nearest ancestor that exists (a folder the batch creates)."""
    folder = os.path.abspath(path)
    while not os.path.isdir(folder) and os.path.dirname(folder) != folder:
        folder = os.path.dirname(folder)
    return folder


class _Dispatch:
    """One batch on the cluster: a pool of actors, a queue of case indices, the attempts of each."""

    def __init__(
        self,
        ray: Any,
        job: BatchJob[Any],
        context: Any,
        items: list[Any],
        settings: RaySettings,
        desc: str,
        on_chunk_error: Callable[[list[Any], BaseException], list[Row]] | None,
        cwd: str,
    ) -> None:
        self.ray, self.items, self.settings, self.desc = ray, items, settings, desc
        self.on_chunk_error = on_chunk_error
        cpus = int(ray.cluster_resources().get("CPU", 0))
        limit = settings.max_workers if settings.max_workers is not None else cpus
        self.size = max(1, min(limit, len(items)))
        self.actor_class = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(CaseWorker)
        self.args = (job, ray.put(context), cwd)
        self.attempts = [0] * len(items)
        self.pending: deque[int] = deque(range(len(items)))
        self.idle: list[Any] = []
        self.starting: dict[Any, Any] = {}  # ready() ref -> actor
        self.running: dict[Any, tuple[Any, int]] = {}  # run() ref -> (actor, case index)
        self.actors: list[Any] = []
        # workers that die while starting (not in a case) are replaced this many times at most
        self.start_failures_left = self.size * (settings.max_retries + 1)
        self.rows: list[Row] = []

    def _start_actor(self) -> None:
        actor = self.actor_class.remote(*self.args)
        self.actors.append(actor)
        self.starting[actor.ready.remote()] = actor

    def _fail(self, indices: list[int], exc: BaseException) -> None:
        cases = [self.items[i] for i in indices]
        if self.on_chunk_error is None:
            raise exc
        logger.error("%d %s case(s) not run: %r", len(cases), self.desc, exc)
        self.rows.extend(self.on_chunk_error(cases, exc))

    def run(self, progress: bool) -> list[Row]:
        from tqdm import tqdm

        RayActorError = self.ray.exceptions.RayActorError
        try:
            for _ in range(self.size):
                self._start_actor()
            bar = tqdm(
                total=len(self.items),
                desc=self.desc,
                unit="case",
                leave=False,
                disable=not progress,
            )
            with bar:
                while self.pending or self.running:
                    while self.pending and self.idle:
                        actor, index = self.idle.pop(), self.pending.popleft()
                        self.running[actor.run.remote([self.items[index]])] = (actor, index)
                    waiting = [*self.running, *self.starting]
                    if not waiting:
                        self._fail(list(self.pending), ClusterError("no Ray worker is left"))
                        self.pending.clear()
                        break
                    timeout = None if self.running else ACTOR_START_TIMEOUT_S
                    done, _ = self.ray.wait(waiting, num_returns=1, timeout=timeout)
                    if not done:
                        reason = f"no Ray worker started within {ACTOR_START_TIMEOUT_S:.0f} s"
                        self._fail(list(self.pending), ClusterError(reason))
                        self.pending.clear()
                        break
                    ref = done[0]
                    if ref in self.starting:
                        actor = self.starting.pop(ref)
                        try:
                            self.ray.get(ref)
                        except RayActorError as exc:
                            logger.warning("a %s worker died while starting: %s", self.desc, exc)
                            if self.start_failures_left > 0:
                                self.start_failures_left -= 1
                                self._start_actor()
                            continue
                        self.idle.append(actor)
                        continue
                    actor, index = self.running.pop(ref)
                    try:
                        self.rows.extend(self.ray.get(ref))
                        self.idle.append(actor)
                    except RayActorError as exc:
                        if not self._worker_died(index, exc):
                            continue
                    except Exception as exc:  # the job raised outside its per-case handling
                        self.idle.append(actor)
                        self._fail([index], exc)
                    bar.update(1)
        finally:
            for actor in self.actors:
                self.ray.kill(actor)
        return self.rows

    def _worker_died(self, index: int, exc: BaseException) -> bool:
        """The worker running case ``index`` died: re-run the case on a fresh worker, or report
        it once it has killed ``max_retries + 1`` workers; returns whether it was reported."""
        self.attempts[index] += 1
        reported = self.attempts[index] > self.settings.max_retries
        if reported:
            logger.error("a %s case killed %d workers: %s", self.desc, self.attempts[index], exc)
            self._fail([index], exc)
        else:
            logger.warning("a %s worker died (%s): re-running its case", self.desc, exc)
            self.pending.appendleft(index)
        if self.pending:
            self._start_actor()
        return reported
