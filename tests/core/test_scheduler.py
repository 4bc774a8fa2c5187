"""The episode loop: rates, dropout, latency, idle action, learning planners."""

import numpy as np
import pytest
from hristudy_toy.plugin import Follow, LearningFollow, ToyExtrapolate, ToyKalman, Walker

from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.types import Participant


def _streams(seed=0):
    return EpisodeStreams(*(np.random.default_rng([seed, i]) for i in range(6)))


def _episode(schedule, planner=None, seed=0, with_predictor=True):
    sim = Walker(length=100.0)
    return run_episode(
        sim,
        ToyKalman(),
        ToyExtrapolate() if with_predictor else None,
        planner or Follow(),
        schedule,
        Participant(0, {"speed": 1.0, "noise": 0.1}),
        _streams(seed),
    )


def test_rates_are_honoured():
    rec = _episode(Schedule(sensor_rate=10, control_rate=2, max_time=5.0))
    assert len(rec.t) == 101  # 0 .. 5 s at 0.05 s
    np.testing.assert_allclose(rec.t, np.arange(101) * 0.05)
    np.testing.assert_allclose(rec.reading_t, np.arange(50) * 0.1, atol=1e-12)
    np.testing.assert_allclose(rec.ctrl_t, np.arange(10) * 0.5, atol=1e-12)
    assert len(rec.est_t) == 50 and len(rec.pred_t) == 10


def test_dropout_delivers_missing_readings():
    rec = _episode(Schedule(sensor_rate=20, dropout=0.3, max_time=50.0))
    dropped = np.isnan(rec.reading_z[:, 0])
    assert 0.25 < dropped.mean() < 0.35
    assert len(rec.est_t) == len(rec.reading_t)  # the estimator saw every reading


def test_latency_delays_delivery():
    rec = _episode(Schedule(sensor_rate=10, latency=0.2, max_time=3.0))
    np.testing.assert_allclose(rec.reading_arrival - rec.reading_t, 0.2, atol=1e-9)
    assert rec.est_t[0] == 0.0  # estimates carry the reading's stamp
    # nothing to act on before the first delivered reading: idle action
    assert rec.ctrl_t[0] == 0.0 and np.all(rec.action[0] == 0)


def test_planner_without_predictor_gets_none():
    class Blind(Follow):
        requires = frozenset({"robot:point2d"})

        def plan(self, t, robot, prediction, estimate):
            assert prediction is None
            return super().plan(t, robot, type("P", (), {"mean": np.zeros((1, 2))})(), estimate)

    rec = _episode(Schedule(max_time=2.0), planner=Blind(), with_predictor=False)
    assert len(rec.ctrl_t) == 4


def test_episode_ends_when_done():
    sim = Walker(length=2.0)
    rec = run_episode(
        sim,
        ToyKalman(),
        ToyExtrapolate(),
        Follow(),
        Schedule(max_time=60),
        Participant(0, {"speed": 1.0}),
        _streams(),
    )
    assert rec.done and rec.duration == pytest.approx(2.0, abs=0.051)


def test_same_streams_same_episode():
    a = _episode(Schedule(dropout=0.2, max_time=3.0), seed=4)
    b = _episode(Schedule(dropout=0.2, max_time=3.0), seed=4)
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(value, b.arrays()[key], err_msg=key)


def test_learning_planner_keeps_state_across_trials(plugins):
    from hristudy.core.session import run_session
    from hristudy.core.study.resolve import resolve_study

    text = """
metrics = ["toy_gap"]
[study]
name = "learn"
seed = 1
trials = 3
[world]
name = "toy-walker"
length = 3.0
[conditions.learn]
estimator = "toy-kf"
predictor = "toy-cv"
planner = "toy-learning-follow"
[participants]
count = 1
"""
    plan = resolve_study(text, plugins=plugins)
    seen = []
    original = LearningFollow.learn

    def spy(self, outcome):
        seen.append((outcome.trial, self.learned_gain, outcome.metrics["toy_gap"]))
        original(self, outcome)

    LearningFollow.learn = spy
    try:
        result = run_session(plan.sessions[0], plugins)
    finally:
        LearningFollow.learn = original
    assert result.error is None and len(result.rows) == 3
    assert [s[0] for s in seen] == [0, 1, 2]
    assert seen[1][1] == pytest.approx(seen[0][1] * 1.2)  # state survived the reset
    assert [s[2] for s in seen] == [r["toy_gap"] for r in result.rows]


def test_metric_series_may_not_overwrite_recorded_arrays(plugins):
    from hristudy_toy.plugin import Gap

    from hristudy.core.session import run_session
    from hristudy.core.study.resolve import resolve_study

    class Clash(Gap):
        name = "toy_gap"

        def series(self, record):
            return {"human": np.zeros(len(record.t))}

    text = """
metrics = ["toy_gap"]
[study]
name = "clash"
seed = 1
[world]
name = "toy-walker"
length = 1.0
[conditions.a]
estimator = "toy-kf"
predictor = "toy-cv"
planner = "toy-follow"
[participants]
count = 1
"""
    plan = resolve_study(text, plugins=plugins)
    original = plugins.registry._items["metric"]["toy_gap"]
    plugins.registry._items["metric"]["toy_gap"] = Clash
    try:
        result = run_session(plan.sessions[0], plugins)
    finally:
        plugins.registry._items["metric"]["toy_gap"] = original
    assert result.error is not None
    assert "metric 'toy_gap' names its series 'human', which is already recorded" in result.error


def test_recorder_fills_absent_samples_with_nan():
    from hristudy.core.record import Recorder
    from hristudy.core.types import Observation, Truth, World

    rec = Recorder(steps=10, readings=10, controls=10)
    z = np.zeros(2)
    for i in range(4):
        extra = {"a": float(i)} if i != 2 else {}
        if i >= 1:
            extra["b"] = 10.0 * i
        rec.add_truth(Truth(0.1 * i, z, z, extra=extra))
        rec.add_reading(Observation(0.1 * i, None if i in (0, 3) else z + i), 0.1 * i)
    out = rec.finish(World("point2d", 0.1, np.zeros((2, 2))), Participant(0))
    np.testing.assert_array_equal(out.extra["a"], [0.0, 1.0, np.nan, 3.0])
    np.testing.assert_array_equal(out.extra["b"], [np.nan, 10.0, 20.0, 30.0])
    np.testing.assert_array_equal(out.reading_z[:, 0], [np.nan, 1.0, 2.0, np.nan])
    assert out.pred_mean is None and out.est_mode_probs is None


def test_recorder_fast_path_gives_the_general_rows():
    # keys in a steady order (the fast path), then None, a new key, a missing key and a
    # reordering: every row as the rule says (NaN where absent or None)
    from hristudy.core.record import Recorder
    from hristudy.core.types import Truth, World

    steps = [
        {"a": 0.0, "v": np.array([0.0, 1.0])},
        {"a": 1.0, "v": np.array([1.0, 2.0])},
        {"a": 2.0, "v": np.array([2.0, 3.0])},
        {"a": None, "v": np.array([3.0, 4.0])},
        {"a": 4.0, "v": np.array([4.0, 5.0]), "b": 40.0},
        {"a": 5.0, "v": np.array([5.0, 6.0]), "b": 50.0},
        {"a": 6.0, "b": 60.0},
        {"b": 70.0, "v": np.array([7.0, 8.0]), "a": 7.0},
        {"b": 80.0, "v": None, "a": 8.0},
        {"b": 90.0, "v": np.array([9.0, 10.0]), "a": 9.0},
    ]
    rec = Recorder(steps=len(steps), readings=1, controls=1)
    z = np.zeros(2)
    for i, extra in enumerate(steps):
        rec.add_truth(Truth(0.1 * i, z + i, z - i, extra=extra))
    out = rec.finish(World("point2d", 0.1, np.zeros((2, 2))), Participant(0))
    nan = np.nan
    np.testing.assert_array_equal(out.extra["a"], [0, 1, 2, nan, 4, 5, 6, 7, 8, 9])
    np.testing.assert_array_equal(out.extra["b"], [nan] * 4 + [40, 50, 60, 70, 80, 90])
    v = np.array([[i, i + 1.0] for i in range(10)])
    v[[6, 8]] = nan
    np.testing.assert_array_equal(out.extra["v"], v)
    np.testing.assert_array_equal(out.human[:, 0], np.arange(10.0))
    np.testing.assert_array_equal(out.robot[:, 1], -np.arange(10.0))


def test_passive_checks_step_out_after_their_calls():
    from hristudy.core.testing import PASSIVE_CALLS, ConformanceError, passive_checks

    sim = Walker(length=100.0)
    parts = {"estimator": ToyKalman(), "predictor": ToyExtrapolate(), "planner": Follow()}
    with passive_checks({"simulator": sim, **parts}):
        run_episode(
            sim,
            parts["estimator"],
            parts["predictor"],
            parts["planner"],
            Schedule(sensor_rate=20, control_rate=20, max_time=2 * PASSIVE_CALLS * 0.05),
            Participant(0, {"speed": 1.0, "noise": 0.1}),
            _streams(),
        )
        # every method called more than PASSIVE_CALLS times is the class's again
        for obj, method in ((sim, "step"), (sim, "truth"), (parts["planner"], "plan")):
            assert method not in vars(obj)
        assert "reset" in vars(sim)  # called once: still guarded
    assert "reset" not in vars(sim)

    # a broken output within the checked calls is still caught
    class Broken(Follow):
        calls = 0

        def plan(self, t, robot, prediction, estimate):
            Broken.calls += 1
            action = super().plan(t, robot, prediction, estimate)
            if Broken.calls == PASSIVE_CALLS:
                action.u[0] = np.nan
            return action

    planner = Broken()
    with pytest.raises(ConformanceError, match="plan"), passive_checks({"planner": planner}):
        run_episode(
            Walker(length=100.0),
            ToyKalman(),
            ToyExtrapolate(),
            planner,
            Schedule(sensor_rate=20, control_rate=20, max_time=5.0),
            Participant(0, {"speed": 1.0, "noise": 0.1}),
            _streams(),
        )
