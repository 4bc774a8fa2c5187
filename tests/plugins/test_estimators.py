"""Tests of the shipped estimators (kf-cv, imm) against filterpy and the paper's claims."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from filterpy.kalman import IMMEstimator as FilterpyIMM
from filterpy.kalman import KalmanFilter

from hristudy.core.params import ParameterError
from hristudy.core.registry import Registry
from hristudy.core.types import Observation, Participant, World
from hristudy.plugins import estimators
from hristudy.plugins.estimators import (
    IMM3Estimator,
    IMMEstimator,
    IMMUKFEstimator,
    KalmanCV,
    cv_matrix,
    process_noise,
    transition_power,
    turn_matrix,
)

T = 0.05
TOL = 1e-9
WORLD = World(robot_type="unicycle", dt=T, bounds=np.array([[0.0, 100.0], [0.0, 50.0]]))


def _reset(est):
    est.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=WORLD)
    return est


def _noisy_track(n: int = 300, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Stamps k*T and noisy fixes of a walk that curves (speed 1.5 m/s, sd 0.5 m)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    heading = 0.3 * np.sin(0.2 * t)
    vel = 1.5 * np.column_stack([np.cos(heading), np.sin(heading)])
    pos = np.array([10.0, 3.3]) + np.cumsum(vel * T, axis=0)
    return t, pos + rng.normal(0.0, 0.5, pos.shape)


def _filterpy_kf(F, Q, z0, p0=5.0, r=0.25):
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F, kf.Q = F, Q
    kf.H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    kf.R = r * np.eye(2)
    kf.x = np.array([[z0[0]], [0.0], [z0[1]], [0.0]])
    kf.P = p0 * np.eye(4)
    return kf


def _filterpy_imm(z0):
    cv = _filterpy_kf(cv_matrix(T), process_noise(T, 2.5e-5, T), z0)
    turn = _filterpy_kf(turn_matrix(0.1, T), process_noise(T, 5e-5, T), z0)
    return FilterpyIMM([cv, turn], [0.5, 0.5], np.array([[0.99, 0.01], [0.01, 0.99]]))


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL)


def test_reference_process_noise():
    # REFERENCE A: Bw = [[T,0],[1,0],[0,T],[0,1]], Qw = 2.5e-5 I (cv) and 5e-5 I (turn)
    bw = np.array([[T, 0], [1, 0], [0, T], [0, 1]])
    _close(process_noise(T, 2.5e-5, T), bw @ (2.5e-5 * np.eye(2)) @ bw.T)
    model = IMMEstimator().model
    _, Q = model.linear_matrices(T)
    M = model.mode_transition(T)
    _close(Q[0], bw @ (2.5e-5 * np.eye(2)) @ bw.T)
    _close(Q[1], bw @ (5e-5 * np.eye(2)) @ bw.T)
    _close(M, [[0.99, 0.01], [0.01, 0.99]])


def test_kf_matches_filterpy():
    t, z = _noisy_track()
    ours = _reset(KalmanCV())
    ref = _filterpy_kf(cv_matrix(T), process_noise(T, 2.5e-5, T), z[0])
    first = ours.update(Observation(t[0], z[0]))
    _close(first.mean, ref.x[:, 0])
    for k in range(1, len(t)):
        est = ours.update(Observation(t[k], z[k]))
        ref.predict()
        ref.update(z[k])
        _close(est.mean, ref.x[:, 0])
        _close(est.cov, ref.P)
    assert est.labels == ("x", "vx", "y", "vy")
    assert est.t == t[-1]


def test_imm_matches_filterpy():
    t, z = _noisy_track()
    ours = _reset(IMMEstimator())
    ref = _filterpy_imm(z[0])
    ours.update(Observation(t[0], z[0]))
    for k in range(1, len(t)):
        est = ours.update(Observation(t[k], z[k]))
        ref.predict()
        ref.update(z[k])
        _close(est.mean, ref.x[:, 0])
        _close(est.cov, ref.P)
        _close(est.mode_probs, ref.mu)
        for j, f in enumerate(ref.filters):
            _close(est.mode_means[j], f.x[:, 0])
            _close(est.mode_covs[j], f.P)
    assert est.mode_names == ("cv", "turn")
    assert abs(est.mode_probs.sum() - 1.0) < 1e-12


def test_dropout_is_predict_only():
    t, z = _noisy_track(200)
    dropped = set(range(20, 60, 3)) | set(range(100, 110))
    kf, imm = _reset(KalmanCV()), _reset(IMMEstimator())
    ref_kf = _filterpy_kf(cv_matrix(T), process_noise(T, 2.5e-5, T), z[0])
    ref_imm = _filterpy_imm(z[0])
    kf.update(Observation(t[0], z[0]))
    imm.update(Observation(t[0], z[0]))
    for k in range(1, len(t)):
        obs = Observation(t[k], None if k in dropped else z[k])
        e_kf, e_imm = kf.update(obs), imm.update(obs)
        ref_kf.predict()
        ref_imm.predict()
        if obs.z is None:
            # predict only: the mode probabilities become the predicted ones, mu @ Pi
            ref_imm.mu = ref_imm.cbar.copy()
            ref_imm._compute_mixing_probabilities()
            ref_imm._compute_state_estimate()
        else:
            ref_kf.update(obs.z)
            ref_imm.update(obs.z)
        _close(e_kf.mean, ref_kf.x[:, 0])
        _close(e_kf.cov, ref_kf.P)
        _close(e_imm.mean, ref_imm.x[:, 0])
        _close(e_imm.cov, ref_imm.P)
        _close(e_imm.mode_probs, ref_imm.mu)
        assert e_imm.t == t[k]


def test_dropout_grows_uncertainty():
    kf = _reset(KalmanCV())
    kf.update(Observation(0.0, np.array([1.0, 2.0])))
    before = kf.update(Observation(T, np.array([1.1, 2.0])))
    after = kf.update(Observation(2 * T, None))
    assert np.all(np.diag(after.cov) >= np.diag(before.cov))
    _close(after.mean, cv_matrix(T) @ before.mean)


@pytest.mark.parametrize("cls", [KalmanCV, IMMEstimator])
def test_before_first_measurement_and_initialisation(cls):
    est = _reset(cls())
    prior = est.update(Observation(0.0, None))
    _close(prior.mean, [50.0, 0.0, 25.0, 0.0])
    assert prior.cov[0, 0] > 100.0 and prior.cov[1, 1] == 5.0
    first = est.update(Observation(0.05, np.array([3.0, 4.0])))
    _close(first.mean, [3.0, 0.0, 4.0, 0.0])
    _close(first.cov, 5.0 * np.eye(4))
    assert first.t == 0.05


def test_irregular_stamps_use_elapsed_time():
    kf = _reset(KalmanCV())
    kf.update(Observation(0.0, np.array([0.0, 0.0])))
    e = kf.update(Observation(0.13, None))
    F, Q = cv_matrix(0.13), process_noise(0.13, 2.5e-5, T)
    _close(e.cov, F @ (5.0 * np.eye(4)) @ F.T + Q)
    imm = _reset(IMMEstimator())
    imm.update(Observation(0.0, np.array([0.0, 0.0])))
    e = imm.update(Observation(2 * T, None))  # two periods: Pi @ Pi
    pi = transition_power(0.01, 0.01, 1.0)
    _close(e.mode_probs, np.array([0.5, 0.5]) @ pi @ pi)
    # a stamp equal to the previous one updates without predicting
    e2 = imm.update(Observation(2 * T, np.array([0.1, 0.0])))
    assert e2.t == 2 * T
    assert e2.cov[0, 0] < e.cov[0, 0]


def test_transition_power_and_turn_limit():
    pi = np.array([[0.9, 0.1], [0.3, 0.7]])
    _close(transition_power(0.1, 0.3, 3.0), pi @ pi @ pi)
    half = transition_power(0.1, 0.3, 0.5)
    _close(half @ half, pi)
    _close(turn_matrix(0.0, 0.5), cv_matrix(0.5))
    _close(turn_matrix(1e-12, 0.5), cv_matrix(0.5))
    # a quarter turn rotates the velocity counter-clockwise
    _close(turn_matrix(np.pi / 2, 1.0) @ [0, 1, 0, 0], [2 / np.pi, 0, 2 / np.pi, 1])


def test_out_of_order_observation_raises():
    kf = _reset(KalmanCV())
    kf.update(Observation(1.0, np.array([0.0, 0.0])))
    with pytest.raises(ValueError, match="earlier"):
        kf.update(Observation(0.5, np.array([0.0, 0.0])))


def _turning_track(v=1.5, w=0.1, straight=20.0):
    """Straight, a counter-clockwise half circle at turn rate w, straight; 20 Hz stamps."""
    n1, n2 = int(straight / T), int(np.pi / w / T)
    p, th, out = np.zeros(2), 0.0, []
    for k in range(2 * n1 + n2):
        turning = n1 <= k < n1 + n2
        out.append((k * T, p.copy(), turning))
        if turning:
            th2 = th + w * T
            p = p + v / w * np.array([np.sin(th2) - np.sin(th), np.cos(th) - np.cos(th2)])
            th = th2
        else:
            p = p + v * T * np.array([np.cos(th), np.sin(th)])
    return out


def test_imm_beats_kf_in_turn():
    track = _turning_track()
    noise = np.random.default_rng(3).normal(0.0, 0.5, (len(track), 2))
    rmse, turn_prob = {}, {}
    for cls in (KalmanCV, IMMEstimator):
        est = _reset(cls())
        errs, probs = {True: [], False: []}, {True: [], False: []}
        for (t, p, turning), n in zip(track, noise, strict=True):
            e = est.update(Observation(t, p + n))
            errs[turning].append(np.hypot(e.mean[0] - p[0], e.mean[2] - p[1]))
            if e.mode_probs is not None:
                probs[turning].append(e.mode_probs[1])
        rmse[cls.name] = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errs.items()}
        turn_prob[cls.name] = probs
    assert rmse["imm"][True] < 0.5 * rmse["kf-cv"][True]
    probs = turn_prob["imm"]
    assert np.mean(probs[True][100:]) > np.mean(probs[False][400:])


@pytest.mark.parametrize(
    ("cls", "bad", "key"),
    [
        (KalmanCV, {"q_sigma": -1.0}, "q_sigma"),
        (KalmanCV, {"meas_var": 0.0}, "meas_var"),
        (KalmanCV, {"period": 0}, "period"),
        (KalmanCV, {"turn_rate": 0.1}, "turn_rate"),  # unknown key for the KF
        (IMMEstimator, {"p_cv_to_turn": 0.7}, "p_cv_to_turn"),
        (IMMEstimator, {"mu0_turn": 1.5}, "mu0_turn"),
        (IMMEstimator, {"turn_rate": 10.0}, "turn_rate"),
        (IMMEstimator, {"p0": -5}, "p0"),
    ],
)
def test_invalid_parameters(cls, bad, key):
    with pytest.raises(ParameterError, match=key):
        cls.validate_params(bad)


@pytest.mark.parametrize("cls", [KalmanCV, IMMEstimator])
def test_contract_fresh_outputs_no_mutation_pickle(cls):
    t, z = _noisy_track(40)
    est = _reset(cls(q_sigma=0.01))
    z_copy = z.copy()
    outs = [est.update(Observation(tk, zk)) for tk, zk in zip(t[:20], z[:20], strict=True)]
    _close(z, z_copy)
    clone = pickle.loads(pickle.dumps(est))
    a = [est.update(Observation(tk, zk)) for tk, zk in zip(t[20:], z[20:], strict=True)]
    b = [clone.update(Observation(tk, zk)) for tk, zk in zip(t[20:], z[20:], strict=True)]
    for ea, eb in zip(a, b, strict=True):
        _close(ea.mean, eb.mean)
        _close(ea.cov, eb.cov)
    assert not np.shares_memory(a[-1].mean, a[-2].mean)
    assert not np.shares_memory(a[-1].cov, a[-2].cov)
    if cls is IMMEstimator:
        assert not np.shares_memory(a[-1].mode_covs, a[-2].mode_covs)
        assert not np.shares_memory(a[-1].mode_means, a[-2].mode_means)
    saved = outs[-1].mean.copy()
    outs[-1].cov[:] = np.nan  # the receiver owns returned arrays
    _close(outs[-1].mean, saved)
    # reset forgets the episode: same inputs give the same outputs
    _reset(est)
    again = [est.update(Observation(tk, zk)) for tk, zk in zip(t[:20], z[:20], strict=True)]
    _close(again[-1].mean, saved)


def test_registration_and_capabilities():
    registry = Registry()
    estimators.hristudy_register_components(registry=registry)
    assert registry.get("estimator", "kf-cv") is KalmanCV
    assert registry.get("estimator", "imm") is IMMEstimator
    assert "estimate:modes" in IMMEstimator.provides
    assert "estimate:modes" not in KalmanCV.provides
    for cls in (KalmanCV, IMMEstimator):
        assert "measurement:position2d" in cls.requires
        assert "estimate:position-velocity2d" in cls.provides


def _circle_track(n=200, seed=4, w=0.4):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    pos = np.column_stack([20 + 5 * np.sin(w * t), 10 - 5 * np.cos(w * t)])
    return t, pos + rng.normal(0.0, 1.0, pos.shape)


@pytest.mark.parametrize("alpha", [1e-3, 0.5])
def test_ukf_turn_mode_matches_filterpy_ukf(alpha):
    # imm-ukf with the turn mode certain and no switching is one UKF on (x, vx, y, vy, w):
    # compare with filterpy's UnscentedKalmanFilter and MerweScaledSigmaPoints. filterpy
    # updates with the propagated sigma points (their spread lacks Q); we redraw them from
    # the predicted moments before its update, which is the exact update for a linear
    # measurement (the Kalman update this estimator uses).
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    from hristudy.plugins.estimators.models import _ct_rate_step

    ours = _reset(IMMUKFEstimator(alpha=alpha, mu0_turn=1.0, p_cv_to_turn=0, p_turn_to_cv=0))
    model = ours.model
    t, z = _circle_track()
    points = MerweScaledSigmaPoints(5, alpha=alpha, beta=2.0, kappa=0.0)
    ukf = UnscentedKalmanFilter(
        dim_x=5, dim_z=2, dt=T, hx=lambda x: x[[0, 2]],
        fx=lambda x, dt: _ct_rate_step(x[None], dt)[0], points=points,
    )  # fmt: skip
    ukf.Q = model.modes[1].noise(T, T, 5)
    ukf.R = 1.5 * np.eye(2)
    ukf.x = np.array([z[0, 0], 0.0, z[0, 1], 0.0, 0.0])
    ukf.P = np.diag([5.0, 5.0, 5.0, 5.0, 0.25])
    ours.update(Observation(t[0], z[0]))
    for k in range(1, len(t)):
        est = ours.update(Observation(t[k], z[k]))
        ukf.predict()
        ukf.sigmas_f = points.sigma_points(ukf.x, ukf.P)
        ukf.update(z[k])
        np.testing.assert_allclose(est.mode_means[1], ukf.x, rtol=0, atol=1e-6)
        np.testing.assert_allclose(est.mode_covs[1], ukf.P, rtol=0, atol=1e-6)
        np.testing.assert_allclose(est.mean, ukf.x, rtol=0, atol=1e-6)
    assert est.labels == ("x", "vx", "y", "vy", "w")
    assert abs(est.mean[4] - 0.4) < 0.15  # the turn rate is learnt


def test_imm3_is_the_paper_imm_with_a_second_turn_mode():
    # imm3 with the right turn unreachable (never entered, never started in) is imm
    t, z = _noisy_track()
    imm = _reset(IMMEstimator(turn_rate=0.3, p_cv_to_turn=0.02, p_turn_to_cv=0.02))
    imm3 = _reset(IMM3Estimator(turn_rate=0.3, p_cv_to_turn=0.04, mu0_cv=0.5))
    # make imm3's Pi exactly imm's with an absorbing-free, unreachable third mode
    from hristudy.plugins.estimators import Mode, MotionModel

    m = imm3.model
    imm3.model = MotionModel(m.labels, m.period, m.modes,
                             ((0.98, 0.02, 0.0), (0.02, 0.98, 0.0), (0.5, 0.0, 0.5)))  # fmt: skip
    imm3._nominal = imm3._matrices_for(T)
    imm3._mu0 = np.array([0.5, 0.5, 0.0])
    imm3._clear()
    assert isinstance(m.modes[2], Mode) and m.modes[2].turn_rate == -0.3
    for k in range(len(t)):
        a, b = imm.update(Observation(t[k], z[k])), imm3.update(Observation(t[k], z[k]))
        _close(a.mean, b.mean)
        _close(a.cov, b.cov)
        _close(a.mode_probs, b.mode_probs[:2])
    assert b.mode_names == ("cv", "left", "right")


def test_imm3_picks_the_turn_direction():
    for sign, mode in ((1.0, 1), (-1.0, 2)):
        est = _reset(IMM3Estimator())
        rng = np.random.default_rng(5)
        for k in range(400):
            a = 0.3 * k * T  # counter-clockwise (left) for sign 1, clockwise for -1
            pos = np.array([50 + 5 * np.cos(a), 20 + sign * 5 * np.sin(a)])
            e = est.update(Observation(k * T, pos + rng.normal(0, 0.5, 2)))
        assert np.argmax(e.mode_probs) == mode, e.mode_probs


def test_estimates_carry_the_model():
    for cls in (KalmanCV, IMMEstimator, IMM3Estimator, IMMUKFEstimator):
        est = _reset(cls())
        before = est.update(Observation(0.0, None))
        after = est.update(Observation(0.0, np.array([1.0, 2.0])))
        assert before.model is after.model is est.model
        assert after.model.labels == after.labels
        assert after.model.mode_names == (after.mode_names or ("cv",))
        assert pickle.loads(pickle.dumps(est.model)) == est.model


def test_two_mode_fast_path_equals_the_general_cycle():
    t, z = _noisy_track(200)
    fast, general = _reset(IMMEstimator()), _reset(IMMEstimator())
    general._fast2 = False
    for k in range(len(t)):
        obs = Observation(t[k], None if k % 7 == 3 else z[k])
        a, b = fast.update(obs), general.update(obs)
        _close(a.mean, b.mean)
        _close(a.cov, b.cov)
        _close(a.mode_probs, b.mode_probs)


@pytest.mark.parametrize("cls", [KalmanCV, IMMEstimator, IMM3Estimator, IMMUKFEstimator])
def test_a_clone_mid_episode_continues_bit_for_bit(cls):
    # the two-mode IMM keeps its corrected moments in a side-by-side buffer and the KF caches
    # per-dt matrices: a pickled copy (buffer views and caches rebuilt) must continue exactly,
    # through dropouts, repeated stamps and an irregular step
    t, z = _noisy_track(120)
    t = t.copy()
    t[60:] += 0.013  # one irregular step
    obs = [Observation(t[k], None if k % 9 == 4 else z[k]) for k in range(len(t))]
    obs.insert(30, Observation(t[29], z[30]))  # a repeated stamp
    est = _reset(cls())
    for o in obs[:40]:
        est.update(o)
    clone = pickle.loads(pickle.dumps(est))
    for o in obs[40:]:
        a, b = est.update(o), clone.update(o)
        for name in ("mean", "cov", "mode_probs", "mode_means", "mode_covs"):
            x, y = getattr(a, name), getattr(b, name)
            assert (x is None and y is None) or x.tobytes() == y.tobytes(), name


def test_motion_model_matrix_cache_is_exact_and_not_pickled():
    model = IMMEstimator().model
    rng = np.random.default_rng(2)
    x, A = rng.normal(size=4), rng.normal(size=(4, 4))
    P = A @ A.T
    for dt in (T, 0.5, 0.0123):
        for j, mode in enumerate(model.modes):
            F, Q = mode.matrix(dt, 4), mode.noise(dt, model.period, 4)
            for _ in range(2):  # built, then from the cache
                xj, Pj = model.propagate(j, x, P, dt)
                assert xj.tobytes() == (F @ x).tobytes()
                assert Pj.tobytes() == (F @ P @ F.T + Q).tobytes()
    assert model._steps and not model._steps[(0, T)][0].flags.writeable
    clone = pickle.loads(pickle.dumps(model))
    assert clone == model and clone._steps == {}
