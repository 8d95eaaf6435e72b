"""Fan-out of independent cases over worker processes, with progress and per-case isolation.

Cases are split into chunks; each chunk runs in a fresh ``spawn`` process (no fork of a process
holding MuJoCo / torch / CVXPY state) that builds its own context (robot model, compiled QPs) once
per chunk and handles its cases one by one. A case that raises becomes a row carrying the error
(``status = "error"`` and the reason) instead of stopping the batch.
"""

from __future__ import annotations

import logging
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, TypeVar

import pandas as pd
from tqdm import tqdm

from gompst.io import atomic_write_text

logger = logging.getLogger(__name__)

T = TypeVar("T")
Row = dict[str, Any]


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


def run_chunks(
    worker: Callable[[Any, list[T]], list[Row]],
    context: Any,
    items: Sequence[T],
    workers: int,
    chunks_per_worker: int = 4,
    desc: str = "cases",
    on_chunk_error: Callable[[list[T], BaseException], list[Row]] | None = None,
) -> list[Row]:
    """Run ``worker(context, chunk)`` over chunks of ``items``; rows in completion order.

    ``worker`` must be a module-level function and ``context`` picklable (spawn). With
    ``workers == 1`` everything runs in this process (no pickling), which tests use; otherwise
    each worker process limits torch to one thread (:func:`limit_threads`) before its chunk.
    ``on_chunk_error(chunk, exc)`` turns a chunk whose worker died (e.g. a crashed process:
    ``BrokenProcessPool``) into error rows; without it the exception propagates.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not items:
        return []
    if workers == 1:
        return worker(context, list(items))
    chunks = chunked(items, workers * chunks_per_worker)
    rows = []
    ctx = multiprocessing.get_context("spawn")
    with (
        ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool,
        tqdm(total=len(items), desc=desc, unit="case", leave=False) as bar,
    ):
        futures = {pool.submit(_in_worker, worker, context, chunk): chunk for chunk in chunks}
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


def _in_worker(
    worker: Callable[[Any, list[T]], list[Row]], context: Any, chunk: list[T]
) -> list[Row]:
    limit_threads(1)
    return worker(context, chunk)


def write_table(df: pd.DataFrame, path: Path | str) -> None:
    """Write a batch's table (plans, trials) atomically as CSV."""
    atomic_write_text(path, df.to_csv(index=False))
