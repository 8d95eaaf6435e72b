"""The virtual cell's hidden physical parameters (``conf/cell``): nominal values + trial ranges.

:class:`CellParams` is the validated config group; :meth:`CellParams.sample_trial` draws one
trial's concrete physics (:class:`TrialPhysics`, SI units throughout: Pa, m, m³, m³/s at standard
conditions, N/m, N·s/m) from an explicit ``numpy.random.Generator``. Only ``gompst.cell`` reads
these values; the learner and the planner never do.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from gompst.config import ConfigError

NL_MIN = 1e-3 / 60.0  # one normal litre per minute in m³/s


@dataclass(frozen=True)
class Randomised:
    """A nominal value with a uniform per-trial range ``[low, high]`` (config units)."""

    nominal: float
    low: float
    high: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high)) if self.high > self.low else self.nominal


@dataclass(frozen=True)
class TrialPhysics:
    """Concrete physics of one trial, SI units. Frames: per-cup quantities are per cup."""

    timestep_s: float
    gravity_m_s2: float
    p_atm_pa: float
    command_period_s: float
    command_delay_periods: int
    kp_per_s2: float
    kd_per_s: float
    ejector_vacuum_pa: float  # gauge, > 0
    ejector_flow_m3_s: float  # at atmosphere, standard conditions
    manifold_volume_m3: float
    cup_volume_m3: float
    tube_conductance_m3_s_pa: float
    discharge_coefficient: float
    air_density_kg_m3: float
    base_leak_m2: float
    max_leak_m2: float
    friction_mu: float  # kinetic (sliding) coefficient
    static_friction_ratio: float  # static / kinetic coefficient (>= 1)
    restick_time_s: float  # no-slip time after which a sliding lip has its static friction back
    axial_stiffness_n_m: float
    axial_damping_n_s_m: float
    shear_stiffness_n_m: float
    shear_damping_n_s_m: float
    seal_compression_m: float
    peel_length_m: float
    shear_peel_ratio: float
    peel_time_constant_s: float
    slip_limit_m: float
    slip_leak_m2_per_m: float
    block_offset_m: tuple[float, float]
    block_yaw_rad: float
    sensor_rate_hz: float
    sensor_lag_s: float
    sensor_noise_pa: float
    sensor_quantum_pa: float
    sensor_phase_s: float
    separation_m: float
    settle_s: float


@dataclass(frozen=True)
class LiftGeometry:
    """The data-collection lift: vertical line of ``height_m`` from ``start_xyz_m`` (base frame)."""

    height_m: float
    v_max_m_s: float
    hold_s: float
    start_xyz_m: tuple[float, float, float]
    start_raise_m: float  # start height added at 90° (× sin θ): keeps the forearm off the table

    def start(self, angle_deg: float) -> np.ndarray:
        """(3,) tool-origin start position (base frame, m) of a lift at ``angle_deg``."""
        xyz = np.asarray(self.start_xyz_m, dtype=float).copy()
        xyz[2] += self.start_raise_m * float(np.sin(np.deg2rad(angle_deg)))
        return xyz


def _num(cfg: Any, key: str, positive: bool = True, allow_zero: bool = False) -> float:
    parts = key.split(".")
    node = cfg
    for part in parts:
        if node is None or part not in node:
            raise ConfigError(f"config key 'cell.{key}' is missing")
        node = node[part]
    try:
        value = float(node)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"config key 'cell.{key}' must be a number, got {node!r}") from exc
    if not np.isfinite(value):
        raise ConfigError(f"config key 'cell.{key}' must be finite, got {value}")
    if positive and not (value > 0 or (allow_zero and value == 0)):
        raise ConfigError(f"config key 'cell.{key}' must be > 0, got {value}")
    return value


def _randomised(cfg: Any, key: str) -> Randomised:
    nominal = _num(cfg, f"{key}.nominal")
    rng_key = f"{key}.range"
    node = OmegaConf.select(OmegaConf.create(cfg) if isinstance(cfg, dict) else cfg, rng_key)
    if node is None:
        raise ConfigError(f"config key 'cell.{rng_key}' is missing")
    values = list(node)
    if len(values) != 2:
        raise ConfigError(f"config key 'cell.{rng_key}' must be [low, high], got {values}")
    low, high = float(values[0]), float(values[1])
    if not (0 < low <= nominal <= high):
        raise ConfigError(
            f"config key 'cell.{rng_key}' must satisfy 0 < low <= nominal ({nominal}) <= high, "
            f"got [{low}, {high}]"
        )
    return Randomised(nominal, low, high)


def _friction_ratio(cfg: Any) -> float:
    ratio = _num(cfg, "cup.static_friction_ratio")
    if ratio < 1.0:
        raise ConfigError(
            f"config key 'cell.cup.static_friction_ratio' must be >= 1 (static friction is never "
            f"below kinetic), got {ratio}"
        )
    return ratio


@dataclass(frozen=True)
class CellParams:
    """The validated ``cell`` config group (config units: kPa, mm, cm³, NL/min as commented)."""

    timestep_s: float
    gravity_m_s2: float
    p_atm_kpa: float
    command_period_s: float
    command_delay_periods: int
    natural_frequency_rad_s: float
    damping_ratio: float
    ejector_vacuum_kpa: Randomised
    ejector_flow_nl_min: float
    manifold_volume_cm3: float
    cup_volume_cm3: float
    tube_conductance_nl_min_kpa: float
    discharge_coefficient: float
    air_density_kg_m3: float
    base_leak_mm2: Randomised
    max_leak_mm2: float
    friction_mu: Randomised
    static_friction_ratio: float
    restick_time_s: float
    axial_stiffness_n_m: Randomised
    axial_damping_n_s_m: float
    shear_stiffness_n_m: Randomised
    shear_damping_n_s_m: float
    seal_compression_mm: float
    peel_length_mm: float
    shear_peel_ratio: float
    peel_time_constant_s: float
    slip_limit_mm: float
    slip_leak_mm2_per_mm: float
    placement_offset_mm: float
    yaw_offset_deg: float
    sensor_rate_hz: float
    sensor_lag_s: float
    sensor_noise_kpa: Randomised
    sensor_quantum_kpa: float
    separation_mm: float
    settle_s: float
    execute_hold_s: float
    lift: LiftGeometry

    @classmethod
    def from_config(cls, cfg: Any) -> CellParams:
        """Validate the ``cell`` group (a DictConfig or dict); errors name the key."""
        if cfg is None:
            raise ConfigError("config group 'cell' is missing")
        if isinstance(cfg, dict):
            cfg = OmegaConf.create(cfg)
        timestep = _num(cfg, "timestep_s")
        if timestep > 0.001 + 1e-12:
            raise ConfigError(f"config key 'cell.timestep_s' must be <= 0.001 s, got {timestep}")
        period = _num(cfg, "control.command_period_s")
        ratio = period / timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                "config key 'cell.control.command_period_s' must be an integer multiple of "
                f"'cell.timestep_s' ({period} / {timestep})"
            )
        start = list(OmegaConf.select(cfg, "lift.start_xyz_m") or [])
        if len(start) != 3:
            raise ConfigError(f"config key 'cell.lift.start_xyz_m' must be 3 numbers, got {start}")
        seal = _num(cfg, "cup.seal_compression_mm")
        return cls(
            timestep_s=timestep,
            gravity_m_s2=_num(cfg, "gravity_m_s2"),
            p_atm_kpa=_num(cfg, "p_atm_kpa"),
            command_period_s=period,
            command_delay_periods=int(_num(cfg, "control.command_delay_periods", allow_zero=True)),
            natural_frequency_rad_s=_num(cfg, "control.natural_frequency_rad_s"),
            damping_ratio=_num(cfg, "control.damping_ratio"),
            ejector_vacuum_kpa=_randomised(cfg, "pneumatics.ejector_vacuum_kpa"),
            ejector_flow_nl_min=_num(cfg, "pneumatics.ejector_flow_nl_min"),
            manifold_volume_cm3=_num(cfg, "pneumatics.manifold_volume_cm3"),
            cup_volume_cm3=_num(cfg, "pneumatics.cup_volume_cm3"),
            tube_conductance_nl_min_kpa=_num(cfg, "pneumatics.tube_conductance_nl_min_kpa"),
            discharge_coefficient=_num(cfg, "pneumatics.discharge_coefficient"),
            air_density_kg_m3=_num(cfg, "pneumatics.air_density_kg_m3"),
            base_leak_mm2=_randomised(cfg, "pneumatics.base_leak_mm2"),
            max_leak_mm2=_num(cfg, "pneumatics.max_leak_mm2"),
            friction_mu=_randomised(cfg, "cup.friction_mu"),
            static_friction_ratio=_friction_ratio(cfg),
            restick_time_s=_num(cfg, "cup.restick_time_s"),
            axial_stiffness_n_m=_randomised(cfg, "cup.axial_stiffness_n_m"),
            axial_damping_n_s_m=_num(cfg, "cup.axial_damping_n_s_m", allow_zero=True),
            shear_stiffness_n_m=_randomised(cfg, "cup.shear_stiffness_n_m"),
            shear_damping_n_s_m=_num(cfg, "cup.shear_damping_n_s_m", allow_zero=True),
            seal_compression_mm=seal,
            peel_length_mm=_num(cfg, "cup.peel_length_mm"),
            shear_peel_ratio=_num(cfg, "cup.shear_peel_ratio", allow_zero=True),
            peel_time_constant_s=_num(cfg, "cup.peel_time_constant_s"),
            slip_limit_mm=_num(cfg, "cup.slip_limit_mm"),
            slip_leak_mm2_per_mm=_num(cfg, "cup.slip_leak_mm2_per_mm"),
            placement_offset_mm=_num(cfg, "block.placement_offset_mm", allow_zero=True),
            yaw_offset_deg=_num(cfg, "block.yaw_offset_deg", allow_zero=True),
            sensor_rate_hz=_num(cfg, "sensor.rate_hz"),
            sensor_lag_s=_num(cfg, "sensor.lag_s"),
            sensor_noise_kpa=_randomised(cfg, "sensor.noise_kpa"),
            sensor_quantum_kpa=_num(cfg, "sensor.quantum_kpa"),
            separation_mm=_num(cfg, "outcome.separation_mm"),
            settle_s=_num(cfg, "outcome.settle_s"),
            execute_hold_s=_num(cfg, "execute.hold_s", allow_zero=True),
            lift=LiftGeometry(
                height_m=_num(cfg, "lift.height_m"),
                v_max_m_s=_num(cfg, "lift.v_max_m_s"),
                hold_s=_num(cfg, "lift.hold_s", allow_zero=True),
                start_xyz_m=tuple(float(v) for v in start),  # type: ignore[arg-type]
                start_raise_m=_num(cfg, "lift.start_raise_m", allow_zero=True),
            ),
        )

    def _physics(
        self, draw: dict[str, float], offset: tuple[float, float], yaw: float, phase: float
    ):
        kpa, mm, mm2 = 1e3, 1e-3, 1e-6
        omega = self.natural_frequency_rad_s
        return TrialPhysics(
            timestep_s=self.timestep_s,
            gravity_m_s2=self.gravity_m_s2,
            p_atm_pa=self.p_atm_kpa * kpa,
            command_period_s=self.command_period_s,
            command_delay_periods=self.command_delay_periods,
            kp_per_s2=omega**2,
            kd_per_s=2.0 * self.damping_ratio * omega,
            ejector_vacuum_pa=draw["ejector_vacuum_kpa"] * kpa,
            ejector_flow_m3_s=self.ejector_flow_nl_min * NL_MIN,
            manifold_volume_m3=self.manifold_volume_cm3 * 1e-6,
            cup_volume_m3=self.cup_volume_cm3 * 1e-6,
            tube_conductance_m3_s_pa=self.tube_conductance_nl_min_kpa * NL_MIN / kpa,
            discharge_coefficient=self.discharge_coefficient,
            air_density_kg_m3=self.air_density_kg_m3,
            base_leak_m2=draw["base_leak_mm2"] * mm2,
            max_leak_m2=self.max_leak_mm2 * mm2,
            friction_mu=draw["friction_mu"],
            static_friction_ratio=self.static_friction_ratio,
            restick_time_s=self.restick_time_s,
            axial_stiffness_n_m=draw["axial_stiffness_n_m"],
            axial_damping_n_s_m=self.axial_damping_n_s_m,
            shear_stiffness_n_m=draw["shear_stiffness_n_m"],
            shear_damping_n_s_m=self.shear_damping_n_s_m,
            seal_compression_m=self.seal_compression_mm * mm,
            peel_length_m=self.peel_length_mm * mm,
            shear_peel_ratio=self.shear_peel_ratio,
            peel_time_constant_s=self.peel_time_constant_s,
            slip_limit_m=self.slip_limit_mm * mm,
            slip_leak_m2_per_m=self.slip_leak_mm2_per_mm * mm2 / mm,
            block_offset_m=(offset[0] * mm, offset[1] * mm),
            block_yaw_rad=float(np.deg2rad(yaw)),
            sensor_rate_hz=self.sensor_rate_hz,
            sensor_lag_s=self.sensor_lag_s,
            sensor_noise_pa=draw["sensor_noise_kpa"] * kpa,
            sensor_quantum_pa=self.sensor_quantum_kpa * kpa,
            sensor_phase_s=phase,
            separation_m=self.separation_mm * mm,
            settle_s=self.settle_s,
        )

    def _randomised_fields(self) -> dict[str, Randomised]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.type == "Randomised"}

    def nominal(self) -> TrialPhysics:
        """The nominal cell: every randomised value at its nominal, block centred."""
        draw = {name: r.nominal for name, r in self._randomised_fields().items()}
        return self._physics(draw, (0.0, 0.0), 0.0, 0.0)

    def sample_trial(self, rng: np.random.Generator) -> TrialPhysics:
        """One trial's physics drawn uniformly in the configured ranges (fixed draw order)."""
        draw = {name: r.draw(rng) for name, r in sorted(self._randomised_fields().items())}
        off = self.placement_offset_mm
        offset = (float(rng.uniform(-off, off)), float(rng.uniform(-off, off)))
        yaw = float(rng.uniform(-self.yaw_offset_deg, self.yaw_offset_deg))
        phase = float(rng.uniform(0.0, 1.0 / self.sensor_rate_hz))
        return self._physics(draw, offset, yaw, phase)

    def with_overrides(self, **changes: Any) -> CellParams:
        """A copy with some fields replaced (for calibration experiments)."""
        return replace(self, **changes)
