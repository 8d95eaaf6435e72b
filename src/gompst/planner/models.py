"""Suction model files kept loaded between plans: :class:`ModelCache`.

A plan reads its suction model from a file (the learned ``.pt`` with its JSON card, or the
analytic ``.json``). A process that plans many requests (``gompst serve``) keeps each loaded
model and reuses it while the file is unchanged: the key of an entry is the resolved path and
the modification time (ns) and size of every file the model is read from, so a file replaced
on disk — by ``dvc repro``, say — is loaded again on the next request that names it.
A model loaded once and reused gives the same constraint as one loaded per plan: the
constraint copies the network (``LearnedSuctionConstraint``) or reads the fits only.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ModelCache"]


def _file_key(path: Path) -> tuple[str, int, int]:
    st = os.stat(path)
    return (str(path), st.st_mtime_ns, st.st_size)


@dataclass
class ModelCache:
    """Loaded model files (a :class:`gompst.planner.presets.ModelSource`), keyed by resolved
    path, mtime and size; at most ``max_entries`` (least recently used evicted). ``loads``
    counts files read, ``hits`` requests served from memory. Not thread-safe (the service plans
    one request at a time)."""

    max_entries: int = 16
    loads: int = 0
    hits: int = 0
    _entries: OrderedDict = field(default_factory=OrderedDict)

    def learned(self, path: Path):
        """The :class:`gompst.learn.modelfile.LoadedModel` of ``path`` (its card next to it);
        raises ``ModelFileError`` like :func:`gompst.learn.modelfile.load_model`."""
        from gompst.learn.modelfile import card_path_for, load_model

        path = Path(path).resolve()
        try:
            key = ("learned", _file_key(path), _file_key(card_path_for(path)))
        except OSError:  # a file is missing: the loader raises naming it (nothing to cache)
            return load_model(path)
        return self._get(key, lambda: load_model(path))

    def analytic(self, path: Path):
        """The :class:`gompst.constraints.analytic.AnalyticModels` of ``path``; raises
        ``ValueError`` naming the file like
        :func:`gompst.constraints.analytic.load_analytic_models`."""
        from gompst.constraints.analytic import load_analytic_models

        path = Path(path).resolve()
        try:
            key = ("analytic", _file_key(path))
        except OSError as exc:
            raise ValueError(f"{path}: {exc.strerror or exc}") from None
        return self._get(key, lambda: load_analytic_models(path))

    def _get(self, key: tuple, load) -> Any:
        value = self._entries.get(key)
        if value is not None:
            self.hits += 1
            self._entries.move_to_end(key)
            return value
        value = load()
        self.loads += 1
        # an older version of the same file is stale for good: drop it now, not by eviction
        for old in [k for k in self._entries if k[0] == key[0] and k[1][0] == key[1][0]]:
            del self._entries[old]
        self._entries[key] = value
        while len(self._entries) > self.max_entries:
            self._entries.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self._entries)
