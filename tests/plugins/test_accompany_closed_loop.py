"""Closed loop of the accompany study (REFERENCE A): field + estimator + predictor + planner.

The real simulator, estimator and predictor through the real scheduler for the whole walk
(about 150 s; sensor 20 Hz, control 2 Hz). Two systems:

- the paper's: IMM + IMM prediction + the replication's MPC (``mpc``, preset ``paper``);
- ours: IMM-UKF + IMM prediction + the MPC with the yield layer (``mpc``, preset ``safe``).

Seeds are fixed, not chosen: ``SEEDS`` = sensor-noise seeds 0..19 (``EpisodeStreams`` from
``np.random.default_rng([seed, i])``); CI runs the first two (``FAST_SEEDS``), the whole set
runs with ``HRISTUDY_SLOW=1``. These are the seeds the preset's ``yield_risk`` was chosen on
(its evaluation is studies/accompany_safety.toml, other walks). Ours must have zero human
contacts on every seed and keep the distance error in the paper's [0, 1] m band more than half
of the time (the issue's "most of the time"); the paper system's contact rate is computed and
reported (``record_property`` and the test output), not asserted: it touches the human at the
sharp turn at destination 4 on about 40 % of the seeds (docs/replications/accompany.md).
Obstacle contacts, losing the human and parking the robot are asserted against for both. (The
deadlock guarded against here: at the small circle the human arcs 1.67 m from it, inside the
robot's 2 m margin; the robot used to enter the margin, find every MPC horizon infeasible and
brake for good.)
"""

from __future__ import annotations

import numpy as np
import pytest

from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.types import Participant
from hristudy.plugins.estimators import IMMEstimator, IMMUKFEstimator
from hristudy.plugins.field import FieldSimulator
from hristudy.plugins.mpc import GreedyPlanner, MPCPlanner
from hristudy.plugins.predictors import IMMPredictor

SCHEDULE = Schedule(sensor_rate=20.0, control_rate=2.0, max_time=200.0)
D_C = 2.0  # eq. (10a) distance of the 2014 code (the accompany metric's default)
SEEDS = tuple(range(20))
FAST_SEEDS = SEEDS[:2]
SYSTEMS = {
    "paper": (IMMEstimator, lambda: MPCPlanner(preset="paper")),
    "safe": (IMMUKFEstimator, lambda: MPCPlanner(preset="safe")),
    "greedy": (IMMEstimator, GreedyPlanner),
}


def walk(system: str, seed: int):
    estimator, planner = SYSTEMS[system]
    streams = EpisodeStreams(*(np.random.default_rng([seed, i]) for i in range(6)))
    participant = Participant(0, {"walking_speed": 1.5, "fix_noise_var": 2.0})
    return run_episode(
        FieldSimulator(), estimator(), IMMPredictor(), planner(), SCHEDULE, participant, streams
    )


def distance_error(rec) -> tuple[np.ndarray, np.ndarray]:
    d = np.linalg.norm(rec.robot[:, :2] - rec.human[:, :2], axis=1) - D_C
    return d, rec.t >= 10.0


def contacts(rec, kind: str = "human") -> int:
    """Contact onsets with the human (or ``"obstacle"``) from the field's truth extras."""
    c = (np.asarray(rec.extra[f"contact_{kind}"]) > 0).astype(int)
    return int(np.sum(np.diff(np.r_[0, c]) == 1))


_CACHE: dict = {}


def record(system: str, seed: int):
    if (system, seed) not in _CACHE:
        _CACHE[system, seed] = walk(system, seed)
    return _CACHE[system, seed]


def _check_walk(rec):
    assert rec.done, "the human did not finish the walk"
    err, late = distance_error(rec)
    # never lost: at most 8 m further than d_c after the first 10 s
    assert err[late].max() < 8.0
    assert np.linalg.norm(rec.robot[-1, :2] - rec.human[-1, :2]) < D_C + 8.0


def _obstacle_contact(rec) -> bool:
    return contacts(rec, "obstacle") > 0


def in_band(rec) -> float:
    """Fraction of the time after 10 s with the distance error in [0, 1] m (claim 3)."""
    err, late = distance_error(rec)
    return float(np.mean((err[late] >= 0.0) & (err[late] <= 1.0)))


def _contact_rates(seeds, record_property, capsys):
    rates, bands = {}, {}
    for system in ("paper", "safe"):
        recs = [record(system, s) for s in seeds]
        for rec in recs:
            _check_walk(rec)
            assert not _obstacle_contact(rec)
        n = [contacts(r) for r in recs]
        rates[system] = (sum(k > 0 for k in n) / len(n), n)
        bands[system] = float(np.mean([in_band(r) for r in recs]))
        record_property(f"{system}_walks_with_contact", rates[system][0])
        record_property(f"{system}_time_in_band", bands[system])
    yields = [int(np.sum(record("safe", s).action_info["yield"])) for s in seeds]
    with capsys.disabled():
        print(
            f"\n[accompany closed loop, seeds {seeds[0]}..{seeds[-1]}] walks with a human "
            f"contact: paper {rates['paper'][0]:.0%} {rates['paper'][1]}, "
            f"safe {rates['safe'][0]:.0%} {rates['safe'][1]}; time in band: paper "
            f"{bands['paper']:.1%}, safe {bands['safe']:.1%}; safe yield steps {yields}"
        )
    return rates, bands


def test_safe_system_never_touches_the_human_fast(record_property, capsys):
    rates, bands = _contact_rates(FAST_SEEDS, record_property, capsys)
    assert rates["safe"][0] == 0.0
    assert bands["safe"] > 0.5


@pytest.mark.slow
def test_safe_system_never_touches_the_human_over_twenty_seeds(record_property, capsys):
    rates, bands = _contact_rates(SEEDS, record_property, capsys)
    assert rates["safe"][0] == 0.0
    assert bands["safe"] > 0.5


@pytest.mark.parametrize("seed", FAST_SEEDS)
@pytest.mark.parametrize("system", ["paper", "safe"])
def test_mpc_accompanies_closely_and_rarely_falls_back(system, seed):
    rec = record(system, seed)
    err, late = distance_error(rec)
    # claim 3 (REFERENCE A): the paper's MPC keeps the distance error near 0 most of the
    # time; the safe one gives some of that up where its yield layer slows it down
    assert in_band(rec) > (0.6 if system == "paper" else 0.5)
    assert err[late].max() < 5.0
    info = rec.action_info
    assert np.mean(info["fallback"]) < 0.05  # the brake is a rare last resort
    assert np.mean(info["recovery"]) < 0.1
    if system == "safe":  # the yield layer's brake (no safe acceleration) stays rare
        assert np.mean(info["yield_brake"]) < 0.1
    assert np.sum(info["qp_failures"]) <= np.sum(info["fallback"]) + np.sum(info["horizon"] < 5)
    ctrl = rec.ctrl_t >= 10.0
    assert np.mean(info["horizon"][ctrl] == 0) < 0.05  # never parked


@pytest.mark.parametrize("seed", FAST_SEEDS)
def test_greedy_walks_without_obstacle_contact(seed):
    rec = record("greedy", seed)
    _check_walk(rec)
    assert not _obstacle_contact(rec)


@pytest.mark.parametrize("seed", FAST_SEEDS)
def test_paper_mpc_is_closer_than_greedy_more_of_the_time(seed):
    err_m, late = distance_error(record("paper", seed))
    err_g, late_g = distance_error(record("greedy", seed))
    in_band = lambda e: np.mean((e >= 0.0) & (e <= 1.0))  # noqa: E731
    assert in_band(err_m[late]) > in_band(err_g[late_g]) + 0.3
