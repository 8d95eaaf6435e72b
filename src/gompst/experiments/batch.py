"""The experiments' batch seam: :func:`gompst.parallel.run_chunks` (a local process pool or a
Ray cluster, chosen by ``experiment.backend``) and the atomic table writer.

A case that raises becomes a row carrying the error (``status = "error"`` and the reason)
instead of stopping the batch; see :mod:`gompst.parallel` for the backends.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from gompst.io import atomic_write_text
from gompst.parallel import (
    Backend,
    BatchJob,
    Row,
    backend_from_config,
    chunked,
    limit_threads,
    run_chunks,
)

__all__ = [
    "Backend",
    "BatchJob",
    "Row",
    "backend_from_config",
    "chunked",
    "limit_threads",
    "run_chunks",
    "write_table",
]


def write_table(df: pd.DataFrame, path: Path | str) -> None:
    """Write a batch's table (plans, trials) atomically as CSV."""
    atomic_write_text(path, df.to_csv(index=False))
