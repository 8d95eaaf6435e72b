"""Quasi-static rigid-cup model of suction failure (paper §4.4, eqs. (1)–(6)) and its fits.

Everything is in the tool frame ``suction_tool`` (z from the gripper towards the object). The
block's grasped face lies on the cup-lip plane z = 0, its centroid at ``(0, 0, c)`` with ``c`` half
its height. The load is the specific force ``s`` (m/s²): the cups must exert ``m s`` on the block
(``s = R_toolᵀ(a − g)``, so a top-down block at rest has ``s = (0, 0, −g)``). The suction normal of
the grasped face is ``n_obj = −z``; ``θ = angle(s, n_obj)`` (see :mod:`gompst.constraints.suction`).

Per cup ``i`` at lip point ``(x_i, y_i, 0)`` (lever ``r_i = (x_i, y_i, −c)`` from the centroid):
suction ``f_s,i = F_s n_obj`` with ``F_s = Δp A`` (datasheet vacuum, effective area), reaction
``f_n,i = −α_i n_obj`` (eq. 3), friction ``f_f,i = β_i t̂`` along the tangential load direction
``t̂ = s_xy / ‖s_xy‖`` (eqs. 4–5, the direction opposing the motion the block would make without
friction), and a common ratio ``β_i = γ α_i`` (eq. 6). Force (1) and moment (2) balance give

    Σ α_i = n F_s + m s_z,   Σ x_i α_i = −c m s_x,   Σ y_i α_i = −c m s_y,   γ Σ α_i = m ‖s_xy‖,

and the moment about z is then balanced identically. With four cups the normal forces are
statically indeterminate by one "twist" mode; the rigid-plate closure (rigid block on equal
contacts, the quasi-static limit the paper argues for) is the minimum-norm solution, ``α`` affine in
the cup position. The grasp holds iff ``α_i ≥ 0`` for all cups and ``β_i ≤ μ α_i`` (i.e. ``γ ≤ μ``);
otherwise it fails by force imbalance (Σα < 0), moment imbalance (some α_i < 0) or sliding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gompst.config import ConfigError
from gompst.robot.model import GripperSpec, ObjectSettings

G0 = 9.80665


@dataclass(frozen=True)
class SuctionDatasheet:
    """Nominal datasheet values the analytic models may use (never the cell's hidden ones).

    ``cup_xy_m`` (n, 2) cup-lip centres in the tool frame (m); ``cup_area_m2`` effective area of
    one cup; ``vacuum_kpa_gauge`` the vacuum below atmosphere (kPa); ``friction_mu`` lip friction;
    ``footprint_m`` (x, y) of the grasped face and ``density_kg_m3`` of the steel block (its height
    follows from the mass).
    """

    cup_xy_m: np.ndarray
    cup_area_m2: float
    vacuum_kpa_gauge: float
    friction_mu: float
    footprint_m: tuple[float, float]
    density_kg_m3: float

    @classmethod
    def from_gripper(
        cls, gripper: GripperSpec, footprint_m: Sequence[float], density_kg_m3: float
    ) -> SuctionDatasheet:
        """The datasheet of ``gripper`` holding a block of ``footprint_m`` (x, y; m) and
        ``density_kg_m3``. Raises ``ValueError`` for a non-positive footprint or density."""
        footprint = tuple(float(v) for v in footprint_m)
        if len(footprint) != 2 or min(footprint) <= 0:
            raise ValueError(f"block footprint must be 2 positive numbers, got {footprint}")
        if not density_kg_m3 > 0:
            raise ValueError(f"block density must be > 0, got {density_kg_m3}")
        return cls(
            cup_xy_m=gripper.cup_positions_tool[:, :2].copy(),
            cup_area_m2=gripper.cup_area_m2,
            vacuum_kpa_gauge=gripper.vacuum_kpa_gauge,
            friction_mu=gripper.friction_mu,
            footprint_m=(footprint[0], footprint[1]),
            density_kg_m3=float(density_kg_m3),
        )

    def with_vacuum(self, vacuum_kpa_gauge: float) -> SuctionDatasheet:
        """The same gripper at another vacuum (kPa gauge, > 0): e.g. the level a lab's pressure
        sensor reads at rest instead of the datasheet's."""
        if not (np.isfinite(vacuum_kpa_gauge) and vacuum_kpa_gauge > 0):
            raise ConfigError(f"vacuum must be a positive number of kPa, got {vacuum_kpa_gauge}")
        return replace(self, vacuum_kpa_gauge=float(vacuum_kpa_gauge))

    @classmethod
    def from_settings(cls, gripper: GripperSpec, block: ObjectSettings) -> SuctionDatasheet:
        """The datasheet of ``gripper`` and the ``object`` group's blocks."""
        return cls.from_gripper(gripper, block.footprint_m, block.density_kg_m3)

    @property
    def n_cups(self) -> int:
        return int(self.cup_xy_m.shape[0])

    @property
    def suction_force_per_cup_n(self) -> float:
        """``F_s = Δp A`` (N)."""
        return self.vacuum_kpa_gauge * 1e3 * self.cup_area_m2

    def centroid_height_m(self, mass_kg: float) -> float:
        """Distance ``c`` of the block centroid from the grasped face (m)."""
        area = self.footprint_m[0] * self.footprint_m[1]
        return mass_kg / (self.density_kg_m3 * area) / 2.0

    def unimodal_a_fail(self, mass_kg: float) -> float:
        """``a_fail = Σ f_s,i / m`` (m/s²), the unimodal limit on ‖s‖."""
        return self.n_cups * self.suction_force_per_cup_n / mass_kg


@dataclass(frozen=True)
class QuasiStaticSolution:
    """Solution of eqs. (1)–(6) for loads ``s`` (..., 3). Forces in N.

    ``alpha``/``beta`` (..., n) normal / friction magnitudes, ``gamma`` (...) common friction
    ratio, and the failure flags (...): ``force_imbalance`` (Σα < 0), ``moment_imbalance`` (some
    α_i < 0), ``sliding`` (γ > μ). ``held`` = none of them.
    """

    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    force_imbalance: np.ndarray
    moment_imbalance: np.ndarray
    sliding: np.ndarray

    @property
    def held(self) -> np.ndarray:
        return ~(self.force_imbalance | self.moment_imbalance | self.sliding)


def solve_quasi_static(
    sheet: SuctionDatasheet, mass_kg: float, s: np.ndarray, tol: float = 1e-12
) -> QuasiStaticSolution:
    """Solve the rigid-cup model for specific forces ``s`` (..., 3) m/s², tool frame."""
    s = np.asarray(s, dtype=float)
    m = float(mass_kg)
    c = sheet.centroid_height_m(m)
    fs = sheet.suction_force_per_cup_n
    xy = sheet.cup_xy_m
    a_mat = np.vstack([np.ones(sheet.n_cups), xy[:, 0], xy[:, 1]])  # (3, n)
    pinv = np.linalg.pinv(a_mat)  # (n, 3): minimum-norm (rigid-plate) closure
    rhs = np.stack(
        [sheet.n_cups * fs + m * s[..., 2], -c * m * s[..., 0], -c * m * s[..., 1]], axis=-1
    )
    alpha = rhs @ pinv.T
    total = rhs[..., 0]
    shear = m * np.hypot(s[..., 0], s[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        gamma = np.where(total > tol, shear / np.where(total > tol, total, 1.0), np.inf)
    gamma = np.where(shear <= tol, 0.0, gamma)
    finite = np.isfinite(gamma)[..., None]
    beta = np.where(finite, np.where(finite, gamma[..., None], 0.0) * alpha, np.inf)
    scale = max(fs, 1.0)
    force_imb = total < -tol * scale
    moment_imb = np.any(alpha < -1e-9 * scale, axis=-1) & ~force_imb
    sliding = gamma > sheet.friction_mu * (1 + 1e-12)
    return QuasiStaticSolution(
        alpha=alpha,
        beta=beta,
        gamma=gamma,
        force_imbalance=force_imb,
        moment_imbalance=moment_imb,
        sliding=sliding,
    )


def load_vectors(theta_rad: np.ndarray, magnitude: np.ndarray, azimuth_rad: float) -> np.ndarray:
    """Specific force of magnitude ``a`` at angle θ from ``n_obj = −z``, azimuth ψ about z."""
    st = np.sin(theta_rad)
    return np.stack(
        [
            magnitude * st * np.cos(azimuth_rad),
            magnitude * st * np.sin(azimuth_rad),
            -magnitude * np.cos(theta_rad),
        ],
        axis=-1,
    )


@dataclass(frozen=True)
class MultimodalFit:
    """Boundary of the multimodal model on a θ grid and its polynomial fit, for one mass.

    ``theta_rad`` (T,), ``boundary`` (T,) largest held ‖s‖ (m/s²) over the worst azimuth
    (``capped`` where no failure occurs up to ``a_grid_max``), ``mode`` (T,) failure mode at the
    boundary, ``coeffs`` (order+1,) of ``p(θ) = Σ c_k θ^k`` (θ in rad, increasing powers) fitted on
    ``[0, theta_max_rad]``; ``held_grid`` (T, A) the classification on the grid ``a_grid``.
    """

    mass_kg: float
    theta_rad: np.ndarray
    boundary: np.ndarray
    capped: np.ndarray
    mode: tuple[str, ...]
    coeffs: np.ndarray
    theta_max_rad: float
    a_grid: np.ndarray
    held_grid: np.ndarray
    a_fail_unimodal: float

    def fit_residual_max(self) -> float:
        p = np.polynomial.polynomial.polyval(self.theta_rad, self.coeffs)
        return float(np.max(np.abs(p - self.boundary)))

    def to_json(self) -> dict[str, Any]:
        return {
            "mass_kg": self.mass_kg,
            "a_fail_unimodal_m_s2": self.a_fail_unimodal,
            "poly_coeffs_increasing_rad": [float(c) for c in self.coeffs],
            "theta_max_rad": self.theta_max_rad,
            "fit_residual_max_m_s2": self.fit_residual_max(),
            "boundary_theta_deg": [float(math.degrees(t)) for t in self.theta_rad],
            "boundary_m_s2": [float(b) for b in self.boundary],
            "boundary_capped": [bool(c) for c in self.capped],
            "boundary_mode": list(self.mode),
        }


def fit_multimodal(
    sheet: SuctionDatasheet,
    mass_kg: float,
    *,
    theta_max_deg: float = 120.0,
    n_theta: int = 121,
    a_grid_max: float = 150.0,
    a_grid_step: float = 0.05,
    azimuths_deg: tuple[float, ...] = (0.0, 15.0, 30.0, 45.0),
    order: int = 4,
) -> MultimodalFit:
    """Solve the model on a (θ, ‖s‖, azimuth) grid, extract the boundary, fit ``p(θ)``."""
    if not (0 < theta_max_deg <= 180) or n_theta < order + 1 or a_grid_step <= 0:
        raise ValueError("fit_multimodal: need 0 < theta_max_deg <= 180, n_theta > order")
    theta = np.radians(np.linspace(0.0, theta_max_deg, n_theta))
    a_grid = np.arange(a_grid_step, a_grid_max + 0.5 * a_grid_step, a_grid_step)
    held = np.ones((n_theta, a_grid.size), dtype=bool)
    modes = np.full((n_theta, a_grid.size), "", dtype=object)
    for psi in np.radians(azimuths_deg):
        s = load_vectors(theta[:, None], a_grid[None, :], float(psi))
        sol = solve_quasi_static(sheet, mass_kg, s)
        newly = held & ~sol.held
        modes[newly & sol.sliding] = "sliding"
        modes[newly & sol.moment_imbalance & ~sol.sliding] = "moment_imbalance"
        modes[newly & sol.force_imbalance] = "force_imbalance"
        held &= sol.held
    boundary = np.empty(n_theta)
    capped = np.zeros(n_theta, dtype=bool)
    mode: list[str] = []
    for k in range(n_theta):
        fails = np.flatnonzero(~held[k])
        if fails.size == 0:
            boundary[k] = a_grid[-1]
            capped[k] = True
            mode.append("none")
        else:
            first = fails[0]
            boundary[k] = a_grid[first - 1] if first > 0 else 0.0
            mode.append(str(modes[k, first]))
    coeffs = np.polynomial.polynomial.polyfit(theta, boundary, order)
    return MultimodalFit(
        mass_kg=float(mass_kg),
        theta_rad=theta,
        boundary=boundary,
        capped=capped,
        mode=tuple(mode),
        coeffs=coeffs,
        theta_max_rad=float(theta[-1]),
        a_grid=a_grid,
        held_grid=held,
        a_fail_unimodal=sheet.unimodal_a_fail(mass_kg),
    )
