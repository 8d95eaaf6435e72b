"""Trajectory files (``.npz``): waypoints at a fixed ``t_step`` plus planner metadata."""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gompst.io import atomic_path

TRAJECTORY_SCHEMA_VERSION = 1
#: Size cap of a trajectory file [bytes], checked before reading: a 6 s plan at 8 ms is ~50 kB.
MAX_TRAJECTORY_BYTES = 64 * 1024 * 1024


class TrajectoryFileError(ValueError):
    """A trajectory file is missing, corrupt or malformed; names the file and the field."""


@dataclass(frozen=True)
class Trajectory:
    """Waypoints ``t = 0..H`` at spacing ``t_step_s``; ``q, qd, qdd`` each (H+1, 6) in rad, rad/s,
    rad/s². ``metadata`` is a JSON-serialisable dict (planner, problem, mass, d_safe, …)."""

    t_step_s: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.q.shape[0]
        for name in ("q", "qd", "qdd"):
            arr = getattr(self, name)
            if arr.ndim != 2 or arr.shape != (n, 6):
                raise ValueError(f"{name} must be (H+1, 6) like q {self.q.shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or inf")
        if not (np.isfinite(self.t_step_s) and self.t_step_s > 0):
            raise ValueError(f"t_step_s must be a finite number > 0, got {self.t_step_s}")

    @property
    def horizon(self) -> int:
        """H: the number of steps (waypoints minus one)."""
        return self.q.shape[0] - 1

    @property
    def motion_time_s(self) -> float:
        return self.horizon * self.t_step_s

    @property
    def times_s(self) -> np.ndarray:
        return np.arange(self.q.shape[0]) * self.t_step_s

    def time_scaled(self, factor: float) -> Trajectory:
        """The same path ``factor`` times slower (``factor`` > 1) or faster: waypoint spacing
        × factor, velocities / factor, accelerations / factor² (jerk / factor³)."""
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"time-scaling factor must be a positive number, got {factor}")
        return Trajectory(
            t_step_s=self.t_step_s * factor,
            q=self.q.copy(),
            qd=self.qd / factor,
            qdd=self.qdd / factor**2,
            metadata={**self.metadata, "time_scale": float(factor)},
        )

    def save(self, path: Path | str) -> None:
        """Write the ``.npz`` file atomically (:func:`gompst.io.atomic_path`)."""
        with atomic_path(Path(path)) as tmp, tmp.open("wb") as fh:
            self._write(fh)

    def to_bytes(self) -> bytes:
        """The contents of the ``.npz`` file :meth:`save` writes (e.g. to send it elsewhere)."""
        buffer = io.BytesIO()
        self._write(buffer)
        return buffer.getvalue()

    def _write(self, fh) -> None:
        meta = json.dumps(
            {"schema_version": TRAJECTORY_SCHEMA_VERSION, **self.metadata}, sort_keys=True
        )
        np.savez(
            fh,
            t_step=np.float64(self.t_step_s),
            q=self.q,
            qd=self.qd,
            qdd=self.qdd,
            metadata=np.array(meta),
        )

    @classmethod
    def load(cls, path: Path | str) -> Trajectory:
        from gompst.inputfiles import InputFileError, load_json_text, read_bytes_capped

        path = Path(path)
        if not path.exists():
            raise TrajectoryFileError(f"{path}: trajectory file not found")
        try:
            data = read_bytes_capped(path, MAX_TRAJECTORY_BYTES)
        except InputFileError as exc:
            raise TrajectoryFileError(str(exc)) from None
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:
                missing = [k for k in ("t_step", "q", "qd", "qdd") if k not in npz.files]
                if missing:
                    raise TrajectoryFileError(f"{path}: missing field(s) {', '.join(missing)}")
                arrays = {k: np.asarray(npz[k], dtype=float) for k in ("q", "qd", "qdd")}
                t_step = float(npz["t_step"])
                metadata = (
                    load_json_text(str(npz["metadata"]), f"{path}: field 'metadata'")
                    if "metadata" in npz.files
                    else {}
                )
        except TrajectoryFileError:
            raise
        except (
            zipfile.BadZipFile,
            OSError,
            ValueError,
            EOFError,
            KeyError,
            TypeError,
        ) as exc:
            raise TrajectoryFileError(f"{path}: not a readable trajectory .npz ({exc})") from exc
        if not isinstance(metadata, dict):
            raise TrajectoryFileError(f"{path}: field 'metadata' must be a JSON object")
        version = metadata.pop("schema_version", TRAJECTORY_SCHEMA_VERSION)
        if version != TRAJECTORY_SCHEMA_VERSION:
            raise TrajectoryFileError(f"{path}: field 'schema_version' is {version}, expected 1")
        try:
            return cls(t_step_s=t_step, metadata=metadata, **arrays)
        except ValueError as exc:
            raise TrajectoryFileError(f"{path}: {exc}") from exc
