"""Interacting multiple model estimators: the paper's two-model IMM, three models, IMM-UKF.

- ``imm``: the paper's IMM (Section III-A): uniform motion (eq. 2a) and a coordinated turn
  with a fixed rate (eq. 2b), both with the noise gain ``Bw`` (eqs. 2c-2d).
- ``imm3``: beyond the paper: uniform motion and *both* turn directions, ``+w`` and ``-w``
  (a fixed-rate turn model can only help at turns to its own side).
- ``imm-ukf``: the 2015 follow-up (REFERENCE A): uniform motion and a coordinated turn whose
  rate is a fifth state, each mode an unscented Kalman filter (the uniform-motion mode is
  linear, so its unscented transform is exact and the plain matrix is used). The measurement
  is linear (positions), so the update is the Kalman update, exactly what the unscented
  update gives with sigma points redrawn from the predicted moments.

Each cycle: mixing (interaction) ``cbar_j = sum_i p_ij mu_i``, ``omega_ij = p_ij mu_i /
cbar_j``, mixed moments ``x0_j = sum_i omega_ij x_i``, ``P0_j = sum_i omega_ij (P_i + (x_i -
x0_j)(x_i - x0_j)^T)``; per-mode prediction (eq. 1a) and update (eqs. 1b, 3); mode
probabilities ``mu_j = L_j cbar_j / c``; combined estimate ``sum_j mu_j x_j`` with the
moment-matched covariance. The returned :class:`Estimate` carries the combined moments,
``mode_probs``, ``mode_means``, ``mode_covs`` and ``model`` (the :class:`~.models.MotionModel`
filtered with, which the IMM predictor propagates).

Time handling, initialisation and dropouts are those of :mod:`.kalman`. See
``bench/bench_imm.py`` for why this is hand-written (filterpy's IMM is a slow, fixed-``dt``
list of filters that re-weights modes with stale likelihoods on a dropout).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from hristudy.core.components import Estimator
from hristudy.core.params import param
from hristudy.core.types import Estimate, Observation, Participant, World

from .kalman import _DT_TOL, MotionNoiseParams, TurnModelParams, prior_from_world
from .kalman import _CommonParams as CommonParams
from .models import LABELS, LABELS_RATE, Mode, MotionModel

__all__ = ["IMM3Estimator", "IMMEstimator", "IMMUKFEstimator"]

_POS = slice(0, 3, 2)


class _IMMBase(Estimator):
    """An IMM over the modes of :meth:`build_model`; subclasses give Params and the model."""

    requires: ClassVar[frozenset[str]] = frozenset({"measurement:position2d"})
    provides: ClassVar[frozenset[str]] = frozenset(
        {"estimate:position-velocity2d", "estimate:modes"}
    )

    _fast2: ClassVar[bool] = True  # scalar mode arithmetic for two linear modes

    def build_model(self) -> MotionModel:  # pragma: no cover - abstract
        """The motion model of this estimator's parameters."""
        raise NotImplementedError

    def initial_mode_probs(self) -> np.ndarray:  # pragma: no cover - abstract
        """``mu(0)``."""
        raise NotImplementedError

    def __init__(self, **params: object) -> None:
        super().__init__(**params)
        p = self.params
        self.model = self.build_model()
        """The motion model filtered with (also in every ``Estimate.model``)."""
        self.mode_names = self.model.mode_names
        self._m, self._d = len(self.model.modes), self.model.dim
        self._mu0 = self.initial_mode_probs()
        self._rate_p0 = float(getattr(p, "rate_p0", 0.0))
        self._R = p.meas_var * np.eye(2)
        self._R_list = self._R.ravel().tolist()
        self._nominal = self._matrices_for(p.period)
        self._cache_dt, self._cache = -1.0, self._nominal
        self._world: World | None = None
        self._clear()

    def _matrices_for(self, dt: float):
        M = self.model.mode_transition(dt)
        if self.model.linear:
            F, Q = self.model.linear_matrices(dt)
            return M, F, np.ascontiguousarray(F.transpose(0, 2, 1)), Q, M.tolist()
        return M, None, None, None, M.tolist()

    def _matrices(self, dt: float):
        period = self.params.period
        if abs(dt - period) <= _DT_TOL * period:
            return self._nominal
        if dt != self._cache_dt:  # e.g. a sensor rate other than 1/period: compute once
            self._cache_dt, self._cache = dt, self._matrices_for(dt)
        return self._cache

    def _clear(self) -> None:
        self._t: float | None = None
        self._mu = self._mu0.copy()
        self._x = np.zeros((self._m, self._d))
        self._P = np.broadcast_to(self._p0_matrix(), (self._m, self._d, self._d)).copy()
        # two-mode path: the corrected (x, P) of both modes side by side in one (2, d + d*d)
        # buffer, so that mixing is one matrix product (bit for bit the two separate ones);
        # (_correct2 writes there; _x and _P are then views of it)
        self._xp = np.empty((self._m, self._d * (self._d + 1)))
        self._make_views()

    def _make_views(self) -> None:
        """Views of ``_xp`` and of the mixing scratch ``_mix``, made once per buffer (slicing
        them every cycle costs more than the arithmetic); not pickled, rebuilt on load."""
        m, d, xp = self._m, self._d, self._xp
        self._xp_x, self._xp_P = xp[:, :d], xp[:, d:].reshape(m, d, d)
        self._xp_rows = tuple(self._xp_x)
        self._mix = np.empty_like(xp)
        self._mix_x, self._mix_P = self._mix[:, :d, None], self._mix[:, d:].reshape(m, d, d)

    _VIEWS: ClassVar[tuple[str, ...]] = ("_xp_x", "_xp_P", "_xp_rows", "_mix", "_mix_x", "_mix_P")

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        for name in self._VIEWS:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict) -> None:
        # _x and _P come back as arrays of their own (pickle keeps no views): the next
        # cycle mixes them separately (bit for bit the same) and then uses the buffer again
        self.__dict__.update(state)
        self._make_views()

    def _p0_matrix(self) -> np.ndarray:
        P0 = self.params.p0 * np.eye(self._d)
        if self._d == 5:
            P0[4, 4] = self._rate_p0
        return P0

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Forget the previous episode (the filter is deterministic; ``rng`` is unused)."""
        self._world = world
        self._clear()

    def update(self, observation: Observation) -> Estimate:
        """Run one IMM cycle to ``observation.t``; on a dropout, mix and predict only.

        Parameters
        ----------
        observation : Observation
            Reading with time stamp ``t`` and position ``z`` (shape (2,)) or None.

        Returns
        -------
        Estimate
            Combined mean and covariance, mode probabilities, mode-conditioned moments and the
            model at ``observation.t``. On a dropout the mode probabilities are the predicted
            ones (``mu @ Pi``). Before the first measurement: a vague prior at the centre of
            the world bounds with the initial mode probabilities.

        Raises
        ------
        ValueError
            If the stamp is earlier than the previous one (out-of-sequence readings).
        """
        t, z = float(observation.t), observation.z
        if self._t is None:
            if z is None:
                mean, cov = prior_from_world(self._world, self.params.p0, self._d, self._rate_p0)
                return Estimate(
                    t=t,
                    mean=mean,
                    cov=cov,
                    labels=self.model.labels,
                    mode_probs=self._mu0.copy(),
                    mode_names=self.mode_names,
                    mode_means=np.stack([mean] * self._m),
                    mode_covs=np.stack([cov] * self._m),
                    model=self.model,
                )
            self._t = t
            self._x[:] = 0.0
            self._x[:, 0] = z[0]
            self._x[:, 2] = z[1]
            return self._estimate()
        dt = t - self._t
        if dt < 0:
            raise ValueError(f"observation at t={t} is earlier than the previous one ({self._t})")
        two = self._fast2 and self._m == 2
        if dt > 0:
            M, F, Ft, Q, M_list = self._matrices(dt)
            if two and F is not None:  # straight to the two-mode cycle (as _predict would)
                self._predict2(M_list, F, Ft, Q)
            else:
                self._predict(dt, M, F, Ft, Q, M_list)
            self._t = t
        if z is not None:
            if two:
                self._correct2(z)
            else:
                self._correct(z)
        return self._estimate()

    def _predict(self, dt, M, F, Ft, Q, M_list) -> None:
        """Mixing and per-mode prediction, any number of modes (two linear: _predict2)."""
        x, P, mu = self._x, self._P, self._mu
        cbar = mu @ M  # cbar_j = sum_i p_ij mu_i
        wt = (M * mu[:, None]).T  # wt[j, i] = p_ij mu_i
        ok = cbar > 0.0
        if ok.all():  # the usual case: the same divisions without the masked assignments
            wt /= cbar[:, None]
        else:
            wt[ok] /= cbar[ok, None]
            wt[~ok] = np.eye(self._m)[~ok]
        xm = wt @ x  # mixed means (m, d)
        d = x[None, :, :] - xm[:, None, :]  # (j, i, d)
        Pm = np.einsum("ji,iab->jab", wt, P) + np.einsum("ji,jia,jib->jab", wt, d, d)
        if F is not None:  # all modes linear: stacked eq. (1a)
            self._x = (F @ xm[:, :, None])[:, :, 0]
            self._P = F @ Pm @ Ft + Q
        else:
            for j in range(self._m):
                x[j], P[j] = self.model.propagate(j, xm[j], Pm[j], dt)
        self._mu = cbar

    def _predict2(self, M_list, F, Ft, Q) -> None:
        """Two linear modes: the same cycle with scalar mode arithmetic (several times faster
        than the general array code at this size; equal to it to round-off, tested)."""
        x, P = self._x, self._P
        mu0, mu1 = self._mu.tolist()
        (m00, m01), (m10, m11) = M_list
        c0 = m00 * mu0 + m10 * mu1
        c1 = m01 * mu0 + m11 * mu1
        w00, w10 = (m00 * mu0 / c0, m10 * mu1 / c0) if c0 > 0.0 else (1.0, 0.0)
        w01, w11 = (m01 * mu0 / c1, m11 * mu1 / c1) if c1 > 0.0 else (0.0, 1.0)
        # wt[j, i] = omega_ij and the spread weights omega_0j omega_1j, in one array
        w = np.array([w00, w10, w01, w11, w00 * w10, w01 * w11])
        wt = w[:4].reshape(2, 2)
        if x is self._xp_x and P is self._xp_P:  # both in the buffer: one product
            np.matmul(wt, self._xp, out=self._mix)
            xm, Pm = self._mix_x, self._mix_P  # xm (2, d, 1)
            delta = np.subtract(*self._xp_rows)
        else:
            xm = (wt @ x)[:, :, None]
            Pm = (wt @ P.reshape(2, -1)).reshape(P.shape)
            delta = x[0] - x[1]
        # for two modes the spread term is omega_0j omega_1j (x_0 - x_1)(x_0 - x_1)^T; added
        # into a new (contiguous) array, not into the scratch view: cheaper products below
        Pm = Pm + w[4:].reshape(2, 1, 1) * (delta[:, None] * delta)
        self._x = (F @ xm)[:, :, 0]
        self._P = F @ Pm @ Ft + Q
        self._mu = np.array([c0, c1])

    def _correct(self, z) -> None:
        x, P = self._x, self._P
        PHt = P[:, :, _POS]  # (m, d, 2)
        S = PHt[:, _POS, :] + self._R  # (m, 2, 2)
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        Si = np.empty_like(S)  # closed-form 2 x 2 inverse
        Si[:, 0, 0], Si[:, 1, 1] = S[:, 1, 1], S[:, 0, 0]
        Si[:, 0, 1], Si[:, 1, 0] = -S[:, 0, 1], -S[:, 1, 0]
        Si /= det[:, None, None]
        y = (np.asarray(z, dtype=float) - x[:, _POS])[:, :, None]  # innovations (m, 2, 1)
        K = PHt @ Si
        x += (K @ y)[:, :, 0]
        P -= K @ PHt.transpose(0, 2, 1)
        self._P = 0.5 * (P + P.transpose(0, 2, 1))
        # log-likelihoods (the common -log(2 pi) cancels); mu_j ∝ cbar_j L_j
        q = (y.transpose(0, 2, 1) @ Si @ y).ravel()
        log_l = -0.5 * (q + np.log(det))
        w = self._mu * np.exp(log_l - log_l.max())
        self._mu = w / w.sum()

    def _correct2(self, z) -> None:
        """:meth:`_correct` for two modes: the same floating-point operations in the same
        order (bit for bit), the 2 x 2 and per-mode scalar parts in Python floats and only
        the matrix products in numpy (fewer, larger calls)."""
        x, P = self._x, self._P
        z0, z1 = np.asarray(z, dtype=float).tolist()
        r00, r01, r10, r11 = self._R_list
        (xa, ya), (xb, yb) = x[:, _POS].tolist()
        ((a00, a01), (a10, a11)), ((b00, b01), (b10, b11)) = P[:, _POS, _POS].tolist()
        a00, a01, a10, a11 = a00 + r00, a01 + r01, a10 + r10, a11 + r11  # S = H P H^T + R
        b00, b01, b10, b11 = b00 + r00, b01 + r01, b10 + r10, b11 + r11
        det_a = a00 * a11 - a01 * a10
        det_b = b00 * b11 - b01 * b10
        # S^-1 = [[S11, -S01], [-S10, S00]] / det per mode and the innovations y, in one array
        Si_y = np.array(
            [
                *(a11 / det_a, -a01 / det_a, -a10 / det_a, a00 / det_a),
                *(b11 / det_b, -b01 / det_b, -b10 / det_b, b00 / det_b),
                *(z0 - xa, z1 - ya, z0 - xb, z1 - yb),
            ]
        )
        Si, y = Si_y[:8].reshape(2, 2, 2), Si_y[8:].reshape(2, 2, 1)
        PHt = P[:, :, _POS]
        K = PHt @ Si
        x_new, P_new = self._xp_x, self._xp_P
        np.add(x, (K @ y)[:, :, 0], out=x_new)
        P = P - K @ PHt.transpose(0, 2, 1)
        np.multiply(0.5, P + P.transpose(0, 2, 1), out=P_new)
        self._x, self._P = x_new, P_new
        ((qa,),), ((qb,),) = (y.transpose(0, 2, 1) @ Si @ y).tolist()
        la, lb = np.log([det_a, det_b]).tolist()
        la, lb = -0.5 * (qa + la), -0.5 * (qb + lb)
        top = max(la, lb) if la == la and lb == lb else math.nan
        ea, eb = np.exp([la - top, lb - top]).tolist()
        mu0, mu1 = self._mu.tolist()
        wa, wb = mu0 * ea, mu1 * eb
        total = wa + wb
        self._mu = np.array([wa / total, wb / total])

    def _estimate(self) -> Estimate:
        x, P, mu = self._x, self._P, self._mu
        mean = mu @ x
        d = x - mean
        cov = np.einsum("j,jab->ab", mu, P) + (d.T * mu) @ d
        return Estimate(
            t=self._t,
            mean=mean,
            cov=cov,
            labels=self.model.labels,
            mode_probs=mu.copy(),
            mode_names=self.mode_names,
            mode_means=x.copy(),
            mode_covs=P.copy(),
            model=self.model,
        )


class IMMEstimator(_IMMBase):
    """The paper's IMM: constant velocity + coordinated turn with a fixed rate.

    Mode 0 ``"cv"`` uses ``A_U`` (eq. 2a) with ``Qw = q_sigma**2 I``; mode 1 ``"turn"`` uses
    ``A_T`` (eq. 2b) with the fixed ``turn_rate`` and ``Qw = turn_q_factor * q_sigma**2 I``
    (the 2014 code's 2.5e-5 and 5e-5; ``turn_q_factor = 1`` is the paper's text, which
    says both models share ``Bw`` and ``w``). See the module docstring for the cycle.
    """

    name: ClassVar[str] = "imm"

    class Params(CommonParams, TurnModelParams):
        p_cv_to_turn: float = param(
            0.01, ge=0, le=0.5, doc="Probability of switching cv -> turn per period."
        )
        p_turn_to_cv: float = param(
            0.01, ge=0, le=0.5, doc="Probability of switching turn -> cv per period."
        )
        mu0_turn: float = param(0.5, ge=0, le=1, doc="Initial probability of the turn mode.")

    def build_model(self) -> MotionModel:
        """``cv`` and ``turn`` with the 2 x 2 transition matrix of the parameters."""
        p = self.params
        a, b = p.p_cv_to_turn, p.p_turn_to_cv
        modes = (
            Mode("cv", "cv", p.q_sigma**2),
            Mode("turn", "ct", p.turn_q_factor * p.q_sigma**2, turn_rate=p.turn_rate),
        )
        return MotionModel(LABELS, p.period, modes, ((1 - a, a), (b, 1 - b)))

    def initial_mode_probs(self) -> np.ndarray:
        """``(1 - mu0_turn, mu0_turn)``."""
        return np.array([1.0 - self.params.mu0_turn, self.params.mu0_turn])


class _ThreeModeParams(CommonParams):
    turn_rate: float = param(
        0.3,
        gt=0,
        le=math.pi,
        doc="Turn rate |w| of the left (+w) and right (-w) turn models (rad/s); 0.3 = the "
        "field's 5 m arc at 1.5 m/s.",
    )
    turn_q_factor: float = param(2.0, ge=0, doc="Turn models' Qw as a multiple of q_sigma^2.")
    p_cv_to_turn: float = param(
        0.02, ge=0, le=0.5, doc="Probability of leaving cv per period (half to each turn)."
    )
    p_turn_to_cv: float = param(
        0.02, ge=0, le=0.5, doc="Probability of a turn returning to cv per period."
    )
    mu0_cv: float = param(0.5, ge=0, le=1, doc="Initial cv probability (the rest split evenly).")


class IMM3Estimator(_IMMBase):
    """Three-model IMM: constant velocity, left turn ``+w`` and right turn ``-w`` (eq. 2b).

    Modes ``"cv"``, ``"left"``, ``"right"``; ``Pi = [[1 - a, a/2, a/2], [b, 1 - b, 0],
    [b, 0, 1 - b]]`` (a turn never reverses without passing through straight walking).
    """

    name: ClassVar[str] = "imm3"

    class Params(_ThreeModeParams):
        pass

    def build_model(self) -> MotionModel:
        """``cv``, ``left`` (+turn_rate) and ``right`` (-turn_rate)."""
        p = self.params
        a, b = p.p_cv_to_turn, p.p_turn_to_cv
        q_turn = p.turn_q_factor * p.q_sigma**2
        modes = (
            Mode("cv", "cv", p.q_sigma**2),
            Mode("left", "ct", q_turn, turn_rate=p.turn_rate),
            Mode("right", "ct", q_turn, turn_rate=-p.turn_rate),
        )
        pi = ((1 - a, a / 2, a / 2), (b, 1 - b, 0.0), (b, 0.0, 1 - b))
        return MotionModel(LABELS, p.period, modes, pi)

    def initial_mode_probs(self) -> np.ndarray:
        """``(mu0_cv, (1 - mu0_cv) / 2, (1 - mu0_cv) / 2)``."""
        c = self.params.mu0_cv
        return np.array([c, (1 - c) / 2, (1 - c) / 2])


class IMMUKFEstimator(_IMMBase):
    """The 2015 follow-up's IMM-UKF: constant velocity + coordinated turn with the rate as state.

    State ``(x, vx, y, vy, w)``. Mode ``"cv"`` moves by eq. (2a) and keeps ``w`` (unused);
    mode ``"turn"`` turns at its own estimated rate ``w`` (eq. 2b with ``w`` the fifth state),
    propagated by the unscented transform (van der Merwe's scaled sigma points, REFERENCE A:
    alpha 1e-3, beta 2, kappa 0). Defaults are the 2015 values where REFERENCE A gives them
    (q_sigma 1.5e-2, V = 1.5); the turn-rate noise and its prior are ours (not in REFERENCE A).
    """

    name: ClassVar[str] = "imm-ukf"

    class Params(MotionNoiseParams):
        q_sigma: float = param(
            1.5e-2, ge=0, doc="Process-noise std of each velocity increment per period (m/s)."
        )
        meas_var: float = param(1.5, gt=0, doc="Measurement-noise variance V per axis (m^2).")
        p0: float = param(5.0, gt=0, doc="Initial variance of position and velocity.")
        rate_sigma: float = param(
            0.05, ge=0, doc="Std of the turn-rate increment per period (rad/s; ours)."
        )
        rate_p0: float = param(0.25, gt=0, doc="Initial turn-rate variance ((rad/s)^2; ours).")
        p_cv_to_turn: float = param(
            0.01, ge=0, le=0.5, doc="Probability of switching cv -> turn per period."
        )
        p_turn_to_cv: float = param(
            0.01, ge=0, le=0.5, doc="Probability of switching turn -> cv per period."
        )
        mu0_turn: float = param(0.5, ge=0, le=1, doc="Initial probability of the turn mode.")
        alpha: float = param(1e-3, gt=0, le=1, doc="UKF sigma-point spread alpha.")
        beta: float = param(2.0, ge=0, doc="UKF prior-knowledge parameter beta (2: Gaussian).")
        kappa: float = param(0.0, ge=0, doc="UKF secondary scaling kappa.")

    def build_model(self) -> MotionModel:
        """``cv`` and ``turn`` (kind ``ct-rate``) in the five-state layout."""
        p = self.params
        a, b = p.p_cv_to_turn, p.p_turn_to_cv
        modes = (
            Mode("cv", "cv", p.q_sigma**2),
            Mode("turn", "ct-rate", p.q_sigma**2, rate_var=p.rate_sigma**2),
        )
        return MotionModel(
            LABELS_RATE, p.period, modes, ((1 - a, a), (b, 1 - b)), (p.alpha, p.beta, p.kappa)
        )

    def initial_mode_probs(self) -> np.ndarray:
        """``(1 - mu0_turn, mu0_turn)``."""
        return np.array([1.0 - self.params.mu0_turn, self.params.mu0_turn])
