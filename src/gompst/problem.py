"""Transport problems: start configuration, goal, box obstacles and the held object's footprint.

A problem file is YAML (schema in ``docs/problem-schema.md``)::

    schema_version: 1
    name: transport_0.8m
    notes: free text
    start_q: [6 floats]                    # rad, UR5 joint order
    goal:                                   # either a joint goal ...
      type: joint
      q: [6 floats]                         # rad
    # ... or a tool pose (world frame) with optional free rotation about the tool z axis:
    #   type: pose, position: [x, y, z] m, rpy: [r, p, y] rad (pinocchio rpyToMatrix),
    #   free_axis_rotation: true, q_seed: [6 floats] (optional IK seed)
    obstacles:                              # boxes, world frame
      - {name: table, center: [x, y, z], size: [sx, sy, sz], yaw_rad: 0.0}
    object:
      footprint_m: [0.1, 0.1]               # grasped face, x/y side lengths
      density_kg_m3: 7850.0                 # the block height follows from the mass
    metadata: {}                            # optional mapping, not interpreted

:func:`load_problem` reads the file strictly (:mod:`gompst.inputfiles`: YAML 1.2 core schema, so
``yes``/``1:30`` are strings, not a bool and 90; duplicate keys and alias bombs refused; a size
cap before reading), validates every field and raises :class:`ProblemFileError` naming the file
and the field.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from gompst.io import atomic_write_text
from gompst.robot.collision import Box, CollisionModel
from gompst.robot.model import BlockSpec, RobotModel

__all__ = [
    "SCHEMA_VERSION",
    "JointGoal",
    "PoseGoal",
    "Problem",
    "ProblemFileError",
    "load_problem",
    "load_problem_set",
    "problem_from_dict",
    "save_problem",
]

SCHEMA_VERSION = 1
#: Size cap of a problem file [bytes], checked before reading (the paper's are ~3 kB; metadata
#: from a generator may be long, a megabyte is not a problem any more).
MAX_PROBLEM_BYTES = 1024 * 1024
_TOP_KEYS = frozenset(
    {
        "schema_version",
        "name",
        "notes",
        "start_q",
        "goal",
        "obstacles",
        "object",
        "metadata",
    }
)
_REQUIRED_TOP = ("name", "start_q", "goal", "obstacles", "object")
_OBSTACLE_KEYS = frozenset({"name", "center", "size", "yaw_rad"})
_OBJECT_KEYS = frozenset({"footprint_m", "density_kg_m3"})
_JOINT_GOAL_KEYS = frozenset({"type", "q"})
_POSE_GOAL_KEYS = frozenset({"type", "position", "rpy", "free_axis_rotation", "q_seed"})


class ProblemFileError(ValueError):
    """A problem file is missing, unreadable or has an invalid field."""

    def __init__(self, path: Path | str, field_name: str, reason: str):
        self.path = str(path)
        self.field = field_name
        self.reason = reason
        super().__init__(f"{path}: field '{field_name}': {reason}")


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float)
    arr.flags.writeable = False
    return arr


class _ValueEq:
    """Equality and hash by the YAML form (dataclasses holding numpy arrays cannot use the
    generated ``__eq__``)."""

    def to_dict(self) -> dict:  # pragma: no cover - overridden
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self.to_dict() == other.to_dict()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(yaml.safe_dump(self.to_dict(), sort_keys=True))


@dataclass(frozen=True, eq=False)
class JointGoal(_ValueEq):
    """Goal configuration ``q`` (6,) rad."""

    q: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "q", _frozen(self.q))

    def to_dict(self) -> dict:
        return {"type": "joint", "q": [float(v) for v in self.q]}


@dataclass(frozen=True, eq=False)
class PoseGoal(_ValueEq):
    """Goal tool pose in the world: ``position`` (3,) m, ``rpy`` (3,) rad; with
    ``free_axis_rotation`` the rotation about the tool z axis (suction normal) is free."""

    position: np.ndarray
    rpy: np.ndarray
    free_axis_rotation: bool = True
    q_seed: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen(self.position))
        object.__setattr__(self, "rpy", _frozen(self.rpy))
        if self.q_seed is not None:
            object.__setattr__(self, "q_seed", _frozen(self.q_seed))

    @property
    def pose(self) -> pin.SE3:
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), self.position.copy())

    def to_dict(self) -> dict:
        out: dict[str, Any] = {
            "type": "pose",
            "position": [float(v) for v in self.position],
            "rpy": [float(v) for v in self.rpy],
            "free_axis_rotation": bool(self.free_axis_rotation),
        }
        if self.q_seed is not None:
            out["q_seed"] = [float(v) for v in self.q_seed]
        return out


@dataclass(frozen=True, eq=False)
class Problem(_ValueEq):
    """One transport problem. ``start_q`` (6,) rad; ``obstacles`` world-frame boxes;
    ``footprint_m`` the grasped face (x, y) of the block, m; ``density_kg_m3`` its density."""

    name: str
    start_q: np.ndarray
    goal: JointGoal | PoseGoal
    obstacles: tuple[Box, ...]
    footprint_m: tuple[float, float]
    density_kg_m3: float = 7850.0
    notes: str = ""
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_q", _frozen(self.start_q))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "footprint_m", tuple(float(v) for v in self.footprint_m))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def block(self, mass_kg: float) -> BlockSpec:
        """The held steel block of ``mass_kg`` kg."""
        return BlockSpec.steel(mass_kg, self.footprint_m, self.density_kg_m3)

    def collision_model(self, robot: RobotModel, mass_kg: float | None, **kwargs) -> CollisionModel:
        """Collision model with the block of ``mass_kg`` held (``None``: no block)."""
        block = None if mass_kg is None else self.block(mass_kg)
        return CollisionModel.build(robot, block, list(self.obstacles), **kwargs)

    def goal_q(self, robot: RobotModel) -> np.ndarray:
        """Goal configuration (6,) rad: the joint goal, or IK of the pose goal seeded with its
        ``q_seed`` (else ``start_q``); raises :class:`gompst.robot.ik.UnreachablePose`."""
        if isinstance(self.goal, JointGoal):
            return self.goal.q.copy()
        from gompst.robot.ik import solve_ik_or_raise

        seed = self.goal.q_seed if self.goal.q_seed is not None else self.start_q
        return solve_ik_or_raise(robot, self.goal.pose, seed, self.goal.free_axis_rotation)

    def to_dict(self) -> dict:
        return {
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
            "notes": self.notes,
            "start_q": [float(v) for v in self.start_q],
            "goal": self.goal.to_dict(),
            "obstacles": [o.to_dict() for o in self.obstacles],
            "object": {
                "footprint_m": [float(v) for v in self.footprint_m],
                "density_kg_m3": float(self.density_kg_m3),
            },
            "metadata": _plain(dict(self.metadata)),
        }


def _plain(value: Any) -> Any:
    """Convert numpy scalars/arrays in nested data to plain Python for YAML."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


# ---------------------------------------------------------------------- validation helpers
def _vector(path: Path | str, name: str, value: Any, n: int) -> np.ndarray:
    if not isinstance(value, list | tuple):
        raise ProblemFileError(path, name, f"must be a list of {n} numbers, got {value!r}")
    if len(value) != n:
        raise ProblemFileError(path, name, f"must have {n} entries, got {len(value)}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ProblemFileError(path, name, f"entries must be numbers, got {v!r}")
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ProblemFileError(path, name, f"entries must be finite, got {value!r}")
    return arr


def _number(path: Path | str, name: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProblemFileError(path, name, f"must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ProblemFileError(path, name, f"must be > 0, got {value!r}")
    return float(value)


def _mapping(path: Path | str, name: str, value: Any, allowed: frozenset[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ProblemFileError(path, name, f"must be a mapping, got {type(value).__name__}")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown and name == "<top level>":
        raise ProblemFileError(path, unknown[0], f"unknown key (allowed: {sorted(allowed)})")
    if unknown:
        raise ProblemFileError(
            path, f"{name}.{unknown[0]}", f"unknown key (allowed: {sorted(allowed)})"
        )
    return value


def _check_limits(path, name: str, q: np.ndarray, robot: RobotModel | None) -> None:
    if robot is None:
        return
    bad = np.nonzero((q < robot.q_min - 1e-9) | (q > robot.q_max + 1e-9))[0]
    if bad.size:
        j = int(bad[0])
        raise ProblemFileError(
            path,
            f"{name}[{j}]",
            f"{q[j]:.4f} rad is outside the joint limits [{robot.q_min[j]:.4f}, "
            f"{robot.q_max[j]:.4f}]",
        )


def _goal(path, raw: Any, robot: RobotModel | None) -> JointGoal | PoseGoal:
    if not isinstance(raw, Mapping):
        raise ProblemFileError(path, "goal", f"must be a mapping, got {type(raw).__name__}")
    kind = raw.get("type")
    if kind == "joint":
        _mapping(path, "goal", raw, _JOINT_GOAL_KEYS)
        if "q" not in raw:
            raise ProblemFileError(path, "goal.q", "missing (required for a joint goal)")
        q = _vector(path, "goal.q", raw["q"], 6)
        _check_limits(path, "goal.q", q, robot)
        return JointGoal(q)
    if kind == "pose":
        _mapping(path, "goal", raw, _POSE_GOAL_KEYS)
        for key in ("position", "rpy"):
            if key not in raw:
                raise ProblemFileError(path, f"goal.{key}", "missing (required for a pose goal)")
        position = _vector(path, "goal.position", raw["position"], 3)
        rpy = _vector(path, "goal.rpy", raw["rpy"], 3)
        free = raw.get("free_axis_rotation", True)
        if not isinstance(free, bool):
            raise ProblemFileError(path, "goal.free_axis_rotation", f"must be a bool, got {free!r}")
        seed = None
        if raw.get("q_seed") is not None:
            seed = _vector(path, "goal.q_seed", raw["q_seed"], 6)
        return PoseGoal(position, rpy, free, seed)
    raise ProblemFileError(path, "goal.type", f"must be 'joint' or 'pose', got {kind!r}")


def _obstacles(path, raw: Any) -> tuple[Box, ...]:
    if not isinstance(raw, list):
        raise ProblemFileError(path, "obstacles", f"must be a list, got {type(raw).__name__}")
    boxes: list[Box] = []
    seen: set[str] = set()
    for i, item in enumerate(raw):
        where = f"obstacles[{i}]"
        _mapping(path, where, item, _OBSTACLE_KEYS)
        for key in ("name", "center", "size"):
            if key not in item:
                raise ProblemFileError(path, f"{where}.{key}", "missing")
        name = item["name"]
        if not isinstance(name, str) or not name.strip() or "|" in name:
            raise ProblemFileError(
                path, f"{where}.name", f"must be a non-empty name without '|', got {name!r}"
            )
        if name in seen:
            raise ProblemFileError(path, f"{where}.name", f"duplicate obstacle name {name!r}")
        seen.add(name)
        center = _vector(path, f"{where}.center", item["center"], 3)
        size = _vector(path, f"{where}.size", item["size"], 3)
        if not np.all(size > 0):
            raise ProblemFileError(path, f"{where}.size", f"side lengths must be > 0, got {size}")
        yaw = _number(path, f"{where}.yaw_rad", item.get("yaw_rad", 0.0))
        boxes.append(Box(name, center, size, yaw))
    return tuple(boxes)


def problem_from_dict(
    raw: Any, path: Path | str = "<problem>", robot: RobotModel | None = None
) -> Problem:
    """Validate a parsed problem mapping; with ``robot``, joint values are checked against its
    limits. Raises :class:`ProblemFileError`."""
    _mapping(path, "<top level>", raw, _TOP_KEYS)
    for key in _REQUIRED_TOP:
        if key not in raw:
            raise ProblemFileError(path, key, "missing")
    version = raw.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise ProblemFileError(path, "schema_version", f"must be {SCHEMA_VERSION}, got {version!r}")
    name = raw["name"]
    if not isinstance(name, str) or not name.strip():
        raise ProblemFileError(path, "name", f"must be a non-empty string, got {name!r}")
    notes = raw.get("notes", "")
    if notes is None:
        notes = ""
    if not isinstance(notes, str):
        raise ProblemFileError(path, "notes", f"must be a string, got {type(notes).__name__}")
    start_q = _vector(path, "start_q", raw["start_q"], 6)
    _check_limits(path, "start_q", start_q, robot)
    goal = _goal(path, raw["goal"], robot)
    obstacles = _obstacles(path, raw["obstacles"])
    obj = _mapping(path, "object", raw["object"], _OBJECT_KEYS)
    if "footprint_m" not in obj:
        raise ProblemFileError(path, "object.footprint_m", "missing")
    footprint = _vector(path, "object.footprint_m", obj["footprint_m"], 2)
    if not np.all(footprint > 0):
        raise ProblemFileError(path, "object.footprint_m", f"must be > 0, got {footprint}")
    density = _number(path, "object.density_kg_m3", obj.get("density_kg_m3", 7850.0), True)
    metadata = raw.get("metadata") or {}
    if not isinstance(metadata, Mapping):
        raise ProblemFileError(
            path, "metadata", f"must be a mapping, got {type(metadata).__name__}"
        )
    return Problem(
        name=name,
        start_q=start_q,
        goal=goal,
        obstacles=obstacles,
        footprint_m=(float(footprint[0]), float(footprint[1])),
        density_kg_m3=density,
        notes=notes,
        metadata=metadata,
    )


def load_problem(path: Path | str, robot: RobotModel | None = None) -> Problem:
    """Read and validate a problem file; see the module text for the schema."""
    from gompst.inputfiles import InputFileError, load_yaml_file

    path = Path(path)
    if not path.exists():
        raise ProblemFileError(path, "<file>", "problem file not found")
    try:
        raw = load_yaml_file(path, MAX_PROBLEM_BYTES)
    except InputFileError as exc:
        raise ProblemFileError(path, "<file>", exc.reason) from None
    return problem_from_dict(raw, path, robot)


def save_problem(problem: Problem, path: Path | str) -> None:
    """Write ``problem`` as YAML (atomically)."""
    text = yaml.safe_dump(problem.to_dict(), sort_keys=False, default_flow_style=None, width=100)
    atomic_write_text(path, text)


def load_problem_set(
    params: Any, root: Path | str | None = None, robot: RobotModel | None = None
) -> list[Problem]:
    """Problems named by ``params.problem.names`` from ``params.paths.problems`` (relative to
    ``root``, default the repository root)."""
    from gompst.config import REPO_ROOT, ConfigError, get

    names = get(params, "problem.names", list)
    directory = Path(get(params, "paths.problems", str))
    base = Path(root) if root is not None else REPO_ROOT
    if not directory.is_absolute():
        directory = base / directory
    if not names:
        raise ConfigError("config key 'problem.names' must list at least one problem")
    return [load_problem(directory / f"{n}.yaml", robot) for n in names]
