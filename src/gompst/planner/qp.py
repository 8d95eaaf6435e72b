"""The convex subproblem of the SQP: one CVXPY problem per *structure*, compiled once.

Decision variable ``X`` of shape (N, 18): row ``t`` is waypoint ``x_t = (q_t, q̇_t, q̈_t)`` in
(rad, rad/s, rad/s²), ``N = N_cap`` the capacity of the compiled problem. A horizon ``H < N_cap``
is imposed through the bound parameters: waypoints ``t ≥ H`` get lower = upper = the goal at rest
(an equality through the bounds; a mask-times-variable equality instead would leave zero rows in
the constraint matrix and slowed Clarabel down by ~40 %), so a single compiled problem serves every
horizon of the time search (the objective and all
constraints are trivially satisfied on the pinned tail). This is what makes the horizon search
cheap: no re-compilation when ``H`` changes, and none inside the SQP loop.

The QP at the current iterate ``X̄`` (all parameters, DPP):

    min  ½ w Σ_t ‖q̈_t‖² + μ Σ_g 1ᵀ σ_g
    s.t. X_0 = x_start;  X_t = x_goal for t ≥ H (through the bounds);
         q_{t+1} = q_t + q̇_t dt + ½ q̈_t dt²,   q̇_{t+1} = q̇_t + q̈_t dt      (t < N−1)
         lo ≤ X_t ≤ hi (joint position, velocity, acceleration boxes)
         |q̈_{t+1} − q̈_t| ≤ j_max dt                                          (jerk)
         |X − X̄| ≤ trust (elementwise; the trust-region box, intersected with the joint
                        box into one pair of bound parameters)
         Σ_j J_{g,j} · X[index_g[:, j], cols_g] ≤ b_g + σ_g,  σ_g ≥ 0     (linearised rows)

where for every non-linear constraint group ``g`` (a :class:`~gompst.constraints.base.
TrajectoryConstraint`) with ``M`` rows of window ``w``, ``J_{g,j}`` is an (M, |cols_g|) parameter
(one per window slot, never a dense M × 18N matrix) and ``b_g = upper − value + Σ_j J_{g,j} ·
X̄[index_g[:, j]]``. The window index arrays are part of the structure (they are fixed per
constraint family and horizon capacity); ``cols_g`` selects the state columns the rows depend on
(collision rows use ``q`` only). The ℓ1 penalty ``μ`` on the slacks ``σ`` is the TrajOpt-style
exact penalty; the SQP (``gompst.planner.sqp``) owns the trust-region / penalty logic.

Clarabel solves go through :class:`~gompst.planner.direct.DirectClarabel`: CVXPY's compiled
parameter map applied directly and one persistent Clarabel solver updated in place — the data
``Problem.solve`` would pass, without its per-call chain (``direct=False`` keeps ``Problem.solve``).
"""

from __future__ import annotations

import hashlib
import logging
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from gompst.constraints.base import STATE_DIM
from gompst.planner.cvx import cp
from gompst.planner.direct import DirectClarabel

log = logging.getLogger(__name__)

__all__ = [
    "GroupStructure",
    "LinearLimits",
    "QPCache",
    "QPSolution",
    "QPStructure",
    "TransportQP",
]

N_JOINTS = 6
Q = slice(0, 6)
QD = slice(6, 12)
QDD = slice(12, 18)


@dataclass(frozen=True)
class GroupStructure:
    """Sparsity structure of one non-linear constraint group.

    ``index`` (M, w) int waypoint indices of each row's window; ``cols`` the state columns (of 18)
    the rows depend on. ``key`` is hashable (includes a digest of ``index``).
    """

    name: str
    index: np.ndarray
    cols: tuple[int, ...]

    @property
    def rows(self) -> int:
        return int(self.index.shape[0])

    @property
    def window(self) -> int:
        return int(self.index.shape[1])

    @property
    def key(self) -> tuple:
        digest = hashlib.sha1(
            np.ascontiguousarray(self.index, dtype=np.int64).tobytes()
        ).hexdigest()
        return (self.name, self.index.shape, self.cols, digest)


@dataclass(frozen=True)
class QPStructure:
    """Everything that changes the compiled problem: capacity and the constraint groups."""

    n_waypoints: int
    groups: tuple[GroupStructure, ...]
    solver: str = "CLARABEL"

    @property
    def key(self) -> tuple:
        return (self.n_waypoints, self.solver, tuple(g.key for g in self.groups))


@dataclass(frozen=True)
class LinearLimits:
    """Per-joint limits (6,) each: rad, rad/s, rad/s², rad/s³; and the step ``dt_s``."""

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray
    qddd_max: np.ndarray
    dt_s: float

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """(18,) lower and upper bounds of one waypoint state."""
        lo = np.concatenate([self.q_min, -self.qd_max, -self.qdd_max])
        hi = np.concatenate([self.q_max, self.qd_max, self.qdd_max])
        return lo, hi


@dataclass
class QPSolution:
    """Result of one QP solve. ``x`` (N, 18) or None; ``slack`` per group; times in s."""

    status: str
    x: np.ndarray | None
    slack: list[np.ndarray]
    objective_smooth: float
    solve_time_s: float

    @property
    def ok(self) -> bool:
        return self.x is not None

    @property
    def slack_total(self) -> float:
        return float(sum(float(np.sum(s)) for s in self.slack))


@dataclass
class QPStats:
    """Counters for a compiled problem (where the time goes)."""

    compile_time_s: float = 0.0
    solves: int = 0
    solve_time_s: float = 0.0
    solver_time_s: float = 0.0


class TransportQP:
    """One compiled CVXPY problem of a given :class:`QPStructure` (see the module docstring).

    Not thread-safe: the parameters are the problem's state. Use :class:`QPCache` to share.
    """

    def __init__(self, structure: QPStructure, *, direct: bool = True) -> None:
        self.structure = structure
        #: keyword options passed to the solver on every solve (see ``planner.solver_options``)
        self.solver_options: dict = {}
        #: Clarabel solves go through :class:`DirectClarabel` (False: ``Problem.solve``)
        self.direct = direct
        self._direct: DirectClarabel | None = None
        self._values: dict[int, np.ndarray] = {}
        n = structure.n_waypoints
        if n < 2:
            raise ValueError(f"the QP needs at least 2 waypoints, got {n}")
        self.n = n
        self.stats = QPStats()
        t0 = time.perf_counter()
        # Three variables rather than one (N, 18) variable: ``sum_squares`` of a whole variable
        # goes into the QP's P matrix directly, while ``sum_squares`` of a slice makes CVXPY add
        # N·6 auxiliary variables and equality rows (measured ~10 % of the KKT system).
        self._blocks = (
            cp.Variable((n, N_JOINTS), name="q"),
            cp.Variable((n, N_JOINTS), name="qd"),
            cp.Variable((n, N_JOINTS), name="qdd"),
        )
        X = cp.hstack(self._blocks)
        self.X = X
        self.dt = cp.Parameter(nonneg=True, name="dt")
        self.dt2h = cp.Parameter(nonneg=True, name="dt2_half")
        self.jdt = cp.Parameter((n - 1, N_JOINTS), nonneg=True, name="jerk_dt")
        # The joint boxes and the trust box intersect into one box per entry (half the rows):
        # lower = max(lo, x_ref − trust), upper = min(hi, x_ref + trust), set in numpy.
        self.lower = cp.Parameter((n, STATE_DIM), name="lower")
        self.upper = cp.Parameter((n, STATE_DIM), name="upper")
        self.start = cp.Parameter(STATE_DIM, name="start")
        self.penalty = cp.Parameter(nonneg=True, name="penalty")
        self.weight = cp.Parameter(nonneg=True, name="objective_weight")

        cons = [
            X[0, :] == self.start,
            X[1:, Q] == X[:-1, Q] + self.dt * X[:-1, QD] + self.dt2h * X[:-1, QDD],
            X[1:, QD] == X[:-1, QD] + self.dt * X[:-1, QDD],
            X - self.lower >= 0,
            self.upper - X >= 0,
            X[1:, QDD] - X[:-1, QDD] <= self.jdt,
            X[:-1, QDD] - X[1:, QDD] <= self.jdt,
        ]
        self.group_jac: list[list[cp.Parameter]] = []
        self.group_rhs: list[cp.Parameter] = []
        self.slacks: list[cp.Variable] = []
        penalty_terms = []
        for gi, g in enumerate(structure.groups):
            if g.index.min(initial=0) < 0 or g.index.max(initial=0) >= n:
                raise ValueError(f"constraint group '{g.name}': window index outside 0..{n - 1}")
            jac = [cp.Parameter((g.rows, len(g.cols)), name=f"J{gi}_{j}") for j in range(g.window)]
            rhs = cp.Parameter(g.rows, name=f"b{gi}")
            # σ ≥ 0 as a constraint, not a variable attribute: an attribute makes CVXPY swap in a
            # new variable, and the direct solve path reads variables by their own columns.
            slack = cp.Variable(g.rows, name=f"slack{gi}")
            cons.append(slack >= 0)
            cols = list(g.cols)
            lhs = 0
            for j in range(g.window):
                gathered = X[g.index[:, j], :][:, cols]
                lhs = lhs + cp.sum(cp.multiply(jac[j], gathered), axis=1)
            cons.append(lhs <= rhs + slack)
            self.group_jac.append(jac)
            self.group_rhs.append(rhs)
            self.slacks.append(slack)
            penalty_terms.append(cp.sum(slack))
        smooth = 0.5 * self.weight * cp.sum_squares(self._blocks[2])
        objective = smooth + (
            self.penalty * cp.sum(cp.hstack(penalty_terms)) if penalty_terms else 0
        )
        self._smooth = smooth
        self.problem = cp.Problem(cp.Minimize(objective), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("TransportQP is not DPP: every solve would re-canonicalise")
        self._compiled = False
        self.stats.compile_time_s = time.perf_counter() - t0

    @property
    def _uses_direct(self) -> bool:
        return self.direct and self.structure.solver == "CLARABEL"

    # ------------------------------------------------------------------ parameters
    def set_problem(
        self,
        limits: LinearLimits,
        start_q: np.ndarray,
        goal_q: np.ndarray,
        horizon: int,
        objective_weight: float = 1.0,
    ) -> None:
        """Set the per-problem parameters: limits, start/goal at rest, horizon ``H``.

        ``start_q``, ``goal_q`` (6,) rad; ``1 ≤ horizon ≤ N_cap − 1``.
        """
        if not 1 <= horizon <= self.n - 1:
            raise ValueError(f"horizon {horizon} outside 1..{self.n - 1} of this compiled QP")
        n = self.n
        self.dt.value = float(limits.dt_s)
        self.dt2h.value = 0.5 * float(limits.dt_s) ** 2
        self.jdt.value = np.tile(limits.qddd_max * limits.dt_s, (n - 1, 1))
        lo, hi = limits.box()
        self._lo = np.tile(lo, (n, 1))
        self._hi = np.tile(hi, (n, 1))
        zeros = np.zeros(N_JOINTS)
        self.start.value = np.concatenate([start_q, zeros, zeros])
        self._tail = horizon
        self._goal = np.concatenate([goal_q, zeros, zeros])
        self.weight.value = float(objective_weight)
        self.horizon = horizon

    def linear_violation(self, x: np.ndarray) -> float:
        """Worst violation by ``x`` (N, 18) of the linear constraints set by ``set_problem``
        (start state, pinned tail, dynamics, joint boxes, jerk), in their own units; 0 if all
        hold. Lets the SQP take a warm start that already satisfies them without a QP."""
        dt, dt2h = float(self.dt.value), float(self.dt2h.value)
        q, qd, qdd = x[:, Q], x[:, QD], x[:, QDD]
        worst = [
            np.abs(x[0] - self.start.value).max(),
            np.abs(x[self._tail :] - self._goal).max(),
            np.abs(q[1:] - q[:-1] - dt * qd[:-1] - dt2h * qdd[:-1]).max(),
            np.abs(qd[1:] - qd[:-1] - dt * qdd[:-1]).max(),
            np.max(self._lo - x),
            np.max(x - self._hi),
            np.max(np.abs(np.diff(qdd, axis=0)) - self.jdt.value),
        ]
        return max(0.0, float(max(worst)))

    def set_iterate(
        self,
        x_ref: np.ndarray,
        trust: np.ndarray,
        penalty: float,
        linearisations: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
    ) -> None:
        """Set the linearisation point ``x_ref`` (N, 18), the trust box (N, 18) ≥ 0, the penalty
        ``μ`` and, per group, ``(value − upper (M,), jac (M, w, |cols|), rhs (M,))``: ``rhs`` is
        computed here if given as None."""
        if np.any(trust < 0):
            raise ValueError("trust box sizes must be >= 0")
        lower = np.maximum(self._lo, x_ref - trust)
        upper = np.minimum(self._hi, x_ref + trust)
        # a reference farther outside the joint box than the trust size (only a warm start can
        # be) would empty the box: fall back to the joint box for those entries
        empty = lower > upper
        lower[empty] = self._lo[empty]
        upper[empty] = self._hi[empty]
        lower[self._tail :] = self._goal  # waypoints t >= H pinned to the goal at rest
        upper[self._tail :] = self._goal
        if not (np.isfinite(penalty) and penalty >= 0.0):
            raise ValueError(f"penalty must be finite and >= 0, got {penalty}")
        self._set(self.lower, lower)
        self._set(self.upper, upper)
        self._set(self.penalty, float(penalty))
        if len(linearisations) != len(self.structure.groups):
            raise ValueError("one linearisation per constraint group is required")
        for gi, (g, (excess, jac, _)) in enumerate(
            zip(self.structure.groups, linearisations, strict=True)
        ):
            cols = list(g.cols)
            jx = np.zeros(g.rows)
            for j in range(g.window):
                block = jac[:, j, :]
                self._set(self.group_jac[gi][j], block)
                jx += np.einsum("mc,mc->m", block, x_ref[g.index[:, j]][:, cols])
            self._set(self.group_rhs[gi], jx - excess)

    def _set(self, param: cp.Parameter, value) -> None:
        """Per-iteration parameter values. The direct path reads them from ``_values``: CVXPY's
        validation on every assignment (~50 µs each, a dozen per QP) is replaced by the shape
        and finiteness checks here; the generic path needs them on the parameters."""
        if not self._uses_direct:
            param.value = value
            return
        value = np.asarray(value, dtype=float)
        if value.shape != param.shape:
            raise ValueError(f"parameter '{param.name()}': shape {value.shape}, not {param.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"parameter '{param.name()}': non-finite values")
        self._values[param.id] = value

    # ------------------------------------------------------------------ solving
    def reset_solver(self) -> None:
        """Make the next solve start from a fresh solver (see :meth:`DirectClarabel.reset`): the
        planner calls this when a plan first uses a cached problem, so that a plan's answer does
        not depend on the problems the cache served before it (``Problem.solve`` builds a new
        solver on every call anyway)."""
        if self._direct is not None:
            self._direct.reset()

    def solve(self) -> QPSolution:
        """Solve with the current parameters. Never raises on solver failure: status says."""
        if self._uses_direct:
            return self._solve_direct()
        solver = self.structure.solver
        kwargs: dict = dict(self.solver_options)
        if solver == "OSQP":
            kwargs = {"warm_start": True, "eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True}
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the status says so and the planner's final
                # feasibility check judges the trajectory itself.
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=solver, enforce_dpp=True, **kwargs)
            status = str(self.problem.status)
        except cp.error.SolverError as exc:
            status = f"solver_error: {exc}"
        dt = time.perf_counter() - t0
        self.stats.solves += 1
        self.stats.solve_time_s += dt
        stats = self.problem.solver_stats
        if stats is not None and stats.solve_time is not None:
            self.stats.solver_time_s += float(stats.solve_time)
        if not self._compiled:
            self._compiled = True
            comp = getattr(self.problem, "compilation_time", None)
            if comp:
                self.stats.compile_time_s += float(comp)
        good = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
        x = self.X.value if good else None
        if x is not None and not np.all(np.isfinite(x)):
            x, status = None, "non_finite_solution"
        slack = [np.maximum(s.value, 0.0) if good else np.zeros(s.shape) for s in self.slacks]
        smooth = float(self._smooth.value) if good else float("nan")
        return QPSolution(status, None if x is None else np.array(x), slack, smooth, dt)

    def _solve_direct(self) -> QPSolution:
        """The same QP through :class:`~gompst.planner.direct.DirectClarabel` (CVXPY's
        parameter map, one persistent Clarabel solver; no generic solve chain per call)."""
        t0 = time.perf_counter()
        if self._direct is None:
            self._direct = DirectClarabel(self.problem, self.solver_options)
            self.stats.compile_time_s += self._direct.setup_time_s
        self._direct.settings = self.solver_options
        try:
            result = self._direct.solve(self._values)
            status = result.status
        except (ValueError, RuntimeError) as exc:  # e.g. Clarabel rejecting an update
            result, status = None, f"solver_error: {exc}"
        dt = time.perf_counter() - t0
        self.stats.solves += 1
        self.stats.solve_time_s += dt
        values = None
        if result is not None:
            self.stats.solver_time_s += result.solve_time_s
            values = result.values
        x = None if values is None else np.hstack([values[b.id] for b in self._blocks])
        if x is not None and not np.all(np.isfinite(x)):
            x, status = None, "non_finite_solution"
        if x is None:
            no_slack = [np.zeros(s.shape) for s in self.slacks]
            return QPSolution(status, None, no_slack, float("nan"), dt)
        slack = [np.maximum(values[s.id], 0.0) for s in self.slacks]
        smooth = 0.5 * float(self.weight.value) * float(np.sum(x[:, QDD] ** 2))
        return QPSolution(status, x, slack, smooth, dt)


@dataclass
class QPCache:
    """Compiled problems keyed by :attr:`QPStructure.key`, reused across horizons and problems.

    Create one per process (or per benchmark) and pass it to the planner; there is no global
    cache. ``max_entries`` bounds memory (oldest evicted first).
    """

    max_entries: int = 64
    _entries: dict = field(default_factory=dict)
    compiles: int = 0

    def get(
        self, structure: QPStructure, builder: Callable[[QPStructure], TransportQP] = TransportQP
    ) -> TransportQP:
        key = structure.key
        qp = self._entries.get(key)
        if qp is None:
            qp = builder(structure)
            self.compiles += 1
            log.debug(
                "compiled QP structure N=%d groups=%d", structure.n_waypoints, len(structure.groups)
            )
            if len(self._entries) >= self.max_entries:
                self._entries.pop(next(iter(self._entries)))
            self._entries[key] = qp
        return qp

    def __len__(self) -> int:
        return len(self._entries)
