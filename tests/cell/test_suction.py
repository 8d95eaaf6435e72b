"""The lumped suction model: friction cone, force balance, pneumatics, leaks."""

from __future__ import annotations

import numpy as np
import pytest

from gompst.cell.simulate import _steady_pressures
from gompst.cell.suction import SuctionModel


@pytest.fixture
def model(robot, cell):
    gs = robot.gripper
    return SuctionModel(cell.nominal(), gs.cup_positions_tool, gs.cup_area_m2)


def _random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_friction_cone_and_vacuum_force_for_random_states(model):
    """Tangential lip force never exceeds μ·N; axial force is N minus the vacuum pull."""
    rng = np.random.default_rng(11)
    ph = model.ph
    for _ in range(200):
        rot_t = _random_rotation(rng)
        pos_t = rng.normal(size=3)
        p_cup = rng.uniform(model.p_ult, model.p_atm, 4)
        state = model.initial_state(model.cups, p_cup[0], model.p_atm)
        state.p_cup = p_cup
        # block displaced from the lips by random compression/shear, both in the tool frame
        offset_tool = rng.normal(scale=[1.5e-3, 1.5e-3, 1e-3])
        rot_b = rot_t
        pos_b = pos_t + rot_t @ offset_tool
        state.delta_prev = None
        forces, points = model.forces(state, rot_t, pos_t, rot_b, pos_b, ph.timestep_s)
        f_tool = forces @ rot_t
        shear = np.linalg.norm(f_tool[:, :2], axis=1)
        # a lip that has not slid has the static coefficient (= kinetic in the strong cell)
        limit = ph.friction_mu * ph.static_friction_ratio * state.normal_force
        assert np.all(shear <= limit + 1e-9)
        vac = (model.p_atm - p_cup) * model.area
        assert np.allclose(f_tool[:, 2], state.normal_force - vac)
        assert np.all(state.normal_force >= 0.0)
        assert np.allclose(points, pos_b + model.cups @ rot_b.T)
        assert np.all(state.leak_area >= ph.base_leak_m2 - 1e-15)
        assert np.all(state.leak_area <= ph.max_leak_m2 + 1e-15)


def test_leak_grows_as_the_lip_unloads(model):
    ph = model.ph
    rot = np.eye(3)
    areas = []
    for comp in np.linspace(1.5e-3, -0.2e-3, 12):
        state = model.initial_state(model.cups, model.p_atm, model.p_atm)
        state.peel_area = np.zeros(4)
        for _ in range(400):  # let the viscoelastic peel settle
            model.forces(state, rot, np.zeros(3), rot, np.array([0, 0, -comp]), ph.timestep_s)
        areas.append(state.leak_area[0])
    assert np.all(np.diff(areas) >= -1e-15)
    assert areas[0] == pytest.approx(ph.base_leak_m2)
    assert areas[-1] == pytest.approx(ph.max_leak_m2)


def test_implicit_pneumatics_agree_with_fine_explicit_integration(model):
    """The linearised implicit step (1 ms) tracks a 1 µs explicit reference of the same ODE."""
    ph = model.ph
    area = np.array([ph.base_leak_m2, 0.5e-6, 2e-6, ph.base_leak_m2])
    implicit = model.initial_state(model.cups, model.p_atm - 20e3, model.p_atm - 21e3)
    implicit.leak_area = area.copy()
    ref_c = np.full(4, model.p_atm - 20e3)
    ref_m = model.p_atm - 21e3
    g = ph.tube_conductance_m3_s_pa
    h = 1e-6
    for _ in range(60):
        model.step_pneumatics(implicit, 1e-3)
        for _ in range(1000):
            q_leak = model._leak_flow(ref_c, area)[0]
            tube = g * (ref_c - ref_m)
            q_gen = model.gen_slope * max(ref_m - model.p_ult, 0.0)
            ref_c = ref_c + h * model.p_atm / ph.cup_volume_m3 * (q_leak - tube)
            ref_m = ref_m + h * model.p_atm / ph.manifold_volume_m3 * (tube.sum() - q_gen)
    assert np.allclose(implicit.p_cup, ref_c, atol=150.0)  # Pa, after 60 ms
    assert implicit.p_manifold == pytest.approx(ref_m, abs=150.0)


def test_static_hold_pressure_is_the_pneumatic_steady_state(model):
    p_cup, p_man = _steady_pressures(model)
    state = model.initial_state(model.cups, model.p_atm, model.p_atm)
    for _ in range(3000):
        model.step_pneumatics(state, 1e-3)
    assert np.allclose(state.p_cup, p_cup, atol=5.0)
    assert state.p_manifold == pytest.approx(p_man, abs=5.0)
    gauge_kpa = (model.p_atm - p_cup) / 1e3
    assert 15.0 < gauge_kpa < 40.0  # a weak ejector with leaky seals (DESIGN §6)
    assert model.p_ult < p_man < p_cup < model.p_atm


def test_static_friction_breaks_once_then_the_lip_slides_at_the_kinetic_level(robot):
    """The paper cell's lip: a sticking lip holds a shear load between μN and r_s·μN; a load
    that breaks the static friction slides the lip, which then holds only μN; after
    ``restick_time_s`` without slip it has its static friction again."""
    from gompst.cell.params import CellParams
    from gompst.config import compose_params, regime_view

    ph = CellParams.from_config(regime_view(compose_params(), "paper").cell).nominal()
    assert ph.static_friction_ratio > 1.0
    gs = robot.gripper
    model = SuctionModel(ph, gs.cup_positions_tool, gs.cup_area_m2)
    rot, dt = np.eye(3), ph.timestep_s
    comp = 0.5e-3
    n = ph.axial_stiffness_n_m * comp
    mu_n = ph.friction_mu * n
    state = model.initial_state(model.cups, model.p_atm, model.p_atm)

    def shear_after(x_m: float, steps: int = 1) -> np.ndarray:
        for _ in range(steps):
            forces, _ = model.forces(state, rot, np.zeros(3), rot, np.array([x_m, 0, -comp]), dt)
        return np.linalg.norm((forces @ rot)[:, :2], axis=1)

    x_hold = 1.2 * mu_n / ph.shear_stiffness_n_m  # between kinetic and static
    shear_after(x_hold, 2)  # first call sets the deflection rate reference
    assert np.allclose(shear_after(x_hold), 1.2 * mu_n)
    assert np.all(state.slip == 0.0)
    x_break = 2.0 * mu_n / ph.shear_stiffness_n_m
    assert np.allclose(shear_after(x_break), ph.static_friction_ratio * mu_n, rtol=1e-3)
    slip_at_break = state.slip[:, 0].copy()
    assert np.allclose(shear_after(x_break), mu_n, rtol=1e-3)  # sliding: the kinetic level
    assert np.all(state.slip[:, 0] > slip_at_break)
    restick = int(np.ceil(ph.restick_time_s / dt)) + 1
    assert np.allclose(shear_after(x_break, restick), mu_n, rtol=1e-3)
    slip_before = state.slip.copy()
    extra = 0.3 * mu_n / ph.shear_stiffness_n_m  # static again: +0.3 μN more holds
    for x in np.linspace(x_break, x_break + extra, 200):  # slowly: the bristle damping stays small
        shear_after(x)
    assert np.allclose(shear_after(x_break + extra, 2), 1.3 * mu_n, rtol=1e-3)
    assert np.array_equal(state.slip, slip_before)
