"""Solve a compiled DPP problem with Clarabel directly from CVXPY's parameter map.

``Problem.solve`` on a DPP problem re-applies the parameters through CVXPY's general chain on
every call: it rebuilds scipy matrices for P, A and b, validates, re-packs the solution and
inverts every reduction — about 2–3 ms per solve of the planner's QP, 10–15 % of a whole
time-optimal plan (benchmarks/README.md). The affine map itself is CVXPY's: ``ParamConeProg``
holds, for P, q and (A, b), a sparse matrix that takes the stacked parameter vector to the
non-zero values of a fixed sparsity pattern. This class applies that map (three sparse
matrix-vector products) and hands the value vectors to one persistent Clarabel solver through
``DefaultSolver.update``, which keeps the symbolic KKT factorisation: the data Clarabel sees is
the data ``Problem.solve`` would pass it, only assembled without the generic chain.

Restrictions (checked at construction, ``ValueError`` otherwise): only zero and non-negative
cones, and variables without attributes (CVXPY would replace those by new variables). Not
thread-safe (one solver, like the problem's parameters).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from gompst.planner.cvx import cp

# cvxpy's submodules after gompst.planner.cvx has imported the package (a `from cvxpy.x import`
# statement would import it first, with scipy.stats: see gompst.planner.cvx)
canonInterface = importlib.import_module("cvxpy.cvxcore.python.canonInterface")
_clarabel_conif = importlib.import_module("cvxpy.reductions.solvers.conic_solvers.clarabel_conif")
CLARABEL = _clarabel_conif.CLARABEL
dims_to_solver_cones = _clarabel_conif.dims_to_solver_cones

__all__ = ["DirectClarabel", "DirectSolution"]


@dataclass
class DirectSolution:
    """``status`` a CVXPY status string; ``values`` maps variable id to its value (None unless
    solved); ``iterations`` and ``solve_time_s`` as Clarabel reports them."""

    status: str
    values: dict[int, np.ndarray] | None
    iterations: int
    solve_time_s: float


class DirectClarabel:
    """One persistent Clarabel solver for ``problem`` (DPP, compiled once here)."""

    def __init__(self, problem: cp.Problem, settings: dict | None = None) -> None:
        if not problem.is_dpp():
            raise ValueError("the direct Clarabel path needs a DPP problem")
        t0 = time.perf_counter()
        data, _, _ = problem.get_problem_data(cp.CLARABEL, enforce_dpp=True)
        prog = data["param_prob"]
        dims = data[CLARABEL.DIMS]
        if dims.soc or dims.psd or dims.exp or dims.p3d or getattr(dims, "pnd", None):
            raise ValueError("the direct Clarabel path handles zero and non-negative cones only")
        for var in problem.variables():
            if var.id not in prog.var_id_to_col:
                raise ValueError(
                    f"variable '{var.name()}' was replaced in canonicalisation (an attribute "
                    "such as nonneg=True?): state it as a constraint instead"
                )
        self._prog = prog
        self._n = int(prog.x.size)
        self._cones = dims_to_solver_cones(dims)
        self._settings = dict(settings or {})
        self._clarabel_settings(self._settings)
        # (A | b) as one CSC pattern of shape (m, n + 1): the last column is the offset b.
        prog.reduced_A.cache(keep_zeros=False)
        self._a_map = prog.reduced_A.reduced_mat
        a_indices, a_indptr, a_shape = prog.reduced_A.problem_data_index
        self._m = int(a_shape[0])
        n_a = int(a_indptr[self._n])
        self._a_pattern = (a_indices[:n_a], a_indptr[: self._n + 1])
        self._n_a = n_a
        self._b_rows = a_indices[n_a:]
        # P: Clarabel takes the upper triangle; keep those entries of CVXPY's pattern.
        self._p_map = None
        if prog.reduced_P.matrix_data is not None:
            prog.reduced_P.cache(keep_zeros=False)
            p_indices, p_indptr, _ = prog.reduced_P.problem_data_index
            cols = np.repeat(np.arange(self._n), np.diff(p_indptr))
            upper = p_indices <= cols
            self._p_map = prog.reduced_P.reduced_mat
            self._p_keep = np.flatnonzero(upper)
            counts = np.bincount(cols[upper], minlength=self._n)
            self._p_pattern = (p_indices[upper], np.concatenate([[0], np.cumsum(counts)]))
        self._solver = None
        self.setup_time_s = time.perf_counter() - t0

    @property
    def settings(self) -> dict:
        """Clarabel settings of every solve; setting different ones starts a new solver."""
        return dict(self._settings)

    @settings.setter
    def settings(self, value: dict) -> None:
        value = dict(value or {})
        if value != self._settings:
            self._clarabel_settings(value)  # unknown names fail here, not inside a solve
            self._settings = value
            self._solver = None

    def reset(self) -> None:
        """Build a fresh Clarabel solver at the next solve. ``DefaultSolver.update`` re-applies the
        equilibration computed for the solver's first data (Clarabel's ``data_updating.rs``), and
        where a QP's optimal set is flat the solution found depends on that scaling (by up to
        1e-2 on the planner's QPs); a fresh solver's scaling comes from the data it is built
        with."""
        self._solver = None

    @staticmethod
    def _clarabel_settings(options: dict) -> clarabel.DefaultSettings:
        settings = clarabel.DefaultSettings()
        # data updates need every structural entry kept and no presolve (rows would vanish)
        settings.presolve_enable = False
        settings.input_sparse_dropzeros = False
        settings.verbose = False
        for key, val in options.items():
            if not hasattr(settings, key):
                raise ValueError(f"unknown Clarabel setting '{key}'")
            setattr(settings, key, val)
        return settings

    def _parameter_vector(self, values: dict[int, np.ndarray]) -> np.ndarray:
        prog = self._prog

        def value(param_id):
            if param_id in values:
                return values[param_id]
            return np.asarray(prog.id_to_param[param_id].value, dtype=float)

        return canonInterface.get_parameter_vector(
            prog.total_param_size, prog.param_id_to_col, prog.param_id_to_size, value
        )

    def _data(self, values: dict[int, np.ndarray]):
        theta = self._parameter_vector(values)
        q = np.asarray(self._prog.q @ theta).ravel()[: self._n]
        flat = np.asarray(self._a_map @ theta).ravel()
        a_values = -flat[: self._n_a]  # CVXPY stores A x + b ∈ K; Clarabel takes A x + s = b
        b = np.zeros(self._m)
        b[self._b_rows] = flat[self._n_a :]
        p_values = None
        if self._p_map is not None:
            p_values = np.asarray(self._p_map @ theta).ravel()[self._p_keep]
        return p_values, q, a_values, b

    def _new_solver(self, p_values, q, a_values, b):
        settings = self._clarabel_settings(self._settings)
        a = sp.csc_matrix((a_values, *self._a_pattern), shape=(self._m, self._n))
        if p_values is None:
            p = sp.csc_matrix((self._n, self._n))
        else:
            p = sp.csc_matrix((p_values, *self._p_pattern), shape=(self._n, self._n))
        return clarabel.DefaultSolver(p, q, a, b, self._cones, settings)

    def solve(self, values: dict[int, np.ndarray] | None = None) -> DirectSolution:
        """Solve with the parameters' current values; ``values`` (parameter id → array of the
        parameter's shape) overrides them, unvalidated: the caller checks."""
        p_values, q, a_values, b = self._data(values or {})
        if self._solver is None:
            self._solver = self._new_solver(p_values, q, a_values, b)
        else:
            kwargs = {"q": q, "A": a_values, "b": b}
            if p_values is not None:
                kwargs["P"] = p_values
            self._solver.update(**kwargs)
        result = self._solver.solve()
        status = CLARABEL.STATUS_MAP.get(str(result.status), cp.SOLVER_ERROR)
        values = None
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            x = np.asarray(result.x)
            values = {}
            for var in self._prog.variables:
                col = self._prog.var_id_to_col[var.id]
                values[var.id] = x[col : col + var.size].reshape(var.shape, order="F")
        return DirectSolution(status, values, int(result.iterations), float(result.solve_time))
