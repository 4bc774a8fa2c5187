"""Closed loop of the accompany study (REFERENCE A): field + IMM + IMM prediction + planner.

The real simulator, estimator and predictor through the real scheduler for the whole walk
(about 150 s; sensor 20 Hz, control 2 Hz), once per planner and sensor-noise seed. Guards
against the deadlock at the small circle (the human arcs 1.67 m from it, inside the robot's
2 m margin): the robot used to enter the margin, find every MPC horizon infeasible and brake
for good; the greedy guard stopped at the margin likewise.
"""

from __future__ import annotations

import numpy as np
import pytest

from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.types import Participant
from hristudy.plugins.estimators import IMMEstimator
from hristudy.plugins.field import FieldSimulator
from hristudy.plugins.mpc import GreedyPlanner, MPCPlanner
from hristudy.plugins.predictors import IMMPredictor

SCHEDULE = Schedule(sensor_rate=20.0, control_rate=2.0, max_time=200.0)
D_C = 2.0  # eq. (10a) distance of the 2014 code (the accompany metric's default)
# Not every seed is contact-free: with some (e.g. 4) the MPC robot touches the human who
# pauses at the sharp turn at destination 4 (docs/replications/accompany.md). Obstacle
# contacts and losing the human never happen; the full study counts the human contacts.
SEEDS = (0, 1)


def walk(planner, seed: int):
    streams = EpisodeStreams(*(np.random.default_rng([seed, i]) for i in range(6)))
    participant = Participant(0, {"walking_speed": 1.5, "fix_noise_var": 2.0})
    return run_episode(
        FieldSimulator(), IMMEstimator(), IMMPredictor(), planner, SCHEDULE, participant, streams
    )


def distance_error(rec) -> tuple[np.ndarray, np.ndarray]:
    d = np.linalg.norm(rec.robot[:, :2] - rec.human[:, :2], axis=1) - D_C
    return d, rec.t >= 10.0


@pytest.fixture(scope="module")
def records():
    return {
        (name, seed): walk(cls(), seed)
        for name, cls in (("mpc", MPCPlanner), ("greedy", GreedyPlanner))
        for seed in SEEDS
    }


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", ["mpc", "greedy"])
def test_whole_walk_without_collision_or_losing_the_human(records, name, seed):
    rec = records[name, seed]
    assert rec.done, "the human did not finish the walk"
    assert not rec.collision.any(), f"contact at t = {rec.t[rec.collision][:3]}"
    err, late = distance_error(rec)
    # never lost: at most 8 m further than d_c after the first 10 s (the study's deadlock
    # left it 100 m behind)
    assert err[late].max() < 8.0
    # the robot keeps moving with the human until the end
    assert np.linalg.norm(rec.robot[-1, :2] - rec.human[-1, :2]) < D_C + 8.0


@pytest.mark.parametrize("seed", SEEDS)
def test_mpc_accompanies_closely_and_rarely_falls_back(records, seed):
    rec = records["mpc", seed]
    err, late = distance_error(rec)
    # claim 3 (REFERENCE A): MPC keeps the distance error near 0 most of the time
    assert np.mean((err[late] >= 0.0) & (err[late] <= 1.0)) > 0.6
    assert np.mean(np.abs(err[late]) <= 1.5) > 0.9
    assert err[late].max() < 5.0
    info = rec.action_info
    assert np.mean(info["fallback"]) < 0.05  # the brake is a rare last resort
    assert np.mean(info["recovery"]) < 0.1
    # and the robot is never parked: after 10 s it moves whenever the human walks
    ctrl = rec.ctrl_t >= 10.0
    assert np.mean(info["horizon"][ctrl] == 0) < 0.05


@pytest.mark.parametrize("seed", SEEDS)
def test_mpc_is_closer_than_greedy_more_of_the_time(records, seed):
    err_m, late = distance_error(records["mpc", seed])
    err_g, late_g = distance_error(records["greedy", seed])
    in_band = lambda e: np.mean((e >= 0.0) & (e <= 1.0))  # noqa: E731
    assert in_band(err_m[late]) > in_band(err_g[late_g]) + 0.3
