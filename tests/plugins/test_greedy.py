"""Tests of the ``greedy`` reactive baseline (paper Sec. IV-B.3)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hristudy.core.params import ParameterError
from hristudy.core.types import Ball, Participant, Prediction, World
from hristudy.plugins.mpc import GreedyPlanner


def make(*obstacles, **params) -> GreedyPlanner:
    world = World("unicycle", 0.05, np.array([[0.0, 100.0], [0.0, 100.0]]), (), obstacles)
    g = GreedyPlanner(**params)
    g.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    return g


def walking(pos, vel, dt=0.5, horizon=5) -> Prediction:
    pos, vel = np.asarray(pos, float), np.asarray(vel, float)
    return Prediction(0.0, dt, mean=np.array([pos + vel * dt * (k + 1) for k in range(horizon)]))


def test_speeds_up_to_match_a_human_walking_away_ahead():
    u = make().plan(0.0, np.array([0.0, 0.0, 0.0, 1.0]), walking([6.0, 0.0], [1.5, 0.0]), None).u
    assert u[0] == pytest.approx(1.0)  # (1.5 - 1.0) / 0.5 = 1.0 = a_max
    assert u[1] == pytest.approx(0.0)


def test_matches_the_human_speed_at_the_comfort_distance():
    u = make().plan(0.0, np.array([0.0, 0.0, 0.0, 1.5]), walking([3.15, 0.0], [1.5, 0.0]), None).u
    assert u == pytest.approx([0.0, 0.0], abs=1e-9)  # one step on: 0.75 ahead, d = d_c = 2.4


def test_turns_towards_the_human_at_the_bounded_rate():
    g = make()
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 1.0]), walking([0.0, 8.0], [0.0, 1.0]), None).u
    assert u[1] == pytest.approx(np.pi / 6)
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 1.0]), walking([0.0, -8.0], [0.0, -1.0]), None).u
    assert u[1] == pytest.approx(-np.pi / 6)


def test_stops_inside_the_safety_distance_and_never_reverses():
    g = make()
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 1.0]), walking([1.5, 0.0], [0.0, 0.0]), None).u
    assert u[0] == pytest.approx(-2.0)  # brake to v = 0 in one step (a >= -3 allows it)
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 0.0]), walking([1.0, 0.0], [0.0, 0.0]), None).u
    assert u[0] == pytest.approx(0.0)


def test_slows_down_between_safety_and_comfort_distance():
    g = make()
    # a standing human: desired speed 0 (v_h = 0), so the robot brakes as hard as allowed
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 1.5]), walking([2.95, 0.0], [0.0, 0.0]), None).u
    assert u[0] == pytest.approx(-3.0)
    # walking human one step ahead at 2.95, robot at 0.75: d = 2.2 in (d_s, d_c)
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 1.5]), walking([2.2, 0.0], [1.5, 0.0]), None).u
    v_des = 1.5 * (2.2 - 2.0) / (2.4 - 2.0)
    assert u[0] == pytest.approx((v_des - 1.5) / 0.5)


def test_obstacle_guard_turns_away_from_a_disc_ahead():
    g = make(Ball(np.array([4.0, 0.3]), 1.0))
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 2.0]), walking([12.0, 0.0], [1.5, 0.0]), None)
    assert u.info["guard"] == 1.0 and u.u[1] < 0  # disc slightly left: turn right
    free = make(Ball(np.array([4.0, 0.3]), 1.0), avoid_obstacles=False)
    assert free.plan(0.0, np.array([0.0, 0.0, 0.0, 2.0]), walking([12.0, 0.0], [1.5, 0]), None).u[
        1
    ] == pytest.approx(0.0, abs=1e-9)


def test_world_limits_are_used():
    world = World(
        "unicycle",
        0.05,
        np.zeros((2, 2)),
        info={"accel_bounds": (-1, 0.5), "turn_rate_bounds": (-0.2, 0.2)},
    )
    g = GreedyPlanner()
    g.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    u = g.plan(0.0, np.array([0.0, 0.0, 0.0, 1.0]), walking([0.0, 8.0], [1.5, 0.0]), None).u
    assert u[0] == pytest.approx(0.5) and u[1] == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("params", "name"),
    [({"dt": 0}, "dt"), ({"turn_rate_max": 0}, "turn_rate_max"), ({"catchup": 1}, "catchup")],
)
def test_invalid_parameters_are_rejected_by_name(params, name):
    with pytest.raises(ParameterError, match=name):
        GreedyPlanner.validate_params(params)


def test_picklable():
    g = make(Ball(np.array([4.0, 0.3]), 1.0))
    clone = pickle.loads(pickle.dumps(g))
    args = (0.0, np.array([0.0, 0.0, 0.0, 2.0]), walking([12.0, 0.0], [1.5, 0.0]), None)
    np.testing.assert_array_equal(g.plan(*args).u, clone.plan(*args).u)


def test_slides_along_an_obstacle_between_it_and_the_human():
    """Human behind a disc: the guard takes the nearest admissible (tangential) turn."""
    from hristudy.plugins.mpc.scene import rollout

    disc = Ball(np.array([10.0, 0.0]), 1.5)
    g = make(disc)
    robot = np.array([4.0, 0.3, 0.0, 1.5])
    human = np.array([18.0, 0.0])
    for _ in range(40):  # the prediction says "walking at 1 m/s" (greedy matches speeds)
        u = g.plan(0.0, robot, walking(human, [0.0, 1.0]), None).u
        nxt = rollout(robot, u[None], 0.5)[1]
        for lam in np.linspace(0.0, 1.0, 11):
            p = (1 - lam) * robot[:2] + lam * nxt[:2]
            assert np.linalg.norm(p - disc.center) - disc.radius >= 2.0 - 1e-6
        robot = nxt
    assert np.linalg.norm(robot[:2] - human) < 3.0  # round the disc and at the human


def test_a_stop_inside_the_margin_is_not_permanent():
    """Stopped at 1.85 m from the circle (margin 2) facing it: turn away, then go round."""
    from hristudy.plugins.mpc.scene import rollout

    disc = Ball(np.array([73.3, 13.3]), 3.33)
    g = make(disc)
    robot = np.array([70.6, 8.85, np.arctan2(4.45, 2.7), 0.0])  # facing the centre
    human = np.array([78.0, 14.0])
    start = np.linalg.norm(robot[:2] - disc.center) - disc.radius
    for _ in range(30):
        u = g.plan(0.0, robot, walking(human, [0.0, 1.0]), None).u
        robot = rollout(robot, u[None], 0.5)[1]
        assert np.linalg.norm(robot[:2] - disc.center) - disc.radius >= start - 1e-6
    assert np.linalg.norm(robot[:2] - human) < 4.0
