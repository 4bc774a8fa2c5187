"""Sequential QP for the human-following MPC of paper eq. (6).

Decision vector (multiple-shooting layout, stages ``i = 1..N``)::

    x = [a_0, w_0, ..., a_{N-1}, w_{N-1},            controls (6e, 6f)
         px_1, py_1, th_1, v_1, ..., v_N,            states (6b-6d)
         s_1..s_N   (objective "2015": epigraph of |.|)
         r_1..r_N   (comfort "soft": band slacks)
         sh_1..sh_N, so_1..so_N]                     elastic slacks of (6h) and (6i, 6j)

The distance rows are *elastic*: the safety rows of stage ``i`` share a slack ``sh_i >= 0``
and the obstacle rows of stage ``i`` (way point ``i`` and the segment ending there, every
obstacle) share ``so_i >= 0``, each with the cost ``penalty * slack`` (an exact L1 penalty:
with a penalty above the constraint multipliers the QP's solution is the hard-constrained one
whenever that exists). So the QP is always feasible, also when the current state already
violates a constraint (inside a margin after zero-order hold between control steps, or a
human walking into the safety zone); the solution then minimises the violation first, i.e.
the robot moves out. ``elastic=False`` fixes the slacks at 0 (hard rows, the 2014 code).

Each iteration linearises around the unicycle roll-out of the current controls (so every
iterate is dynamically feasible), builds the QP values into the fixed pattern and solves it;
the next controls are the QP's. A proximal term on the controls damps the steps (it vanishes
at a fixed point, which is therefore a KKT point of eq. 6).

A shorter horizon ``n < N`` (shrinking horizon) reuses the same pattern: rows of stages
beyond ``n`` get infinite bounds and their costs are zero.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import Shapes, _as_slice, separation, support
from .problem import Problem, Settings, SQPResult
from .qp import INF, Pattern, QPSolver

__all__ = ["Problem", "SQPResult", "UnicycleSQP"]

_MAX_HALVINGS = 4
_MU_MIN, _MU_MAX = 1e-6, 1e4  # range of the proximal (Levenberg-Marquardt) weight


_TILT = 0.2  # rad: rotation of the half-plane of an obstacle the human stands behind
_COS_BEHIND = np.cos(np.radians(30.0))
_NEG_COS_BEHIND = -_COS_BEHIND  # negation is exact: the value the rows computed per call


def _support_at(shapes: Shapes, k: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Support of obstacle ``k[j]`` along angle ``phi[j]`` for each ``j``."""
    grid = np.zeros((shapes.count, len(phi)))
    grid[k, np.arange(len(phi))] = phi
    return support(shapes, grid)[k, np.arange(len(phi))]


def _max_abs_change(new: list[list[float]], old: list[list[float]]) -> float:
    """``np.max(np.abs(new - old))`` of two (N, 2) lists (a max is exact in any order)."""
    top, nan = 0.0, False
    for (a0, a1), (b0, b1) in zip(new, old, strict=True):
        for d in (abs(a0 - b0), abs(a1 - b1)):
            if d > top:
                top = d
            elif d != d:
                nan = True
    return math.nan if nan else top


class UnicycleSQP:
    """Fixed-pattern sequential QP of eq. (6) for ``shapes`` obstacles.

    Parameters
    ----------
    settings : Settings
        Problem constants.
    shapes : Shapes
        Static obstacles.
    solver : str
        QP solver name (see :class:`~.qp.QPSolver`).
    via_qpsolvers : bool
        Route OSQP through qpsolvers too.
    """

    def __init__(
        self, settings: Settings, shapes: Shapes, solver: str = "osqp", via_qpsolvers: bool = False
    ):
        self.s = settings
        self.shapes = shapes
        self._bounds: tuple[np.ndarray, np.ndarray] | None = None
        self._build()
        Pm, Pperm = self._P.finish()
        Am, Aperm = self._A.finish()
        self.qp = QPSolver(
            Pm, Pperm, Am, Aperm, solver=solver, via_qpsolvers=via_qpsolvers,
            eps=settings.qp_eps, max_iter=settings.qp_max_iter,
        )  # fmt: skip

    # -- structure ----------------------------------------------------------------------

    def _build(self) -> None:
        s, N = self.s, self.s.horizon
        self.iu = 0
        self.ix = 2 * N
        nv = 6 * N
        self.i_eps = nv if s.objective == "2015" else -1
        nv += N if s.objective == "2015" else 0
        self.i_slack = nv if s.comfort == "soft" else -1
        nv += N if s.comfort == "soft" else 0
        self.i_soft = nv  # elastic slacks: safety sh_1..N, then obstacles so_1..N
        nv += 2 * N
        self.nv = nv

        xi = self._xi
        P = Pattern(nv, nv)
        self.P_slots = np.array([P.add(j, j) for j in range(nv)])  # diagonal cost
        self._P = P

        rows: list[tuple[int, int]] = []  # (row, col) in order; slots are list indices
        r = 0
        self.dyn_lin = []  # slots of the linearised entries: (i, vx, thx, vy, thy)
        for i in range(N):
            for c in range(4):
                rows.append((r + c, xi(i + 1, c)))
            if i >= 1:
                base = len(rows)
                rows += [(r, xi(i, 0)), (r + 1, xi(i, 1)), (r + 2, xi(i, 2)), (r + 3, xi(i, 3))]
                rows += [(r, xi(i, 3)), (r, xi(i, 2)), (r + 1, xi(i, 3)), (r + 1, xi(i, 2))]
                self.dyn_lin.append(base + 4)
            rows += [(r + 2, 2 * i + 1), (r + 3, 2 * i)]
            r += 4
        self.r_dyn = (0, r)
        self.r_u = (r, r + 2 * N)
        rows += [(r + j, j) for j in range(2 * N)]
        r += 2 * N
        self.r_v = (r, r + N)
        rows += [(r + i - 1, xi(i, 3)) for i in range(1, N + 1)]
        r += N

        def point_rows(extra_col=None):
            nonlocal r
            start = r
            for i in range(1, N + 1):
                rows.extend([(r, xi(i, 0)), (r, xi(i, 1))])
                if extra_col is not None:
                    rows.append((r, extra_col(i)))
                r += 1
            return start

        self.r_safe = point_rows(lambda i: self.i_soft + i - 1)
        self.r_clo = self.r_chi = -1
        if s.comfort != "off":
            slack = (lambda i: self.i_slack + i - 1) if s.comfort == "soft" else None
            self.r_clo = point_rows(slack)
            self.r_chi = point_rows(slack)
        k = self.shapes.count
        self.r_obs_pt = r  # k blocks of N rows
        for _ in range(k):
            point_rows(lambda i: self.i_soft + N + i - 1)
        self.r_obs_seg = r  # k blocks of 2 (N - 1) rows: segment i = 1..N-1, ends i, i + 1
        for _ in range(k):
            for i in range(1, N):
                for end in (i, i + 1):  # slack of stage i + 1, where the segment ends
                    rows.extend([(r, xi(end, 0)), (r, xi(end, 1)), (r, self.i_soft + N + i)])
                    r += 1
        self.r_epi = -1
        if s.objective == "2015":
            self.r_epi = r  # rows: eps_i - g.p_i >= c_i, then eps_i + g.p_i >= -c_i
            for _ in range(2):
                for i in range(1, N + 1):
                    rows.extend([(r, self.i_eps + i - 1), (r, xi(i, 0)), (r, xi(i, 1))])
                    r += 1
        self.r_slack = -1
        if s.comfort == "soft":
            self.r_slack = r
            rows += [(r + i, self.i_slack + i) for i in range(N)]
            r += N
        self.r_soft = r  # 0 <= sh_i, so_i (<= 0 when not elastic)
        rows += [(r + j, self.i_soft + j) for j in range(2 * N)]
        r += 2 * N
        self.m = r
        check = np.zeros(r, bool)
        check[self.r_v[0] : self.r_obs_seg + 2 * k * (N - 1)] = True
        if s.comfort == "soft":
            check[self.r_clo : self.r_chi + N] = False
        self._check_rows = check
        A = Pattern(r, nv)
        for rr, cc in rows:
            A.add(rr, cc)
        self._A = A
        self._entries = np.array(rows)
        self._consts = self._constant_values()
        self._index_rows()
        self._near_cache: dict[tuple[int, ...], tuple] = {}
        self._safe_const: np.ndarray | None = None  # safety rows' bounds without extra
        self._by_horizon: dict[int, dict] = {}

    def _xi(self, i: int, c: int) -> int:
        """Column of state component ``c`` (x, y, theta, v) of stage ``i`` (1..N)."""
        return self.ix + 4 * (i - 1) + c

    def _constant_values(self) -> np.ndarray:
        """A's values that never change: dynamics identities, bounds, slack coefficients."""
        s, N = self.s, self.s.horizon
        vals = np.zeros(len(self._entries))
        rows, cols = self._entries[:, 0], self._entries[:, 1]
        d0, d1 = self.r_dyn
        dyn = (rows >= d0) & (rows < d1)
        is_next = np.zeros_like(dyn)
        for i in range(N):
            for c in range(4):
                is_next |= (rows == 4 * i + c) & (cols == self._xi(i + 1, c))
        vals[dyn & is_next] = 1.0
        prev = np.zeros_like(dyn)
        for i in range(1, N):
            for c in range(4):
                prev |= (rows == 4 * i + c) & (cols == self._xi(i, c))
        vals[dyn & prev] = -1.0
        ctrl = dyn & (cols < 2 * N)
        vals[ctrl] = -s.dt
        box = (rows >= self.r_u[0]) & (rows < self.r_v[1])
        vals[box] = 1.0
        if s.comfort == "soft":
            sl = (cols >= self.i_slack) & (cols < self.i_slack + N)
            lo_block = (rows >= self.r_clo) & (rows < self.r_clo + N)
            vals[sl & lo_block] = 1.0
            vals[sl & ~lo_block & (rows < self.r_slack)] = -1.0
            vals[(rows >= self.r_slack) & (rows < self.r_slack + N)] = 1.0
        vals[(cols >= self.i_soft) & (cols < self.i_soft + 2 * N)] = 1.0  # elastic slacks
        if s.objective == "2015":
            vals[(cols >= self.i_eps) & (cols < self.i_eps + N)] = 1.0
        return vals

    # -- one SQP solve --------------------------------------------------------------------

    def solve(self, prob: Problem, n: int, controls: np.ndarray) -> SQPResult:
        """Run SQP iterations at horizon ``n <= N`` from initial ``controls`` (N, 2)."""
        s = self.s
        U, X, Ul, Xl = self._clipped_rollout(prob.state, np.asarray(controls, float).tolist())
        self._near, self._near_shapes = self._reachable_obstacles(prob.state)
        self._templates(prob, n)
        y = None
        iters = 0
        status = "solved"
        mu = s.damping
        cost = worst = None  # cost and row violation of (U, X) under this iteration's rows
        for iters in range(1, s.max_iters + 1):  # noqa: B007 - used after the loop
            P_vals, q, A_vals, lo, up, x0 = self._values(prob, n, U, X, mu)
            res = self.qp.solve(P_vals, q, A_vals, lo, up, x0=x0, y0=y)
            status = res.status
            if status == "infeasible" and s.elastic:
                # the distance rows cannot all hold: free their slacks (exact L1 penalty)
                self._make_elastic(q, up)
                res = self.qp.solve(P_vals, q, A_vals, lo, up, x0=x0)
                status = res.status
            if status != "solved":
                break
            y = res.y
            # backtracking on cost + penalty * violation of this iteration's rows: the
            # Gauss-Newton model of the heading is only local (sin/cos), full steps can cycle
            self._check_coefficients(A_vals, lo, up)
            # the cost of (U, X) is known from the step that accepted it (same function)
            merit, cost, worst = self._merit(U, X, Xl, cost)
            Uq = res.x[: 2 * s.horizon].reshape(-1, 2).tolist()
            alpha, accepted = 1.0, False
            for _ in range(_MAX_HALVINGS):
                # U + alpha (U_qp - U), element by element as numpy's array operations
                trial = [
                    [u0 + alpha * (q0 - u0), u1 + alpha * (q1 - u1)]
                    for (u0, u1), (q0, q1) in zip(Ul, Uq, strict=True)
                ]
                U_try, X_try, trial, Xl_try = self._clipped_rollout(prob.state, trial)
                merit_try, cost_try, worst_try = self._merit(U_try, X_try, Xl_try)
                if merit_try <= merit + 1e-12:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                if mu >= _MU_MAX:
                    break  # no descent even for short steps: a local solution
                mu *= 10.0
                continue
            # Levenberg-Marquardt: trust the model more after a full step, less otherwise
            mu = max(mu * 0.1, _MU_MIN) if alpha == 1.0 else min(mu * 10.0, _MU_MAX)
            step = _max_abs_change(trial, Ul)
            gain = merit - merit_try
            U, X, Ul, Xl = U_try, X_try, trial, Xl_try  # X is always the roll-out of U
            cost, worst = cost_try, worst_try
            if step < s.tol or gain <= s.rtol * (1.0 + abs(merit)):
                break
        if cost is None:
            cost = self.cost(prob, n, U, X)
        if status == "infeasible":
            return SQPResult(False, U, X, iters, cost, "QP infeasible")
        if status != "solved":
            return SQPResult(False, U, X, iters, cost, "QP solver failed")
        # the last rows are valid half-planes wherever they were linearised: if the final
        # roll-out keeps them it is feasible; otherwise measure the true distances
        if worst is None:
            worst = np.inf
        if worst > s.check_tol:
            worst = self.violation(prob, n, X)
        if worst > s.check_tol:
            reason = f"constraint violated by {worst:.3g}"
            return SQPResult(False, U, X, iters, cost, reason, violation=worst)
        return SQPResult(True, U, X, iters, cost, violation=max(worst, 0.0))

    def _tilt_behind(self, normal, offset, gap, pos, human, heading) -> None:
        """Tilt the way-point half-planes of obstacles the human stands behind (in place).

        The closest-point normal makes the tangent half-plane perpendicular to the way to a
        human straight behind the obstacle, and the objective's pull along the obstacle
        vanishes there: the SQP would freeze in front of it. Where the direction to the
        human is within 30 degrees of straight into the obstacle, the normal is rotated by
        ``_TILT`` towards the human's side (the heading's side, else counter-clockwise, when
        exactly behind). Any normal gives a valid half-plane (support function), so this
        only makes the row push the robot round the obstacle.
        """
        N = len(pos)
        n = normal[:, :N]
        d = human - pos  # (N, 2) towards the human
        dist = np.sqrt(np.add.reduce(d * d, axis=-1))  # np.linalg.norm's own operations
        into = np.add.reduce(n * d, axis=-1) < _NEG_COS_BEHIND * dist  # within 30 deg of -n
        if not np.logical_or.reduce(into, axis=None):  # into.any() without its wrapper
            return
        q = pos[None] - gap[:, :N, None] * n  # closest obstacle points
        side = np.sign(n[..., 0] * (human[None, :, 1] - q[..., 1])
                       - n[..., 1] * (human[None, :, 0] - q[..., 0]))  # fmt: skip
        hs = np.sign(n[..., 0] * np.sin(heading) - n[..., 1] * np.cos(heading))
        side = np.where(np.abs(side) > 0, side, np.where(np.abs(hs) > 0, hs, 1.0))
        phi = np.arctan2(n[..., 1], n[..., 0]) + side * _TILT
        k, i = np.nonzero(into)
        normal[k, i] = np.column_stack([np.cos(phi[k, i]), np.sin(phi[k, i])])
        offset[k, i] = _support_at(self._near_shapes, k, phi[k, i])

    def _make_elastic(self, q: np.ndarray, up: np.ndarray) -> None:
        """Free the slacks of the distance rows at the cost ``penalty`` per metre (in place).

        Slacks are fixed at 0 (hard rows) unless the QP is infeasible: a large linear cost
        on a free slack slows OSQP down, so the elastic QP is only solved when needed.
        """
        N = self.s.horizon
        q[self.i_soft : self.i_soft + 2 * N] = self.s.penalty
        up[self.r_soft : self.r_soft + 2 * N] = INF

    def _reachable_obstacles(self, state: np.ndarray) -> tuple[np.ndarray, Shapes]:
        """Obstacles some roll-out of the horizon can come within the margin (+ 0.5 m) of.

        Every stage lies within ``dt (N v_0 + a_ub dt N (N - 1) / 2)`` of the current
        position (v >= 0, a <= a_ub), so the rows of obstacles farther than that plus the
        margin can never be active: they are left out (infinite bounds) for this solve.
        The distance is bounded below by the distance to each obstacle's bounding disc
        (sectors and balls lie in the disc of their radius; polygons in the disc through
        their farthest vertex), which costs a few array operations instead of a separation.
        """
        s, N = self.s, self.s.horizon
        if not self.shapes.count:
            return np.zeros(0, int), self.shapes
        v0 = max(float(state[3]), 0.0)
        reach = s.dt * (N * v0 + max(s.accel[1], 0.0) * s.dt * N * (N - 1) / 2)
        if self._bounds is None:
            sh = self.shapes
            cs = [sh.center] + [v.mean(axis=0)[None] for v in sh.polygons]
            rs = [sh.radius] + [
                np.array([np.max(np.linalg.norm(v - v.mean(axis=0), axis=1))]) for v in sh.polygons
            ]
            centre = np.concatenate(cs)
            cx, cy = np.ascontiguousarray(centre[:, 0]), np.ascontiguousarray(centre[:, 1])
            self._bounds = (cx, cy, np.concatenate(rs))
        cx, cy, radius = self._bounds
        gap = np.hypot(cx - state[0], cy - state[1]) - radius
        near = (gap <= reach + s.margin + s.backoff + 0.5).nonzero()[0]  # np.flatnonzero
        key = tuple(near.tolist())
        hit = self._near_cache.get(key)
        if hit is None:  # the sub-set's shapes and QP rows, built once per set of obstacles
            shapes = self.shapes if len(near) == self.shapes.count else self.shapes.take(near)
            both = np.concatenate(self._obstacle_rows(near), axis=1)  # way points, segments
            hit = self._near_cache[key] = (near, shapes, (both, self._pair_slots[both]))
        self._near_all = hit[2]
        return hit[0], hit[1]

    def _merit(
        self, U: np.ndarray, X: np.ndarray, Xl: list, cost: float | None = None
    ) -> tuple[float, float, float]:
        """Cost plus ``penalty`` times the violation of the current distance rows (exact L1).

        ``Xl`` is ``X`` as tuples of floats; ``cost``, when given, is :meth:`cost` of this
        ``(U, X)`` already computed. Returns the merit, the cost and the largest row
        violation.
        """
        n = self._n
        if cost is None:
            if n < 8:  # :meth:`cost` with this solve's human reference as floats
                dv = X[1 : n + 1, 3] - self._speed_n
                u = U[:n].ravel()
                pos, band = self._stage_costs(Xl[1 : n + 1], self._human_n)
                # Python floats round like numpy's float64 scalars: the same sum, cheaper
                cost = pos + self.s.w_speed * float(dv @ dv) + band + self.s.w_input * float(u @ u)
            else:
                cost = self.cost(self._prob, n, U, X)
        v = self._row_violation(X)
        if not len(v):
            return cost, cost, 0.0
        # v.sum() and v.max() without their Python wrappers: the same reductions
        total = float(np.add.reduce(v, axis=None))
        return cost + self.s.penalty * total, cost, float(np.maximum.reduce(v, axis=None))

    def _check_coefficients(self, A_vals: np.ndarray, lo: np.ndarray, up: np.ndarray) -> None:
        """Coefficients and bounds of the checked distance rows as last built."""
        coef = A_vals.take(self._chk_slots)
        coef[1, : len(self._chk_sv)] = 0.0  # speed rows: one entry
        self._chk_a = coef  # (2, rows): the first and the second entry's coefficient
        self._chk_lo = lo.take(self._chk_rows)
        self._chk_up = up.take(self._chk_rows) if self.s.comfort == "hard" else None

    def _row_violation(self, X: np.ndarray) -> np.ndarray:
        """Violation of each checked distance row (as last built) by the roll-out ``X``.

        ``A x`` of these rows from their two position entries (or the speed entry of the
        ``v >= 0`` rows, plus 0): the same products and sums, in the same order, as the
        sparse product (the slack entries multiply slacks that are 0 in a roll-out).
        """
        ax = X.take(self._chk_x)  # the entries' roll-out values, (2, rows)
        ax *= self._chk_a  # a0 x0 and a1 x1 in one call (the same products)
        Ax = ax[0] + ax[1]
        v = np.maximum(self._chk_lo - Ax, 0.0)
        if self._chk_up is not None:
            v += np.maximum(Ax - self._chk_up, 0.0)
        return v

    def _clipped_rollout(
        self, state: np.ndarray, rows: list[list[float]]
    ) -> tuple[np.ndarray, np.ndarray, list[list[float]], list[tuple[float, ...]]]:
        """Clip controls to (6e, 6f) with v >= 0, then roll the unicycle out (one loop).

        ``rows`` (N lists ``[a, w]`` of floats) are clipped in place. Returns the controls
        (N, 2), the roll-out (N + 1, 4), and both as Python lists. The clipping is
        ``min(max(u, lo), hi)`` written as comparisons (the same value, NaN included); the
        roll-out repeats :func:`~.scene.rollout` operation by operation (same ``math`` calls,
        same order). A scalar loop: cheaper than numpy calls at N <= 50, one pass for both.
        """
        s = self.s
        a_lo, a_hi = float(s.accel[0]), float(s.accel[1])
        w_lo, w_hi = float(s.turn_rate[0]), float(s.turn_rate[1])
        dt = s.dt
        x, y, th, v = state[:4].tolist()
        vf = v  # the speed the clipping keeps >= 0 (the roll-out's may dip below by rounding)
        out = [(x, y, th, v)]
        cos, sin = math.cos, math.sin
        for row in rows:
            a, w = row
            a = a_lo if a_lo > a else a  # max(a, a_lo)
            a = a_hi if a_hi < a else a  # min(., a_hi)
            low = -vf / dt
            a = low if low > a else a
            w = w_lo if w_lo > w else w
            w = w_hi if w_hi < w else w
            row[0], row[1] = a, w
            vf = vf + a * dt
            vf = 0.0 if vf < 0.0 else vf
            x, y = x + v * cos(th) * dt, y + v * sin(th) * dt
            th, v = th + w * dt, v + a * dt
            out.append((x, y, th, v))
        return np.array(rows), np.array(out), rows, out  # N >= 1 rows: shape (N, 2)

    def _horizon_templates(self, n: int) -> dict:
        """What the QP values of horizon ``n`` share across problems (cached per ``n``)."""
        s, N = self.s, self.s.horizon
        stage = np.arange(1, N + 1)
        active = stage <= n  # stage i has a cost
        cons = active & (stage >= 2)  # stage 1 is fixed by the current state
        # cost: 1/2 x'Px + q'x (eq. 6a; "2015": w1 eps_i with eps_i >= |e_i|)
        Pd = np.zeros(self.nv)
        q = np.zeros(self.nv)
        ipx = self.ix + 4 * np.arange(N)
        w_pos = np.where(active, s.w_position, 0.0)
        w_spd = np.where(active, s.w_speed, 0.0)
        t: dict = {}
        if s.objective == "2014":
            for c in range(2):
                Pd[ipx + c] = 2.0 * w_pos
            t["q_pos"] = -2.0 * w_pos  # times the human's positions
        else:
            rho = s.w_position  # proximal curvature on the positions
            for c in range(2):
                Pd[ipx + c] = 2.0 * rho * active
            t["q_prox"] = -2.0 * rho * active  # times the positions, per iteration
            Pd[self.i_eps : self.i_eps + N] = 1e-9
            q[self.i_eps : self.i_eps + N] = w_pos
        Pd[ipx + 3] = 2.0 * w_spd
        t["q_spd"] = -2.0 * w_spd  # times the human's speeds
        if s.comfort == "soft":
            Pd[self.i_slack : self.i_slack + N] = 1e-9
            q[self.i_slack : self.i_slack + N] = s.comfort_penalty * active
        Pd[self.i_soft : self.i_soft + 2 * N] = 1e-9
        lo = np.full(self.m, -INF)
        up = np.full(self.m, INF)
        lo[: 4 * N] = up[: 4 * N] = 0.0  # dynamics: the initial rows per problem, the rest
        a0, a1 = self.r_u  # per iteration
        lo[a0:a1:2], up[a0:a1:2] = s.accel
        lo[a0 + 1 : a1 : 2], up[a0 + 1 : a1 : 2] = s.turn_rate
        v0, v1 = self.r_v
        lo[v0:v1] = np.where(active, 0.0, -INF)
        lo[self.r_soft : self.r_soft + 2 * N] = 0.0
        up[self.r_soft : self.r_soft + 2 * N] = 0.0  # hard; see _make_elastic
        if s.comfort == "soft":
            lo[self.r_slack : self.r_slack + N] = 0.0
        t.update(Pd=Pd, q=q, bounds=np.array([lo, up]), P={})
        seg_on = np.arange(1, N) < n  # segment i joins stages i and i + 1 <= n
        # the obstacle rows with bounds: way points of stages 2..n, then each segment's two
        t["obs_on"] = np.concatenate([cons, np.repeat(seg_on, 2)])
        return t

    def _templates(self, prob: Problem, n: int) -> None:
        """The QP values that stay fixed during one :meth:`solve` (this ``prob`` and ``n``).

        Cost diagonal and linear terms that do not depend on the iterate, the bounds of the
        dynamics' initial rows, the input and speed boxes and the slack rows; :meth:`_values`
        copies them and fills in what the linearisation point changes.
        """
        s = self.s
        t = self._by_horizon.get(n)
        if t is None:
            t = self._by_horizon[n] = self._horizon_templates(n)
        self._t = t
        self._prob, self._n = prob, n
        self._human_n = prob.human[1 : n + 1].tolist()
        self._H1 = prob.human[1:]
        self._speed_n = prob.human_speed[1 : n + 1]
        x0 = prob.state
        H = prob.human
        N = s.horizon
        q = t["q"].copy()
        if s.objective == "2014":  # q[px], q[py] = q_pos * (hx, hy): one product, one write
            q[self._state_cols].reshape(N, 4)[:, :2] = t["q_pos"][:, None] * H[1:]
        q[self._v_cols] = t["q_spd"] * prob.human_speed[1:]
        self._q0 = q
        bounds = t["bounds"].copy()  # lower and upper bounds as one (2, m) array
        bounds[:, :4] = (  # both rows at once (equality rows)
            x0[0] + s.dt * x0[3] * np.cos(x0[2]),
            x0[1] + s.dt * x0[3] * np.sin(x0[2]),
            x0[2],
            x0[3],
        )
        self._bounds0 = bounds
        if prob.safety_extra is None:  # base + backoff at every stage: the same each problem
            if self._safe_const is None or len(self._safe_const) != len(prob.human) - 1:
                self._safe_const = prob.safety_rows(s.safety_row)[1:] + s.backoff
                self._safe_const.flags.writeable = False  # shared by every problem
            self._safe_base = self._safe_const
        else:
            self._safe_base = prob.safety_rows(s.safety_row)[1:] + s.backoff

    def _values(self, prob: Problem, n: int, U: np.ndarray, X: np.ndarray, mu: float):
        """QP values linearised at the roll-out ``X`` of ``U`` (after :meth:`_templates`).

        Rows of stages without constraints keep the templates' infinite bounds (only the
        constrained stages ``2..n`` are written), and blocks of slots with a fixed stride are
        written through slices: the values equal those of writing every row.
        """
        s, N, dt, t = self.s, self.s.horizon, self.s.dt, self._t
        H1 = self._H1
        pos = X[1:, :2]

        Pd = t["P"].get(mu)  # the diagonal depends on the proximal weight only
        if Pd is None:
            Pd = t["P"][mu] = t["Pd"].copy()
            Pd[: 2 * N] = 2.0 * (s.w_input + mu)
        q = self._q0.copy()
        q[: 2 * N] = -2.0 * mu * U.ravel()
        if s.objective == "2015":
            # q[px], q[py] = q_prox * (px, py): both columns in one product and one write
            q[self._state_cols].reshape(N, 4)[:, :2] = t["q_prox"][:, None] * pos

        vals = self._consts.copy()
        bounds = self._bounds0.copy()
        lo, up = bounds[0], bounds[1]  # views (indexing: cheaper than unpacking the array)
        # dynamics (6b-6d) linearised at the roll-out, stages 1..N-1
        if N > 1:
            th, v = X[1:N, 2], X[1:N, 3]
            # sin and cos in one buffer, so each product below takes both rows in one call
            # (every element the same product; (-dt) v is -(dt v) exactly)
            T = np.empty((2, N - 1))
            np.sin(th, out=T[0])
            np.cos(th, out=T[1])
            DV = T * (v * self._dt_pm)  # rows dt v sin(th), -dt v cos(th)
            MT = T * -dt  # rows -dt sin(th), -dt cos(th)
            d0, d1, d2, d3 = self._dyn_cols
            vals[d0], vals[d1], vals[d2], vals[d3] = MT[1], DV[0], MT[0], DV[1]
            # dt v sin(th) th and -dt v cos(th) th: equality rows 4i + 4 and 4i + 5
            bounds[:, 4 : 4 * N].reshape(2, N - 1, 4)[:, :, :2] = (DV * th).T

        # safety distance (6h): half-plane tangent to the circle of radius d_s around h_i
        rel = pos - H1
        rx, ry = rel[:, 0], rel[:, 1]
        dist = np.hypot(rx, ry)
        away = rel / np.maximum(dist, 1e-9)[:, None]
        # a stage on the human (or NaN) takes the heading's direction; one reduction tells
        # whether there is one (a NaN distance makes the minimum NaN, and the test fail)
        if not np.minimum.reduce(dist) > 1e-9:
            on = ~(dist > 1e-9)
            away[on] = np.column_stack([np.cos(X[1:, 2]), np.sin(X[1:, 2])])[on]
        nh = away * H1  # the x and y products in one call, then their sum (same values)
        nh = nh[:, 0] + nh[:, 1]
        c0, c1 = 1, n  # constrained stages 2..n: indices 1..n-1
        vals[self._away_slots] = away  # the safety (and band) rows' (px, py): one write
        r0 = self.r_safe
        lo[r0 + c0 : r0 + c1] = (self._safe_base + nh)[c0:c1]
        if s.comfort != "off":
            cmin, cmax = s.comfort_band
            lo[self.r_clo + c0 : self.r_clo + c1] = (cmin + nh)[c0:c1]
            up[self.r_chi + c0 : self.r_chi + c1] = (cmax + nh)[c0:c1]

        # obstacles: way points (6i) and segments between way points (6j)
        near = self._near
        if len(near):
            ends = pos.take(self._seg_ends, axis=0)  # way points, segment starts; ends
            normal, offset, gap = separation(self._near_shapes, ends[0], ends[1])
            self._tilt_behind(normal, offset, gap, pos, H1, X[1:, 2])
            need = offset + s.margin + s.backoff
            # way points (6i), rows r_obs_pt + j N + (i - 1), then segments (6j), rows
            # r_obs_seg + j 2 (N - 1) + 2 (i - 1) + end: every row's normal and bound by one
            # take (a segment's twice, one per end), written at once; rows of stages without
            # constraints get -inf, what the templates have there
            cols = self._obs_cols
            nrm = normal.take(cols, axis=1)  # (kn, N + 2 (N - 1), 2)
            req = np.where(t["obs_on"], need.take(cols, axis=1), -INF)
            if N > 1:
                # the first segment's first end at stage 1 is fixed: keep what it already has
                have = nrm[:, N] @ pos[0]
                req[:, N] = np.minimum(req[:, N], have - s.backoff)
            rows, idx = self._near_all
            vals[idx] = nrm
            lo[rows] = req

        if s.objective == "2015":
            e = dist**2 - s.comfort_distance**2
            g = 2.0 * rel
            cst = e - np.add.reduce(g * pos, axis=1)  # np.sum without its Python wrapper
            r0 = self.r_epi
            gg = np.empty((2, N, 2))  # -g for the rows eps_i - g.p_i, g for eps_i + g.p_i
            np.negative(g, out=gg[0])
            gg[1] = g
            vals[self._epi_pairs] = gg  # one write for both blocks
            # the active stages are 1..n: the rows of the others keep the templates' -inf
            # (what np.where(active, cst, -INF) writes there)
            lo[r0 : r0 + n] = cst[:n]
            lo[r0 + N : r0 + N + n] = -cst[:n]
            return Pd, q, vals, lo, up, lambda: self._warm_start(U, X, np.abs(e))
        return Pd, q, vals, lo, up, lambda: self._warm_start(U, X)

    def _warm_start(self, U: np.ndarray, X: np.ndarray, eps: np.ndarray | None = None):
        """The QP's primal start: the controls and the roll-out (and ``|e_i|``, "2015")."""
        N = self.s.horizon
        xw = np.zeros(self.nv)
        xw[: 2 * N] = U.ravel()
        xw[self.ix : self.ix + 4 * N] = X[1:].ravel()
        if eps is not None:
            xw[self.i_eps : self.i_eps + N] = eps
        return xw

    def _index_rows(self) -> None:
        """Slots of the (px, py) entries of every row, of the dynamics and epigraph rows."""
        rows = self._entries[:, 0]
        first = np.full(self.m, -1)
        for slot in range(len(rows) - 1, -1, -1):
            first[rows[slot]] = slot
        self._pair_slots = np.column_stack([first, first + 1])  # (m, 2)
        # checked rows (see _row_violation): the speed rows, then rows led by (px, py)
        cols = self._entries[:, 1]
        chk = np.flatnonzero(self._check_rows)
        v_rows = chk[(chk >= self.r_v[0]) & (chk < self.r_v[1])]
        p_rows = chk[chk >= self.r_v[1]]
        if not np.array_equal(chk, np.concatenate([v_rows, p_rows])):
            raise AssertionError("the speed rows must lead the checked rows")
        to_x = 4 - self.ix  # decision column -> index into the flat roll-out X (N + 1, 4)
        self._chk_sv = sv = first[v_rows]
        s1 = np.concatenate([sv, first[p_rows]])
        s2 = np.concatenate([sv, first[p_rows] + 1])  # speed rows: coefficient set to 0
        self._chk_slots = np.stack([s1, s2])
        self._chk_x = np.stack([cols[s1], cols[s2]]) + to_x
        self._chk_rows = chk
        in_chk = self._check_rows[rows]
        state_col = (cols >= self.ix) & (cols < self.ix + 4 * self.s.horizon)
        n_state = np.count_nonzero(in_chk & state_col)
        if n_state != len(v_rows) + 2 * len(p_rows):  # every other entry multiplies a slack
            raise AssertionError("checked rows must have one speed or two position entries")
        if len(self.dyn_lin):
            self._dyn_idx = np.asarray(self.dyn_lin)[:, None] + np.arange(4)
            self._dyn_cols = tuple(_as_slice(c) for c in self._dyn_idx.T)
        self._dt_pm = np.array([[self.s.dt], [-self.s.dt]])
        N = self.s.horizon
        # (px, py) slots of the safety and band rows, (blocks, N, 2): ``away`` broadcasts
        self._away_slots = np.stack(
            [self._pair_slots[r0 : r0 + N] for r0 in (self.r_safe, self.r_clo, self.r_chi)
             if r0 >= 0]
        )  # fmt: skip
        self._v_cols = _as_slice(self.ix + 3 + 4 * np.arange(N))  # each stage's speed
        self._state_cols = slice(self.ix, self.ix + 4 * N)  # (px, py, th, v) per stage
        i = np.arange(N)
        self._seg_ends = np.array([np.r_[i, i[:-1]], np.r_[i, i[1:]]])  # way points + segments
        # separation's column per obstacle row: way points, then each segment twice
        self._obs_cols = np.concatenate([i, np.repeat(np.arange(N, 2 * N - 1), 2)])
        if self.r_epi >= 0:
            f = first[self.r_epi : self.r_epi + 2 * N]
            pair = np.column_stack([f + 1, f + 2])
            self._epi_pairs = pair.reshape(2, N, 2)  # (block, stage, px/py)

    def _obstacle_rows(self, near: np.ndarray):
        """Row indices of the way-point (kn, N) and segment (kn, 2 (N - 1)) rows of ``near``."""
        N = self.s.horizon
        pt = self.r_obs_pt + near[:, None] * N + np.arange(N)
        seg = self.r_obs_seg + near[:, None] * 2 * (N - 1) + np.arange(2 * (N - 1))
        return pt, seg

    # -- evaluation -------------------------------------------------------------------

    def cost(self, prob: Problem, n: int, U: np.ndarray, X: np.ndarray) -> float:
        """Objective (6a) of the roll-out over stages ``1..n``, with the input weight."""
        s = self.s
        dv = X[1 : n + 1, 3] - prob.human_speed[1 : n + 1]
        spd = s.w_speed * (dv @ dv)
        u = U[:n].ravel()
        if n < 8:  # a few stages: Python floats cost less than numpy calls (same sums, below)
            pos, band = self._stage_costs(X[1 : n + 1].tolist(), prob.human[1 : n + 1].tolist())
            return float(pos + spd + band + s.w_input * (u @ u))
        rel = X[1 : n + 1, :2] - prob.human[1 : n + 1]
        d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]
        if s.objective == "2014":
            pos = s.w_position * d2.sum()
        else:
            pos = s.w_position * np.abs(d2 - s.comfort_distance**2).sum()
        band = 0.0
        if s.comfort == "soft" and n >= 2:
            d = np.sqrt(d2[1:])
            lo_, hi_ = s.comfort_band
            band = s.comfort_penalty * float(
                (np.maximum(lo_ - d, 0) + np.maximum(d - hi_, 0)).sum()
            )
        return float(pos + spd + band + s.w_input * (u @ u))

    def _stage_costs(self, X: list, H: list) -> tuple[float, float]:
        """Position and comfort-band terms of :meth:`cost` for fewer than 8 stages.

        numpy sums fewer than 8 numbers one after the other from 0 (its pairwise sum
        starts at 8), so these left-to-right sums give the same floats as the array code.
        One pass over the stages adds both sums, each in stage order; ``max(a, 0.0)`` is
        written as a comparison (the same value, -0.0 and NaN included).
        """
        s = self.s
        y2014 = s.objective == "2014"
        c2 = s.comfort_distance**2
        soft = s.comfort == "soft"
        lo_, hi_ = s.comfort_band
        sqrt = math.sqrt
        total = acc = 0.0
        banded = False  # the band counts from the second stage on
        for x, h in zip(X, H, strict=True):
            rx, ry = x[0] - h[0], x[1] - h[1]
            e = rx * rx + ry * ry
            total += e if y2014 else abs(e - c2)
            if banded:
                d = sqrt(e)
                below, above = lo_ - d, d - hi_
                acc += (0.0 if below < 0.0 else below) + (0.0 if above < 0.0 else above)
            banded = soft
        band = s.comfort_penalty * acc if soft and len(X) >= 2 else 0.0
        return s.w_position * total, band

    def violation(self, prob: Problem, n: int, X: np.ndarray) -> float:
        """Largest violation of the distance constraints by a roll-out (stages 2..n).

        The uncontrollable first stage counts only by how much worse its segment got.
        """
        s = self.s
        worst = 0.0
        if n >= 2:
            d = np.linalg.norm(X[2 : n + 1, :2] - prob.human[2 : n + 1], axis=1)
            need = prob.safety_rows(s.safety_row)[2 : n + 1]
            worst = max(worst, float(np.max(need - d)))
            if s.comfort == "hard":
                worst = max(worst, float(np.max(s.comfort_band[0] - d)))
                worst = max(worst, float(np.max(d - s.comfort_band[1])))
            if self.shapes.count:
                # the way points 2..n, the segments 1..n-1 and the point p_1 in one call:
                # separation treats every pair on its own and a zero-length segment [p, p]
                # as the point p (its projection is p exactly), so the gaps are those of
                # three calls (tests/plugins/test_mpc_exact_rewrites.py compares them)
                P = X[:, :2]
                a = np.concatenate([P[2 : n + 1], P[1:n], P[1:2]])
                b = np.concatenate([P[2 : n + 1], P[2 : n + 1], P[1:2]])
                _, _, g = separation(self.shapes, a, b)
                gp, gs, g1 = g[:, : n - 1], g[:, n - 1 : 2 * n - 2], g[:, 2 * n - 2 :]
                worst = max(worst, float(np.max(s.margin - gp)))
                allowed = np.minimum(s.margin, g1[:, :1])  # segment 1 starts at fixed p_1
                need = np.full_like(gs, s.margin)
                need[:, :1] = allowed
                worst = max(worst, float(np.max(need - gs)))
        return worst
