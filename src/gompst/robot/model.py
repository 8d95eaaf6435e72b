"""The UR5 + 4-cup suction gripper as an immutable pinocchio model.

The UR5 comes from example-robot-data's installed URDF (never a copy). A fixed frame
``suction_tool`` is added at the centre of the cup-lip plane: its origin is where the cup lips
touch the grasped face, its z axis is the suction normal pointing *out of the gripper towards
the object* (the same direction as the flange frame ``tool0``'s z axis).

Model/data split as in pinocchio: :class:`RobotModel` is immutable and shared; every computation
takes an explicit ``pinocchio.Data`` from :meth:`RobotModel.new_data`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from gompst.config import ConfigError, settings

URDF_RELATIVE = Path("robots/ur_description/urdf/ur5_robot.urdf")
JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


def example_robot_data_dir() -> Path:
    """Directory of example-robot-data's installed share folder (holds ``robots/``)."""
    import pinocchio

    # example-robot-data 6 ships its files in the cmeel prefix next to pinocchio's.
    prefix = Path(pinocchio.__file__).resolve().parents[4]
    candidate = prefix / "share" / "example-robot-data"
    if not (candidate / URDF_RELATIVE).is_file():
        raise FileNotFoundError(
            f"example-robot-data's UR5 URDF not found at {candidate / URDF_RELATIVE}; "
            "is the package example-robot-data==6.0.0 installed?"
        )
    return candidate


@dataclass(frozen=True)
class RobotSettings:
    """The ``robot`` config group: the controller period (s), the frame names, and the limits
    the planner uses (6 joints each; velocity and effort are capped by the URDF's)."""

    name: str
    control_period_s: float
    tool_frame: str
    flange_frame: str
    effort_limit_nm: tuple[float, ...]
    velocity_limit_rad_s: tuple[float, ...]
    acceleration_limit_rad_s2: tuple[float, ...]
    jerk_limit_rad_s3: tuple[float, ...]
    home_q: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.control_period_s > 0:
            raise ValueError(f"'control_period_s' must be > 0, got {self.control_period_s}")
        for key in (
            "effort_limit_nm",
            "velocity_limit_rad_s",
            "acceleration_limit_rad_s2",
            "jerk_limit_rad_s3",
            "home_q",
        ):
            value = np.asarray(getattr(self, key), dtype=float)
            if value.shape != (6,) or not np.all(np.isfinite(value)):
                raise ValueError(f"'{key}' must be 6 finite numbers, got {list(value)}")
            if key != "home_q" and not np.all(value > 0):
                raise ValueError(f"'{key}' must be positive, got {list(value)}")


@dataclass(frozen=True)
class GripperSpec:
    """Datasheet geometry of the 4-cup gripper. Lengths in m, vacuum in kPa (gauge)."""

    cup_diameter_m: float
    cup_effective_diameter_m: float
    cup_spacing_m: float
    cup_height_m: float
    plate_offset_m: float
    plate_thickness_m: float
    plate_size_m: float
    vacuum_kpa_gauge: float
    friction_mu: float
    mass_kg: float
    name: str

    def __post_init__(self) -> None:
        for key in self.__dataclass_fields__:
            value = getattr(self, key)
            if key != "name" and not value > 0:
                raise ValueError(f"'{key}' must be > 0, got {value}")

    @property
    def tool_offset_m(self) -> float:
        """Distance along tool0's z from the flange face to the cup-lip plane."""
        return self.plate_offset_m + self.plate_thickness_m + self.cup_height_m

    @property
    def cup_area_m2(self) -> float:
        """Effective suction area of one cup."""
        return float(np.pi * self.cup_effective_diameter_m**2 / 4.0)

    @property
    def cup_positions_tool(self) -> np.ndarray:
        """(4, 3) cup-lip centres in the tool frame (z = 0 plane), m."""
        half = self.cup_spacing_m / 2.0
        return np.array(
            [[half, half, 0.0], [-half, half, 0.0], [-half, -half, 0.0], [half, -half, 0.0]]
        )


@dataclass(frozen=True)
class ObjectSettings:
    """The ``object`` config group: the steel blocks. ``footprint_m`` (x, y) of the grasped face
    (m), ``density_kg_m3``; the masses (kg) trained on, tested (Table 1 rows), all of them, and
    the default of a request that gives none."""

    density_kg_m3: float
    footprint_m: tuple[float, ...]
    train_masses_kg: tuple[float, ...]
    test_masses_kg: tuple[float, ...]
    all_masses_kg: tuple[float, ...]
    default_mass_kg: float

    def __post_init__(self) -> None:
        if len(self.footprint_m) != 2 or min(self.footprint_m) <= 0:
            raise ValueError(f"'footprint_m' must be 2 positive numbers, got {self.footprint_m}")
        if not self.density_kg_m3 > 0:
            raise ValueError(f"'density_kg_m3' must be > 0, got {self.density_kg_m3}")
        masses = (*self.train_masses_kg, *self.test_masses_kg, *self.all_masses_kg)
        if not all(m > 0 for m in (*masses, self.default_mass_kg)):
            raise ValueError("every mass must be > 0 kg")


@dataclass(frozen=True)
class BlockSpec:
    """A steel block held with its grasped face on the cup-lip plane; lengths in m."""

    mass_kg: float
    size_m: tuple[float, float, float]

    @classmethod
    def steel(cls, mass_kg: float, footprint_m: tuple[float, float], density_kg_m3: float):
        if not mass_kg > 0:
            raise ConfigError(f"block mass must be > 0 kg, got {mass_kg}")
        height = mass_kg / (density_kg_m3 * footprint_m[0] * footprint_m[1])
        return cls(mass_kg=float(mass_kg), size_m=(footprint_m[0], footprint_m[1], height))

    @property
    def centre_in_tool(self) -> np.ndarray:
        """(3,) block centroid in the tool frame: half its height along +z."""
        return np.array([0.0, 0.0, self.size_m[2] / 2.0])


@dataclass(frozen=True)
class RobotModel:
    """Immutable description of the arm + gripper. Arrays are (6,) in joint order."""

    model: pin.Model
    tool_frame_id: int
    flange_frame_id: int
    gripper: GripperSpec
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray
    qddd_max: np.ndarray
    effort_max: np.ndarray
    home_q: np.ndarray
    control_period_s: float
    urdf_path: Path
    package_dir: Path
    extras: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def nq(self) -> int:
        return self.model.nq

    def new_data(self) -> pin.Data:
        """A fresh per-run data object (pinocchio's Data) for this model."""
        return self.model.createData()

    @cached_property
    def collision_geometry(self) -> pin.GeometryModel:
        """The URDF's collision geometry, loaded once per model (mesh loading took ~16 ms of
        every collision-model build). Shared by every collision model of this robot: read-only
        apart from the convex hulls :mod:`gompst.robot.collision` builds once on it."""
        return pin.buildGeomFromUrdf(
            self.model,
            str(self.urdf_path),
            pin.GeometryType.COLLISION,
            package_dirs=[str(self.package_dir.parent.parent)],
        )

    @cached_property
    def tool_placement_in_flange(self) -> pin.SE3:
        return self.model.frames[self.tool_frame_id].placement

    def tool_pose(self, q: np.ndarray, data: pin.Data | None = None) -> pin.SE3:
        """World pose of ``suction_tool`` at configuration ``q`` (6,)."""
        data = data if data is not None else self.new_data()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=float))
        return data.oMf[self.tool_frame_id].copy()

    def within_position_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q)
        return bool(np.all(q >= self.q_min - tol) and np.all(q <= self.q_max + tol))


def load_robot(robot_cfg: RobotSettings, gripper: GripperSpec) -> RobotModel:
    """Build the UR5 + gripper model (see :func:`load_robot_from_params` for the config)."""
    share = example_robot_data_dir()
    urdf = share / URDF_RELATIVE
    model = pin.buildModelFromUrdf(str(urdf))
    names = tuple(model.names[1:])
    if names != JOINT_NAMES:
        raise RuntimeError(f"{urdf}: unexpected joints {names}")
    flange_name = robot_cfg.flange_frame
    tool_name = robot_cfg.tool_frame
    flange_id = model.getFrameId(flange_name)
    flange = model.frames[flange_id]
    placement = flange.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, gripper.tool_offset_m]))
    tool_frame = pin.Frame(tool_name, flange.parentJoint, flange_id, placement, pin.OP_FRAME)
    tool_id = model.addFrame(tool_frame)

    qd_max = np.minimum(
        model.velocityLimit.copy(), np.array(robot_cfg.velocity_limit_rad_s, dtype=float)
    )
    effort = np.minimum(model.effortLimit.copy(), np.array(robot_cfg.effort_limit_nm, dtype=float))
    qdd_max = np.array(robot_cfg.acceleration_limit_rad_s2, dtype=float)
    qddd_max = np.array(robot_cfg.jerk_limit_rad_s3, dtype=float)
    home = np.array(robot_cfg.home_q, dtype=float)
    return RobotModel(
        model=model,
        tool_frame_id=tool_id,
        flange_frame_id=flange_id,
        gripper=gripper,
        q_min=model.lowerPositionLimit.copy(),
        q_max=model.upperPositionLimit.copy(),
        qd_max=qd_max,
        qdd_max=qdd_max,
        qddd_max=qddd_max,
        effort_max=effort,
        home_q=home,
        control_period_s=float(robot_cfg.control_period_s),
        urdf_path=urdf,
        package_dir=share / "robots",
    )


def load_robot_from_params(params: Any) -> RobotModel:
    """:func:`load_robot` from a composed params object (its ``robot`` and ``gripper`` groups);
    raises :class:`gompst.config.ConfigError` naming a bad key."""
    return load_robot(
        settings(params, "robot", RobotSettings), settings(params, "gripper", GripperSpec)
    )
