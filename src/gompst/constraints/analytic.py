"""GOMP-FIT's analytic suction constraints (paper §4.4) behind the constraint interface.

- :class:`UnimodalConstraint`: ``‖s_t‖ ≤ a_fail`` with ``a_fail = Σ f_s,i / m``.
- :class:`MultimodalConstraint`: ``‖s_t‖ − p(θ_t) ≤ 0`` with ``p`` the 4th-order polynomial fit of
  the rigid-cup model's boundary (:mod:`gompst.constraints.multimodal_model`) and ``θ_t`` the angle
  between ``s_t`` and the suction normal ``n_obj = −z_tool`` (:func:`suction.load_angle`). Beyond
  the fitted range ``θ_max`` the polynomial is held at ``p(θ_max)`` (conservative where the model's
  limit keeps growing, as it does towards loads that push the block into the cups).

``s_t`` is the specific force (tool frame, m/s²). One row per waypoint; window ``w = 1``.
Jacobians are analytic (chain rule through the specific-force Jacobian), tested against finite
differences. :func:`save_analytic_models` / :func:`load_analytic_models` keep the per-mass values
in one JSON file written by the ``analytic`` stage.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gompst.constraints.base import STATE_DIM, ConstraintValue
from gompst.constraints.multimodal_model import MultimodalFit
from gompst.constraints.suction import (
    SpecificForceJacobianFn,
    check_trajectory,
    default_value_fn,
    load_angle,
    trajectory_specific_force,
)
from gompst.io import atomic_write_json
from gompst.robot.model import RobotModel

_EPS = 1e-9


def multimodal_limit(
    theta_rad: np.ndarray, coeffs: np.ndarray, theta_max_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """``p(min(θ, θ_max))`` (m/s²) and ``dp/dθ`` (0 beyond θ_max); coeffs increasing powers."""
    th = np.asarray(theta_rad, dtype=float)
    coeffs = np.asarray(coeffs, dtype=float)
    clamped = np.minimum(th, theta_max_rad)
    p = np.polynomial.polynomial.polyval(clamped, coeffs)
    dcoeffs = np.polynomial.polynomial.polyder(coeffs)
    dp = np.where(th < theta_max_rad, np.polynomial.polynomial.polyval(clamped, dcoeffs), 0.0)
    return p, dp


def multimodal_ratio(s: np.ndarray, coeffs: np.ndarray, theta_max_rad: float) -> np.ndarray:
    """(N,) ``‖s‖ / p(θ)`` for specific forces ``s`` (N, 3): > 1 predicts a failure."""
    theta, _ = load_angle(s)
    p, _ = multimodal_limit(theta, coeffs, theta_max_rad)
    return np.linalg.norm(s, axis=-1) / np.maximum(p, _EPS)


class _NormConstraintBase(abc.ABC):
    """Shared evaluation: rows ``f(s_t) ≤ upper`` with ``∂f/∂s`` chained to the waypoint state."""

    name = "suction_analytic"

    def __init__(self, robot: RobotModel, jacobian_fn: SpecificForceJacobianFn | None) -> None:
        self.robot = robot
        self._jacobian_fn = jacobian_fn

    @abc.abstractmethod
    def row_values(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N,) values, (N,) upper bounds and (N, 3) ∂value/∂s for specific forces s (N, 3)."""

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        """Rows (N,), index (N, 1) = t, jacobian (N, 1, 18)."""
        sf = trajectory_specific_force(self.robot, q, qd, qdd, self._jacobian_fn)
        value, upper, dv_ds = self.row_values(sf.s)
        n = value.shape[0]
        jac = dv_ds[:, None, :] @ sf.ds_dx  # (N, 1, 18)
        return ConstraintValue(
            value=value,
            upper=upper,
            index=np.arange(n)[:, None],
            jacobian=jac,
            labels=tuple(f"{self.name} waypoint {t}" for t in range(n)),
        )

    def values(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> ConstraintValue:
        q, qd, qdd = check_trajectory(q, qd, qdd)
        if self._jacobian_fn is not None:
            s = np.asarray(self._jacobian_fn(self.robot, q, qd, qdd).s).reshape(-1, 3)
        else:
            s = default_value_fn()(self.robot, q, qd, qdd)
        value, upper, _ = self.row_values(s)
        n = value.shape[0]
        return ConstraintValue(
            value=value,
            upper=upper,
            index=np.arange(n)[:, None],
            jacobian=np.zeros((n, 1, STATE_DIM)),
            labels=tuple(f"{self.name} waypoint {t}" for t in range(n)),
        )


class UnimodalConstraint(_NormConstraintBase):
    """``‖s_t‖ ≤ a_fail`` (m/s²) at every waypoint."""

    name = "suction_unimodal"

    def __init__(
        self,
        robot: RobotModel,
        a_fail: float,
        *,
        jacobian_fn: SpecificForceJacobianFn | None = None,
    ) -> None:
        if not (math.isfinite(a_fail) and a_fail > 0):
            raise ValueError(f"a_fail must be > 0 m/s², got {a_fail}")
        super().__init__(robot, jacobian_fn)
        self.a_fail = float(a_fail)

    def row_values(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        norm = np.linalg.norm(s, axis=1)
        grad = s / np.maximum(norm, _EPS)[:, None]
        return norm, np.full(norm.shape, self.a_fail), grad


class MultimodalConstraint(_NormConstraintBase):
    """``‖s_t‖ − p(θ_t) ≤ 0`` (m/s²); ``poly_coeffs`` increasing powers of θ (rad)."""

    name = "suction_multimodal"

    def __init__(
        self,
        robot: RobotModel,
        poly_coeffs: np.ndarray,
        theta_max_rad: float = math.pi,
        *,
        jacobian_fn: SpecificForceJacobianFn | None = None,
    ) -> None:
        coeffs = np.asarray(poly_coeffs, dtype=float).reshape(-1)
        if coeffs.size < 1 or not np.all(np.isfinite(coeffs)):
            raise ValueError(f"poly_coeffs must be finite numbers, got {poly_coeffs}")
        if not (0 < theta_max_rad <= math.pi + 1e-12):
            raise ValueError(f"theta_max_rad must be in (0, π], got {theta_max_rad}")
        super().__init__(robot, jacobian_fn)
        self.coeffs = coeffs
        self.dcoeffs = np.polynomial.polynomial.polyder(coeffs)
        self.theta_max_rad = float(theta_max_rad)

    @classmethod
    def from_fit(cls, robot: RobotModel, fit: MultimodalFit, **kwargs: Any):
        return cls(robot, fit.coeffs, fit.theta_max_rad, **kwargs)

    def limit(self, theta_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``p(min(θ, θ_max))`` (m/s²) and its derivative w.r.t. θ."""
        return multimodal_limit(theta_rad, self.coeffs, self.theta_max_rad)

    def row_values(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        norm = np.linalg.norm(s, axis=1)
        theta, dtheta = load_angle(s)
        p, dp = self.limit(theta)
        grad = s / np.maximum(norm, _EPS)[:, None] - dp[:, None] * dtheta
        return norm - p, np.zeros(norm.shape), grad


@dataclass(frozen=True)
class AnalyticModels:
    """Per-mass analytic models: ``a_fail`` and multimodal fits keyed by mass (kg)."""

    entries: dict[float, dict[str, Any]]
    source: dict[str, Any]

    def entry(self, mass_kg: float) -> dict[str, Any]:
        for m, e in self.entries.items():
            if abs(m - mass_kg) < 1e-6:
                return e
        raise KeyError(
            f"no analytic model for mass {mass_kg} kg (have {sorted(self.entries)}); "
            "compute it with gompst.constraints.multimodal_model.fit_multimodal"
        )

    def unimodal(self, robot: RobotModel, mass_kg: float, **kw: Any) -> UnimodalConstraint:
        return UnimodalConstraint(robot, self.entry(mass_kg)["a_fail_unimodal_m_s2"], **kw)

    def multimodal(self, robot: RobotModel, mass_kg: float, **kw: Any) -> MultimodalConstraint:
        e = self.entry(mass_kg)
        return MultimodalConstraint(
            robot, np.asarray(e["poly_coeffs_increasing_rad"]), e["theta_max_rad"], **kw
        )


def save_analytic_models(path: Path | str, fits: list[MultimodalFit], source: dict) -> None:
    """Write the per-mass unimodal limits and multimodal fits as JSON (atomically)."""
    atomic_write_json(path, {"source": source, "masses": [f.to_json() for f in fits]})


def load_analytic_models(path: Path | str) -> AnalyticModels:
    """Read :func:`save_analytic_models` output strictly (size cap, no duplicate keys); raises
    ``ValueError`` naming the file and the field if malformed: every entry needs a finite
    ``mass_kg`` > 0 (unique), ``a_fail_unimodal_m_s2`` > 0, non-empty finite
    ``poly_coeffs_increasing_rad`` and ``theta_max_rad`` in (0, π]."""
    from gompst.inputfiles import InputFileError, load_json_file

    path = Path(path)
    try:
        raw = load_json_file(path)
    except InputFileError as exc:
        raise ValueError(f"not a valid analytic model file ({exc})") from None

    def bad(where: str, reason: str) -> ValueError:
        return ValueError(f"{path}: field '{where}': {reason}")

    def number(entry: dict, where: str, key: str, lo: float, hi: float) -> float:
        value = entry.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad(f"{where}.{key}", f"must be a number, got {value!r}")
        if not (math.isfinite(value) and lo < value <= hi):
            raise bad(f"{where}.{key}", f"must be in ({lo}, {hi:.6g}], got {value}")
        return float(value)

    if not isinstance(raw, dict) or not isinstance(raw.get("masses"), list) or not raw["masses"]:
        raise bad("masses", "the file must be an object with a non-empty list 'masses'")
    entries: dict[float, dict[str, Any]] = {}
    for i, entry in enumerate(raw["masses"]):
        where = f"masses[{i}]"
        if not isinstance(entry, dict):
            raise bad(where, "must be an object")
        mass = number(entry, where, "mass_kg", 0.0, 1.0e3)
        if mass in entries:
            raise bad(f"{where}.mass_kg", f"mass {mass} kg appears twice")
        number(entry, where, "a_fail_unimodal_m_s2", 0.0, 1.0e4)
        number(entry, where, "theta_max_rad", 0.0, math.pi + 1e-12)
        coeffs = entry.get("poly_coeffs_increasing_rad")
        if (
            not isinstance(coeffs, list)
            or not coeffs
            or not all(
                isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c)
                for c in coeffs
            )
        ):
            raise bad(f"{where}.poly_coeffs_increasing_rad", "must be a non-empty list of numbers")
        entries[mass] = entry
    source = raw.get("source", {})
    if not isinstance(source, dict):
        raise bad("source", "must be an object")
    return AnalyticModels(entries=entries, source=dict(source))
