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
