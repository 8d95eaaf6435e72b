"""The manifold pressure sensor (an Adafruit MPRLS in the gripper): first-order lag, noise,
quantisation, sampled at ~167 Hz on its own clock (not aligned with the 125 Hz joint stream)."""

from __future__ import annotations

import math

import numpy as np

from gompst.cell.params import TrialPhysics


class PressureSensor:
    """Per-run sensor state. Pressures absolute, Pa; times s.

    ``update(p_true, t, dt)`` is called every physics step; it advances the lag and, when a
    sample time has passed, appends one reading ``(t, p)`` with Gaussian noise drawn from ``rng``
    and quantised to the sensor's resolution.
    """

    def __init__(self, physics: TrialPhysics, rng: np.random.Generator, p_initial: float) -> None:
        self.period = 1.0 / physics.sensor_rate_hz
        self.lag_s = physics.sensor_lag_s
        self.noise = physics.sensor_noise_pa
        self.quantum = physics.sensor_quantum_pa
        self.rng = rng
        self.filtered = float(p_initial)
        self.phase = physics.sensor_phase_s
        self.count = 0
        self.next_time = self.phase
        self.times: list[float] = []
        self.values: list[float] = []
        self._alpha_dt = -1.0
        self._alpha = 0.0

    def update(self, p_true: float, t: float, dt: float) -> None:
        if dt != self._alpha_dt:
            self._alpha = 1.0 - math.exp(-dt / self.lag_s)
            self._alpha_dt = dt
        self.filtered += (p_true - self.filtered) * self._alpha
        while t >= self.next_time - 1e-12:
            noisy = self.filtered + self.noise * float(self.rng.standard_normal())
            self.times.append(self.next_time)
            self.values.append(round(noisy / self.quantum) * self.quantum)
            self.count += 1
            self.next_time = self.phase + self.count * self.period

    def latest(self) -> tuple[float, float] | None:
        """The newest reading (time s, absolute pressure Pa), None before the first."""
        if not self.times:
            return None
        return self.times[-1], self.values[-1]

    def readings(self) -> tuple[np.ndarray, np.ndarray]:
        """(timestamps (K,) s, absolute pressure (K,) Pa)."""
        return np.asarray(self.times, dtype=float), np.asarray(self.values, dtype=float)
