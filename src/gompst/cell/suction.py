"""Lumped physical model of the 4-cup suction interface (DESIGN.md §6), vectorised over cups.

Per cup ``i`` (arrays have a leading axis of 4):

* **Geometry.** The anchor ``a_i`` is the undeformed lip centre on the gripper (tool frame
  ``c_i``, z = 0); the contact point ``b_i`` is the material point of the block face where the lip
  sealed. ``δ_i = R_toolᵀ (b_i − a_i)`` (tool frame, m): its z is minus the lip compression
  ``u_i`` (``u > 0`` pressed in), its x-y the shear deflection.
* **Lip (axial).** Compressive-only spring-damper: ``N_i = max(0, k_a u_i + c_a u̇_i)`` while
  ``u_i > 0`` (N). **Vacuum:** ``F_i = (p_atm − p_i) A_eff`` pulls the block towards the plate.
  Axial force on the block along tool +z: ``N_i − F_i``.
* **Lip (shear) and friction.** Elasto-plastic bristle: ``f_t = −k_s e − c_s ė`` with elastic
  deflection ``e = δ_t − s_i`` (``s_i`` the accumulated slip, m); ``|f_t| ≤ μ N_i``; beyond it
  the lip slides and ``s_i`` moves so that ``|k_s e| = μ N_i``. A sticking lip has the static
  coefficient ``r_s μ`` (``r_s`` = ``static_friction_ratio`` ≥ 1, elastomer on steel: static
  friction well above kinetic); from the step it slides it has the kinetic ``μ``, and it gets the
  static coefficient back only after ``t_restick`` without slip. So a short peak that breaks
  the static friction leaves the lip sliding at a lower load (a slide, once started, goes on),
  while a slower load of the same size that never breaks it holds. ``r_s = 1`` is pure Coulomb.
* **Seal.** Leak area ``A_i = A_0 + P_i`` (capped; fully open when the lip leaves the face).
  Below the seal limit ``u_seal`` (axial stretch past the limit) the interface leak grows
  exponentially as the lip unloads — rubber-seal leakage falls exponentially with contact
  pressure (Persson & Yang 2008) — and gross sliding past the slip limit opens channels
  ``k_slip·max(0, |s_i| − s_lim)``; the interface leak ``P_i`` tends to
  ``A_0 (exp((u_seal − u_i)/ℓ) − 1) + k_slip·max(0, |s_i| − s_lim)`` with the lip's
  viscoelastic time constant ``τ_peel`` (the lip needs time to lift, to open the channels and
  to reseal: the progressive leak seen as > 0.1 s of cup deformation before a failure).
  Shear deflection ``e`` tilts the lip and lifts its trailing
  edge by ``κ |e|``, which counts as lost compression for the leak (not for friction); the
  contact line breaks after gross sliding past the slip limit.
* **Pneumatics.** Isothermal volumes (cups ``V_c``, manifold ``V_m``); flows in m³/s at standard
  (atmospheric) conditions: orifice inflow through ``A_i`` (regularised at Δp → 0), laminar tube
  ``G (p_i − p_m)`` to the manifold, and a vacuum generator with a linear flow curve
  ``Q_max (p_m − p_ult)/(p_atm − p_ult)``. Integrated by linearised implicit Euler per volume,
  which stays stable when a cup vents in well under a step.

Forces are returned in the world frame and applied at ``b_i`` on the block and, opposite, on the
gripper (same points, so angular momentum is conserved).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gompst.cell.params import TrialPhysics

DP_REGULARISE_PA = 300.0  # orifice-flow regularisation near zero pressure difference


@dataclass
class SuctionState:
    """Mutable per-run state. Pressures absolute (Pa); lengths m."""

    p_cup: np.ndarray  # (4,)
    p_manifold: float
    slip: np.ndarray  # (4, 2) accumulated lip slip in the tool x-y plane
    contact_block: np.ndarray  # (4, 3) lip contact points in the block frame
    leak_area: np.ndarray  # (4,) m², last computed
    compression: np.ndarray  # (4,) m, last computed
    normal_force: np.ndarray  # (4,) N, lip compressive load, last computed
    peel_area: np.ndarray  # (4,) m², leak area opened by lip peel (lags the peel excess)
    delta_prev: np.ndarray | None = None  # (4, 3) last deflection (tool frame), m
    slip_mag: np.ndarray | None = None  # (4,) |slip|, m (None until the first slip)
    # (4,) s since the lip last slid; inf: it has not slid (its static friction holds)
    since_slip: np.ndarray = field(default_factory=lambda: np.full(4, np.inf))

    def copy(self) -> SuctionState:
        return SuctionState(
            self.p_cup.copy(),
            self.p_manifold,
            self.slip.copy(),
            self.contact_block.copy(),
            self.leak_area.copy(),
            self.compression.copy(),
            self.normal_force.copy(),
            self.peel_area.copy(),
            None if self.delta_prev is None else self.delta_prev.copy(),
            None if self.slip_mag is None else self.slip_mag.copy(),
            self.since_slip.copy(),
        )


class SuctionModel:
    """The suction interface of one trial (immutable constants; state in :class:`SuctionState`).

    Args:
        physics: the trial's physics.
        cup_positions_tool: (4, 3) lip centres in the tool frame, m.
        cup_area_m2: effective area of one cup, m².
    """

    def __init__(
        self, physics: TrialPhysics, cup_positions_tool: np.ndarray, cup_area_m2: float
    ) -> None:
        self.ph = physics
        self.cups = np.asarray(cup_positions_tool, dtype=float)
        if self.cups.shape != (4, 3):
            raise ValueError(f"cup_positions_tool must be (4, 3), got {self.cups.shape}")
        self.area = float(cup_area_m2)
        self.p_atm = physics.p_atm_pa
        self.p_ult = physics.p_atm_pa - physics.ejector_vacuum_pa
        self.orifice = physics.discharge_coefficient * np.sqrt(2.0 / physics.air_density_kg_m3)
        self.gen_slope = physics.ejector_flow_m3_s / physics.ejector_vacuum_pa
        self._peel_cache = (-1.0, 0.0)
        self._zero43 = np.zeros((4, 3))
        self._ks_neg = -physics.shear_stiffness_n_m
        self._tilt = physics.shear_peel_ratio / physics.shear_stiffness_n_m
        self._inv_peel = 1.0 / physics.peel_length_m
        # pure Coulomb (ratio 1) keeps the single-coefficient arithmetic of the strong cell
        self._stick_slip = physics.static_friction_ratio > 1.0

    def _friction_limit(self, state: SuctionState, n: np.ndarray) -> np.ndarray:
        """(4,) friction limit (N): static ``r_s μ N`` for a sticking lip, kinetic ``μ N`` within
        ``t_restick`` of its last slip."""
        mu = self.ph.friction_mu
        if not self._stick_slip:
            return mu * n
        sticking = state.since_slip >= self.ph.restick_time_s
        return np.where(sticking, mu * self.ph.static_friction_ratio, mu) * n

    def _peel_alpha(self, dt: float) -> float:
        if dt != self._peel_cache[0]:
            self._peel_cache = (dt, 1.0 - float(np.exp(-dt / self.ph.peel_time_constant_s)))
        return self._peel_cache[1]

    # ---- pneumatics -------------------------------------------------------------------------
    def _leak_flow(self, p_cup: np.ndarray, area: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inflow (m³/s std) through ``area`` and its derivative w.r.t. the cup pressure."""
        dp = np.maximum(self.p_atm - p_cup, 0.0)
        root = np.sqrt(dp + DP_REGULARISE_PA)
        q = self.orifice * area * dp / root
        dq_ddp = self.orifice * area * (dp + 2.0 * DP_REGULARISE_PA) / (2.0 * root**3)
        return q, -dq_ddp

    def step_pneumatics(self, state: SuctionState, dt: float) -> None:
        """Advance cup and manifold pressures by ``dt``: linearised implicit Euler on the coupled
        5-volume system (cups couple only through the manifold, so the solve is a Schur
        complement on the manifold pressure)."""
        ph = self.ph
        g = ph.tube_conductance_m3_s_pa
        q_leak, dq = self._leak_flow(state.p_cup, state.leak_area)
        kc = self.p_atm / ph.cup_volume_m3
        km = self.p_atm / ph.manifold_volume_m3
        pm = state.p_manifold
        tube = g * (state.p_cup - pm)
        f_c = kc * (q_leak - tube)
        active = pm > self.p_ult
        slope = self.gen_slope if active else 0.0
        f_m = km * (float(tube.sum()) - slope * (pm - self.p_ult))
        a = 1.0 - dt * kc * (dq - g)  # (4,) diagonal of I − dt J for the cups
        b = dt * kc * g  # cup row: coupling to the manifold
        c = dt * km * g  # manifold row: coupling to each cup
        d_mm = 1.0 + dt * km * (4.0 * g + slope)
        inv_a = 1.0 / a
        dpm = (dt * f_m + c * float(np.sum(dt * f_c * inv_a))) / (d_mm - c * b * float(inv_a.sum()))
        p_cup = state.p_cup + (dt * f_c + b * dpm) * inv_a
        np.clip(p_cup, self.p_ult, self.p_atm, out=p_cup)
        state.p_cup = p_cup
        state.p_manifold = float(min(max(pm + dpm, self.p_ult), self.p_atm))

    def steady_state(self, iterations: int = 4000, dt: float = 1e-3) -> tuple[float, float]:
        """Static-hold cup and manifold pressures (Pa) with only the base leaks open."""
        state = self.initial_state(np.zeros((4, 3)), self.p_atm, self.p_atm)
        for _ in range(iterations):
            self.step_pneumatics(state, dt)
        return float(state.p_cup.mean()), state.p_manifold

    def initial_state(
        self, contact_block: np.ndarray, p_cup: float, p_manifold: float
    ) -> SuctionState:
        return SuctionState(
            p_cup=np.full(4, float(p_cup)),
            p_manifold=float(p_manifold),
            slip=np.zeros((4, 2)),
            contact_block=np.asarray(contact_block, dtype=float).copy(),
            leak_area=np.full(4, self.ph.base_leak_m2),
            compression=np.zeros(4),
            normal_force=np.zeros(4),
            peel_area=np.zeros(4),
        )

    # ---- mechanics --------------------------------------------------------------------------
    def forces(
        self,
        state: SuctionState,
        tool_rot: np.ndarray,
        tool_pos: np.ndarray,
        block_rot: np.ndarray,
        block_pos: np.ndarray,
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cup forces on the block and update of slip, compression and leak area.

        Deflection rates are backward differences of the deflection over the step (the
        spring-dampers are explicit elements, so this is their natural discretisation).

        Args:
            state: updated in place (slip, compression, normal force, leak area, deflection).
            tool_rot, tool_pos: (3, 3), (3,) world pose of the tool frame.
            block_rot, block_pos: (3, 3), (3,) world pose of the block frame (its centroid).
            dt: physics step (s).

        Returns:
            (forces (4, 3) on the block in world frame [N], points (4, 3) world [m]).
        """
        ph = self.ph
        b_w = block_pos + state.contact_block @ block_rot.T
        delta = (b_w - tool_pos) @ tool_rot - self.cups  # (4,3) tool frame
        prev = state.delta_prev
        state.delta_prev = delta
        rate = self._zero43 if prev is None else (delta - prev) * (1.0 / dt)
        comp = -delta[:, 2]
        touching = comp > 0.0
        n = np.maximum(ph.axial_stiffness_n_m * comp - ph.axial_damping_n_s_m * rate[:, 2], 0.0)
        n *= touching
        # shear bristle + Coulomb limit: f_t = -k_s e - c_s ė with e = δ_t - slip
        ft = self._ks_neg * (delta[:, :2] - state.slip) - ph.shear_damping_n_s_m * rate[:, :2]
        mag = np.sqrt(ft[:, 0] ** 2 + ft[:, 1] ** 2)
        limit = self._friction_limit(state, n)
        sliding = mag > limit
        if self._stick_slip:
            # a lip held at exactly its kinetic limit has stopped (its slip no longer moves):
            # only a load above the limit, not its rounding, keeps it sliding
            moving = mag > limit * (1.0 + 1e-9)
            state.since_slip = np.where(moving, 0.0, state.since_slip + dt)
        if sliding.any():
            scale = np.where(sliding, limit / np.maximum(mag, 1e-12), 1.0)
            ft *= scale[:, None]
            mag = np.minimum(mag, limit)
            state.slip = np.where(
                sliding[:, None], delta[:, :2] + ft / ph.shear_stiffness_n_m, state.slip
            )
            state.slip_mag = np.sqrt(state.slip[:, 0] ** 2 + state.slip[:, 1] ** 2)
        f_tool = np.empty((4, 3))
        f_tool[:, :2] = ft
        f_tool[:, 2] = n - (self.p_atm - state.p_cup) * self.area
        # seal: lost compression (plus the shear tilt of the lip, |e| ≈ |f_t| / k_s)
        lost = ph.seal_compression_m - comp + self._tilt * mag
        target = ph.base_leak_m2 * np.expm1(np.clip(lost * self._inv_peel, 0.0, 12.0))
        if state.slip_mag is not None:  # channels opened by the slid lip
            target += ph.slip_leak_m2_per_m * np.maximum(state.slip_mag - ph.slip_limit_m, 0.0)
        # the lip's viscoelastic response: the interface leak follows its target with τ_peel
        state.peel_area += (target - state.peel_area) * self._peel_alpha(dt)
        area = ph.base_leak_m2 + state.peel_area
        area[~touching] = ph.max_leak_m2  # lip off the face: the cup is open
        state.leak_area = np.minimum(area, ph.max_leak_m2)
        state.compression = comp
        state.normal_force = n
        return f_tool @ tool_rot.T, b_w
