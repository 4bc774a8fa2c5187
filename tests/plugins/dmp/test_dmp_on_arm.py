"""The DMP planners on the real ``arm`` world: kinematics from World.info, rows, exports."""

import fnmatch

import numpy as np
import pytest

pytest.importorskip("dartpy")

from hristudy.core.types import Participant, TrialOutcome
from hristudy.plugins.arm.kinematics import fk
from hristudy.plugins.arm.simulator import ArmSimulator
from hristudy.plugins.dmp.planner import DHJacobian, DMPAdaptivePlanner, _ee_start


def _world(**params):
    sim = ArmSimulator(robot_goal=-2, **params)
    world = sim.reset(
        rng=np.random.default_rng(0),
        sensor_rng=np.random.default_rng(1),
        participant=Participant(0),
    )
    return sim, world


def test_jacobian_from_dh_matches_finite_differences_of_fk():
    _, world = _world()
    info = world.info
    J = DHJacobian(info["dh"], info["base"], info["flange"])
    q = np.array(info["start_q"]) + np.random.default_rng(3).normal(0, 0.3, 7)
    num = np.empty((3, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = 1e-6
        hi = fk(info["dh"], q + dq, info["base"], info["flange"])[:3, 3]
        lo = fk(info["dh"], q - dq, info["base"], info["flange"])[:3, 3]
        num[:, i] = (hi - lo) / 2e-6
    assert np.allclose(J(q), num, atol=1e-8)
    # REFERENCE B: the start pose puts the flange at (1.3578, -0.2227, 0.5928) m
    assert np.allclose(_ee_start(info), [1.3578, -0.2227, 0.5928], atol=1e-4)


def test_a_trial_on_the_arm_reaches_the_planners_goal_and_reports_its_row():
    sim, world = _world()
    planner = DMPAdaptivePlanner(habituation_trials=0, n_updates=1)
    planner.reset(rng=np.random.default_rng(5), participant=Participant(0), world=world)
    goal = planner.trial.goal
    for _ in range(500):
        tr = sim.truth()
        if tr.extra["robot_at_goal"]:
            break
        sim.step(planner.plan(tr.t, tr.robot, None, None))
    assert np.linalg.norm(tr.robot[14:17] - world.goals[goal]) <= 0.02
    metrics = {"prediction_time": 1.2, "wrong_prediction": 0.0, "human_motion_time": 0.8}
    row = planner.learn(TrialOutcome(0, metrics))
    declared = planner.reports(planner.params)
    assert all(any(fnmatch.fnmatchcase(k, d) for d in declared) for k in row)
    assert row["V_pred"] == pytest.approx(8 * 1.2) and row["robot_goal"] == goal
    assert row["pibbo_update"] == 0.0 and row["pibbo_rollout"] == 0.0
    exported = planner.export()
    assert exported["weights"].shape == (3, 3, 5)
    assert np.allclose(exported["start"], _ee_start(world.info))
    assert exported["goal_plane"].shape == (3, 2) and float(exported["mounting_deg"]) == 180.0
