"""Tests of the ``mpc`` planner (paper eq. 6) and its obstacle geometry."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hristudy.core.params import ParameterError
from hristudy.core.types import Ball, Estimate, Participant, Prediction, Sector, World
from hristudy.plugins.mpc import MPCPlanner
from hristudy.plugins.mpc.geometry import Shapes, separation
from hristudy.plugins.mpc.scene import rollout

SEMI = Sector(np.array([100.0, 33.0]), 20.0, np.pi / 2, 3 * np.pi / 2)  # REFERENCE A field
DISC = Ball(np.array([73.3, 13.3]), 3.33)
TOL = 1e-3


def make_world(*obstacles, **info) -> World:
    return World("unicycle", 0.05, np.array([[0.0, 100.0], [0.0, 100.0]]), (), obstacles, info)


def planner(world: World, **params) -> MPCPlanner:
    mpc = MPCPlanner(**params)
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    return mpc


def straight_prediction(t, pos, vel, horizon=5, dt=0.5) -> Prediction:
    mean = np.array([pos + vel * dt * (k + 1) for k in range(horizon)])
    return Prediction(t, dt, mean=mean, cov=np.tile(np.eye(2), (horizon, 1, 1)))


def estimate(t, pos, vel) -> Estimate:
    return Estimate(
        t, np.array([pos[0], vel[0], pos[1], vel[1]]), np.eye(4), ("x", "vx", "y", "vy")
    )


# -- independent geometry: exact point distance to a disc / sector of span <= pi -----------


def point_distance(ob, p: np.ndarray) -> float:
    c = np.asarray(ob.center, float)
    v = p - c
    rho = float(np.hypot(*v))
    if isinstance(ob, Ball):
        return max(rho - ob.radius, 0.0)
    ang = np.mod(np.arctan2(v[1], v[0]) - ob.start, 2 * np.pi)
    span = ob.end - ob.start
    if ang <= span and rho <= ob.radius:
        return 0.0
    cands = []
    if ang <= span:
        cands.append(rho - ob.radius)
    for edge_angle in (ob.start, ob.end):
        e = c + ob.radius * np.array([np.cos(edge_angle), np.sin(edge_angle)])
        d = e - c
        t = np.clip(np.dot(p - c, d) / np.dot(d, d), 0.0, 1.0)
        cands.append(float(np.hypot(*(p - c - t * d))))
    return min(cands)


def dense_segment_distance(ob, a, b, n=400) -> float:
    lam = np.linspace(0.0, 1.0, n)
    return min(point_distance(ob, (1 - s) * a + s * b) for s in lam)


def sample_obstacle(ob, n=4000, rng=None) -> np.ndarray:
    rng = rng or np.random.default_rng(0)
    span = 2 * np.pi if isinstance(ob, Ball) else ob.end - ob.start
    start = 0.0 if isinstance(ob, Ball) else ob.start
    ang = start + span * np.concatenate([rng.random(n), np.linspace(0, 1, 200)])
    rad = ob.radius * np.concatenate([np.sqrt(rng.random(n)), np.ones(200)])
    return np.asarray(ob.center) + np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])


# -- geometry -------------------------------------------------------------------------------


def test_separating_half_plane_is_valid_and_tight_for_points_and_segments():
    rng = np.random.default_rng(1)
    obstacles = [SEMI, DISC]
    shapes = Shapes.from_obstacles(obstacles)
    a = np.column_stack([rng.uniform(55, 110, 60), rng.uniform(0, 60, 60)])
    b = a + rng.normal(scale=4.0, size=a.shape)
    b[:10] = a[:10]  # some points
    normal, offset, gap = separation(shapes, a, b)
    for j, ob in enumerate(obstacles):
        q = sample_obstacle(ob)
        # valid: the whole obstacle lies in n.q <= offset
        assert np.all(q @ normal[j].T <= offset[j] + 1e-9)
        for m in range(len(a)):
            true = dense_segment_distance(ob, a[m], b[m], n=200)
            if true > 0.05:
                # tight: the gap of the best half-plane is the segment-obstacle distance
                assert gap[j, m] == pytest.approx(true, abs=2e-2)
            # the segment lies in the half-plane shifted by the gap
            assert min(normal[j, m] @ a[m], normal[j, m] @ b[m]) - offset[j, m] == pytest.approx(
                gap[j, m]
            )


def test_segment_half_plane_catches_a_segment_whose_ends_are_clear():
    shapes = Shapes.from_obstacles([DISC])
    a, b = np.array([[60.0, 13.3]]), np.array([[90.0, 13.3]])  # ends far, middle through it
    _, _, g_ends = separation(shapes, np.vstack([a, b]))
    _, _, g_seg = separation(shapes, a, b)
    assert np.all(g_ends > 9) and g_seg[0, 0] == pytest.approx(-DISC.radius, abs=1e-2)


# -- constraints on a hand-built scene ------------------------------------------------------


def check_plan(mpc: MPCPlanner, human: np.ndarray, obstacles, u_hist) -> None:
    s = mpc._sqp.s
    X = mpc.last_plan
    assert X is not None
    n = len(X) - 1
    assert np.all(X[1:, 3] >= -1e-9)
    for i in range(2, n + 1):
        assert np.linalg.norm(X[i, :2] - human[i]) >= s.safety - TOL
        for ob in obstacles:
            assert point_distance(ob, X[i, :2]) >= s.margin - TOL
    for i in range(1, n):
        for ob in obstacles:
            assert dense_segment_distance(ob, X[i, :2], X[i + 1, :2]) >= s.margin - TOL
    u = np.array(u_hist)
    assert np.all(u[:, 0] >= s.accel[0] - 1e-9) and np.all(u[:, 0] <= s.accel[1] + 1e-9)
    assert np.all(np.abs(u[:, 1]) <= s.turn_rate[1] + 1e-9)


@pytest.mark.parametrize("objective", ["2014", "2015"])
def test_mpc_keeps_every_constraint_near_semicircle_and_circle(objective):
    world = make_world(SEMI, DISC)
    mpc = planner(world, objective=objective)
    robot = np.array([70.0, 5.0, 0.3, 1.2])
    h, hv = np.array([74.0, 6.0]), np.array([1.5, 0.6])  # walks between the obstacles
    u_hist = []
    for k in range(14):
        t = 0.5 * k
        pred = straight_prediction(t, h, hv)
        act = mpc.plan(t, robot, pred, estimate(t, h, hv))
        assert act.info["fallback"] == 0.0
        u_hist.append(act.u)
        human = np.vstack([h, pred.mean])
        check_plan(mpc, human, [SEMI, DISC], u_hist)
        robot = rollout(robot, act.u[None], 0.5)[1]
        h = h + 0.5 * hv


# -- against an independent nonlinear solve (CasADi + IPOPT) --------------------------------


@pytest.mark.parametrize("objective", ["2014", "2015"])
def test_mpc_matches_ipopt_within_three_percent(objective):
    pytest.importorskip("casadi")
    from hristudy.plugins.mpc.reference import IpoptReference

    world = make_world(SEMI, DISC)
    mpc = planner(world, objective=objective)
    ref = IpoptReference(mpc._sqp.s, mpc._shapes)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    robots = [[66.0, 8.0, 0.0, 1.0], [68.0, 6.0, 0.3, 1.5], [72.0, 5.0, 0.5, 1.5]]
    for robot in robots:
        prob = mpc.problem(0.0, np.array(robot), straight_prediction(0.0, h, hv), None)
        mpc._previous = None
        act = mpc.solve(0.0, prob)
        _, ref_cost, ok = ref.solve(prob, np.zeros((5, 2)))
        assert ok and act.info["horizon"] == 5
        assert act.info["cost"] <= ref_cost * 1.03 + 1e-6


# -- infeasibility: shrinking horizon and fallback ------------------------------------------


def test_horizon_shrinks_when_the_full_horizon_is_infeasible():
    # a human running at the robot: stage 5 cannot keep d_s, stages 2..4 can
    mpc = planner(make_world())
    robot = np.array([0.0, 0.0, 0.0, 1.0])
    pred = straight_prediction(0.0, np.array([16.0, 0.0]), np.array([-6.0, 0.0]))
    act = mpc.plan(0.0, robot, pred, None)
    assert act.info["infeasible"] == 1.0 and act.info["fallback"] == 0.0
    assert act.info["recovery"] == 0.0 and 2 <= act.info["horizon"] < 5
    # the 2014 code's hard constraints shrink the horizon of this scene down to 1
    world = make_world(Ball(np.array([10.0, 0.0]), 1.0))
    mpc = planner(world, constraints="hard")
    robot = np.array([0.0, 0.0, 0.0, 8.0])  # too fast to stop or turn before the margin
    pred = straight_prediction(0.0, np.array([0.0, 30.0]), np.zeros(2))
    act = mpc.plan(0.0, robot, pred, None)
    assert act.info["infeasible"] == 1.0 and act.info["fallback"] == 0.0
    assert 1 <= act.info["horizon"] < 5


def test_elastic_recovery_when_no_horizon_keeps_the_margin():
    world = make_world(Ball(np.array([10.0, 0.0]), 1.0))
    mpc = planner(world)
    robot = np.array([0.0, 0.0, 0.0, 8.0])  # too fast to stop or turn before the margin
    pred = straight_prediction(0.0, np.array([0.0, 30.0]), np.zeros(2))
    act = mpc.plan(0.0, robot, pred, None)
    info = act.info
    assert info["infeasible"] == 1.0 and info["recovery"] == 1.0 and info["fallback"] == 0.0
    assert info["horizon"] == 5 and info["violation"] > 0.0
    # the least-violating plan swerves round the disc (human to the left) without touching it
    X = mpc.last_plan
    assert act.u[1] == pytest.approx(np.pi / 6)
    for i in range(len(X) - 1):
        assert dense_segment_distance(world.obstacles[0], X[i, :2], X[i + 1, :2]) > 0.5


@pytest.mark.parametrize("mode", ["brake", "brake_turn"])
def test_fallback_brakes_when_every_horizon_is_infeasible(mode):
    world = make_world(Ball(np.array([10.0, 0.5]), 1.0))
    mpc = planner(world, fallback=mode, constraints="hard")
    robot = np.array([6.0, 0.0, 0.0, 4.0])  # stage 1 (fixed) is already inside the margin
    pred = straight_prediction(0.0, np.array([0.0, 30.0]), np.zeros(2))
    act = mpc.plan(0.0, robot, pred, None)
    assert act.info["fallback"] == 1.0 and act.info["infeasible"] == 1.0
    assert act.info["horizon"] == 0.0
    assert act.u[0] == pytest.approx(-3.0)
    if mode == "brake":
        assert act.u[1] == 0.0
    else:
        assert act.u[1] == pytest.approx(-np.pi / 6)  # obstacle to the left: turn right


def test_fallback_once_stopped_turns_and_moves_away():
    from hristudy.plugins.mpc.planner import fallback_action
    from hristudy.plugins.mpc.scene import Limits

    lim = Limits((-3.0, 1.0), (-np.pi / 6, np.pi / 6), 0.0, 0.0)
    threat = np.array([[1.0, 0.2]])  # ahead, slightly left
    u = fallback_action(np.array([0.0, 0.0, 0.0, 0.0]), lim, 0.5, threats=threat)
    assert u[0] == 0.0 and u[1] == pytest.approx(-np.pi / 6)  # turn right, away from it
    u = fallback_action(np.array([0.0, 0.0, np.pi, 0.0]), lim, 0.5, threats=threat)
    assert u[0] > 0.0  # already facing away: drive off


def test_stopped_inside_the_margin_recovers_instead_of_deadlocking():
    """The study's deadlock: stopped at 1.85 m from the circle (margin 2), human beyond it."""
    world = make_world(DISC)
    mpc = planner(world)
    robot = np.array([70.6, 8.85, 0.3, 0.0])  # clearance 5.18 - 3.33 = 1.85 < 2
    h, hv = np.array([76.0, 8.8]), np.array([1.0, 1.0])
    infos = []
    for k in range(16):
        t = 0.5 * k
        act = mpc.plan(t, robot, straight_prediction(t, h, hv), None)
        infos.append(act.info)
        robot = rollout(robot, act.u[None], 0.5)[1]
        h = h + 0.5 * hv
        assert point_distance(DISC, robot[:2]) > 1.5  # never closer than it started (- ZOH)
    assert infos[0]["fallback"] == 0.0
    assert sum(i["fallback"] for i in infos) == 0
    assert point_distance(DISC, robot[:2]) >= 2.0 - TOL  # out of the margin again
    assert robot[3] > 0.5 and np.linalg.norm(robot[:2] - h) < 6.0  # and following


def test_slides_round_an_obstacle_with_the_human_directly_behind_it():
    """Human standing straight behind the disc: the half-plane must not freeze the robot."""
    disc = Ball(np.array([10.0, 0.0]), 1.0)
    mpc = planner(make_world(disc))
    robot = np.array([4.0, 0.0, 0.0, 1.0])
    h = np.array([16.0, 0.0])
    for k in range(40):
        t = 0.5 * k
        act = mpc.plan(t, robot, straight_prediction(t, h, np.zeros(2)), None)
        assert act.info["fallback"] == 0.0
        nxt = rollout(robot, act.u[None], 0.5)[1]
        for lam in np.linspace(0.0, 1.0, 11):
            assert point_distance(disc, (1 - lam) * robot[:2] + lam * nxt[:2]) >= 2.0 - TOL
        robot = nxt
    assert np.linalg.norm(robot[:2] - h) < 3.0  # got round and reached the human


# -- warm start, solvers, parameters, pickling -----------------------------------------------


def closed_loop_iters(**params) -> float:
    mpc = planner(make_world(SEMI, DISC), **params)
    robot = np.array([66.0, 8.0, 0.0, 1.0])
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    total = 0.0
    for k in range(12):
        act = mpc.plan(0.5 * k, robot, straight_prediction(0.5 * k, h, hv), None)
        total += act.info["sqp_iters"]
        robot = rollout(robot, act.u[None], 0.5)[1]
        h = h + 0.5 * hv
    return total


def test_warm_start_reduces_iterations():
    assert closed_loop_iters(warm_start=True) < closed_loop_iters(warm_start=False)


@pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")
def test_qpsolvers_path_gives_the_direct_osqp_answer():
    world = make_world(SEMI, DISC)
    direct = planner(world, solver="osqp")
    routed = MPCPlanner(solver="osqp")
    routed._via_qpsolvers = True
    routed.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    robot = np.array([68.0, 6.0, 0.3, 1.5])
    a = direct.plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    b = routed.plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    assert direct._sqp.qp.direct and not routed._sqp.qp.direct
    np.testing.assert_allclose(a.u, b.u, atol=2e-3)
    assert a.info["cost"] == pytest.approx(b.info["cost"], rel=1e-3)


def test_another_qpsolvers_solver_gives_the_same_plan():
    pytest.importorskip("clarabel")
    world = make_world(SEMI, DISC)
    direct = planner(world)
    other = MPCPlanner(solver="clarabel")
    other.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    robot = np.array([68.0, 6.0, 0.3, 1.5])
    a = direct.plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    b = other.plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    assert not other._sqp.qp.direct
    np.testing.assert_allclose(a.u, b.u, atol=5e-3)
    assert a.info["cost"] == pytest.approx(b.info["cost"], rel=5e-3)


@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"horizon": 0}, "horizon"),
        ({"dt": 0.0}, "dt"),
        ({"safety_distance": -1.0}, "safety_distance"),
        ({"accel_max": -1.0}, "accel_max"),
        ({"solver": "no-such-solver"}, "solver"),
        ({"objective": "2016"}, "objective"),
        ({"comfort_min": 4.0, "comfort_max": 3.0}, "comfort_min"),
        ({"horizn": 5}, "horizn"),
    ],
)
def test_invalid_parameters_are_rejected_by_name(params, name):
    with pytest.raises(ParameterError, match=name):
        MPCPlanner.validate_params(params)


def test_limits_come_from_the_world_and_presets_apply():
    world = make_world(DISC, accel_bounds=(-2.0, 0.5), turn_rate_bounds=(-2.0, 2.0))
    s = planner(world, objective="2015")._sqp.s
    # acceleration from the world, the turn rate is the 2015 preset's (within the world's)
    assert s.accel == (-2.0, 0.5) and s.turn_rate == (-np.pi / 2, np.pi / 2)
    assert (s.safety, s.margin, s.w_speed, s.comfort) == (1.0, 1.0, 2.0, "soft")
    # a planner may use less than the world allows
    s = planner(world, objective="2015", turn_rate_max=0.3, accel_max=0.25)._sqp.s
    assert s.turn_rate == (-0.3, 0.3) and s.accel == (-2.0, 0.25)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"objective": "2015"}, "2015 objective's preset"),  # pi/2 > the world's 0.3
        ({"turn_rate_max": 0.5}, "turn_rate_max = 0.5"),
        ({"accel_min": -3.0}, "accel_bounds"),
    ],
)
def test_a_limit_that_cannot_take_effect_is_an_error(params, match):
    world = make_world(DISC, accel_bounds=(-2.0, 0.5), turn_rate_bounds=(-0.3, 0.3))
    with pytest.raises(ValueError, match=match):
        planner(world, **params)


def test_mpc_step_must_equal_the_control_period():
    from hristudy.core.types import Timing

    params = MPCPlanner.Params(dt=0.5)
    assert MPCPlanner.timing_problems(params, Timing(0.05, 0.5, 0.05)) == []
    (problem,) = MPCPlanner.timing_problems(params, Timing(0.05, 0.25, 0.05))
    assert "dt = 0.5" in problem and "control period 0.25" in problem
    s = planner(make_world(DISC, robot_radius=1.5, human_radius=1.0))._sqp.s
    assert s.safety == 2.5 and s.margin == 2.0


def test_picklable_and_inputs_untouched():
    mpc = planner(make_world(SEMI, DISC))
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    robot = np.array([66.0, 8.0, 0.0, 1.0])
    pred = straight_prediction(0.0, h, hv)
    robot_copy, mean_copy = robot.copy(), pred.mean.copy()
    first = mpc.plan(0.0, robot, pred, estimate(0.0, h, hv))
    np.testing.assert_array_equal(robot, robot_copy)
    np.testing.assert_array_equal(pred.mean, mean_copy)
    clone = pickle.loads(pickle.dumps(mpc))
    nxt = straight_prediction(0.5, h + 0.5 * hv, hv)
    r1 = rollout(robot, first.u[None], 0.5)[1]
    np.testing.assert_allclose(mpc.plan(0.5, r1, nxt, None).u, clone.plan(0.5, r1, nxt, None).u)


# -- closed loop ------------------------------------------------------------------------------


def scripted_human(t: np.ndarray) -> np.ndarray:
    """Walks +x at 1.5 m/s along y = 10 past the disc, then turns left (north) at x = 40."""
    t = np.asarray(t, float)
    x = np.minimum(10.0 + 1.5 * t, 40.0)
    y = 10.0 + np.maximum(1.5 * t - 30.0, 0.0)
    return np.stack([x, y], axis=-1)


def test_closed_loop_never_violates_safety_or_obstacle():
    disc = Ball(np.array([30.0, 6.0]), 1.5)  # beside the human's path, in the robot's way
    world = make_world(disc)
    mpc = planner(world)
    s = mpc._sqp.s
    robot = np.array([6.0, 7.0, 0.0, 1.0])
    dt = 0.5
    infos = []
    for k in range(60):
        t = k * dt
        mean = scripted_human(t + dt * np.arange(1, 6))  # oracle prediction
        act = mpc.plan(t, robot, Prediction(t, dt, mean=mean), None)
        infos.append(act.info)
        nxt = rollout(robot, act.u[None], dt)[1]
        # eq. (5): the robot moves straight between control steps; check the whole segment
        for lam in np.linspace(0.0, 1.0, 21):
            assert point_distance(disc, (1 - lam) * robot[:2] + lam * nxt[:2]) >= s.margin - TOL
        robot = nxt
        assert np.linalg.norm(robot[:2] - scripted_human(t + dt)) >= s.safety - TOL
    assert sum(i["fallback"] for i in infos) == 0
    # it accompanies: ends near the human
    assert np.linalg.norm(robot[:2] - scripted_human(60 * dt)) < 4.0


# -- beyond the paper: chance constraint, solver status, stopping rule ----------------------


def test_chance_margin_hand_computed():
    from hristudy.plugins.mpc.scene import chance_margin

    # prediction covariance diag(0.25, 0.09) at every step: lambda_max = 0.25, sigma 0.5;
    # risk 0.01 -> k = sqrt(-2 ln 0.01) = 3.0349; need = contact + k sigma - base
    cov = np.tile(np.diag([0.25, 0.09]), (5, 1, 1))
    pred = Prediction(0.0, 0.5, mean=np.zeros((5, 2)), cov=cov)
    k = np.sqrt(-2 * np.log(0.01))
    out = chance_margin(0.0, pred, None, 5, 0.5, 0.01, cap=10.0, contact=1.0, base=2.0)
    np.testing.assert_allclose(out, np.full(6, 1.0 + k * 0.5 - 2.0))
    # a rotated covariance: the largest eigenvalue, not the diagonal
    R = np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    pred = Prediction(0.0, 0.5, mean=np.zeros((5, 2)), cov=np.tile(R @ np.diag([4.0, 0.1]) @ R.T,
                                                                   (5, 1, 1)))  # fmt: skip
    out = chance_margin(0.0, pred, None, 5, 0.5, 0.01, cap=10.0, contact=1.0, base=2.0)
    np.testing.assert_allclose(out, 1.0 + k * 2.0 - 2.0)
    # never negative, never above the cap
    assert chance_margin(0.0, pred, None, 5, 0.5, 0.01, cap=1.5, contact=1.0, base=2.0).max() == 1.5
    assert chance_margin(0.0, pred, None, 5, 0.5, 0.01, cap=9, contact=0.0, base=99).max() == 0.0


def test_chance_safety_model_keeps_the_chance_distance_on_the_first_stages():
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.0])
    robot = np.array([66.0, 7.0, 0.0, 1.5])
    pred = straight_prediction(0.0, h, hv)
    pred = Prediction(0.0, 0.5, mean=pred.mean, cov=np.tile(np.eye(2), (5, 1, 1)))
    # the first "safe" design (the yield layer's predecessor), still selectable
    safe = planner(make_world(), preset="safe", safety_model="chance", yield_model="off",
                   chance_stages=2)  # fmt: skip
    paper = planner(make_world())
    assert paper.params.resolved("safety_model") == "fixed"
    assert paper.params.resolved("yield_model") == "off"
    assert safe.params.resolved("safety_model") == "chance"
    prob = safe.problem(0.0, robot, pred, None)
    # radii 0, contact margin 0.1, sigma 1, base d_s + buffer = 2.5: 0.1 + k - 2.5 with
    # k = sqrt(-2 ln 0.03) = 2.648
    expected = 0.1 + np.sqrt(-2 * np.log(0.03)) - 2.5
    np.testing.assert_allclose(prob.safety_extra[1:3], expected)
    assert np.all(prob.safety_extra[3:] == 0.0)
    act = safe.solve(0.0, prob)
    X = safe.last_plan
    d = np.linalg.norm(X[2:3, :2] - prob.human[2:3], axis=1)
    assert np.all(d >= 2.5 + expected - 1e-3)
    assert act.info["fallback"] == 0.0


def test_an_osqp_status_other_than_solved_is_never_taken_as_solved():
    # an iteration limit OSQP cannot meet: every QP is retried from a cold start with 10x
    # the iterations and, if still unsolved, counted as a failure, never used as a plan
    world = make_world(SEMI, DISC)
    mpc = planner(world, solver="osqp", qp_max_iter=10, qp_eps=1e-9)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    act = mpc.plan(0.0, np.array([66.0, 8.0, 0.0, 1.0]), straight_prediction(0.0, h, hv), None)
    info = act.info
    assert info["qp_retries"] >= 1
    # Clarabel solves what OSQP could not: counted, and the plan is a solved QP's
    assert info["qp_second"] >= 1 and info["qp_failures"] == 0 and info["fallback"] == 0.0
    # without a second solver the unsolved QPs are failures, and no plan uses them
    mpc = planner(world, solver="osqp", qp_max_iter=10, qp_eps=1e-9)
    mpc._sqp.qp._second = None
    act = mpc.plan(0.0, np.array([66.0, 8.0, 0.0, 1.0]), straight_prediction(0.0, h, hv), None)
    assert act.info["qp_failures"] >= 1 and act.info["qp_second"] == 0
    assert act.info["fallback"] == 1.0 and mpc.last_plan is None
    ok = planner(world, solver="osqp").plan(0.0, np.array([66.0, 8.0, 0.0, 1.0]),
                             straight_prediction(0.0, h, hv), None)  # fmt: skip
    assert ok.info["qp_failures"] == 0.0 and ok.info["qp_retries"] == 0.0


def test_a_daqp_exit_flag_other_than_optimal_is_solved_again_by_osqp(monkeypatch):
    import daqp

    world = make_world(SEMI, DISC)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    robot = np.array([66.0, 8.0, 0.0, 1.0])
    reference = planner(world, solver="osqp").plan(
        0.0, robot, straight_prediction(0.0, h, hv), None
    )
    real = daqp.solve

    def cycling(*args, **kwargs):  # DAQP's exit flag -2: cycling detected
        x, f, _, info = real(*args, **kwargs)
        return x, f, -2, info

    monkeypatch.setattr(daqp, "solve", cycling)
    act = planner(world).plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    assert act.info["qp_retries"] >= act.info["sqp_iters"] >= 1
    assert act.info["fallback"] == 0.0 and act.info["qp_failures"] == 0.0
    np.testing.assert_array_equal(act.u, reference.u)  # OSQP's answer, not DAQP's


def test_daqp_and_osqp_give_the_same_plan():
    world = make_world(SEMI, DISC)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    for robot in (np.array([68.0, 6.0, 0.3, 1.5]), np.array([66.0, 8.0, 0.0, 1.0])):
        a = planner(world).plan(0.0, robot, straight_prediction(0.0, h, hv), None)
        b = planner(world, solver="osqp").plan(0.0, robot, straight_prediction(0.0, h, hv), None)
        np.testing.assert_allclose(a.u, b.u, atol=2e-3)
        assert a.info["cost"] == pytest.approx(b.info["cost"], rel=1e-4)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_direct_qp_backends_solve_a_hand_computed_qp(solver):
    # min (x - 1)^2 + (y - 2)^2 + x y / 2  s.t.  x + y <= 1, x = y - 1 (rows), -5 <= x, y <= 5:
    # on x = y - 1 and x + y = 1 the only point is (0, 1); the unconstrained optimum
    # violates x + y <= 1, so the answer is the intersection of the two rows
    from hristudy.plugins.mpc.qp import Pattern, QPSolver

    P, A = Pattern(2, 2), Pattern(3, 2)
    p_slots = [P.add(0, 0), P.add(0, 1), P.add(1, 1)]
    a_slots = [A.add(0, 0), A.add(0, 1), A.add(1, 0), A.add(1, 1), A.add(2, 0), A.add(2, 1)]
    (Pm, Pperm), (Am, Aperm) = P.finish(), A.finish()
    qp = QPSolver(Pm, Pperm, Am, Aperm, solver=solver)
    P_vals = np.array([2.0, 0.5, 2.0])[np.argsort(p_slots)]
    A_vals = np.array([1.0, 1.0, 1.0, -1.0, 1.0, 0.0])[np.argsort(a_slots)]
    res = qp.solve(P_vals, np.array([-2.0, -4.0]), A_vals, np.array([-np.inf, -1.0, -5.0]),
                   np.array([1.0, -1.0, 5.0]))  # fmt: skip
    assert res.status == "solved"
    np.testing.assert_allclose(res.x, [0.0, 1.0], atol=1e-6)
    # infeasible rows (x + y <= 1 and x + y >= 2 via the third row on x) are reported so
    res = qp.solve(P_vals, np.array([-2.0, -4.0]), np.array([1.0, 1.0, 1.0, -1.0, 1.0, 1.0]),
                   np.array([-np.inf, -1.0, 2.0]), np.array([1.0, -1.0, 5.0]))  # fmt: skip
    assert res.status == "infeasible"


def test_failed_qp_status_ends_the_sqp(monkeypatch):
    from hristudy.plugins.mpc.qp import QPResult, QPSolver

    world = make_world(SEMI, DISC)
    mpc = planner(world)
    monkeypatch.setattr(QPSolver, "solve", lambda self, *a, **k: QPResult("failed", None))
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    act = mpc.plan(0.0, np.array([66.0, 8.0, 0.0, 1.0]), straight_prediction(0.0, h, hv), None)
    assert act.info["fallback"] == 1.0 and mpc.last_plan is None


def test_sqp_stopping_rule_is_a_parameter():
    world = make_world(SEMI, DISC)
    h, hv = np.array([70.0, 7.0]), np.array([1.5, 0.2])
    robot = np.array([66.0, 8.0, 0.0, 1.0])
    loose = planner(world, sqp_rtol=0.5, sqp_tol=1.0)
    tight = planner(world, sqp_rtol=1e-9, sqp_tol=1e-9)
    assert loose._sqp.s.rtol == 0.5 and tight._sqp.s.qp_eps == 1e-6
    a = loose.plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    b = tight.plan(0.0, robot, straight_prediction(0.0, h, hv), None)
    assert a.info["sqp_iters"] < b.info["sqp_iters"]
    assert b.info["cost"] <= a.info["cost"] + 1e-9


def test_cold_start_tries_a_pursuit_guess_and_keeps_the_best():
    world = make_world(SEMI, DISC)
    mpc = planner(world)
    h, hv = np.array([60.0, 20.0]), np.array([-1.5, 0.0])  # head-on
    prob = mpc.problem(0.0, np.array([66.0, 8.0, 0.0, 1.0]), straight_prediction(0.0, h, hv), None)
    guesses = mpc._initial_guesses(0.0, prob)
    assert len(guesses) == 2 and np.all(guesses[0] == 0.0)
    U = guesses[1]
    assert np.all(np.abs(U[:, 1]) <= np.pi / 6 + 1e-12) and np.all(U[:, 0] >= -3.0)
    costs = [mpc._sqp.solve(prob, 5, g).cost for g in guesses]
    act = mpc.solve(0.0, prob)
    assert act.info["cost"] <= min(costs) + 1e-9
    assert len(mpc._initial_guesses(0.5, prob)) == 1  # then the shifted plan only
