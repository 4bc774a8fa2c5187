"""QP with a fixed sparsity pattern and its solver back ends.

The QP is ``min 1/2 x'Px + q'x  s.t.  l <= Ax <= u`` (OSQP's form). Its pattern is fixed
when the planner is reset; each SQP iteration only changes the values.

Back ends:

- ``"daqp"`` (default of the MPC): DAQP, a dual active-set solver for dense QPs. At the
  MPC's size (N = 5: 40 variables, 102 rows) an active-set method ends on the exact
  solution of its active set after a few changes of the active set, where ADMM needs
  hundreds of iterations to reach 1e-6 (``bench/bench_mpc.py`` prints both counts and
  times). The dense matrices are filled in place from the slot values (no sparse
  conversion per solve).
- ``"osqp"``: the OSQP API directly (set up once, then ``update``: OSQP factorises the KKT
  structure once).
- any other name: ``qpsolvers.solve_qp`` after converting the two-sided rows to
  ``Gx <= h`` and ``Ax = b``.

Neither direct back end takes a status other than its own "solved" as solved; see
:class:`QPSolver` for the retries and the second opinion.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hristudy.core.registry import lazy_import

sp = lazy_import("scipy.sparse", install="scipy")  # imported at first use (start-up time)

__all__ = ["DIRECT", "INF", "Pattern", "QPResult", "QPSolver"]

INF = np.inf
DIRECT = ("daqp", "osqp")
"""Solvers called through their own API (the others through qpsolvers)."""

_DAQP_INF = 1e30  # DAQP's bound for "no bound"
_DAQP_EQUALITY = 5  # DAQP's sense flag of an equality row


class Pattern:
    """A sparse matrix pattern built entry by entry; values are later set per slot.

    Parameters
    ----------
    n_rows, n_cols : int
        Shape of the matrix.
    """

    def __init__(self, n_rows: int, n_cols: int) -> None:
        self.shape = (n_rows, n_cols)
        self._rows: list[int] = []
        self._cols: list[int] = []

    def add(self, row: int, col: int) -> int:
        """Reserve entry ``(row, col)``; return its slot number."""
        self._rows.append(row)
        self._cols.append(col)
        return len(self._rows) - 1

    def finish(self) -> tuple[sp.csc_matrix, np.ndarray]:
        """Return the CSC matrix (data = slot order) and ``perm``: CSC data index per slot."""
        n = len(self._rows)
        rows, cols = np.array(self._rows, int), np.array(self._cols, int)
        if len(set(zip(rows.tolist(), cols.tolist(), strict=True))) != n:
            raise ValueError("duplicate entries in the QP pattern")
        m = sp.csc_matrix((np.arange(1, n + 1, dtype=float), (rows, cols)), shape=self.shape)
        m.sort_indices()
        perm = np.empty(n, int)
        perm[m.data.astype(int) - 1] = np.arange(n)
        return m, perm


@dataclass
class QPResult:
    """Outcome of one QP solve."""

    status: str  # "solved", "infeasible" or "failed"
    x: np.ndarray | None
    y: np.ndarray | None = None
    iters: int = 0
    info: dict = field(default_factory=dict)


class _Dense:
    """Dense copies of the sparse ``P`` (upper triangle, mirrored) and ``A``, filled in place.

    The slot values go straight to their dense positions (slot -> CSC data index -> row and
    column, composed once), with the bound and sense arrays DAQP takes reused per solve.
    """

    def __init__(
        self, P: sp.csc_matrix, P_perm: np.ndarray, A: sp.csc_matrix, A_perm: np.ndarray
    ) -> None:
        self.H = np.zeros(P.shape)
        self.A = np.zeros(A.shape)
        rows, cols = self._coordinates(P)
        rows, cols = rows[P_perm], cols[P_perm]  # per slot
        self._H_flat, self._A_flat = self.H.reshape(-1), self.A.reshape(-1)
        self._P_at = rows * P.shape[1] + cols
        off = rows != cols
        self._P_off = np.flatnonzero(off) if off.any() else None
        self._P_mirror = cols[off] * P.shape[1] + rows[off]
        rows, cols = self._coordinates(A)
        self._A_at = rows[A_perm] * A.shape[1] + cols[A_perm]
        m = A.shape[0]
        self.lo, self.up = np.empty(m), np.empty(m)
        self.eq = np.empty(m, bool)
        self.sense = np.empty(m, np.int32)

    @staticmethod
    def _coordinates(m: sp.csc_matrix) -> tuple[np.ndarray, np.ndarray]:
        """(row, column) of each entry of ``m.data``."""
        return m.indices.copy(), np.repeat(np.arange(m.shape[1]), np.diff(m.indptr))

    def fill(self, P_vals: np.ndarray, A_vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``H`` and ``A`` with these values (slot order); the arrays are reused."""
        self._H_flat[self._P_at] = P_vals
        if self._P_off is not None:
            self._H_flat[self._P_mirror] = P_vals[self._P_off]
        self._A_flat[self._A_at] = A_vals
        return self.H, self.A

    def bounds(self, lo: np.ndarray, up: np.ndarray):
        """``lo``, ``up`` clipped to DAQP's ``+-1e30`` and the sense flags (equality where
        ``lo == up``, else 0), in the reused arrays."""
        np.maximum(lo, -_DAQP_INF, out=self.lo)
        np.minimum(up, _DAQP_INF, out=self.up)
        np.equal(self.lo, self.up, out=self.eq)
        np.multiply(self.eq, _DAQP_EQUALITY, out=self.sense, dtype=np.int32)
        return self.lo, self.up, self.sense


@functools.cache
def _installed(name: str) -> bool:
    import qpsolvers

    return name in qpsolvers.available_solvers


def _extension(solver):
    """The compiled solver behind an ``osqp.OSQP`` (None if this OSQP has none we know)."""
    ext = getattr(solver, "_solver", None)
    needed = ("update_data_vec", "update_data_mat", "solve", "info", "solution")
    return ext if all(hasattr(ext, name) for name in needed) else None


class QPSolver:
    """Solve QPs of one fixed pattern repeatedly.

    Parameters
    ----------
    P_pattern, A_pattern : scipy.sparse.csc_matrix
        Patterns (``P`` upper triangular), with ``perm`` arrays mapping slot to data index.
    P_perm, A_perm : np.ndarray
        From :meth:`Pattern.finish`.
    solver : str
        ``"daqp"`` (DAQP, dense) or ``"osqp"`` (OSQP's API, setup once, then ``update``)
        directly; any other name is passed to ``qpsolvers.solve_qp``.
    via_qpsolvers : bool
        Route ``"osqp"`` through qpsolvers as well (for cross-checks).
    eps : float
        OSQP's absolute and relative tolerance; DAQP's primal (feasibility) tolerance.
    max_iter : int
        OSQP's iteration limit.
    second_solver : str or None
        qpsolvers name of the solver asked when OSQP's retry is not solved either
        (default Clarabel, an interior-point method; None or not installed: none).

    Only a solver's own "solved" counts as solved. DAQP: exit flag 1 is solved, -1
    infeasible; any other flag (cycling, iteration limit, a singular active set) is retried
    with OSQP (counted in ``n_retries``). OSQP: "solved inaccurate" and the iteration limit
    get one retry from a cold start (the warm start may be the cause) with ten times the
    iterations; if that is not ``solved`` either, ``second_solver`` solves the same QP; if it
    fails too, the result is ``"failed"`` (never taken as a solution). ``n_retries``,
    ``n_second`` and ``n_failures`` count them since the last :meth:`reset_counts`.
    """

    def __init__(
        self,
        P_pattern: sp.csc_matrix,
        P_perm: np.ndarray,
        A_pattern: sp.csc_matrix,
        A_perm: np.ndarray,
        solver: str = "osqp",
        via_qpsolvers: bool = False,
        eps: float = 1e-6,
        max_iter: int = 4000,
        second_solver: str | None = "clarabel",
    ) -> None:
        self.P, self.P_perm = P_pattern.copy(), P_perm
        self.A, self.A_perm = A_pattern.copy(), A_perm
        self.solver = solver
        self.direct = solver in DIRECT and not via_qpsolvers
        self.eps = eps
        self.max_iter = max_iter
        self._osqp = None
        self._ext = None
        self._dense = None  # DAQP's dense H, A and the slots' coordinates
        self._second = second_solver  # checked when first needed (importing qpsolvers is slow)
        self.n_retries = 0
        self.n_failures = 0
        self.n_second = 0
        self.solve_time = 0.0
        """Seconds spent inside the solvers: ``daqp.solve`` calls, OSQP's own ``run_time``
        (set-up, update, solve, polish), Clarabel's calls."""

    def reset_counts(self) -> None:
        """Zero ``n_retries``, ``n_second``, ``n_failures`` and ``solve_time``."""
        self.n_retries = self.n_failures = self.n_second = 0
        self.solve_time = 0.0

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_osqp"] = state["_ext"] = None  # OSQP's workspace does not pickle; rebuilt lazily
        state["_dense"] = None
        return state

    def solve(
        self,
        P_vals: np.ndarray,
        q: np.ndarray,
        A_vals: np.ndarray,
        lo: np.ndarray,
        up: np.ndarray,
        x0: np.ndarray | Callable[[], np.ndarray] | None = None,
        y0: np.ndarray | None = None,
    ) -> QPResult:
        """Solve with the given values (in slot order) and an optional warm start.

        ``x0`` may also be a function returning it: it is called only by back ends that
        use a primal start (DAQP does not, unless OSQP retries its QP).
        """
        if self.direct and self.solver == "daqp":  # the sparse data only for OSQP's retry
            return self._solve_daqp(P_vals, A_vals, q, lo, up, x0)
        if callable(x0):
            x0 = x0()
        self.P.data[self.P_perm] = P_vals
        self.A.data[self.A_perm] = A_vals
        if self.direct:
            return self._solve_osqp(q, lo, up, x0, y0)
        return self._solve_qpsolvers(q, lo, up, x0)

    def _solve_daqp(self, P_vals, A_vals, q, lo, up, x0) -> QPResult:
        import daqp

        if self._dense is None:
            self._dense = _Dense(self.P, self.P_perm, self.A, self.A_perm)
        H, A = self._dense.fill(P_vals, A_vals)
        lo_d, up_d, sense = self._dense.bounds(lo, up)
        start = time.perf_counter()
        x, _, flag, info = daqp.solve(H, q, A, up_d, lo_d, sense, primal_tol=self.eps)
        self.solve_time += time.perf_counter() - start
        if flag == 1:  # x and lam are new arrays per call
            return QPResult("solved", np.asarray(x), np.asarray(info["lam"]), info["iterations"])
        if flag == -1:
            return QPResult("infeasible", None, None, info["iterations"])
        # cycling, iteration limit, singular active set ...: OSQP solves the same QP
        self.n_retries += 1
        self.P.data[self.P_perm] = P_vals
        self.A.data[self.A_perm] = A_vals
        x0 = x0() if callable(x0) else x0
        return self._solve_osqp(q, lo, up, x0, None)

    def _solve_osqp(self, q, lo, up, x0, y0) -> QPResult:
        import osqp

        if self._osqp is None:
            self._osqp = osqp.OSQP()
            self._osqp.setup(
                self.P, q, self.A, lo, up,
                verbose=False, eps_abs=self.eps, eps_rel=self.eps, polishing=True,
                max_iter=self.max_iter, warm_starting=True,
                adaptive_rho_interval=25,  # fixed: the default (0) adapts by wall time
            )  # fmt: skip
            self._ext = _extension(self._osqp)
            self._inf = float(self._osqp.constant("OSQP_INFTY"))
        elif self._ext is not None:
            # the calls OSQP.update makes (bounds clipped to OSQP_INFTY), without its
            # bookkeeping for derivatives: at this size that Python costs a fifth of a solve
            inf = self._inf
            self._ext.update_data_vec(q=q, l=np.maximum(lo, -inf), u=np.minimum(up, inf))
            self._ext.update_data_mat(P_x=self.P.data, P_i=None, A_x=self.A.data, A_i=None)
        else:
            self._osqp.update(q=q, l=lo, u=up, Px=self.P.data, Ax=self.A.data)
        if x0 is not None:
            (self._osqp if self._ext is None else self._ext).warm_start(x0, y0)
        res = None  # the wrapper's result, when it solved
        if self._ext is not None:
            self._ext.solve()
            info = self._ext.info
        else:
            res = self._osqp.solve(raise_error=False)
            info = res.info
        status = info.status_val
        S = osqp.SolverStatus
        self.solve_time += info.run_time
        if status in (S.OSQP_SOLVED_INACCURATE, S.OSQP_MAX_ITER_REACHED):
            # retry once from a cold start with more iterations; never accept inaccuracy
            self.n_retries += 1
            self._osqp.update_settings(max_iter=10 * self.max_iter, warm_starting=False)
            res = self._osqp.solve(raise_error=False)
            info = res.info
            self._osqp.update_settings(max_iter=self.max_iter, warm_starting=True)
            self.solve_time += info.run_time
            status = info.status_val
        if (
            status in (S.OSQP_SOLVED_INACCURATE, S.OSQP_MAX_ITER_REACHED)
            and self._second
            and _installed(self._second)
        ):
            # ADMM stalls on some ill-conditioned QPs: an interior-point solve of the same QP
            return self._second_opinion(q, lo, up)
        if status == S.OSQP_SOLVED:
            name = "solved"
        elif status in (S.OSQP_PRIMAL_INFEASIBLE, S.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
            name = "infeasible"
        else:
            name = "failed"
            self.n_failures += 1
        if name != "solved":
            return QPResult(name, None, None, int(info.iter))
        sol = res if res is not None else self._ext.solution
        return QPResult(name, np.array(sol.x), np.array(sol.y), int(info.iter))

    def _second_opinion(self, q, lo, up) -> QPResult:
        """Clarabel (interior point) through qpsolvers when OSQP's retry was not solved."""
        import warnings

        t0 = time.perf_counter()
        solver, self.solver = self.solver, self._second
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # its status is what we report
                res = self._solve_qpsolvers(q, lo, up, None)
        finally:
            self.solver = solver
        self.solve_time += time.perf_counter() - t0
        self.n_second += 1
        if res.status == "infeasible":
            return res  # the SQP's elastic re-solve handles infeasible distance rows
        if res.status != "solved":
            self.n_failures += 1
            return QPResult("failed", None)
        return res

    def _solve_qpsolvers(self, q, lo, up, x0) -> QPResult:
        import qpsolvers

        A = self.A.tocsr()
        eq = np.isfinite(lo) & np.isfinite(up) & (up - lo <= 1e-12)
        has_up = np.isfinite(up) & ~eq
        has_lo = np.isfinite(lo) & ~eq
        G = sp.vstack([A[has_up], -A[has_lo]]).tocsc()
        h = np.concatenate([up[has_up], -lo[has_lo]])
        P = self.P + sp.triu(self.P, 1).T  # qpsolvers wants the full symmetric matrix
        kwargs = {}
        if self.solver == "osqp":
            kwargs = {"eps_abs": self.eps, "eps_rel": self.eps, "polishing": True}
        elif self.solver == "clarabel":
            kwargs = {"tol_gap_abs": self.eps, "tol_gap_rel": self.eps, "tol_feas": self.eps}
        try:
            x = qpsolvers.solve_qp(
                P.tocsc(), q, G, h, A[eq].tocsc(), lo[eq],
                solver=self.solver, initvals=x0, **kwargs,
            )  # fmt: skip
        except Exception as exc:  # solver-specific errors: report as a failed solve
            return QPResult("failed", None, info={"error": repr(exc)})
        if x is None:
            return QPResult("infeasible", None)
        return QPResult("solved", np.asarray(x, float))
