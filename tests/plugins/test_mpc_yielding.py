"""The yield layer of the MPC preset ``safe`` (``hristudy.plugins.mpc.yielding``).

Every expected number is worked by hand from ISO/TS 15066 eq. 1 as the module states it:
the path over ``dt`` at the current speed (eq. 5a), then braking at ``a_lb``; required
clearance ``S_h + C + Z`` with ``Z = Phi^-1(1 - risk) sigma_n``.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
import pytest

from hristudy.core.params import ParameterError
from hristudy.core.types import Estimate, Participant, Prediction, World
from hristudy.plugins.mpc import MPCPlanner
from hristudy.plugins.mpc.scene import Limits
from hristudy.plugins.mpc.yielding import (
    Hazard,
    brake_control,
    check_control,
    filter_control,
    segment_distance,
)

LIM = Limits(accel=(-2.0, 1.0), turn_rate=(-0.5, 0.5), robot_radius=0.3, human_radius=0.3)
ROBOT = np.array([0.0, 0.0, 0.0, 2.0])  # at the origin, heading +x at 2 m/s
COV = np.diag([0.25, 1.0])  # sigma 0.5 m along x (the robot-human direction below)
Z = NormalDist().inv_cdf(1 - 0.001)  # 3.0902


def test_segment_distance_by_hand():
    a, b = np.array([-1.0, 0.0]), np.array([1.0, 0.0])
    assert segment_distance(np.array([0.0, 1.0]), a, b) == pytest.approx(1.0)
    assert segment_distance(np.array([3.0, 0.0]), a, b) == pytest.approx(2.0)
    assert segment_distance(np.array([3.0, 4.0]), a, a) == pytest.approx(np.hypot(4.0, 4.0))


def _hazard(pos, vel, cov=COV, **goals) -> Hazard:
    """The estimated human at ``pos`` with contact distance 0.7 m and risk 0.001."""
    return Hazard(np.array(pos, float), np.array(vel, float), cov, 0.7, 0.001, **goals)


def test_check_control_by_hand():
    # u = (0, 0) for dt = 0.5: p1 = (1, 0), v1 = 2, braking 2^2 / (2 * 2) = 1 m in 1 s:
    # the path ends at (2, 0); a stopped human at (4, 0) is 2 m from it
    check = check_control(ROBOT, np.zeros(2), _hazard([4.0, 0.0], [0.0, 0.0]), LIM, 0.5)
    assert check.clearance == pytest.approx(2.0)
    assert check.required == pytest.approx(0.7 + Z * 0.5)  # 2.245: not kept
    assert not check.ok
    # the same human walking towards the robot at 1 m/s: S_h = 1 * (0.5 + 1) = 1.5 m more
    towards = check_control(ROBOT, np.zeros(2), _hazard([4.0, 0.0], [-1.0, 0.0]), LIM, 0.5)
    assert towards.required == pytest.approx(1.5 + 0.7 + Z * 0.5)
    # walking away earns no credit (the human may stop at any time)
    away = check_control(ROBOT, np.zeros(2), _hazard([4.0, 0.0], [1.5, 0.0]), LIM, 0.5)
    assert away.required == pytest.approx(0.7 + Z * 0.5)
    # only the uncertainty along the robot-human direction counts: beside the path at
    # (1, 2.5) the direction is (1, 2.5)/|.|, so sigma_n^2 = (0.25 + 6.25) / 7.25
    n = np.array([1.0, 2.5]) / np.hypot(1.0, 2.5)
    side = check_control(ROBOT, np.zeros(2), _hazard([1.0, 2.5], [0.0, 0.0]), LIM, 0.5)
    assert side.clearance == pytest.approx(2.5)
    assert side.required == pytest.approx(0.7 + Z * np.sqrt(n @ COV @ n))


def test_a_goal_near_the_estimate_is_a_hazard_by_hand():
    # path (0,0) -> (1,0) -> (2,0), T_s = 1 s; the human estimated at (6, 0) walks away at
    # 1 m/s with no position uncertainty: the estimate itself needs only C = 0.7 (slack 3.3)
    zero = np.zeros((2, 2))

    def check(goals, stop_lag):
        hazard = Hazard(np.array([6.0, 0.0]), np.array([1.0, 0.0]), zero, 0.7, 0.01,
                        np.array(goals), stop_lag)  # fmt: skip
        return check_control(ROBOT, np.zeros(2), hazard, LIM, 0.5)

    # goal (4, 1): 2.24 m from the estimate, within reach 1 m/s * 3 s; a human standing there
    # may walk off towards the robot: clearance sqrt(5) = 2.236 >= 1 * (0.5 + 1) + 0.7 = 2.2
    far = check([[4.0, 1.0]], stop_lag=3.0)
    assert far.clearance == pytest.approx(np.sqrt(5.0))
    assert far.required == pytest.approx(2.2)
    assert far.ok
    # goal (3.5, 0.5): 1.58 m from the path's end, so not kept
    near = check([[4.0, 1.0], [3.5, 0.5]], stop_lag=3.0)
    assert near.clearance == pytest.approx(np.hypot(1.5, 0.5))
    assert not near.ok
    # with a 1 s lag the goal (2.55 m from the estimate) is out of reach: the estimate decides
    out = check([[3.5, 0.5]], stop_lag=1.0)
    assert out.clearance == pytest.approx(4.0) and out.required == pytest.approx(0.7)


def test_filter_slows_only_as_much_as_the_separation_needs():
    u, status = filter_control(ROBOT, np.zeros(2), _hazard([4.0, 0.0], [0.0, 0.0]), LIM, 0.5)
    # clearance 4 - 1 - v1^2 / 4 = 0.7 + 0.5 Z  =>  v1 = 2 sqrt(2.3 - 0.5 Z), a = (v1 - 2) / 0.5
    v1 = 2.0 * np.sqrt(2.3 - 0.5 * Z)
    assert status == 1
    assert u[0] == pytest.approx((v1 - 2.0) / 0.5, abs=1e-6)
    assert u[1] == 0.0
    # far away: the control is kept as it is
    far = _hazard([9.0, 0.0], [0.0, 0.0])
    u, status = filter_control(ROBOT, np.array([0.5, 0.1]), far, LIM, 0.5)
    assert status == 0 and np.array_equal(u, [0.5, 0.1])


def test_filter_brakes_when_no_acceleration_keeps_the_separation():
    # human at (2.5, 0): even braking (a = -2: v1 = 1, 0.25 m more) ends 1.25 m from it
    near = _hazard([2.5, 0.0], [0.0, 0.0])
    u, status = filter_control(ROBOT, np.array([1.0, -0.2]), near, LIM, 0.5)
    assert status == 2
    np.testing.assert_array_equal(u, [-2.0, -0.2])
    # the brake never reverses: at 0.5 m/s it decelerates by v / dt = 1 m/s^2 only
    slow = np.array([0.0, 0.0, 0.0, 0.5])
    np.testing.assert_array_equal(brake_control(slow, np.array([1.0, 0.3]), LIM, 0.5), [-1.0, 0.3])


def test_hazard_reads_the_labels_and_needs_a_covariance():
    est = Estimate(1.0, np.array([1.0, 2.0, 3.0, 4.0, 0.1]), np.diag([1.0, 2, 3, 4, 5]),
                   ("x", "y", "vx", "vy", "w"))  # fmt: skip
    hazard = Hazard.from_estimate(est, 0.7, 0.001)
    np.testing.assert_array_equal(hazard.pos, [1.0, 2.0])
    np.testing.assert_array_equal(hazard.vel, [3.0, 4.0])
    np.testing.assert_array_equal(hazard.cov, np.diag([1.0, 2.0]))
    assert hazard.z == pytest.approx(Z)
    bare = Estimate(1.0, np.zeros(4), None, ("x", "vx", "y", "vy"))
    with pytest.raises(ValueError, match="covariance"):
        Hazard.from_estimate(bare, 0.7, 0.001)


# -- in the planner -------------------------------------------------------------------------


def _planner(**params) -> MPCPlanner:
    world = World("unicycle", 0.05, np.array([[0.0, 100.0], [0.0, 100.0]]), (), (), {})
    mpc = MPCPlanner(**params)
    mpc.reset(rng=np.random.default_rng(0), participant=Participant(0), world=world)
    return mpc


def _stopped_human_ahead(distance: float):
    # the prediction runs on 1.5 m ahead at 1.5 m/s (a stop the predictor has not seen);
    # the estimate (what the yield layer checks) puts the human where it stands, so the MPC
    # closes in and the layer must slow it
    h = np.array([10.0 + distance, 7.0])
    mean = np.array([h + np.array([1.5 + 0.75 * (k + 1), 0.0]) for k in range(5)])
    pred = Prediction(0.0, 0.5, mean=mean, cov=np.tile(0.1 * np.eye(2), (5, 1, 1)))
    est = Estimate(0.0, np.array([h[0], 0.0, h[1], 0.0]), 0.1 * np.eye(4), ("x", "vx", "y", "vy"))
    return np.array([10.0, 7.0, 0.0, 2.0]), pred, est


def test_presets_resolve_the_safety_layers():
    paper, safe = MPCParamsOf(), MPCParamsOf(preset="safe")
    assert (paper.resolved("safety_model"), paper.resolved("yield_model")) == ("fixed", "off")
    assert (safe.resolved("safety_model"), safe.resolved("yield_model")) == ("fixed", "ssm")
    assert MPCParamsOf(preset="safe", yield_model="off").resolved("yield_model") == "off"
    with pytest.raises(ParameterError, match="yield_risk"):
        MPCPlanner.validate_params({"yield_risk": 0.5})


def MPCParamsOf(**params):  # noqa: N802 - reads like the schema it builds
    return MPCPlanner.Params(**params)


def test_safe_preset_slows_before_a_stopped_human_and_counts_it():
    robot, pred, est = _stopped_human_ahead(2.5)
    paper = _planner().plan(0.0, robot, pred, est)
    safe = _planner(preset="safe", yield_risk=0.001).plan(0.0, robot, pred, est)
    assert "yield" not in paper.info  # the paper's planner reports what it always did
    assert paper.u[0] == pytest.approx(1.0)  # the MPC speeds up towards the prediction
    assert safe.info["yield"] == 1.0
    # radii 0, contact margin 0.1, a_lb = -3: the path to p1 = (11, 7) is fixed, so
    # 12.5 - 11 - v1^2 / 6 = 0.1 + Z sqrt(0.1)  =>  a = (v1 - 2) / 0.5 = -0.8146
    v1 = np.sqrt(6.0 * (1.5 - 0.1 - Z * np.sqrt(0.1)))
    assert safe.u[0] == pytest.approx((v1 - 2.0) / 0.5, abs=1e-6)
    assert safe.u[1] == pytest.approx(paper.u[1])
    # what it applied keeps the separation (checked independently of the filter's bisection)
    lim = _planner(preset="safe")._limits
    check = check_control(robot, safe.u, Hazard.from_estimate(est, 0.1, 0.001), lim, 0.5)
    assert safe.info["yield_brake"] == 0.0
    assert check.clearance >= check.required - 1e-6


def test_safe_preset_leaves_a_distant_human_to_the_tracking_objective():
    robot, pred, est = _stopped_human_ahead(9.0)
    paper = _planner().plan(0.0, robot, pred, est)
    safe = _planner(preset="safe").plan(0.0, robot, pred, est)
    assert safe.info["yield"] == 0.0 and safe.info["yield_brake"] == 0.0
    np.testing.assert_array_equal(safe.u, paper.u)


def test_safe_preset_without_an_estimate_brakes_and_says_so():
    robot, pred, _ = _stopped_human_ahead(9.0)
    act = _planner(preset="safe").plan(0.0, robot, pred, None)
    assert act.info["yield"] == 1.0 and act.info["yield_brake"] == 1.0
    assert act.u[0] == pytest.approx(-3.0)  # the default a_lb (REFERENCE A)
