"""The learned warm start (DJ-GOMP's idea): a network that guesses a GOMP-ST plan from its request.

Input of one request (``INPUT_DEFINITION``): start and goal joints (rad, 6 each), the held mass
(kg), ``d_safe``, and a one-hot of the constraint model among the card's ``models`` (identified by
the SHA-256 of the learned model's weights). Output: the log of the answer's horizon over Ruckig's
time-optimal estimate ``H_0`` (:func:`gompst.planner.horizon.ruckig_time_optimal`), and the path
as ``knots`` joint samples at normalised times ``τ_k = k / (knots + 1)``, each as its offset from
the minimum-jerk straight line between start and goal (rad). Inputs and outputs are normalised by
buffers of the module (fitted on the training split), so the module maps physical inputs to
physical outputs.

Model files follow :mod:`gompst.learn.modelfile`: ``<stem>.pt`` (state dict, loaded with
``weights_only=True``) and ``<stem>.json`` (the card, with the SHA-256 of the weights); every
problem with them raises :class:`~gompst.learn.modelfile.ModelFileError` naming file and field.
"""

from __future__ import annotations

import hashlib
import io
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from gompst.io import atomic_write_bytes, atomic_write_json
from gompst.learn.modelfile import MAX_CARD_BYTES, MAX_WEIGHTS_BYTES, ModelFileError
from gompst.learn.modelfile import _field as _card_field  # the same typed-field check as g_θ's

__all__ = [
    "INPUT_DEFINITION",
    "WarmStartCard",
    "WarmStartNet",
    "line_profile",
    "load_warm_start",
    "path_knots",
    "request_inputs",
    "save_warm_start",
    "start_horizon",
]

INPUT_DEFINITION = "start_q6+goal_q6+mass_kg+d_safe+model_onehot"
FORMAT_VERSION = 1


def line_profile(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk blend ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` and its first two derivatives in ``τ``."""
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    dds = 60 * tau - 180 * tau**2 + 120 * tau**3
    return s, ds, dds


def path_knots(q: np.ndarray, horizon: int, knots: int) -> np.ndarray:
    """(knots, 6) offsets (rad) of the planned path ``q`` (≥ horizon + 1, 6; waypoints
    ``0..horizon``) from the minimum-jerk line between ``q[0]`` and ``q[horizon]``, at the
    normalised times ``τ_k = k / (knots + 1)``, k = 1..knots (linear interpolation between
    waypoints)."""
    tau = np.arange(1, knots + 1) / (knots + 1)
    t = np.arange(horizon + 1) / horizon
    sampled = np.stack([np.interp(tau, t, q[: horizon + 1, j]) for j in range(6)], axis=1)
    s = line_profile(tau)[0]
    line = q[0] + s[:, None] * (q[horizon] - q[0])
    return sampled - line


def start_horizon(h0, log_ratio, offset_steps: float):
    """The horizon the search starts at: ``⌈H_0 · exp(log_ratio) + offset⌉``, at least
    ``H_0 − 2`` and 1 (steps; numpy arrays or scalars, elementwise)."""
    predicted = np.ceil(np.asarray(h0) * np.exp(log_ratio) + offset_steps - 1e-9)
    return np.maximum(np.maximum(np.asarray(h0) - 2, 1), predicted).astype(np.int64)


class WarmStartNet(nn.Module):
    """ELU MLP ``(B, 14 + n_models) -> (B, 1 + 6·knots)``: log horizon ratio, path offsets.

    Normalisation buffers: ``input_mean``/``input_std`` (inputs), ``output_mean``/``output_std``
    (outputs); identity until set."""

    def __init__(self, n_models: int, knots: int, hidden_sizes: Sequence[int]) -> None:
        super().__init__()
        if n_models < 1 or knots < 1:
            raise ValueError(f"need n_models >= 1 and knots >= 1, got {n_models}, {knots}")
        hidden = [int(n) for n in hidden_sizes]
        if not hidden or any(n < 1 for n in hidden):
            raise ValueError(f"hidden_sizes must be positive integers, got {list(hidden_sizes)}")
        self.n_models = int(n_models)
        self.knots = int(knots)
        self.hidden_sizes = tuple(hidden)
        layers: list[nn.Module] = []
        width = self.n_inputs
        for n in hidden:
            layers += [nn.Linear(width, n), nn.ELU()]
            width = n
        layers.append(nn.Linear(width, self.n_outputs))
        self.net = nn.Sequential(*layers)
        self.register_buffer("input_mean", torch.zeros(self.n_inputs))
        self.register_buffer("input_std", torch.ones(self.n_inputs))
        self.register_buffer("output_mean", torch.zeros(self.n_outputs))
        self.register_buffer("output_std", torch.ones(self.n_outputs))

    @property
    def n_inputs(self) -> int:
        return 14 + self.n_models

    @property
    def n_outputs(self) -> int:
        return 1 + 6 * self.knots

    def normalised(self, x: torch.Tensor) -> torch.Tensor:
        """(B, n_inputs) physical inputs -> (B, n_outputs) normalised outputs."""
        return self.net((x - self.input_mean) / self.input_std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, n_inputs) physical inputs -> (B, n_outputs) physical outputs."""
        return self.normalised(x) * self.output_std + self.output_mean


@dataclass(frozen=True)
class WarmStartCard:
    """What the planner needs to use a warm-start network. ``models``: the constraint models it
    was trained for, ``[{"h": int, "weights_sha256": str}]`` in one-hot order;
    ``environment_sha256``: the obstacles of the cell its problems were drawn in
    (:func:`environment_digest`); ``horizon_offset_steps``: added to the predicted horizon before
    rounding up (calibrated so most predictions are at or above the answer); ``normalisation``:
    ``{"input_mean", "input_std", "output_mean", "output_std"}``; ``metrics``: held-back figures."""

    t_step_s: float
    knots: int
    hidden_sizes: tuple[int, ...]
    models: tuple[dict[str, Any], ...]
    environment_sha256: str
    horizon_offset_steps: float
    normalisation: dict[str, list[float]]
    training_data_hash: str
    input_definition: str = INPUT_DEFINITION
    metrics: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
    weights_sha256: str = ""
    format_version: int = FORMAT_VERSION

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["hidden_sizes"] = list(self.hidden_sizes)
        out["models"] = [dict(m) for m in self.models]
        return out

    def model_index(self, weights_sha256: str) -> int | None:
        """One-hot position of the constraint model with these weights (None: not trained for)."""
        for k, entry in enumerate(self.models):
            if entry["weights_sha256"] == weights_sha256:
                return k
        return None


def environment_digest(obstacles: Sequence[Any]) -> str:
    """SHA-256 of the obstacles' names, centres, sizes and yaws (rounded to 0.1 mm / 1e-6 rad):
    equal for the same cell, different for another."""
    text = ";".join(
        f"{o.name}:{np.round(np.asarray(o.center, float), 4).tolist()}:"
        f"{np.round(np.asarray(o.size, float), 4).tolist()}:{round(float(o.yaw_rad), 6)}"
        for o in sorted(obstacles, key=lambda o: o.name)
    )
    return hashlib.sha256(text.encode()).hexdigest()


def save_warm_start(path: Path | str, module: WarmStartNet, card: WarmStartCard) -> WarmStartCard:
    """Write ``<stem>.pt`` and ``<stem>.json`` atomically; returns the card as written."""
    path = Path(path)
    if card.knots != module.knots or len(card.models) != module.n_models:
        raise ValueError("card does not describe the module (knots or models differ)")
    buf = io.BytesIO()
    torch.save({k: v.detach().cpu().clone() for k, v in module.state_dict().items()}, buf)
    payload = buf.getvalue()
    written = replace(card, weights_sha256=hashlib.sha256(payload).hexdigest())
    atomic_write_bytes(path, payload)
    atomic_write_json(path.with_suffix(".json"), written.to_json())
    return written


def read_warm_start_card(card_file: Path | str) -> WarmStartCard:
    """Parse and validate a warm-start card (strict JSON, known fields of their types, the input
    definition :data:`INPUT_DEFINITION`). Raises :class:`ModelFileError` naming the field."""
    from gompst.inputfiles import InputFileError, load_json_file

    card_file = Path(card_file)
    if not card_file.exists():
        raise ModelFileError(card_file, "warm-start card not found")
    try:
        raw = load_json_file(card_file, MAX_CARD_BYTES, allow_nan=True)
    except InputFileError as exc:
        raise ModelFileError(card_file, exc.reason) from None
    if not isinstance(raw, dict):
        raise ModelFileError(card_file, "card must be a JSON object")
    known = {f for f in WarmStartCard.__dataclass_fields__}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ModelFileError(card_file, f"unknown card field(s) {unknown}")
    if _card_field(card_file, raw, "input_definition", str) != INPUT_DEFINITION:
        raise ModelFileError(
            card_file, f"input definition is not '{INPUT_DEFINITION}': not a warm-start card"
        )
    if _card_field(card_file, raw, "format_version", int) != FORMAT_VERSION:
        raise ModelFileError(card_file, f"format_version must be {FORMAT_VERSION}")
    knots = _card_field(card_file, raw, "knots", int)
    hidden = _card_field(card_file, raw, "hidden_sizes", list)
    models = _card_field(card_file, raw, "models", list)
    if knots < 1 or not hidden or not all(isinstance(n, int) and n > 0 for n in hidden):
        raise ModelFileError(card_file, "card fields 'knots'/'hidden_sizes' must be positive ints")
    for k, entry in enumerate(models):
        if (
            not isinstance(entry, dict)
            or set(entry) != {"h", "weights_sha256"}
            or not isinstance(entry["h"], int)
            or not isinstance(entry["weights_sha256"], str)
            or len(entry["weights_sha256"]) != 64
        ):
            raise ModelFileError(
                card_file, f"card field 'models[{k}]' must be {{h: int, weights_sha256: hex64}}"
            )
    if not models:
        raise ModelFileError(card_file, "card field 'models' is empty")
    norm = _card_field(card_file, raw, "normalisation", dict)
    sizes = {
        "input_mean": 14 + len(models),
        "input_std": 14 + len(models),
        "output_mean": 1 + 6 * knots,
        "output_std": 1 + 6 * knots,
    }
    for key, size in sizes.items():
        values = norm.get(key)
        if (
            not isinstance(values, list)
            or len(values) != size
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)
        ):
            raise ModelFileError(
                card_file, f"card field 'normalisation.{key}' must be {size} finite numbers"
            )
    weights_sha = _card_field(card_file, raw, "weights_sha256", str)
    if len(weights_sha) != 64:
        raise ModelFileError(card_file, "card field 'weights_sha256' must be a 64-digit hex digest")
    offset = _card_field(card_file, raw, "horizon_offset_steps", (int, float))
    t_step = _card_field(card_file, raw, "t_step_s", (int, float))
    if not (math.isfinite(offset) and math.isfinite(t_step) and t_step > 0):
        raise ModelFileError(card_file, "card fields 't_step_s'/'horizon_offset_steps' invalid")
    return WarmStartCard(
        t_step_s=float(t_step),
        knots=knots,
        hidden_sizes=tuple(hidden),
        models=tuple(dict(m) for m in models),
        environment_sha256=_card_field(card_file, raw, "environment_sha256", str),
        horizon_offset_steps=float(offset),
        normalisation={k: [float(v) for v in norm[k]] for k in sizes},
        training_data_hash=_card_field(card_file, raw, "training_data_hash", str),
        metrics=dict(raw.get("metrics", {})),
        training=dict(raw.get("training", {})),
        weights_sha256=weights_sha,
    )


@dataclass(frozen=True)
class LoadedWarmStart:
    """A loaded warm-start network (eval mode, float64) and its card."""

    module: WarmStartNet
    card: WarmStartCard
    path: Path


def load_warm_start(path: Path | str) -> LoadedWarmStart:
    """Load ``<stem>.pt`` + ``<stem>.json``. Raises :class:`ModelFileError` for a missing,
    corrupt, truncated or mismatched file (weights not the card's, wrong shapes, NaN)."""
    from gompst.inputfiles import InputFileError, read_bytes_capped

    path = Path(path)
    card = read_warm_start_card(path.with_suffix(".json"))
    if not path.exists():
        raise ModelFileError(path, "weights file not found")
    try:
        payload = read_bytes_capped(path, MAX_WEIGHTS_BYTES)
    except InputFileError as exc:
        raise ModelFileError(path, exc.reason) from None
    if hashlib.sha256(payload).hexdigest() != card.weights_sha256:
        raise ModelFileError(path, "weights file does not match the card's weights_sha256")
    try:
        state = torch.load(io.BytesIO(payload), weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises many types for a bad archive
        raise ModelFileError(path, f"cannot read the weights ({type(exc).__name__})") from None
    module = WarmStartNet(len(card.models), card.knots, card.hidden_sizes)
    expected = module.state_dict()
    if not isinstance(state, dict) or set(state) != set(expected):
        raise ModelFileError(path, "state dict does not fit the card's architecture")
    for key, tensor in expected.items():
        value = state[key]
        if not isinstance(value, torch.Tensor) or tuple(value.shape) != tuple(tensor.shape):
            raise ModelFileError(path, f"tensor '{key}' does not have shape {tuple(tensor.shape)}")
        if not bool(torch.isfinite(value).all()):
            raise ModelFileError(path, f"tensor '{key}' holds NaN or inf values")
    module.load_state_dict(state)
    return LoadedWarmStart(module.double().eval(), card, path)


def request_inputs(
    start_q: np.ndarray,
    goal_q: np.ndarray,
    mass_kg: np.ndarray,
    d_safe: np.ndarray,
    model_index: np.ndarray,
    n_models: int,
) -> np.ndarray:
    """(N, 14 + n_models) network inputs of N requests (shapes (N, 6), (N, 6), (N,), (N,), (N,))."""
    onehot = np.zeros((len(model_index), n_models))
    onehot[np.arange(len(model_index)), np.asarray(model_index, dtype=int)] = 1.0
    return np.column_stack(
        [start_q, goal_q, np.asarray(mass_kg, float), np.asarray(d_safe, float), onehot]
    )
