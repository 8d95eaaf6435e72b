"""The data-collection lift: a vertical straight line at a grasp angle, timed by Ruckig.

The tool starts at ``cell.lift.start_xyz_m`` (robot base frame; raised by ``start_raise_m ×
sin θ`` so the forearm stays clear of the table at side grasps) with its suction normal (tool z)
at ``grasp_angle_deg`` from gravity: 0° top-down (z = −Z_world), 90° horizontal, pointing away
from the robot (+X_world): ``z = (sin θ, 0, −cos θ)``. The path is ``height_m`` straight up.
Ruckig times one DoF along the path length (``a_max``, ``j_max`` as requested, ``v_max_m_s``
fixed); the joint path ``q(s)`` comes from :func:`gompst.robot.ik.solve_ik` at 5 mm spacing
(each solve seeded by the previous, so the branch is continuous) and a cubic spline, so
``q̇ = q'(s) ṡ`` and ``q̈ = q''(s) ṡ² + q'(s) s̈`` are exact for the spline. The setpoints go to
the cell at 125 Hz; the block is held ``hold_s`` at the top so late failures show.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from gompst.cell.params import CellParams, TrialPhysics
from gompst.cell.scene import CellScene, build_scene
from gompst.cell.simulate import RunRecord, Setpoints, StepObserver, simulate
from gompst.robot.model import BlockSpec, RobotModel

log = logging.getLogger(__name__)

CELL_EPOCH = "2023-06-01T00:00:00+00:00"  # the virtual cell's clock origin (logs are reproducible)
IK_SPACING_M = 0.005
MASS_RANGE_KG = (0.05, 5.0)  # UR5 rated payload 5 kg (gripper included in practice)
A_MAX_RANGE = (0.0, 200.0)
J_MAX_RANGE = (0.0, 1.0e5)


class CellInputError(ValueError):
    """Invalid input to the cell (mass, angle, limits, trajectory); names the field."""


@dataclass(frozen=True)
class LiftRequest:
    """One lift: block ``mass_kg``, ``grasp_angle_deg`` ∈ [0, 90], path limits ``a_max`` [m/s²]
    and ``j_max`` [m/s³], and the trial ``seed`` (per-trial randomisation and sensor noise)."""

    mass_kg: float
    grasp_angle_deg: float
    a_max: float
    j_max: float
    seed: int = 0

    def validate(self) -> None:
        def finite(name: str) -> float:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise CellInputError(f"lift '{name}' must be a number, got {value!r}")
            if not np.isfinite(value):
                raise CellInputError(f"lift '{name}' must be finite, got {value}")
            return float(value)

        mass = finite("mass_kg")
        if not MASS_RANGE_KG[0] <= mass <= MASS_RANGE_KG[1]:
            raise CellInputError(f"lift 'mass_kg' must be in {list(MASS_RANGE_KG)} kg, got {mass}")
        angle = finite("grasp_angle_deg")
        if not 0.0 <= angle <= 90.0:
            raise CellInputError(f"lift 'grasp_angle_deg' must be in [0, 90], got {angle}")
        for name, (lo, hi) in (("a_max", A_MAX_RANGE), ("j_max", J_MAX_RANGE)):
            value = finite(name)
            if not lo < value <= hi:
                raise CellInputError(f"lift '{name}' must be in ({lo}, {hi}], got {value}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise CellInputError(f"lift 'seed' must be a non-negative integer, got {self.seed!r}")
        if self.seed < 0:
            raise CellInputError(f"lift 'seed' must be a non-negative integer, got {self.seed}")

    @property
    def lift_id(self) -> str:
        return (
            f"m{self.mass_kg:.3f}_a{self.grasp_angle_deg:05.1f}_am{self.a_max:.3f}"
            f"_jm{self.j_max:.2f}_s{self.seed}"
        )


@dataclass(frozen=True)
class LiftResult:
    """Outcome of one lift. ``t_fail_s`` is the true separation time on the log clock (the grasp
    is lost: no cup holds; None if held), ``t_drop_s`` the drop confirmation (block moved
    ``outcome.separation_mm`` from its grasp pose); ``peak_specific_force`` is max ‖s‖ (m/s²,
    gravity included) of the true tool motion during the lift and hold."""

    failed: bool
    t_fail_s: float | None
    peak_specific_force: float
    log_dir: Path | None
    motion_time_s: float
    saturated_steps: int
    record: RunRecord | None = field(default=None, compare=False, repr=False)
    t_drop_s: float | None = None


def grasp_rotation(angle_deg: float) -> np.ndarray:
    """(3, 3) world rotation of the tool frame at ``angle_deg`` (see the module docstring)."""
    th = np.deg2rad(angle_deg)
    c, s = np.cos(th), np.sin(th)
    z = np.array([s, 0.0, -c])
    y = np.array([0.0, -1.0, 0.0])
    x = np.cross(y, z)
    return np.column_stack((x, y, z))


def ruckig_profile(
    length_m: float, v_max: float, a_max: float, j_max: float, period_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time-optimal jerk-limited rest-to-rest profile along a path of ``length_m``, sampled at
    ``period_s`` (last sample at the end). Returns (s, ṡ, s̈), each (K,)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position = [0.0]
    inp.target_position = [float(length_m)]
    inp.max_velocity = [float(v_max)]
    inp.max_acceleration = [float(a_max)]
    inp.max_jerk = [float(j_max)]
    traj = Trajectory(1)
    result = Ruckig(1).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise CellInputError(f"Ruckig could not time the lift: {result}")
    n = int(np.ceil(traj.duration / period_s - 1e-9)) + 1
    out = np.empty((3, n))
    for k in range(n):
        p, v, a = traj.at_time(min(k * period_s, traj.duration))
        out[:, k] = (p[0], v[0], a[0])
    out[:, -1] = (length_m, 0.0, 0.0)
    return out[0], out[1], out[2]


class LiftRunner:
    """Runs lifts for one robot and cell; caches scenes per mass and joint paths per angle.

    Args:
        robot: arm + gripper model.
        cell: validated cell parameters.
        footprint_m, density_kg_m3: the steel block family (``conf/object``).
        robot_name, gripper_name: names written to ``meta.json``.
    """

    def __init__(
        self,
        robot: RobotModel,
        cell: CellParams,
        footprint_m: tuple[float, float] = (0.100, 0.100),
        density_kg_m3: float = 7850.0,
        robot_name: str = "ur5",
        gripper_name: str | None = None,
    ) -> None:
        self.robot = robot
        self.cell = cell
        self.footprint_m = (float(footprint_m[0]), float(footprint_m[1]))
        self.density = float(density_kg_m3)
        self.robot_name = robot_name
        self.gripper_name = gripper_name or robot.gripper.name
        self._scenes: dict[float, CellScene] = {}
        self._paths: dict[float, CubicSpline] = {}

    @classmethod
    def from_params(cls, robot: RobotModel, params: Any) -> LiftRunner:
        """From a composed params object (groups ``cell``, ``object``, ``robot``)."""
        obj = params["object"]
        return cls(
            robot,
            CellParams.from_config(params["cell"]),
            footprint_m=tuple(obj["footprint_m"]),  # type: ignore[arg-type]
            density_kg_m3=float(obj["density_kg_m3"]),
            robot_name=str(params["robot"].get("name", "ur5")),
        )

    def scene(self, mass_kg: float) -> CellScene:
        key = round(float(mass_kg), 6)
        if key not in self._scenes:
            block = BlockSpec.steel(key, self.footprint_m, self.density)
            self._scenes[key] = build_scene(self.robot, block, (), self.cell)
        return self._scenes[key]

    def joint_path(self, angle_deg: float) -> CubicSpline:
        """Cubic spline ``s -> q(s)`` (s in m along the vertical path) at ``angle_deg``."""
        from gompst.robot.ik import solve_ik

        key = round(float(angle_deg), 6)
        if key in self._paths:
            return self._paths[key]
        geo = self.cell.lift
        rot = grasp_rotation(key)
        start = geo.start(key)
        n = int(np.ceil(geo.height_m / IK_SPACING_M)) + 1
        s_grid = np.linspace(0.0, geo.height_m, n)
        qs = np.empty((n, 6))
        seed = self.robot.home_q.copy()
        for k, s in enumerate(s_grid):
            target = pin.SE3(rot, start + np.array([0.0, 0.0, s]))
            result = solve_ik(self.robot, target, seed, restarts=8 if k == 0 else 0)
            if not result.ok:
                raise CellInputError(
                    f"lift path at angle {angle_deg} deg unreachable at height {s:.3f} m "
                    f"({result.status.name}, position error {result.position_error_m:.2e} m)"
                )
            if k and np.max(np.abs(result.q - qs[k - 1])) > 0.2:
                raise CellInputError(
                    f"lift path at angle {angle_deg} deg: IK branch jump at height {s:.3f} m"
                )
            qs[k] = result.q
            seed = result.q
        spline = CubicSpline(s_grid, qs, axis=0, bc_type="natural")
        self._paths[key] = spline
        return spline

    def path_speed_limit(self, angle_deg: float) -> float:
        """Path speed (m/s): ``v_max_m_s``, lowered so that no joint exceeds 95 % of its speed
        limit anywhere on the path (|q̇_j| = |q_j'(s)| ṡ)."""
        path = self.joint_path(angle_deg)
        s = np.linspace(0.0, self.cell.lift.height_m, 121)
        slope = np.max(np.abs(path(s, 1)), axis=0)  # (6,) rad per m
        with np.errstate(divide="ignore"):
            joint_limited = np.where(slope > 0, 0.95 * self.robot.qd_max / slope, np.inf)
        return float(min(self.cell.lift.v_max_m_s, joint_limited.min()))

    def setpoints(
        self, request: LiftRequest, period_s: float | None = None, *, lower: bool = False
    ) -> Setpoints:
        """The lift's joint setpoints at ``period_s`` (default: the cell's command period);
        ``lower``: the same path downwards (top to start), timed with the request's limits."""
        geo = self.cell.lift
        period = self.cell.command_period_s if period_s is None else float(period_s)
        path = self.joint_path(request.grasp_angle_deg)
        v_max = self.path_speed_limit(request.grasp_angle_deg)
        s, sd, sdd = ruckig_profile(geo.height_m, v_max, request.a_max, request.j_max, period)
        if lower:
            s, sd, sdd = geo.height_m - s, -sd, -sdd
        q = path(s)
        dq = path(s, 1)
        ddq = path(s, 2)
        qd = dq * sd[:, None]
        qdd = ddq * (sd**2)[:, None] + dq * sdd[:, None]
        return Setpoints(period, q, qd, qdd)

    def run(
        self,
        request: LiftRequest,
        log_dir: Path | str | None = None,
        keep_record: bool = False,
        *,
        physics: TrialPhysics | None = None,
        observer: StepObserver | None = None,
    ) -> LiftResult:
        """Execute one lift; write its raw log to ``log_dir / request.lift_id`` when given.

        Args:
            request: the lift (mass kg, grasp angle deg, a_max m/s², j_max m/s³, seed).
            log_dir: parent folder of the raw log; None writes nothing.
            keep_record: attach the full :class:`RunRecord` (1 ms truth) to the result.
            physics: the trial's physics. None (data collection) draws it from
                ``request.seed`` with :meth:`CellParams.sample_trial`; pass
                ``self.cell.nominal()`` to run the nominal cell. The generator is seeded from
                ``request.seed`` either way and drives the sensor noise (with ``physics``
                given no draw precedes the noise, so the readings differ from those of the
                drawn trial of that seed). A log of such a run records the given physics in
                ``truth.json`` (``trial_physics``, SI units): its seed no longer reproduces it.
            observer: passed to :func:`simulate` (sees every physics step, read-only).
        """
        request.validate()
        rng = np.random.default_rng(request.seed)
        trial = self.cell.sample_trial(rng) if physics is None else physics
        sp = self.setpoints(request)
        scene = self.scene(request.mass_kg)
        record = simulate(
            scene, trial, sp, rng, hold_after_s=self.cell.lift.hold_s, observer=observer
        )
        i0 = int(np.searchsorted(record.joint_t, record.motion_start_s - 1e-9))
        peak = float(np.max(np.linalg.norm(record.specific_force_tool[i0:], axis=1)))
        out_dir = None
        if log_dir is not None:
            out_dir = self.write_log(request, record, Path(log_dir), physics=physics)
        return LiftResult(
            failed=record.failed,
            t_fail_s=record.t_separation_s,
            peak_specific_force=peak,
            log_dir=out_dir,
            motion_time_s=sp.duration_s,
            saturated_steps=record.saturated_steps,
            record=record if keep_record else None,
            t_drop_s=record.t_drop_s,
        )

    def write_log(
        self,
        request: LiftRequest,
        record: RunRecord,
        parent: Path,
        physics: TrialPhysics | None = None,
    ) -> Path:
        """Raw log (DESIGN §4) + the cell's ground truth, through ``gompst.data.rawlog``;
        ``physics``, when the caller chose it (not drawn from the seed), goes to ``truth.json``."""
        from gompst.data.rawlog import JointLimits, RawLogMeta, write_raw_log

        joints: dict[str, np.ndarray] = {"timestamp": record.joint_t}
        for j in range(6):
            joints[f"actual_q_{j}"] = record.joint_q[:, j]
        for j in range(6):
            joints[f"actual_qd_{j}"] = record.joint_qd[:, j]
        pressure = {"timestamp": record.pressure_t, "p_kpa": record.pressure_pa / 1e3}
        meta = RawLogMeta(
            lift_id=request.lift_id,
            source="cell",
            mass_kg=float(request.mass_kg),
            grasp_angle_deg=float(request.grasp_angle_deg),
            a_max=float(request.a_max),
            j_max=float(request.j_max),
            robot=self.robot_name,
            gripper=self.gripper_name,
            started_at=CELL_EPOCH,
            seed=int(request.seed),
            t_motion_start_s=float(record.motion_start_s),
            extra={"t_motion_end_s": float(record.motion_end_s)},
        )
        truth = {
            "failed": record.failed,
            "t_fail_s": record.t_separation_s,  # true separation (grasp lost), log clock
            "t_separation_s": record.t_separation_s,
            "t_drop_s": record.t_drop_s,  # drop confirmed (block moved separation_mm)
            "t_motion_start_s": record.motion_start_s,
            "t_motion_end_s": record.motion_end_s,
            "collision": None if record.collision is None else list(record.collision),
            "saturated_steps": record.saturated_steps,
            "max_torque_ratio": record.max_torque_ratio,
        }
        if physics is not None:  # only then: logs of drawn trials stay byte-identical
            truth["trial_physics"] = asdict(physics)
        dt = float(record.truth_t[1] - record.truth_t[0])
        idx = np.minimum(np.round(record.joint_t / dt).astype(int), len(record.truth_t) - 1)
        arrays = {
            "timestamp": record.joint_t,
            "qdd": record.joint_qdd,
            "specific_force": record.specific_force_tool,
            "p_manifold_kpa": record.manifold_pa[idx] / 1e3,
            "fine_timestamp": record.truth_t,
            "fine_p_manifold_kpa": record.manifold_pa / 1e3,
            "fine_p_cup_kpa": record.cup_pa / 1e3,
            "fine_separation_m": record.separation_m,
        }
        if record.cups_holding is not None:
            arrays["fine_cups_holding"] = record.cups_holding
        return write_raw_log(
            parent / request.lift_id,
            meta,
            joints,
            pressure,
            truth=truth,
            truth_arrays=arrays,
            limits=JointLimits.from_robot(self.robot),
        )


def run_lift(
    request: LiftRequest, robot: RobotModel, params: Any, log_dir: Path | str | None = None
) -> LiftResult:
    """One lift (contract of docs/architecture.md); ``params`` is the composed config.

    For many lifts build one :class:`LiftRunner` and call :meth:`LiftRunner.run` (it caches the
    scenes and the IK paths).
    """
    return LiftRunner.from_params(robot, params).run(request, log_dir)
