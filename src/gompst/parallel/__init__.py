"""Fan-out of independent cases over workers: a local process pool or a Ray cluster.

Every batch of the pipeline (collection walks, plans, evaluations, cell targets) goes through
:func:`run_chunks`. The backend comes from the configuration (:func:`backend_from_config`):

* ``experiment.backend: local`` (the default): cases are split into chunks; each chunk runs in a
  fresh ``spawn`` process (no fork of a process holding MuJoCo / torch / CVXPY state) that builds
  the job's per-worker state once per chunk and handles its cases one by one;
* ``experiment.backend: ray``: one Ray actor per worker builds the state once and is handed one
  case at a time (:mod:`gompst.parallel.raycluster`; ``ray.address`` names the cluster).

A case that raises becomes a row carrying the error (the job's own ``try``), a worker that dies
turns its cases into rows through ``on_chunk_error`` (or the batch fails): no case is dropped
silently. Results never depend on the backend, the number of workers or the scheduling: every
case's randomness derives from the case itself, and callers sort the rows.
"""

from __future__ import annotations

import logging
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from gompst.config import ConfigError, get, settings

logger = logging.getLogger(__name__)

T = TypeVar("T")
Row = dict[str, Any]
BACKENDS = ("local", "ray")


def _context_is_state(context: Any) -> Any:
    return context


@dataclass(frozen=True)
class BatchJob(Generic[T]):
    """A batch's work: ``setup(context) -> state`` builds what a worker needs for every case
    (robot model, compiled QPs, MuJoCo scenes; once per worker process or Ray actor),
    ``run(state, cases) -> rows`` handles cases. Both must be module-level functions (they are
    pickled by reference)."""

    run: Callable[[Any, list[T]], list[Row]]
    setup: Callable[[Any], Any] = _context_is_state


@dataclass(frozen=True)
class RaySettings:
    """The ``ray`` group. ``address``: ``auto`` (the cluster ``ray start`` runs on this machine,
    or ``RAY_ADDRESS``) or the head's ``host:port``; ``max_workers``: actors (one CPU each;
    None: one per CPU of the cluster); ``max_retries``: times a case is re-run after its worker
    died before it becomes an error row; ``runtime_env``: passed to ``ray.init`` (e.g.
    ``{pip: [...]}``; empty: the nodes' own environment)."""

    address: str
    max_workers: int | None
    max_retries: int
    runtime_env: dict[str, Any]

    def __post_init__(self) -> None:
        if not self.address.strip():
            raise ValueError("'address' must be 'auto' or host:port")
        if self.address != "auto" and ":" not in self.address:
            raise ValueError(f"'address' must be 'auto' or host:port, got {self.address!r}")
        if self.max_workers is not None and self.max_workers < 1:
            raise ValueError(f"'max_workers' must be >= 1 or null, got {self.max_workers}")
        if self.max_retries < 0:
            raise ValueError(f"'max_retries' must be >= 0, got {self.max_retries}")


@dataclass(frozen=True)
class Backend:
    """Where a batch runs: ``kind`` ``local`` (``workers`` spawned processes; 1: in this
    process) or ``ray`` (``ray`` settings; ``workers`` is then unused)."""

    kind: str = "local"
    workers: int = 1
    ray: RaySettings | None = None

    def __post_init__(self) -> None:
        if self.kind not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.kind!r}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.kind == "ray" and self.ray is None:
            raise ValueError("the ray backend needs its settings (the 'ray' group)")


def backend_from_config(cfg: Any, workers: int) -> Backend:
    """The backend of ``experiment.backend`` (``local`` with ``workers`` processes, or ``ray``
    with the ``ray`` group). Raises :class:`ConfigError` naming the key."""
    kind = get(cfg, "experiment.backend", str)
    if kind not in BACKENDS:
        raise ConfigError(
            f"config key 'experiment.backend': must be one of {BACKENDS}, got {kind!r}"
        )
    ray = settings(cfg, "ray", RaySettings) if kind == "ray" else None
    return Backend(kind, workers, ray)


def chunked(items: Sequence[T], n_chunks: int) -> list[list[T]]:
    """Split ``items`` round-robin into at most ``n_chunks`` non-empty lists (order kept per chunk).

    Round-robin spreads expensive neighbouring cases (e.g. the same problem at several masses)
    over the workers.
    """
    if n_chunks < 1:
        raise ValueError(f"n_chunks must be >= 1, got {n_chunks}")
    chunks: list[list[T]] = [[] for _ in range(min(n_chunks, len(items)))]
    for i, item in enumerate(items):
        chunks[i % len(chunks)].append(item)
    return chunks


def limit_threads(threads: int = 1) -> None:
    """Limit torch / OpenMP intra-op threads in a worker process (called by the workers of a
    parallel batch, so that N workers use N cores instead of N × cores). Before torch is imported
    this sets ``OMP_NUM_THREADS`` (read at import); afterwards it calls ``torch.set_num_threads``.
    """
    import os
    import sys

    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    else:
        os.environ["OMP_NUM_THREADS"] = str(threads)


def as_job(worker: BatchJob[T] | Callable[[Any, list[T]], list[Row]]) -> BatchJob[T]:
    """A plain ``worker(context, cases)`` is the job whose state is the context itself."""
    return worker if isinstance(worker, BatchJob) else BatchJob(run=worker)


def run_chunks(
    worker: BatchJob[T] | Callable[[Any, list[T]], list[Row]],
    context: Any,
    items: Sequence[T],
    workers: int = 1,
    chunks_per_worker: int = 4,
    desc: str = "cases",
    on_chunk_error: Callable[[list[T], BaseException], list[Row]] | None = None,
    backend: Backend | None = None,
    shared_paths: Sequence[str] = (),
    progress: bool = True,
) -> list[Row]:
    """Run the job over ``items``; rows in completion order (callers sort them).

    ``worker``: a :class:`BatchJob` or a module-level ``worker(context, cases)``; ``context``
    must be picklable. ``backend`` (default: local with ``workers``) decides where: locally with
    one worker everything runs in this process (no pickling); otherwise each worker limits torch
    to one thread (:func:`limit_threads`). ``on_chunk_error(cases, exc)`` turns cases whose
    worker died (a crashed process: ``BrokenProcessPool``; on Ray, a case that killed its worker
    more than ``ray.max_retries`` times) into error rows; without it the exception propagates.
    ``shared_paths``: folders the workers read or write; the Ray backend checks before any work
    that every node sees them (a cluster needs them on a shared filesystem). ``progress``: show
    a progress bar.
    Raises :class:`gompst.parallel.raycluster.ClusterError` when the Ray cluster is unusable.
    """
    backend = backend if backend is not None else Backend("local", workers)
    job = as_job(worker)
    if not items:
        return []
    if backend.kind == "ray":
        from gompst.parallel.raycluster import run_on_ray

        assert backend.ray is not None  # Backend checks it
        return run_on_ray(
            job, context, list(items), backend.ray, desc, on_chunk_error, shared_paths, progress
        )
    return _run_local(
        job, context, items, backend.workers, chunks_per_worker, desc, on_chunk_error, progress
    )


def _run_local(
    job: BatchJob[T],
    context: Any,
    items: Sequence[T],
    workers: int,
    chunks_per_worker: int,
    desc: str,
    on_chunk_error: Callable[[list[T], BaseException], list[Row]] | None,
    progress: bool,
) -> list[Row]:
    from tqdm import tqdm

    if workers == 1:
        return job.run(job.setup(context), list(items))
    chunks = chunked(items, workers * chunks_per_worker)
    rows = []
    ctx = multiprocessing.get_context("spawn")
    with (
        ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool,
        tqdm(total=len(items), desc=desc, unit="case", leave=False, disable=not progress) as bar,
    ):
        futures = {pool.submit(_in_worker, job, context, chunk): chunk for chunk in chunks}
        for future in as_completed(futures):
            chunk = futures[future]
            try:
                rows.extend(future.result())
            except Exception as exc:
                if on_chunk_error is None:
                    raise
                logger.error("a %s worker failed on %d case(s): %r", desc, len(chunk), exc)
                rows.extend(on_chunk_error(chunk, exc))
            bar.update(len(chunk))
    return rows


def _in_worker(job: BatchJob[T], context: Any, chunk: list[T]) -> list[Row]:
    limit_threads(1)
    return job.run(job.setup(context), chunk)
