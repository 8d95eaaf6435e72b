"""Model files of the learned suction constraint: weights + a JSON model card.

A model is two files side by side: ``<stem>.pt`` (``torch.save`` of the state dict only, loaded
with ``weights_only=True`` so no pickled code ever runs) and ``<stem>.json`` (the card: input
definition, history ``h``, sample spacing ``t_step_s``, hidden sizes, input normalisation,
training-data hash, metrics, and the SHA-256 of the weights file). Every problem with a model file
— missing, corrupt, truncated, inconsistent or not matching what the caller needs — raises
:class:`ModelFileError` naming the file and the field, never a torch traceback.
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import torch

from gompst.io import atomic_write_bytes, atomic_write_json
from gompst.learn.mlp import INPUT_DEFINITION, SuctionMLP, input_size

FORMAT_VERSION = 1
#: The only frame the specific-force input is defined in (``gompst.robot.specific_force``).
CARD_FRAME = "suction_tool"
#: Size caps [bytes], checked before reading: a card is ~2 kB, the weights of the largest
#: architecture tried (hidden 256×3, h = 12) ~0.6 MB.
MAX_CARD_BYTES = 1024 * 1024
MAX_WEIGHTS_BYTES = 64 * 1024 * 1024
_SHA256_HEX = frozenset("0123456789abcdef")


class ModelFileError(ValueError):
    """A model file (weights or card) is missing, corrupt, or does not match the request."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


@dataclass(frozen=True)
class ModelCard:
    """What a user (or the planner) must know to use a model. Units: s, m/s², kg.

    ``normalisation`` is ``{"mean": [3h+1], "std": [3h+1]}`` in input order (window samples oldest
    first, x/y/z each, then mass). ``metrics`` holds the held-out test metrics.
    """

    h: int
    t_step_s: float
    hidden_sizes: tuple[int, ...]
    normalisation: dict[str, list[float]]
    training_data_hash: str
    input_definition: str = INPUT_DEFINITION
    frame: str = "suction_tool"
    metrics: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
    weights_sha256: str = ""
    format_version: int = FORMAT_VERSION

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["hidden_sizes"] = list(self.hidden_sizes)
        return out


@dataclass(frozen=True)
class LoadedModel:
    """A loaded network (eval mode, float32) and its card."""

    module: SuctionMLP
    card: ModelCard
    path: Path


def card_path_for(weights_path: Path | str) -> Path:
    return Path(weights_path).with_suffix(".json")


def save_model(weights_path: Path | str, module: SuctionMLP, card: ModelCard) -> ModelCard:
    """Write ``<stem>.pt`` and ``<stem>.json`` atomically; returns the card as written."""
    weights_path = Path(weights_path)
    if card.h != module.h or tuple(card.hidden_sizes) != module.hidden_sizes:
        raise ValueError(
            f"card (h={card.h}, hidden={card.hidden_sizes}) does not describe the module "
            f"(h={module.h}, hidden={module.hidden_sizes})"
        )
    buf = io.BytesIO()
    state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}
    torch.save(state, buf)
    payload = buf.getvalue()
    digest = hashlib.sha256(payload).hexdigest()
    written = replace(card, hidden_sizes=tuple(card.hidden_sizes), weights_sha256=digest)
    atomic_write_bytes(weights_path, payload)
    atomic_write_json(card_path_for(weights_path), written.to_json())
    return written


def _field(card_file: Path, raw: dict, key: str, kind: type | tuple[type, ...]) -> Any:
    if key not in raw:
        raise ModelFileError(card_file, f"card field '{key}' is missing")
    value = raw[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise ModelFileError(
            card_file, f"card field '{key}' must be {names}, got {type(value).__name__}"
        )
    return value


def read_card(card_file: Path | str) -> ModelCard:
    """Parse and validate a model card (JSON) like a schema: strict JSON (no duplicate keys; NaN
    only inside ``metrics``/``training``, where an undefined metric is written as NaN), only the
    known fields, each of its type; ``frame`` must be :data:`CARD_FRAME`;
    ``weights_sha256`` a 64-digit hex SHA-256 (required: it ties the card to its weights).
    Raises :class:`ModelFileError` naming the file and the field."""
    from gompst.inputfiles import InputFileError, check_finite_tree, load_json_file

    card_file = Path(card_file)
    if not card_file.exists():
        raise ModelFileError(card_file, "model card not found")
    try:
        raw = load_json_file(card_file, MAX_CARD_BYTES, allow_nan=True)
        if isinstance(raw, dict):
            check_finite_tree(
                {k: v for k, v in raw.items() if k not in ("metrics", "training")}, card_file
            )
    except InputFileError as exc:
        raise ModelFileError(card_file, exc.reason if exc.field == "-" else str(exc)) from None
    if not isinstance(raw, dict):
        raise ModelFileError(card_file, "model card must be a JSON object")
    known = set(ModelCard.__dataclass_fields__)
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ModelFileError(
            card_file, f"card field '{unknown[0]}' is not a model-card field ({sorted(known)})"
        )
    version = _field(card_file, raw, "format_version", int)
    if version != FORMAT_VERSION:
        raise ModelFileError(card_file, f"unsupported format_version {version}")
    h = _field(card_file, raw, "h", int)
    if not 1 <= h <= 1000:
        raise ModelFileError(card_file, f"card field 'h' must be in [1, 1000], got {h}")
    t_step = float(_field(card_file, raw, "t_step_s", (int, float)))
    if not (math.isfinite(t_step) and 0 < t_step <= 10.0):
        raise ModelFileError(card_file, f"card field 't_step_s' must be in (0, 10] s, got {t_step}")
    hidden = _field(card_file, raw, "hidden_sizes", list)
    if not hidden or not all(
        isinstance(n, int) and not isinstance(n, bool) and 0 < n <= 4096 for n in hidden
    ):
        raise ModelFileError(
            card_file, f"card field 'hidden_sizes' must list layer widths in [1, 4096]: {hidden}"
        )
    norm = _field(card_file, raw, "normalisation", dict)
    extra = sorted(set(norm) - {"mean", "std"})
    if extra:
        raise ModelFileError(card_file, f"card field 'normalisation.{extra[0]}' is unknown")
    for key in ("mean", "std"):
        vec = norm.get(key)
        if not isinstance(vec, list) or len(vec) != input_size(h):
            raise ModelFileError(
                card_file, f"card field 'normalisation.{key}' must list {input_size(h)} numbers"
            )
        if not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in vec
        ):
            raise ModelFileError(card_file, f"card field 'normalisation.{key}' is not finite")
    frame = raw.get("frame", CARD_FRAME)
    if frame != CARD_FRAME:
        raise ModelFileError(card_file, f"card field 'frame' must be {CARD_FRAME!r}, got {frame!r}")
    for key in ("metrics", "training"):
        if not isinstance(raw.get(key, {}), dict):
            raise ModelFileError(card_file, f"card field '{key}' must be a JSON object")
    weights_sha256 = _field(card_file, raw, "weights_sha256", str)
    if len(weights_sha256) != 64 or not set(weights_sha256) <= _SHA256_HEX:
        raise ModelFileError(
            card_file,
            f"card field 'weights_sha256' must be the 64-digit hex SHA-256 of the weights, "
            f"got {weights_sha256!r}",
        )
    training_data_hash = _field(card_file, raw, "training_data_hash", str)
    if not training_data_hash.strip():
        raise ModelFileError(card_file, "card field 'training_data_hash' must not be empty")
    return ModelCard(
        h=h,
        t_step_s=t_step,
        hidden_sizes=tuple(hidden),
        normalisation={"mean": list(norm["mean"]), "std": list(norm["std"])},
        training_data_hash=training_data_hash,
        input_definition=str(_field(card_file, raw, "input_definition", str)),
        frame=frame,
        metrics=dict(raw.get("metrics", {})),
        training=dict(raw.get("training", {})),
        weights_sha256=weights_sha256,
        format_version=version,
    )


def load_model(
    weights_path: Path | str,
    *,
    expected_h: int | None = None,
    expected_t_step_s: float | None = None,
    expected_input_definition: str = INPUT_DEFINITION,
) -> LoadedModel:
    """Load ``<stem>.pt`` + ``<stem>.json``, validating both and the caller's expectations.

    Raises :class:`ModelFileError` for a missing/corrupt/truncated file, a weights file that is not
    the one the card describes, or a model whose ``h``, ``t_step_s`` or input definition differs
    from the expected ones (``t_step`` compared to 1e-9 s).
    """
    weights_path = Path(weights_path)
    card_file = card_path_for(weights_path)
    card = read_card(card_file)
    if card.input_definition != expected_input_definition:
        raise ModelFileError(
            card_file,
            f"input definition '{card.input_definition}' does not match the expected "
            f"'{expected_input_definition}'",
        )
    if expected_h is not None and card.h != int(expected_h):
        raise ModelFileError(card_file, f"model has history h={card.h}, expected h={expected_h}")
    if expected_t_step_s is not None and abs(card.t_step_s - float(expected_t_step_s)) > 1e-9:
        raise ModelFileError(
            card_file,
            f"model was trained with t_step_s={card.t_step_s}, expected {expected_t_step_s}",
        )
    from gompst.inputfiles import InputFileError, read_bytes_capped

    if not weights_path.exists():
        raise ModelFileError(weights_path, "weights file not found")
    try:
        payload = read_bytes_capped(weights_path, MAX_WEIGHTS_BYTES)
    except InputFileError as exc:
        raise ModelFileError(weights_path, exc.reason) from None
    if hashlib.sha256(payload).hexdigest() != card.weights_sha256:
        raise ModelFileError(
            weights_path,
            "weights file does not match the card's weights_sha256 (corrupt or "
            "truncated, or the card belongs to another model)",
        )
    try:
        state = torch.load(io.BytesIO(payload), weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises many types for a bad archive
        raise ModelFileError(
            weights_path, f"cannot read the weights ({type(exc).__name__}: corrupt or truncated)"
        ) from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ModelFileError(weights_path, "weights file does not hold a state dict of tensors")
    module = SuctionMLP(card.h, card.hidden_sizes)
    expected = module.state_dict()
    if set(state) != set(expected):
        missing = sorted(set(expected) - set(state))
        extra = sorted(set(state) - set(expected))
        raise ModelFileError(
            weights_path,
            f"state dict does not fit the card's architecture (missing {missing}, "
            f"unexpected {extra})",
        )
    for key, tensor in expected.items():
        if tuple(state[key].shape) != tuple(tensor.shape):
            raise ModelFileError(
                weights_path,
                f"tensor '{key}' has shape {tuple(state[key].shape)}, the card's "
                f"architecture needs {tuple(tensor.shape)}",
            )
        if not tensor.is_floating_point() or not state[key].is_floating_point():
            raise ModelFileError(weights_path, f"tensor '{key}' is not floating point")
        if not bool(torch.isfinite(state[key]).all()):
            raise ModelFileError(
                weights_path, f"tensor '{key}' holds NaN or inf values (a diverged training?)"
            )
    module.load_state_dict({k: v.to(torch.float32) for k, v in state.items()})
    mean = torch.tensor(card.normalisation["mean"], dtype=torch.float32)
    std = torch.tensor(card.normalisation["std"], dtype=torch.float32)
    if not (
        torch.allclose(module.input_mean, mean, rtol=1e-5, atol=1e-6)
        and torch.allclose(module.input_std, torch.clamp(std, min=1e-6), rtol=1e-5, atol=1e-6)
    ):
        raise ModelFileError(card_file, "card normalisation differs from the weights' buffers")
    module.eval()
    return LoadedModel(module=module, card=card, path=weights_path)
