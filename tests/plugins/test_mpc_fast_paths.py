"""The shortcuts of the MPC, the greedy guard and the field against the plain computations.

Each fast path (vectorised obstacle separation, the SQP's merit rows, the greedy guard's
culling of far obstacles, the field's skipped contact sub-steps) is compared with the
computation it replaces on the same inputs.
"""

from __future__ import annotations

import numpy as np
import pytest

from hristudy.core.types import Action, Ball, Participant, Polygon, Prediction, Sector, World
from hristudy.plugins.field import FieldSimulator
from hristudy.plugins.mpc import GreedyPlanner, MPCPlanner
from hristudy.plugins.mpc.geometry import Shapes, separation

SEMI = Sector(np.array([100.0, 33.0]), 20.0, np.pi / 2, 3 * np.pi / 2)  # REFERENCE A field
TOP = Sector(np.array([65.0, 100.0]), 20.0, np.pi, 2 * np.pi)
DISC = Ball(np.array([73.3, 13.3]), 3.33)
WIDE = Sector(np.array([40.0, 40.0]), 6.0, 0.0, 1.5 * np.pi)  # non-convex: searched
BOX = Polygon(np.array([[20.0, 60.0], [26.0, 60.0], [26.0, 66.0], [20.0, 66.0]]))
ALL = (SEMI, DISC, WIDE, BOX, TOP)


def world(*obstacles) -> World:
    return World("unicycle", 0.05, np.array([[0.0, 100.0], [0.0, 100.0]]), (), obstacles, {})


def test_separation_rows_do_not_depend_on_the_other_obstacles():
    # balls, convex and non-convex sectors and polygons in one call: every row must be what
    # the obstacle alone gives (closed forms, search and their assembly)
    rng = np.random.default_rng(3)
    a = np.column_stack([rng.uniform(10, 100, 80), rng.uniform(0, 90, 80)])
    b = a + rng.normal(scale=5.0, size=a.shape)
    b[:8] = a[:8]
    together = separation(Shapes.from_obstacles(ALL), a, b)
    # Shapes order sectors and balls first, then polygons
    order = [SEMI, DISC, WIDE, TOP, BOX]
    for j, ob in enumerate(order):
        alone = separation(Shapes.from_obstacles([ob]), a, b)
        for x, y in zip(together, alone, strict=True):
            np.testing.assert_array_equal(x[j], y[0])


def test_sqp_merit_rows_equal_the_sparse_product():
    # the merit's row violation from two entries per row against A x of the QP's matrix
    mpc = MPCPlanner(objective="2014")
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world(SEMI, DISC))
    sqp = mpc._sqp
    robot = np.array([76.0, 9.0, 0.3, 1.2])
    h = np.array([80.0, 10.0]) + np.outer(np.arange(6), [0.75, 0.1])
    pred = Prediction(0.0, 0.5, mean=h[1:])
    prob = mpc.problem(0.0, robot, pred, None)
    rng = np.random.default_rng(1)
    U = rng.normal(scale=0.3, size=(sqp.s.horizon, 2))
    from hristudy.plugins.mpc.scene import rollout

    X = rollout(prob.state, U, sqp.s.dt)
    sqp._near, sqp._near_shapes = sqp._reachable_obstacles(prob.state)
    sqp._templates(prob, sqp.s.horizon)
    _, _, A_vals, lo, up, _ = sqp._values(prob, sqp.s.horizon, U, X, sqp.s.damping)
    sqp._check_coefficients(A_vals, lo, up)
    A = sqp.qp.A.copy()
    A.data[sqp.qp.A_perm] = A_vals
    x = np.zeros(sqp.nv)
    x[: 2 * sqp.s.horizon] = U.ravel()
    x[sqp.ix : sqp.ix + 4 * sqp.s.horizon] = X[1:].ravel()
    for Xt in (X, X + rng.normal(scale=1.0, size=X.shape)):
        x[sqp.ix : sqp.ix + 4 * sqp.s.horizon] = Xt[1:].ravel()
        Ax = (A @ x)[sqp._chk_rows]
        want = np.maximum(lo[sqp._chk_rows] - Ax, 0) + np.maximum(Ax - up[sqp._chk_rows], 0)
        np.testing.assert_allclose(sqp._row_violation(Xt), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_greedy_guard_culls_only_obstacles_that_change_nothing(seed):
    rng = np.random.default_rng(seed)
    culled = GreedyPlanner()
    culled.reset(rng=rng, participant=Participant(0), world=world(*ALL))
    full = GreedyPlanner()
    full.reset(rng=rng, participant=Participant(0), world=world(*ALL))
    full._near = lambda p1, reach, margin: full._shapes  # every obstacle, always
    for _ in range(300):
        ob = ALL[rng.integers(len(ALL))]
        c = ob.vertices.mean(axis=0) if isinstance(ob, Polygon) else ob.center
        r = 4.0 if isinstance(ob, Polygon) else ob.radius
        ang = rng.uniform(0, 2 * np.pi)
        p1 = c + (r + rng.uniform(-1.0, 8.0)) * np.array([np.cos(ang), np.sin(ang)])
        th, v = rng.uniform(-np.pi, np.pi), rng.uniform(0.0, 2.0)
        a, w = rng.uniform(-3.0, 1.0), rng.uniform(-0.5, 0.5)
        args = (p1, th, v, max(a, -v / 0.5), w, 2.0)
        assert culled._guard(*args) == full._guard(*args)


def test_field_skips_contact_substeps_only_where_no_contact_is_possible():
    # a robot driven into the disc stops at it the same way with and without the shortcut
    def run(shortcut: bool) -> list[np.ndarray]:
        sim = FieldSimulator(robot_start=[60.0, 13.3, 0.0, 1.5])
        sim.reset(
            rng=np.random.default_rng(0),
            sensor_rng=np.random.default_rng(1),
            participant=Participant(0),
        )
        out = []
        for k in range(300):
            if not shortcut:
                sim._obstacle_distance = -np.inf  # always check the sub-steps
            sim.step(Action(np.array([0.5, 0.02 * np.sin(0.1 * k)])))
            out.append(sim.truth().robot.copy())
        return out

    fast, slow = run(True), run(False)
    np.testing.assert_array_equal(np.array(fast), np.array(slow))
    path = np.array(fast)
    assert np.any(path[:, 3] == 0.0)  # it reached the disc and was stopped there
    assert np.all(np.hypot(*(path[:, :2] - DISC.center).T) >= DISC.radius + 0.3 - 1e-6)


def test_osqp_compiled_calls_give_the_plans_of_the_public_api(monkeypatch):
    # the QP wrapper calls OSQP's compiled solver directly; through osqp.OSQP's public
    # update/solve (what it falls back to) every plan of a short closed loop is the same
    from hristudy.plugins.mpc import qp
    from hristudy.plugins.mpc.scene import rollout

    def loop() -> np.ndarray:
        mpc = MPCPlanner(objective="2014")
        mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world(DISC))
        robot, out = np.array([62.0, 12.0, 0.0, 1.0]), []
        for k in range(12):
            h = np.array([66.0 + 0.75 * k, 12.5]) + np.outer(np.arange(1, 6), [0.75, 0.0])
            act = mpc.plan(0.5 * k, robot, Prediction(0.5 * k, 0.5, mean=h), None)
            out.append(act.u)
            robot = rollout(robot, act.u[None], 0.5)[1]
        return np.array(out)

    direct = loop()
    monkeypatch.setattr(qp, "_extension", lambda solver: None)
    np.testing.assert_array_equal(loop(), direct)


# -- the SQP's per-iteration shortcuts against the plain code they replace -----------------


def _plain_clip(sqp, state, U):
    """Clip to (6e, 6f) keeping v >= 0 with builtin min/max (the former code)."""
    s = sqp.s
    (a_lo, a_hi), (w_lo, w_hi), dt = s.accel, s.turn_rate, s.dt
    v = float(state[3])
    rows = U.tolist()
    for row in rows:
        a = min(max(row[0], a_lo), a_hi)
        a = max(a, -v / dt)
        row[0] = a
        row[1] = min(max(row[1], w_lo), w_hi)
        v = max(v + a * dt, 0.0)
    out = U.copy()
    out[:] = rows
    return out


def _plain_tilt(sqp, normal, offset, gap, pos, human, heading):
    """The tilt of way-point half-planes behind obstacles, as first written."""
    from hristudy.plugins.mpc.sqp import _COS_BEHIND, _TILT, _support_at

    N = len(pos)
    n = normal[:, :N]
    d = human[None] - pos[None]
    dist = np.linalg.norm(d, axis=-1)
    into = np.sum(n * d, axis=-1) < -_COS_BEHIND * dist
    if not into.any():
        return False
    q = pos[None] - gap[:, :N, None] * n
    side = np.sign(n[..., 0] * (human[None, :, 1] - q[..., 1])
                   - n[..., 1] * (human[None, :, 0] - q[..., 0]))  # fmt: skip
    hs = np.sign(n[..., 0] * np.sin(heading) - n[..., 1] * np.cos(heading))
    side = np.where(np.abs(side) > 0, side, np.where(np.abs(hs) > 0, hs, 1.0))
    phi = np.arctan2(n[..., 1], n[..., 0]) + side * _TILT
    k, i = np.nonzero(into)
    normal[k, i] = np.column_stack([np.cos(phi[k, i]), np.sin(phi[k, i])])
    offset[k, i] = _support_at(sqp._near_shapes, k, phi[k, i])
    return True


def _plain_values(sqp, prob, n, U, X, mu):
    """The QP values with every row written (np.where over all stages), as first written."""
    from hristudy.plugins.mpc.qp import INF

    s, N, dt, t = sqp.s, sqp.s.horizon, sqp.s.dt, sqp._t
    H = prob.human
    pos = X[1:, :2]
    stage = np.arange(1, N + 1)
    active = stage <= n
    cons = active & (stage >= 2)
    Pd = t["Pd"].copy()
    Pd[: 2 * N] = 2.0 * (s.w_input + mu)
    q = sqp._q0.copy()
    q[: 2 * N] = -2.0 * mu * U.ravel()
    if s.objective == "2015":
        ipx = sqp.ix + 4 * np.arange(N)
        q[ipx] = t["q_prox"] * pos[:, 0]
        q[ipx + 1] = t["q_prox"] * pos[:, 1]
    vals = sqp._consts.copy()
    lo, up = sqp._bounds0.copy()
    th, v = X[1:N, 2], X[1:N, 3]
    c, sn = np.cos(th), np.sin(th)
    dtv = dt * v
    dvc, dvs = dtv * c, dtv * sn
    ndvc = -dvc
    d0, d1, d2, d3 = sqp._dyn_idx.T
    vals[d0], vals[d1], vals[d2], vals[d3] = -dt * c, dvs, -dt * sn, ndvc
    lo[4 : 4 * N : 4] = up[4 : 4 * N : 4] = dvs * th
    lo[5 : 4 * N : 4] = up[5 : 4 * N : 4] = ndvc * th
    rel = pos - H[1:]
    dist = np.hypot(rel[:, 0], rel[:, 1])
    away = rel / np.maximum(dist, 1e-9)[:, None]
    nh = away[:, 0] * H[1:, 0] + away[:, 1] * H[1:, 1]

    def point_rows(bound, r0, normal, value):
        vals[sqp._pair_slots[r0 : r0 + len(normal)]] = normal
        bound[r0 : r0 + len(normal)] = value

    point_rows(lo, sqp.r_safe, away, np.where(cons, sqp._safe_base + nh, -INF))
    if s.comfort != "off":
        cmin, cmax = s.comfort_band
        point_rows(lo, sqp.r_clo, away, np.where(cons, cmin + nh, -INF))
        point_rows(up, sqp.r_chi, away, np.where(cons, cmax + nh, INF))
    tilted = False
    if len(sqp._near):
        a = np.concatenate([pos, pos[:-1]])
        b = np.concatenate([pos, pos[1:]])
        normal, offset, gap = separation(sqp._near_shapes, a, b)
        tilted = _plain_tilt(sqp, normal, offset, gap, pos, H[1:], X[1:, 2])
        need = offset + s.margin + s.backoff
        rows, srows = sqp._obstacle_rows(sqp._near)
        idx, sidx = sqp._pair_slots[rows], sqp._pair_slots[srows]
        vals[idx.reshape(-1, 2)] = normal[:, :N].reshape(-1, 2)
        lo[rows.ravel()] = np.where(cons, need[:, :N], -INF).ravel()
        nrm = np.repeat(normal[:, N:], 2, axis=1)
        req = np.repeat(np.where(np.arange(1, N) < n, need[:, N:], -INF), 2, axis=1)
        req[:, 0] = np.minimum(req[:, 0], nrm[:, 0] @ pos[0] - s.backoff)
        vals[sidx.reshape(-1, 2)] = nrm.reshape(-1, 2)
        lo[srows.ravel()] = req.ravel()
    xw = np.zeros(sqp.nv)
    xw[: 2 * N] = U.ravel()
    xw[sqp.ix : sqp.ix + 4 * N] = X[1:].ravel()
    if s.objective == "2015":
        e = dist**2 - s.comfort_distance**2
        g = 2.0 * rel
        cst = e - np.sum(g * pos, axis=1)
        r0 = sqp.r_epi
        vals[sqp._epi_pairs[0].ravel()] = -g.ravel()
        vals[sqp._epi_pairs[1].ravel()] = g.ravel()
        lo[r0 : r0 + N] = np.where(active, cst, -INF)
        lo[r0 + N : r0 + 2 * N] = np.where(active, -cst, -INF)
        xw[sqp.i_eps : sqp.i_eps + N] = np.abs(e)
    return (Pd, q, vals, lo, up, xw), tilted


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _sqp_cases(objective, comfort=None, count=150):
    """An SQP on the field's disc and sector, and random iterates near them."""
    kw = {} if comfort is None else {"comfort": comfort}
    mpc = MPCPlanner(objective=objective, horizon=6, **kw)
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world(SEMI, DISC))
    rng = np.random.default_rng(5)
    for _ in range(count):
        ob = (SEMI, DISC)[rng.integers(2)]
        ang = rng.uniform(0, 2 * np.pi)
        c = ob.center + (ob.radius + rng.uniform(0.5, 4.0)) * np.array([np.cos(ang), np.sin(ang)])
        robot = np.array([*c, rng.uniform(-np.pi, np.pi), rng.uniform(0.0, 1.5)])
        side = rng.uniform(-1, 1, 2)
        # humans beside the robot and behind the obstacle (the tilted rows)
        start = c + 2.0 * side if rng.random() < 0.5 else 2 * ob.center - c
        h = start + np.outer(np.arange(7), rng.normal(scale=0.7, size=2))
        prob = mpc.problem(0.0, robot, Prediction(0.0, 0.5, mean=h[1:]), None)
        U = rng.normal(scale=[1.5, 0.6], size=(6, 2))
        yield mpc._sqp, prob, U


@pytest.mark.parametrize(("objective", "comfort"), [("2014", None), ("2015", None),
                                                    ("2015", "hard")])  # fmt: skip
def test_sqp_values_equal_the_plain_rows(objective, comfort):
    # QP values with only the constrained stages' bounds written, slices for strided slots
    # and the warm start built on demand: bit for bit the values of writing every row
    tilted = near = 0
    for sqp, prob, U in _sqp_cases(objective, comfort):
        U, X, _, _ = sqp._clipped_rollout(prob.state, U.tolist())
        sqp._near, sqp._near_shapes = sqp._reachable_obstacles(prob.state)
        near += len(sqp._near) > 0
        for n in (6, 3):
            sqp._templates(prob, n)
            fast = sqp._values(prob, n, U, X, 1e-2)
            plain, tilt = _plain_values(sqp, prob, n, U, X, 1e-2)
            tilted += tilt
            fast = (*fast[:5], fast[5]())
            for got, want in zip(fast, plain, strict=True):
                assert _same_bits(got, want)
            # the merit: the accepted step's cost reused, reductions without wrappers
            sqp._check_coefficients(fast[2], fast[3], fast[4])
            merit, cost, worst = sqp._merit(U, X, X.tolist())
            v = sqp._row_violation(X)
            assert cost == sqp.cost(prob, n, U, X) and sqp._merit(U, X, None, cost)[0] == merit
            assert (merit, worst) == (cost + sqp.s.penalty * float(v.sum()), float(v.max()))
    assert near > 50 and tilted > 5  # the obstacle rows and their tilt were exercised


def test_sqp_clipped_rollout_equals_clipping_then_rollout():
    from hristudy.plugins.mpc.scene import rollout
    from hristudy.plugins.mpc.sqp import _max_abs_change

    for sqp, prob, U in _sqp_cases("2014", count=200):
        U[2, 0] = -50.0  # a brake below -v / dt: v must stay >= 0
        got_U, got_X, rows, tuples = sqp._clipped_rollout(prob.state, U.tolist())
        want_U = _plain_clip(sqp, prob.state, U)
        want_X = rollout(prob.state, want_U, sqp.s.dt)
        assert _same_bits(got_U, want_U) and _same_bits(got_X, want_X)
        assert rows == want_U.tolist() and [list(t) for t in tuples] == want_X.tolist()
        other = U + 0.1
        assert _max_abs_change(other.tolist(), rows) == np.max(np.abs(other - got_U))
    other[1, 1] = np.nan
    assert np.isnan(_max_abs_change(other.tolist(), rows))


def test_daqp_dense_matrices_and_bounds_equal_the_sparse_ones():
    # slot values straight into the dense H and A: what the CSC data would give
    from hristudy.plugins.mpc.qp import _DAQP_EQUALITY, _DAQP_INF, INF, Pattern, QPSolver

    rng = np.random.default_rng(2)
    P, A = Pattern(4, 4), Pattern(5, 4)
    for i, j in [(0, 0), (2, 3), (1, 1), (0, 2), (3, 3)]:
        P.add(i, j)
    for i, j in [(4, 0), (0, 1), (2, 2), (1, 0), (3, 3), (0, 3), (2, 1)]:
        A.add(i, j)
    qp = QPSolver(*P.finish(), *A.finish(), solver="daqp")
    Pv, Av = rng.normal(size=5), rng.normal(size=7)
    qp.P.data[qp.P_perm], qp.A.data[qp.A_perm] = Pv, Av
    from hristudy.plugins.mpc.qp import _Dense

    dense = _Dense(qp.P, qp.P_perm, qp.A, qp.A_perm)
    H, Ad = dense.fill(Pv, Av)
    full = qp.P.toarray()
    np.testing.assert_array_equal(H, full + np.triu(full, 1).T)
    np.testing.assert_array_equal(Ad, qp.A.toarray())
    lo = np.array([-INF, 0.0, 1.0, -2.0, 3.0])
    up = np.array([INF, 0.0, 2.0, -2.0, INF])
    blo, bup, sense = dense.bounds(lo, up)
    want_lo, want_up = np.maximum(lo, -_DAQP_INF), np.minimum(up, _DAQP_INF)
    assert _same_bits(blo, want_lo) and _same_bits(bup, want_up)
    assert _same_bits(sense, np.where(want_lo == want_up, _DAQP_EQUALITY, 0).astype(np.int32))


def test_sqp_clipped_rollout_keeps_the_speed_at_zero_like_the_plain_clipping():
    # full braking at a step where v + (-v / dt) dt rounds below 0: both keep v >= 0 alike
    from hristudy.plugins.mpc.scene import rollout

    mpc = MPCPlanner(objective="2014", dt=0.3)
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world())
    sqp, rng = mpc._sqp, np.random.default_rng(4)
    below = 0
    for v in rng.uniform(0.0, 2.0, 300):
        state = np.array([0.0, 0.0, 0.1, v])
        U = np.column_stack([np.full(5, -50.0), np.zeros(5)])
        got_U, got_X, _, _ = sqp._clipped_rollout(state, U.tolist())
        want_U = _plain_clip(sqp, state, U)
        assert _same_bits(got_U, want_U)
        assert _same_bits(got_X, rollout(state, want_U, 0.3))
        below += v + (-v / 0.3) * 0.3 < 0.0
    assert below > 0
