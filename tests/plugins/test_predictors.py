"""Tests of the shipped predictors (cv, imm, arma)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hristudy.core.params import ParameterError
from hristudy.core.registry import Registry
from hristudy.core.types import Estimate, Observation, Participant, World
from hristudy.plugins import predictors
from hristudy.plugins.estimators import (
    LABELS,
    IMM3Estimator,
    IMMEstimator,
    IMMUKFEstimator,
    process_noise,
    transition_power,
    turn_matrix,
)
from hristudy.plugins.predictors import ARMAPredictor, CVPredictor, IMMPredictor

WORLD = World(robot_type="unicycle", dt=0.05, bounds=np.array([[0.0, 100.0], [0.0, 100.0]]))


def _reset(pred):
    pred.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=WORLD)
    return pred


def _estimate(mean, cov=None, t=0.0, **modes):
    cov = np.zeros((4, 4)) if cov is None else cov
    return Estimate(t=t, mean=np.asarray(mean, float), cov=cov, labels=LABELS, **modes)


def test_cv_hand_computed_mean_and_cov():
    # x = 1 + 2 s, y = 3 - s. Noise: q_var 0.01 per period, period = step = 0.5, so per axis
    # Q = 0.01 [[0.25, 0.5], [0.5, 1]] and P_k = F P_{k-1} F^T + Q gives position variances
    # 0.0025, 0.0025 + 0.005 + 0.0025 + 0.0025 = 0.0125 and 0.0125 + 0.015 + 0.005 + 0.0025.
    pred = _reset(CVPredictor(step=0.5, horizon=3, q_sigma=0.1, period=0.5))
    cov0 = np.diag([0.1, 0.2, 0.3, 0.4])
    est = _estimate([1.0, 2.0, 3.0, -1.0], cov0, t=2.0)
    out = pred.predict(est, 2.0)
    np.testing.assert_allclose(out.mean, [[2.0, 2.5], [3.0, 2.0], [4.0, 1.5]])
    assert out.t == 2.0 and out.dt == 0.5
    assert out.mean.shape == (3, 2) and out.cov.shape == (3, 2, 2)
    # initial covariance propagated: var_x(s) = 0.1 + 0.2 s^2, var_y(s) = 0.3 + 0.4 s^2
    s = np.array([0.5, 1.0, 1.5])
    noise = np.array([0.0025, 0.0125, 0.035])
    np.testing.assert_allclose(out.cov[:, 0, 0], 0.1 + s**2 * 0.2 + noise)
    np.testing.assert_allclose(out.cov[:, 1, 1], 0.3 + s**2 * 0.4 + noise)
    np.testing.assert_allclose(out.cov[:, 0, 1], 0.0, atol=1e-15)


def test_cv_extrapolates_from_estimate_time_to_control_time():
    pred = _reset(CVPredictor(q_sigma=0.0))
    est = _estimate([0.0, 1.0, 0.0, 0.5], t=1.0)
    out = pred.predict(est, 1.2)
    s = 0.2 + 0.5 * np.arange(1, 6)
    np.testing.assert_allclose(out.mean, np.column_stack([s, 0.5 * s]))
    assert out.t == 1.2
    with pytest.raises(ValueError, match="later than the control time"):
        pred.predict(est, 0.9)


def test_cv_reads_labels_and_does_not_mutate():
    pred = _reset(CVPredictor())
    est = Estimate(
        t=0.0,
        mean=np.array([1.0, 2.0, 3.0, 4.0]),
        cov=np.eye(4),
        labels=("x", "y", "vx", "vy"),
    )
    mean0 = est.mean.copy()
    out = pred.predict(est, 0.0)
    np.testing.assert_allclose(out.mean[0], [1.0 + 3.0 * 0.5, 2.0 + 4.0 * 0.5])
    np.testing.assert_array_equal(est.mean, mean0)
    bad = Estimate(t=0.0, mean=np.zeros(2), cov=np.eye(2), labels=("x", "y"))
    with pytest.raises(ValueError, match="position-velocity"):
        pred.predict(bad, 0.0)


def _two_mode_estimate(mu, t=0.0, model=None):
    means = np.array([[0.0, 1.5, 0.0, 0.0], [0.2, 1.4, -0.1, 0.3]])
    covs = np.stack([np.diag([0.2, 0.05, 0.3, 0.04]), np.diag([0.25, 0.06, 0.2, 0.05])])
    mu = np.asarray(mu, float)
    mean = mu @ means
    d = means - mean
    cov = np.tensordot(mu, covs, 1) + (d.T * mu) @ d
    return Estimate(
        t=t,
        mean=mean,
        cov=cov,
        labels=LABELS,
        mode_probs=mu,
        mode_names=("cv", "turn"),
        mode_means=means,
        mode_covs=covs,
        model=IMMEstimator().model if model is None else model,
    )


def test_imm_equals_cv_when_cv_mode_certain():
    est = _two_mode_estimate([1.0, 0.0], t=3.0)
    imm = _reset(IMMPredictor()).predict(est, 3.1)
    cv_est = Estimate(t=3.0, mean=est.mode_means[0], cov=est.mode_covs[0], labels=LABELS)
    cv = _reset(CVPredictor()).predict(cv_est, 3.1)
    np.testing.assert_allclose(imm.mean, cv.mean, atol=1e-12)
    np.testing.assert_allclose(imm.cov, cv.cov, atol=1e-12)
    assert imm.t == cv.t == 3.1


def test_imm_is_mode_weighted_mixture():
    mu = np.array([0.3, 0.7])
    # the predictor takes turn rate and noise from the estimator's model in the estimate
    est = _two_mode_estimate(mu, model=IMMEstimator(turn_rate=0.4, q_sigma=0.01).model)
    out = _reset(IMMPredictor(step=0.5, horizon=4)).predict(est, 0.0)
    F = [
        np.array([[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.5], [0, 0, 0, 1.0]]),
        turn_matrix(0.4, 0.5),
    ]
    Q = [process_noise(0.5, 1e-4, 0.05), process_noise(0.5, 2e-4, 0.05)]
    x = [m.copy() for m in est.mode_means]
    P = [c.copy() for c in est.mode_covs]
    for k in range(4):
        for j in range(2):
            x[j] = F[j] @ x[j]
            P[j] = F[j] @ P[j] @ F[j].T + Q[j]
        pos = [xj[[0, 2]] for xj in x]
        mean = mu[0] * pos[0] + mu[1] * pos[1]  # eq. (4a), mode probabilities held fixed
        cov = sum(
            mu[j] * (P[j][np.ix_([0, 2], [0, 2])] + np.outer(pos[j] - mean, pos[j] - mean))
            for j in range(2)
        )
        np.testing.assert_allclose(out.mean[k], mean, atol=1e-12)
        np.testing.assert_allclose(out.cov[k], cov, atol=1e-12)


def test_imm_needs_modes():
    pred = _reset(IMMPredictor())
    with pytest.raises(ValueError, match="estimate:modes"):
        pred.predict(_estimate([0, 1, 0, 0]), 0.0)
    est = _two_mode_estimate([0.5, 0.5])
    odd = Estimate(**{**est.__dict__, "mode_names": ("cv", "jump")})
    with pytest.raises(ValueError, match="jump"):
        pred.predict(odd, 0.0)


def test_imm_markov_mode_probabilities():
    # mu(k + i) = mu(k) Pi^(i step / period): with step = 10 periods, Pi^10 per step
    mu = np.array([0.2, 0.8])
    est = _two_mode_estimate(mu)
    fixed = _reset(IMMPredictor(horizon=3)).predict(est, 0.0)
    markov = _reset(IMMPredictor(horizon=3, mode_probs="markov")).predict(est, 0.0)
    M = transition_power(0.01, 0.01, 0.5 / 0.05)
    w = mu.copy()
    for k in range(3):
        w = w @ M
        pos = [_reset(IMMPredictor(horizon=3)).predict(_two_mode_estimate(np.eye(2)[j]), 0.0)
               for j in range(2)]  # fmt: skip
        np.testing.assert_allclose(markov.mean[k], w[0] * pos[0].mean[k] + w[1] * pos[1].mean[k])
    assert not np.allclose(fixed.mean, markov.mean)


@pytest.mark.parametrize("cls", [IMMEstimator, IMM3Estimator, IMMUKFEstimator])
def test_imm_predictor_continues_the_estimators_model(cls):
    # a mismatch is impossible: the estimate carries the model; one step of prediction of
    # each mode equals the estimator's own (observation-free) predict of that mode
    est_ = cls()
    est_.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=WORLD)
    rng = np.random.default_rng(3)
    for k in range(60):
        a = 0.4 * k * 0.05
        e = est_.update(Observation(k * 0.05, np.array([10 + 5 * np.sin(a), 5 * np.cos(a)])
                                    + rng.normal(0, 0.3, 2)))  # fmt: skip
    assert e.model is est_.model
    assert pickle.loads(pickle.dumps(e.model)) == e.model
    with pytest.raises(AttributeError):
        e.model.period = 1.0  # immutable
    pred = _reset(IMMPredictor(step=0.05, horizon=1)).predict(e, e.t)
    # the IMM's own prediction (mixing excluded: one mode certain) for the first mode
    m0 = Estimate(**{**e.__dict__, "mode_probs": np.eye(len(e.mode_probs))[0]})
    one = _reset(IMMPredictor(step=0.05, horizon=1)).predict(m0, e.t)
    x1, P1 = e.model.propagate(0, e.mode_means[0], e.mode_covs[0], 0.05)
    np.testing.assert_allclose(one.mean[0], x1[[0, 2]])
    np.testing.assert_allclose(one.cov[0], P1[np.ix_([0, 2], [0, 2])])
    assert pred.mean.shape == (1, 2)


def _linear_estimates(duration, rate=20.0, v=(1.2, -0.5), noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(duration * rate) + 1):
        t = k / rate
        x, y = 5.0 + v[0] * t, 40.0 + v[1] * t
        mean = np.array([x, v[0], y, v[1]]) + rng.normal(0, noise, 4)
        out.append(_estimate(mean, 0.01 * np.eye(4), t=t))
    return out


def test_arma_forecasts_linear_track():
    pred = _reset(ARMAPredictor())
    ests = _linear_estimates(12.0)
    for e in ests:
        pred.observe(e)
    last = ests[-1]
    t = last.t + 0.1  # control time after the estimate
    out = pred.predict(last, t)
    assert pred.last_method == "arma"
    s = t + 0.5 * np.arange(1, 6)
    truth = np.column_stack([5.0 + 1.2 * s, 40.0 - 0.5 * s])
    assert np.max(np.hypot(*(out.mean - truth).T)) < 0.1
    assert out.mean.shape == (5, 2) and out.cov.shape == (5, 2, 2)
    var = out.cov[:, 0, 0]
    assert np.all(var >= 0.01) and np.all(np.isfinite(var))  # estimate var + forecast var
    np.testing.assert_allclose(out.cov, out.cov.transpose(0, 2, 1))
    assert out.t == t and out.dt == 0.5


def test_arma_falls_back_to_cv_until_enough_history():
    pred = _reset(ARMAPredictor(min_history=10))
    ests = _linear_estimates(3.0)  # 7 resampled points < 10
    for e in ests:
        pred.observe(e)
    out = pred.predict(ests[-1], ests[-1].t)
    ref = _reset(CVPredictor()).predict(ests[-1], ests[-1].t)
    assert pred.last_method == "cv" and pred.n_fallbacks == 1
    np.testing.assert_allclose(out.mean, ref.mean)
    np.testing.assert_allclose(out.cov, ref.cov)


def test_arma_refits_every_k_predictions(monkeypatch):
    fits = []
    original = predictors._arima

    def counting(series, p, q, params, n_ahead, **kw):
        fits.append(params is None)
        return original(series, p, q, params, n_ahead, **kw)

    monkeypatch.setattr(predictors, "_arima", counting)
    pred = _reset(ARMAPredictor(refit_every=3, ar_order=1, ma_order=1))
    ests = _linear_estimates(14.0)
    for e in ests[:200]:
        pred.observe(e)
    for e in ests[200::10][:6]:
        pred.observe(e)
        pred.predict(e, e.t)
    # two coordinates per prediction; a fit at predictions 1 and 4
    assert fits == [True, True, False, False, False, False] * 2
    clone = pickle.loads(pickle.dumps(pred))
    a, b = pred.predict(ests[-1], ests[-1].t), clone.predict(ests[-1], ests[-1].t)
    np.testing.assert_allclose(a.mean, b.mean)
    _reset(pred)
    assert pred._fitted is None and not pred._history


@pytest.mark.parametrize(
    ("cls", "bad", "key"),
    [
        (CVPredictor, {"horizon": 0}, "horizon"),
        (CVPredictor, {"step": -0.5}, "step"),
        (IMMPredictor, {"turn_rate": -4.0}, "turn_rate"),
        (IMMPredictor, {"turn_q_factor": -1}, "turn_q_factor"),
        (ARMAPredictor, {"window": 2}, "window"),
        (ARMAPredictor, {"refit_every": 0}, "refit_every"),
        (ARMAPredictor, {"ar_order": 9}, "ar_order"),
        (ARMAPredictor, {"orders": 1}, "orders"),
    ],
)
def test_invalid_parameters(cls, bad, key):
    with pytest.raises(ParameterError, match=key):
        cls.validate_params(bad)


def test_registration_and_capabilities():
    registry = Registry()
    predictors.hristudy_register_components(registry=registry)
    assert registry.names("predictor") == ["arma", "cv", "imm"]
    assert "estimate:modes" in IMMPredictor.requires
    for cls in (CVPredictor, IMMPredictor, ARMAPredictor):
        assert {"prediction:mean", "prediction:cov"} <= cls.provides
        assert "estimate:position-velocity2d" in cls.requires
        pickle.loads(pickle.dumps(cls()))


def test_cv_predictions_do_not_depend_on_earlier_leads():
    # the predictor caches the lead-time matrices: interleaved leads give exactly what a
    # fresh predictor gives for each
    est = _estimate([1.0, 1.2, 2.0, -0.4], np.diag([0.3, 0.1, 0.2, 0.05]), t=1.0)
    shared = _reset(CVPredictor())
    for lead in (0.0, 0.05, 0.0, 0.137, 0.05):
        a = shared.predict(est, 1.0 + lead)
        b = _reset(CVPredictor()).predict(est, 1.0 + lead)
        assert a.mean.tobytes() == b.mean.tobytes() and a.cov.tobytes() == b.cov.tobytes()
