"""Known-answer tests of the accompanying-robot metrics (plugins/accompany_metrics.py)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pytest

from hristudy.core.components import Planner
from hristudy.core.record import EpisodeRecord
from hristudy.core.registry import Registry
from hristudy.core.scheduler import EpisodeStreams, Schedule, run_episode
from hristudy.core.types import Action, Participant, World
from hristudy.plugins import accompany_metrics as am
from hristudy.plugins.field import FieldSimulator

DT = 0.1


def make_record(
    t,
    human,
    robot,
    *,
    collision=None,
    extra=None,
    est_t=None,
    est_mean=None,
    labels=("x", "vx", "y", "vy"),
    pred_t=None,
    pred_mean=None,
    pred_dt=0.5,
    robot_type="unicycle",
):
    t = np.asarray(t, float)
    est_t = np.zeros(0) if est_t is None else np.asarray(est_t, float)
    n = 0 if est_mean is None else np.asarray(est_mean).shape[1]
    est_mean = np.zeros((0, 0)) if est_mean is None else np.asarray(est_mean, float)
    return EpisodeRecord(
        t=t,
        human=np.asarray(human, float),
        robot=np.asarray(robot, float),
        collision=np.zeros(len(t), bool) if collision is None else np.asarray(collision, bool),
        extra=extra or {},
        reading_t=np.zeros(0),
        reading_z=np.zeros((0, 2)),
        reading_arrival=np.zeros(0),
        est_t=est_t,
        est_mean=est_mean,
        est_cov=np.zeros((len(est_t), n, n)),
        est_mode_probs=None,
        est_labels=labels if len(est_t) else (),
        mode_names=(),
        ctrl_t=np.zeros(0),
        action=np.zeros((0, 2)),
        action_info={},
        pred_t=np.zeros(0) if pred_t is None else np.asarray(pred_t, float),
        pred_dt=np.full(0 if pred_t is None else len(pred_t), pred_dt),
        pred_mean=None if pred_mean is None else np.asarray(pred_mean, float),
        pred_cov=None,
        goal_probs=None,
        world=World(robot_type, DT, np.array([[0.0, 100.0], [0.0, 100.0]])),
        participant=Participant(0),
        done=True,
    )


def walking(n=101):
    """Human at (t, 0) walking at 1 m/s along x; robot 2 m behind at the same speed."""
    t = np.arange(n) * DT
    human = np.column_stack([t, np.zeros(n)])
    robot = np.column_stack([t - 2.0, np.zeros(n), np.zeros(n), np.ones(n)])
    vel = np.tile([1.0, 0.0], (n, 1))
    return t, human, robot, vel


def test_duration():
    t, h, r, _ = walking()
    assert am.Duration().compute(make_record(t, h, r)) == {"duration": pytest.approx(10.0)}


def test_estimation_error_known_answer():
    t, h, r, vel = walking()
    turning = (t >= 5.0).astype(float)
    offset = np.where(turning > 0, 2.0, 1.0)
    est = np.column_stack([h[:, 0] + offset, vel[:, 0], h[:, 1], vel[:, 1] + 3.0])
    extra = {"human_velocity": vel, "turning": turning}
    rec = make_record(t, h, r, extra=extra, est_t=t, est_mean=est)
    out = am.EstimationError().compute(rec)
    n_on = turning.sum()
    n_off = len(t) - n_on
    assert out["est_pos_rmse"] == pytest.approx(math.sqrt((n_off + 4 * n_on) / len(t)))
    assert out["est_pos_mean"] == pytest.approx((n_off + 2 * n_on) / len(t))
    assert out["est_pos_max"] == pytest.approx(2.0)
    assert out["est_vel_rmse"] == pytest.approx(3.0)
    assert out["est_vel_mean"] == pytest.approx(3.0)
    assert out["est_pos_rmse_turning"] == pytest.approx(2.0)
    assert out["est_pos_rmse_straight"] == pytest.approx(1.0)
    assert out["est_vel_rmse_turning"] == pytest.approx(3.0)
    # warmup drops the straight part entirely
    late = am.EstimationError(warmup=5.0).compute(rec)
    assert late["est_pos_rmse"] == pytest.approx(2.0)
    assert math.isnan(late["est_pos_rmse_straight"])


def test_estimation_error_at_estimate_times_and_series():
    t, h, r, vel = walking()
    est_t = t[::4]  # 2.5 Hz estimates; x labels in another order
    est = np.column_stack([h[::4, 1] + 0.5, vel[::4, 0], h[::4, 0], vel[::4, 1]])
    rec = make_record(
        t, h, r, extra={"human_velocity": vel}, est_t=est_t, est_mean=est,
        labels=("y", "vx", "x", "vy"),
    )  # fmt: skip
    m = am.EstimationError()
    out = m.compute(rec)
    assert out["est_pos_rmse"] == pytest.approx(0.5)
    assert out["est_vel_rmse"] == pytest.approx(0.0)
    assert math.isnan(out["est_pos_rmse_turning"])  # no turning flag in this record
    s = m.series(rec)["est_pos_error"]
    assert s.shape == t.shape
    np.testing.assert_allclose(s[::4], 0.5)
    assert np.isnan(s[1::4]).all()


def test_estimation_error_without_estimator_is_nan():
    t, h, r, _ = walking()
    rec = make_record(t, h, r)
    out = am.EstimationError().compute(rec)
    assert set(out) == set(am.EstimationError.COLUMNS)
    assert all(math.isnan(v) for v in out.values())
    assert np.isnan(am.EstimationError().series(rec)["est_vel_error"]).all()


def _predictions(t, offsets):
    """Predictions each second, H = 3 steps of 0.5 s, perpendicular offsets per step."""
    pred_t = t[::10]
    steps = (np.arange(3) + 1) * 0.5
    mean = np.zeros((len(pred_t), 3, 2))
    mean[..., 0] = pred_t[:, None] + steps[None, :]
    mean[..., 1] = offsets(pred_t)
    return pred_t, mean


def test_prediction_error_known_answer():
    t, h, r, _ = walking()  # t in [0, 10]
    turning = ((t >= 4.0) & (t <= 4.2)).astype(float)
    # predictions at 3 s and 4 s see the turn within their 1.5 s horizon: offset twice as large
    scale = np.where(np.isin(np.arange(0, 11), [3, 4]), 2.0, 1.0)
    pred_t, mean = _predictions(t, lambda pt: scale[: len(pt), None] * np.array([0.1, 0.2, 0.3]))
    rec = make_record(t, h, r, extra={"turning": turning}, pred_t=pred_t, pred_mean=mean)
    out = am.PredictionError().compute(rec)
    # predictions at 9 s and 10 s reach past the episode end: excluded
    kept = scale[:9]
    assert out["pred_error_eq8"] == pytest.approx(0.6 * kept.mean())
    assert out["pred_error_mean"] == pytest.approx(0.2 * kept.mean())
    assert out["pred_error_step1"] == pytest.approx(0.1 * kept.mean())
    assert out["pred_error_step3"] == pytest.approx(0.3 * kept.mean())
    assert out["pred_error_final"] == pytest.approx(out["pred_error_step3"])
    assert math.isnan(out["pred_error_step4"]) and math.isnan(out["pred_error_step5"])
    assert out["pred_error_turning"] == pytest.approx(0.4)
    assert out["pred_error_straight"] == pytest.approx(0.2)
    s = am.PredictionError().series(rec)["pred_error"]
    assert s.shape == t.shape
    assert s[30] == pytest.approx(1.2) and s[0] == pytest.approx(0.6)
    assert np.isnan(s[90]) and np.isnan(s[5])


def test_prediction_error_uses_each_predictions_step_and_handles_missing():
    t, h, r, _ = walking()
    pred_t, mean = _predictions(t, lambda pt: np.zeros((len(pt), 3)))
    rec = make_record(t, h, r, pred_t=pred_t, pred_mean=mean)
    assert am.PredictionError().compute(rec)["pred_error_mean"] == pytest.approx(0.0, abs=1e-12)
    # made with a 1 s step the same predictions are 0.5, 1.0, 1.5 m behind
    rec = make_record(t, h, r, pred_t=pred_t, pred_mean=mean, pred_dt=1.0)
    out = am.PredictionError(steps=3).compute(rec)
    assert out["pred_error_step2"] == pytest.approx(1.0)
    assert "pred_error_step4" not in out
    none = am.PredictionError().compute(make_record(t, h, r))
    assert all(math.isnan(v) for v in none.values())


def test_accompany_distance_and_speed_known_answer():
    n = 11
    t = np.arange(n) * DT
    human = np.column_stack([t, np.zeros(n)])
    gap = np.array([2.5] * 4 + [3.5] * 4 + [1.5] * 2 + [2.5])  # errors 0.5, 1.5, -0.5
    robot = np.column_stack([t - gap, np.zeros(n), np.zeros(n), np.full(n, 1.2)])
    vel = np.tile([0.6, 0.8], (n, 1))  # |v_h| = 1
    rec = make_record(t, human, robot, extra={"human_velocity": vel})
    m = am.Accompany()
    out = m.compute(rec)
    assert out["dist_err_pct_band"] == pytest.approx(40.0)
    assert out["dist_err_pct_above"] == pytest.approx(40.0)
    assert out["dist_err_pct_below"] == pytest.approx(20.0)
    assert out["dist_err_min"] == pytest.approx(-0.5)
    assert out["dist_err_max"] == pytest.approx(1.5)
    assert out["dist_err_mean"] == pytest.approx((0.5 * 5 + 1.5 * 4 - 0.5 * 2) / 11)
    assert out["dist_err_abs_mean"] == pytest.approx((0.5 * 5 + 1.5 * 4 + 0.5 * 2) / 11)
    assert out["speed_diff_mean"] == pytest.approx(0.2)
    assert out["speed_diff_signed_mean"] == pytest.approx(0.2)
    assert out["speed_diff_max"] == pytest.approx(0.2)
    s = m.series(rec)
    np.testing.assert_allclose(s["distance_error"], gap - 2.0)
    np.testing.assert_allclose(s["speed_difference"], 0.2)
    # the 2015 comfort distance moves every error by -0.4
    out24 = am.Accompany(comfort_distance=2.4).compute(rec)
    assert out24["dist_err_max"] == pytest.approx(1.1)


def test_accompany_without_velocity_extra_uses_finite_differences():
    t, h, r, _ = walking()
    out = am.Accompany().compute(make_record(t, h, r))
    assert out["speed_diff_mean"] == pytest.approx(0.0, abs=1e-9)
    assert out["dist_err_pct_band"] == pytest.approx(100.0)


def test_collisions_known_answer():
    n = 8
    t = np.arange(n) * DT
    flag = np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)
    h = np.zeros((n, 2))
    r = np.zeros((n, 4))
    extra = {
        "contact_human": np.array([0, 1, 1, 0, 0, 0, 0, 0.0]),
        "contact_obstacle": np.array([0, 0, 0, 0, 1, 0, 0, 1.0]),
        "obstacle_clearance": np.array([3, 2, 1, 0, -0.1, 1, 2, 3.0]),
    }
    out = am.Collisions().compute(make_record(t, h, r, collision=flag, extra=extra))
    assert out["collision_count"] == 3
    assert out["collision_time"] == pytest.approx(3 * DT)  # the last sample lasts 0 s
    assert out["human_contact_count"] == 1
    assert out["obstacle_contact_count"] == 2
    assert out["min_obstacle_clearance"] == pytest.approx(-0.1)
    bare = am.Collisions().compute(make_record(t, h, r, collision=np.ones(n, bool)))
    assert bare["collision_count"] == 1 and math.isnan(bare["human_contact_count"])


def test_proxemics_known_answer():
    d = np.array([0.3, 0.3, 1.0, 1.0, 1.0, 2.0, 5.0, 5.0, 5.0])
    n = len(d)
    t = np.arange(n) * DT
    h = np.zeros((n, 2))
    r = np.column_stack([d, np.zeros(n), np.zeros(n), np.zeros(n)])
    m = am.Proxemics()
    out = m.compute(make_record(t, h, r))
    assert out["min_distance"] == pytest.approx(0.3)
    assert out["time_intimate"] == pytest.approx(0.2)
    assert out["time_personal"] == pytest.approx(0.3)
    assert out["time_social"] == pytest.approx(0.1)
    assert out["pct_intimate"] == pytest.approx(25.0)
    np.testing.assert_allclose(m.series(make_record(t, h, r))["human_robot_distance"], d)


def test_path_length_and_jerk_known_answer():
    t = np.arange(0, 4.0001, DT)
    n = len(t)
    c = 0.3
    v = c * t**2  # straight along x: jerk 2c, acceleration 2ct
    robot = np.column_stack([np.zeros(n), np.zeros(n), np.zeros(n), v])
    human = np.column_stack([np.r_[0.0, np.full(n - 1, 3.0)], np.r_[0.0, np.full(n - 1, 4.0)]])
    rec = make_record(t, human, robot)
    out = am.RobotJerk().compute(rec)
    assert out["robot_jerk_rms"] == pytest.approx(2 * c)
    t_mid = 0.5 * (t[1:] + t[:-1])
    assert out["robot_accel_rms"] == pytest.approx(math.sqrt(np.mean((2 * c * t_mid) ** 2)))
    tri = np.array([[0, 0, 0, 0], [3, 0, 0, 0], [3, 4, 0, 0]], float)
    lengths = am.PathLength().compute(make_record(t[:3], human[:3], tri))
    assert lengths == {"robot_path_length": 7.0, "human_path_length": 5.0}


class _Cruise(Planner):
    name: ClassVar[str] = "test-cruise"

    def reset(self, *, rng, participant, world):
        pass

    def plan(self, t, robot, prediction, estimate):
        return Action(np.array([0.5, 0.1]))


def test_all_metrics_on_a_scheduler_episode():
    sim = FieldSimulator(dt=0.1)
    streams = EpisodeStreams(*(np.random.default_rng(i) for i in range(6)))
    rec = run_episode(
        sim, None, None, _Cruise(), Schedule(sensor_rate=10, max_time=30.0), Participant(0),
        streams,
    )  # fmt: skip
    registry = Registry()
    am.hristudy_register_components(registry)
    for cls in am.METRICS:
        metric = registry.get("metric", cls.name)()
        cols = metric.compute(rec)
        assert cols and all(isinstance(v, float) for v in cols.values()), cls.name
        for name, series in metric.series(rec).items():
            assert series.shape == rec.t.shape, (cls.name, name)
    assert math.isnan(am.EstimationError().compute(rec)["est_pos_rmse"])
    assert am.Duration().compute(rec)["duration"] == pytest.approx(30.0)
    assert am.Collisions().compute(rec)["min_obstacle_clearance"] > 0


def test_mode_probability_on_turning_and_straight_samples():
    import dataclasses

    t, h, r, _ = walking()
    turning = (t >= 5.0).astype(float)  # the second half of the walk is "turning"
    est_t = t[::2]
    rec = make_record(
        t, h, r, extra={"turning": turning}, est_t=est_t, est_mean=np.zeros((len(est_t), 4))
    )
    probs = np.where(est_t[:, None] >= 5.0, [0.2, 0.8], [0.7, 0.3])
    rec = dataclasses.replace(rec, est_mode_probs=probs, mode_names=("cv", "turn"))
    out = am.ModeProbability().compute(rec)
    assert out["mode_prob_turning"] == pytest.approx(0.8)
    assert out["mode_prob_straight"] == pytest.approx(0.3)
    assert out["mode_prob_difference"] == pytest.approx(0.5)
    assert am.ModeProbability(mode="cv").compute(rec)["mode_prob_turning"] == pytest.approx(0.2)
    without = am.ModeProbability().compute(make_record(t, h, r, extra={"turning": turning}))
    assert all(math.isnan(v) for v in without.values())
