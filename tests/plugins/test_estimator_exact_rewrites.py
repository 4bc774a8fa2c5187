"""The estimators' and predictors' rewritten per-step code against the code it replaces: bit
for bit.

The IMM's two-mode cycle (buffer views made once, ``S^-1`` and the innovations in one array),
the general IMM mixing (no masked assignments when every ``cbar_j > 0``), ``np.sinc`` inlined
in the turn-rate model, the IMM predictor's stacked propagation of linear modes and the CV
predictor's single-mode propagation (a vector, not a stack of one) were rewritten for fewer
numpy calls. The replaced code is kept below (``Plain*``, ``plain_*``) and every test
compares the two with exact equality (``np.array_equal`` and ``tobytes``, so that also
``-0.0`` against ``0.0`` counts) on random tracks with dropouts, repeated stamps,
irregular steps, mid-episode pickling and mode probabilities that reach zero.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from hristudy.core.types import Estimate, Observation, Participant, World
from hristudy.plugins.estimators import (
    IMM3Estimator,
    IMMEstimator,
    IMMUKFEstimator,
    KalmanCV,
    models,
)
from hristudy.plugins.estimators.models import cv_matrix, process_noise
from hristudy.plugins.predictors import CVPredictor, IMMPredictor

_POS = slice(0, 3, 2)
WORLD = World(robot_type="unicycle", dt=0.05, bounds=np.array([[0.0, 100.0], [0.0, 50.0]]))

# ---------------------------------------------------------------- the replaced code


class _PlainCycle:
    """The replaced code."""

    def _predict(self, dt, M, F, Ft, Q, M_list) -> None:
        if self._fast2 and self._m == 2 and F is not None:
            return self._predict2(M_list, F, Ft, Q)
        x, P, mu = self._x, self._P, self._mu
        cbar = mu @ M
        wt = (M * mu[:, None]).T
        ok = cbar > 0.0
        wt[ok] /= cbar[ok, None]
        wt[~ok] = np.eye(self._m)[~ok]
        xm = wt @ x
        d = x[None, :, :] - xm[:, None, :]
        Pm = np.einsum("ji,iab->jab", wt, P) + np.einsum("ji,jia,jib->jab", wt, d, d)
        if F is not None:
            self._x = (F @ xm[:, :, None])[:, :, 0]
            self._P = F @ Pm @ Ft + Q
        else:
            for j in range(self._m):
                x[j], P[j] = self.model.propagate(j, xm[j], Pm[j], dt)
        self._mu = cbar

    def _predict2(self, M_list, F, Ft, Q) -> None:
        x, P = self._x, self._P
        mu0, mu1 = self._mu.tolist()
        (m00, m01), (m10, m11) = M_list
        c0 = m00 * mu0 + m10 * mu1
        c1 = m01 * mu0 + m11 * mu1
        w00, w10 = (m00 * mu0 / c0, m10 * mu1 / c0) if c0 > 0.0 else (1.0, 0.0)
        w01, w11 = (m01 * mu0 / c1, m11 * mu1 / c1) if c1 > 0.0 else (0.0, 1.0)
        wt = np.array([[w00, w10], [w01, w11]])
        if self._x.base is self._xp and self._P.base is self._xp:
            mixed = wt @ self._xp
            xm, Pm = mixed[:, : self._d], mixed[:, self._d :].reshape(P.shape)
        else:
            xm = wt @ x
            Pm = (wt @ P.reshape(2, -1)).reshape(P.shape)
        delta = x[0] - x[1]
        Pm += np.array([w00 * w10, w01 * w11]).reshape(2, 1, 1) * (delta[:, None] * delta)
        self._x = (F @ xm[:, :, None])[:, :, 0]
        self._P = F @ Pm @ Ft + Q
        self._mu = np.array([c0, c1])

    def _correct2(self, z) -> None:
        x, P = self._x, self._P
        z0, z1 = np.asarray(z, dtype=float).tolist()
        r00, r01, r10, r11 = self._R_list
        (xa, ya), (xb, yb) = x[:, _POS].tolist()
        ((a00, a01), (a10, a11)), ((b00, b01), (b10, b11)) = P[:, _POS, _POS].tolist()
        a00, a01, a10, a11 = a00 + r00, a01 + r01, a10 + r10, a11 + r11
        b00, b01, b10, b11 = b00 + r00, b01 + r01, b10 + r10, b11 + r11
        det_a = a00 * a11 - a01 * a10
        det_b = b00 * b11 - b01 * b10
        inv_a = [a11 / det_a, -a01 / det_a, -a10 / det_a, a00 / det_a]
        inv_b = [b11 / det_b, -b01 / det_b, -b10 / det_b, b00 / det_b]
        Si = np.array([*inv_a, *inv_b]).reshape(2, 2, 2)
        y = np.array([z0 - xa, z1 - ya, z0 - xb, z1 - yb]).reshape(2, 2, 1)
        PHt = P[:, :, _POS]
        K = PHt @ Si
        d = self._d
        x_new, P_new = self._xp[:, :d], self._xp[:, d:].reshape(P.shape)
        np.add(x, (K @ y)[:, :, 0], out=x_new)
        P = P - K @ PHt.transpose(0, 2, 1)
        np.multiply(0.5, P + P.transpose(0, 2, 1), out=P_new)
        self._x, self._P = x_new, P_new
        qa, qb = (y.transpose(0, 2, 1) @ Si @ y).ravel().tolist()
        la, lb = np.log(np.array([det_a, det_b])).tolist()
        la, lb = -0.5 * (qa + la), -0.5 * (qb + lb)
        top = max(la, lb) if la == la and lb == lb else math.nan
        ea, eb = np.exp(np.array([la - top, lb - top])).tolist()
        mu0, mu1 = self._mu.tolist()
        wa, wb = mu0 * ea, mu1 * eb
        total = wa + wb
        self._mu = np.array([wa / total, wb / total])


class PlainIMM(_PlainCycle, IMMEstimator):
    """The replaced code."""


class PlainIMM3(_PlainCycle, IMM3Estimator):
    """The replaced code."""


class PlainIMMUKF(_PlainCycle, IMMUKFEstimator):
    """The replaced code."""


PLAIN = {IMMEstimator: PlainIMM, IMM3Estimator: PlainIMM3, IMMUKFEstimator: PlainIMMUKF}


def plain_ct_rate_step(X, dt):
    """The replaced code."""
    vx, vy, w = X[:, 1], X[:, 3], X[:, 4]
    wt = w * dt
    s, c = np.sin(wt), np.cos(wt)
    s_w = dt * np.sinc(wt / np.pi)
    c_w = dt * np.sin(wt / 2.0) * np.sinc(wt / (2.0 * np.pi))
    out = np.empty_like(X)
    out[:, 0] = X[:, 0] + s_w * vx - c_w * vy
    out[:, 1] = c * vx - s * vy
    out[:, 2] = X[:, 2] + c_w * vx + s_w * vy
    out[:, 3] = s * vx + c * vy
    out[:, 4] = w
    return out


def plain_imm_predict(params, estimate, t):
    """The replaced code (IMMPredictor.predict after its checks)."""
    p, model = params, estimate.model
    mu = np.asarray(estimate.mode_probs, dtype=float)
    x = np.asarray(estimate.mode_means, dtype=float)
    P = np.asarray(estimate.mode_covs, dtype=float)
    m = len(mu)
    lead = max(t - estimate.t, 0.0)
    pos = np.empty((p.horizon, m, 2))
    Ps = np.empty((p.horizon, m, 2, 2))
    for j in range(m):
        xj, Pj = x[j], P[j]
        if lead > 0.0:
            xj, Pj = model.propagate(j, xj, Pj, lead)
        for k in range(p.horizon):
            xj, Pj = model.propagate(j, xj, Pj, p.step)
            pos[k, j], Ps[k, j] = xj[_POS], Pj[_POS, _POS]
    if p.mode_probs == "markov":
        M = model.mode_transition(p.step)
        weights = np.empty((p.horizon, m))
        w = mu @ model.mode_transition(lead) if lead > 0.0 else mu
        for k in range(p.horizon):
            w = w @ M
            weights[k] = w
    else:
        weights = np.broadcast_to(mu, (p.horizon, m))
    mean = np.einsum("kj,kjd->kd", weights, pos)
    d = pos - mean[:, None, :]
    cov = np.einsum("kj,kjab->kab", weights, Ps) + np.einsum("kj,kja,kjb->kab", weights, d, d)
    return mean, cov


def plain_cv_predict(params, estimate, t):
    """The replaced code (CVPredictor.predict: the state as a stack of one mode)."""
    p = params
    q_var = p.q_sigma**2

    def step(dt):
        F = cv_matrix(dt)[None]
        return F, F.transpose(0, 2, 1), process_noise(dt, q_var, p.period)[None]

    (F_lead, Ft_lead, Q_lead), (F, Ft, Q) = step(max(t - estimate.t, 0.0)), step(p.step)
    x, P = np.asarray(estimate.mean)[None], np.asarray(estimate.cov)[None]
    x = (F_lead @ x[:, :, None])[:, :, 0]
    P = F_lead @ P @ Ft_lead + Q_lead
    pos, Ps = np.empty((p.horizon, 1, 2)), np.empty((p.horizon, 1, 2, 2))
    for k in range(p.horizon):
        x = (F @ x[:, :, None])[:, :, 0]
        P = F @ P @ Ft + Q
        pos[k], Ps[k] = x[:, _POS], P[:, _POS, _POS]
    return pos[:, 0], Ps[:, 0]


# ---------------------------------------------------------------- helpers


def _same(a, b, what=""):
    if a is None or b is None:
        assert a is None and b is None, what
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert np.array_equal(a, b, equal_nan=True), what
    assert a.tobytes() == b.tobytes(), what


def _same_estimate(a: Estimate, b: Estimate) -> None:
    assert a.t == b.t
    for name in ("mean", "cov", "mode_probs", "mode_means", "mode_covs"):
        _same(getattr(a, name), getattr(b, name), name)


def _reset(est):
    est.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=WORLD)
    return est


def _observations(seed: int, n: int = 240) -> list[Observation]:
    """A walk that turns both ways, with noise, dropouts, repeated stamps and odd steps."""
    rng = np.random.default_rng(seed)
    dt = np.full(n, 0.05)
    dt[rng.random(n) < 0.05] = 0.0  # repeated stamps
    odd = rng.random(n) < 0.05
    dt[odd] = rng.uniform(0.001, 0.3, odd.sum())  # irregular steps
    t = 3.0 + np.cumsum(dt)
    heading = 0.8 * np.sin(0.15 * t * (1 + seed % 3))
    speed = 1.5 * (rng.random() + 0.5)
    vel = speed * np.column_stack([np.cos(heading), np.sin(heading)])
    pos = np.array([20.0, 10.0]) + np.cumsum(vel * dt[:, None], axis=0)
    z = pos + rng.normal(0.0, rng.choice([0.05, 0.5, 1.5]), pos.shape)
    drop = rng.random(n) < 0.08
    obs = [Observation(float(t[k]), None if drop[k] else z[k]) for k in range(n)]
    return [Observation(2.9, None), *obs]  # a dropout before the first fix


PARAMS = {
    IMMEstimator: [
        {},
        {"turn_rate": -0.4, "meas_var": 2.0},
        {"p_cv_to_turn": 0.0, "mu0_turn": 0.0},
    ],
    IMM3Estimator: [{}, {"turn_rate": 0.8}, {"p_cv_to_turn": 0.0, "mu0_cv": 1.0}],
    IMMUKFEstimator: [{}, {"rate_sigma": 0.2, "meas_var": 0.25}],
}
CASES = [(cls, kw) for cls, kws in PARAMS.items() for kw in kws]


# ---------------------------------------------------------------- tests


@pytest.mark.parametrize(("cls", "params"), CASES)
@pytest.mark.parametrize("seed", range(6))
def test_imm_cycle_is_the_replaced_code(cls, params, seed, monkeypatch):
    new = _reset(cls(**params))
    old = _reset(PLAIN[cls](**params))
    obs = _observations(seed)
    for o in obs:
        a = new.update(o)
        monkeypatch.setattr(models, "_ct_rate_step", plain_ct_rate_step)
        b = old.update(o)
        monkeypatch.undo()
        _same_estimate(a, b)


@pytest.mark.parametrize(("cls", "params"), CASES)
def test_a_pickled_imm_continues_as_the_replaced_code(cls, params):
    obs = _observations(11)
    new, old = _reset(cls(**params)), _reset(PLAIN[cls](**params))
    for o in obs[:100]:
        new.update(o), old.update(o)
    new = pickle.loads(pickle.dumps(new))
    assert new._xp_x.base is new._xp and new._mix_P.base is new._mix  # views rebuilt
    for o in obs[100:]:
        _same_estimate(new.update(o), old.update(o))


def test_sinc_and_turn_rate_step_are_numpys():
    rng = np.random.default_rng(5)
    u = np.r_[0.0, -0.0, 1e-300, -5e-324, 1e-8, np.inf, -np.inf, np.nan, rng.normal(0, 3, 5000)]
    with np.errstate(invalid="ignore"):  # sin(inf)
        _same(models._sinc(u), np.sinc(u))
    for dt in (0.05, 0.5, 0.0123, 0.0):
        X = rng.normal(0.0, 2.0, (11, 5))
        X[::3, 4] = 0.0
        X[1, 4] = -0.0
        _same(models._ct_rate_step(X, dt), plain_ct_rate_step(X, dt))


def test_stacked_step_is_the_per_mode_step():
    model = IMM3Estimator().model
    for dt in (0.05, 0.5, 0.0123):
        F, Ft, Q = model.stacked_step(dt)
        for j in range(len(model.modes)):
            Fj, Ftj, Qj = model._step(j, dt)
            _same(F[j], Fj), _same(Q[j], Qj), _same(Ft[j], Ftj)
            assert Ft[j].strides == Ftj.strides  # the same operand layout in the products
        assert not (F.flags.writeable or Q.flags.writeable)
        assert model.stacked_step(dt)[0] is F


@pytest.mark.parametrize("cls", list(PARAMS))
@pytest.mark.parametrize("mode_probs", ["fixed", "markov"])
def test_imm_predictor_is_the_replaced_code(cls, mode_probs):
    pred = IMMPredictor(mode_probs=mode_probs, horizon=7, step=0.4)
    pred.reset(rng=np.random.default_rng(0), participant=Participant(id=0), world=WORLD)
    est = _reset(cls())
    rng = np.random.default_rng(3)
    for k, o in enumerate(_observations(4)):
        e = est.update(o)
        for lead in (0.0, 0.05, float(rng.uniform(0.0, 0.7))):
            out = pred.predict(e, e.t + lead)
            mean, cov = plain_imm_predict(pred.params, e, e.t + lead)
            _same(out.mean, mean, f"mean {k} {lead}")
            _same(out.cov, cov, f"cov {k} {lead}")


@pytest.mark.parametrize("params", [{}, {"step": 0.3, "horizon": 9, "q_sigma": 0.05}])
def test_cv_predictor_is_the_replaced_code(params):
    pred = CVPredictor(**params)
    est = _reset(KalmanCV())
    rng = np.random.default_rng(8)
    for k, o in enumerate(_observations(2)):
        e = est.update(o)
        for lead in (0.0, 0.05, float(rng.uniform(0.0, 0.7))):
            out = pred.predict(e, e.t + lead)
            mean, cov = plain_cv_predict(pred.params, e, e.t + lead)
            _same(out.mean, mean, f"mean {k} {lead}")
            _same(out.cov, cov, f"cov {k} {lead}")
