"""Human-state estimators: a constant-velocity Kalman filter and an IMM (CV + coordinated turn).

Both follow the human-accompanying robot paper (``seeds/000_*``): the state is
``(x, vx, y, vy)`` (eq. 1a), only the position is measured (eqs. 1b, 3a-3b), and the IMM
mixes a uniform-motion (constant-velocity, eq. 2a) and a turn-motion model with a fixed turn
rate (eq. 2b) that share the noise gain ``Bw`` (eq. 2c, 2d). Its combined estimate and mode
probabilities are the paper's IMM equations (unnumbered, Section III-A).

Time handling
-------------
The filters predict by the time elapsed between the stamps of consecutive
:class:`~hristudy.core.types.Observation` s, so irregular stamps, latency (stamps are the
reading times) and dropouts (``z is None``: predict only) all work. The paper's model is a
discrete-time model with sampling time ``T``; here ``period`` is that nominal ``T`` and the
process noise of a step of length ``dt`` is

    Q(dt) = Bw(dt) (q_var * dt / period) Bw(dt)^T,   Bw(dt) = [[dt, 0], [1, 0], [0, dt], [0, 1]]

i.e. ``q_sigma**2`` is the variance of the velocity increment accumulated over one nominal
period (a velocity random walk whose variance grows with elapsed time). At ``dt == period``
this is exactly the paper's ``Bw Q Bw^T``. The IMM's mode transition matrix is likewise a
per-period matrix ``Pi``; a step of length ``dt`` uses ``Pi ** (dt / period)`` (exact for a
two-state Markov chain, see :func:`transition_power`).

Initialisation: the first measurement sets the position (velocity 0) with covariance
``p0 * I``; it is not also used as an update. Before the first measurement the estimators
return a vague prior at the centre of the world bounds (see :meth:`KalmanCV.update`).

Why hand-written rather than filterpy
-------------------------------------
filterpy's ``IMMEstimator`` is a general, list-of-filters implementation: every update goes
through Python loops over filters, ``deepcopy`` of the measurement, ``numpy.linalg.inv`` and
scipy's ``multivariate_normal.logpdf`` per filter, which makes it several times slower than
needed for thousands of simulated episodes. It also knows only a fixed ``dt``, and on a
missing measurement it re-weights the modes with the previous step's (stale) likelihoods,
while we need predict-only dropouts (mode probabilities become the predicted ones), irregular
``dt`` and mode-conditioned posteriors for IMM prediction. The implementation below works on
stacked fixed-size arrays (modes x 4, modes x 4 x 4) with a closed-form 2 x 2 innovation
inverse and log-domain likelihoods (no underflow when an innovation is huge). On regular
stamps without dropouts it agrees with filterpy to 1e-9 (tests) and is several times faster
(``bench/bench_imm.py``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from hristudy.core.components import Estimator
from hristudy.core.hookspecs import hookimpl
from hristudy.core.params import ParamSchema, param
from hristudy.core.types import Estimate, Observation, Participant, World

if TYPE_CHECKING:
    from hristudy.core.registry import Registry

__all__ = [
    "LABELS",
    "IMMEstimator",
    "KalmanCV",
    "cv_matrix",
    "noise_gain",
    "process_noise",
    "transition_power",
    "turn_matrix",
]

LABELS: tuple[str, ...] = ("x", "vx", "y", "vy")
_POS = slice(0, 3, 2)  # x and y in LABELS (indices 0, 2): the measurement matrix C, eq. (3a)
# Stamps within this relative distance of the nominal period reuse the precomputed matrices.
_DT_TOL = 1e-9


def cv_matrix(dt: float) -> np.ndarray:
    """State transition of the uniform-motion (constant-velocity) model, eq. (2a)."""
    return np.array(
        [[1.0, dt, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, dt], [0.0, 0.0, 0.0, 1.0]]
    )


def turn_matrix(turn_rate: float, dt: float) -> np.ndarray:
    """State transition of the coordinated-turn model with fixed turn rate, eq. (2b).

    Positive ``turn_rate`` turns counter-clockwise. Written with ``sinc`` so that
    ``turn_rate = 0`` gives the constant-velocity matrix instead of 0/0.
    """
    wt = turn_rate * dt
    s, c = math.sin(wt), math.cos(wt)
    s_w = dt * float(np.sinc(wt / math.pi))  # sin(wT) / w
    c_w = dt * math.sin(wt / 2.0) * float(np.sinc(wt / (2.0 * math.pi)))  # (1 - cos(wT)) / w
    return np.array(
        [
            [1.0, s_w, 0.0, -c_w],
            [0.0, c, 0.0, -s],
            [0.0, c_w, 1.0, s_w],
            [0.0, s, 0.0, c],
        ]
    )


def noise_gain(dt: float) -> np.ndarray:
    """Process-noise gain ``Bw`` of eq. (2c) for state ``(x, vx, y, vy)``."""
    return np.array([[dt, 0.0], [1.0, 0.0], [0.0, dt], [0.0, 1.0]])


def process_noise(dt: float, q_var: float, period: float) -> np.ndarray:
    """Process-noise covariance ``Bw Q Bw^T`` (eqs. 1a, 2c-2d) for a step of ``dt`` seconds.

    Parameters
    ----------
    dt : float
        Step length (s), >= 0.
    q_var : float
        Variance of each component of ``w`` over one nominal period (m^2/s^2).
    period : float
        Nominal period ``T`` (s) at which ``q_var`` applies; the variance scales with
        ``dt / period``.

    Returns
    -------
    np.ndarray
        Shape (4, 4).
    """
    bw = noise_gain(dt)
    return (q_var * dt / period) * (bw @ bw.T)


def transition_power(p_ab: float, p_ba: float, s: float) -> np.ndarray:
    """Two-mode Markov transition matrix over ``s`` periods.

    ``Pi = [[1 - a, a], [b, 1 - b]]`` (row = from, column = to) has eigenvalues 1 and
    ``lam = 1 - a - b``; ``Pi**s = (1 / (a + b)) [[b + a lam**s, a (1 - lam**s)],
    [b (1 - lam**s), a + b lam**s]]``, defined for real ``s >= 0`` when ``lam >= 0``.
    """
    a, b = p_ab, p_ba
    if a + b == 0.0:
        return np.eye(2)
    decay = (1.0 - a - b) ** s
    return np.array([[b + a * decay, a - a * decay], [b - b * decay, a + b * decay]]) / (a + b)


def _prior_from_world(world: World | None, p0: float) -> tuple[np.ndarray, np.ndarray]:
    """Vague prior before the first measurement: centre of the bounds, uniform-sized spread."""
    mean = np.zeros(4)
    var = np.full(4, p0)
    if world is not None and np.shape(world.bounds)[:1] == (2,):
        bounds = np.asarray(world.bounds, dtype=float)
        mean[_POS] = bounds.mean(axis=1)
        var[_POS] += (bounds[:, 1] - bounds[:, 0]) ** 2 / 12.0
    return mean, np.diag(var)


class MotionNoiseParams(ParamSchema):
    """Process noise of the motion models, shared by the estimators and the predictors."""

    period: float = param(
        0.05, gt=0, doc="Nominal filter period T (s) at which q_sigma applies (REFERENCE A)."
    )
    q_sigma: float = param(
        5e-3, ge=0, doc="Process-noise std of each velocity increment per period (m/s)."
    )


class TurnModelParams(ParamSchema):
    """The coordinated-turn model (paper eq. 2), shared by the IMM estimator and predictor."""

    turn_rate: float = param(
        0.1,
        ge=-math.pi,
        le=math.pi,
        doc="Fixed turn rate w of the turn model (rad/s, positive = counter-clockwise).",
    )
    turn_q_factor: float = param(
        2.0, ge=0, doc="Turn model's Qw as a multiple of q_sigma^2 (2014 code: 2)."
    )


class _CommonParams(MotionNoiseParams):
    meas_var: float = param(0.25, gt=0, doc="Measurement-noise variance V per axis (m^2).")
    p0: float = param(5.0, gt=0, doc="Initial state variance: P0 = p0 * I.")


class KalmanCV(Estimator):
    """Single-model constant-velocity Kalman filter (the paper's single-model baseline).

    State ``(x, vx, y, vy)``, model eq. (1a) with ``A = A_U`` (eq. 2a), measurement eq. (1b)
    with ``C`` of eq. (3a). See the module docstring for time handling and initialisation.
    """

    name: ClassVar[str] = "kf-cv"
    requires: ClassVar[frozenset[str]] = frozenset({"measurement:position2d"})
    provides: ClassVar[frozenset[str]] = frozenset({"estimate:position-velocity2d"})

    class Params(_CommonParams):
        pass

    def __init__(self, **params: object) -> None:
        super().__init__(**params)
        p = self.params
        self._F = cv_matrix(p.period)
        self._Q = process_noise(p.period, p.q_sigma**2, p.period)
        self._R = p.meas_var * np.eye(2)
        self._world: World | None = None
        self._clear()

    def _clear(self) -> None:
        self._t: float | None = None
        self._x = np.zeros(4)
        self._P = self.params.p0 * np.eye(4)

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Forget the previous episode (the filter is deterministic; ``rng`` is unused)."""
        self._world = world
        self._clear()

    def _matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        if abs(dt - p.period) <= _DT_TOL * p.period:
            return self._F, self._Q
        return cv_matrix(dt), process_noise(dt, p.q_sigma**2, p.period)

    def update(self, observation: Observation) -> Estimate:
        """Predict to ``observation.t`` and, unless ``observation.z`` is None, update.

        Parameters
        ----------
        observation : Observation
            Reading with time stamp ``t`` and position ``z`` (shape (2,)) or None.

        Returns
        -------
        Estimate
            Posterior (or, on a dropout, predicted) mean and covariance at ``observation.t``.
            Before the first measurement: a vague prior at the centre of the world bounds.

        Raises
        ------
        ValueError
            If the stamp is earlier than the previous one (out-of-sequence readings).
        """
        t, z = float(observation.t), observation.z
        if self._t is None:
            if z is None:
                mean, cov = _prior_from_world(self._world, self.params.p0)
                return Estimate(t=t, mean=mean, cov=cov, labels=LABELS)
            self._t = t
            self._x = np.array([z[0], 0.0, z[1], 0.0], dtype=float)
            self._P = self.params.p0 * np.eye(4)
            return self._estimate()
        dt = t - self._t
        if dt < 0:
            raise ValueError(f"observation at t={t} is earlier than the previous one ({self._t})")
        if dt > 0:
            F, Q = self._matrices(dt)
            self._x = F @ self._x
            self._P = F @ self._P @ F.T + Q
            self._t = t
        if z is not None:
            self._correct(np.asarray(z, dtype=float))
        return self._estimate()

    def _correct(self, z: np.ndarray) -> None:
        x, P = self._x, self._P
        PHt = P[:, _POS]
        S = PHt[_POS, :] + self._R
        K = PHt @ _inv2(S)
        self._x = x + K @ (z - x[_POS])
        P = P - K @ PHt.T
        self._P = 0.5 * (P + P.T)

    def _estimate(self) -> Estimate:
        return Estimate(t=self._t, mean=self._x.copy(), cov=self._P.copy(), labels=LABELS)


def _inv2(S: np.ndarray) -> np.ndarray:
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    return np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det


class IMMEstimator(Estimator):
    """Interacting multiple model estimator: constant velocity + coordinated turn.

    Mode 0 ``"cv"`` uses ``A_U`` (eq. 2a) with ``Qw = q_sigma**2 I``; mode 1 ``"turn"`` uses
    ``A_T`` (eq. 2b) with the fixed ``turn_rate`` and ``Qw = turn_q_factor * q_sigma**2 I``
    (the 2014 code's 2.5e-5 and 5e-5; ``turn_q_factor = 1`` is the paper's text, which
    says both models share ``Bw`` and ``w``). Each cycle: mixing (interaction), per-mode
    prediction and update (eqs. 1-3), mode probabilities ``mu_j = (1/c) L_j sum_i p_ij mu_i``
    and the combined estimate ``z = sum_j mu_j z_j``. The returned :class:`Estimate` carries
    the combined moments plus ``mode_probs``, ``mode_means`` and ``mode_covs``
    (mode-conditioned posteriors) for IMM prediction.
    """

    name: ClassVar[str] = "imm"
    requires: ClassVar[frozenset[str]] = frozenset({"measurement:position2d"})
    provides: ClassVar[frozenset[str]] = frozenset(
        {"estimate:position-velocity2d", "estimate:modes"}
    )
    mode_names: ClassVar[tuple[str, ...]] = ("cv", "turn")

    class Params(_CommonParams, TurnModelParams):
        p_cv_to_turn: float = param(
            0.01, ge=0, le=0.5, doc="Probability of switching cv -> turn per period."
        )
        p_turn_to_cv: float = param(
            0.01, ge=0, le=0.5, doc="Probability of switching turn -> cv per period."
        )
        mu0_turn: float = param(0.5, ge=0, le=1, doc="Initial probability of the turn mode.")

    def __init__(self, **params: object) -> None:
        super().__init__(**params)
        p = self.params
        self._q_vars = (p.q_sigma**2, p.turn_q_factor * p.q_sigma**2)
        self._nominal = self._models(p.period)
        self._cache_dt = -1.0
        self._cache = self._nominal
        self._R = p.meas_var * np.eye(2)
        self._mu0 = np.array([1.0 - p.mu0_turn, p.mu0_turn])
        # preallocated work arrays (2 modes, 4 states)
        self._x = np.zeros((2, 4))
        self._P = np.zeros((2, 4, 4))
        self._mu_s = (1.0 - p.mu0_turn, p.mu0_turn)  # mode probabilities as Python floats
        self._adj_sign = np.array([[1.0, -1.0], [-1.0, 1.0]])
        self._xm = np.zeros((2, 4))
        self._Pm = np.zeros((2, 4, 4))
        self._tmp = np.zeros((2, 4, 4))
        self._world: World | None = None
        self._clear()

    def _models(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        p = self.params
        F = np.stack([cv_matrix(dt), turn_matrix(p.turn_rate, dt)])
        Q = np.stack([process_noise(dt, q, p.period) for q in self._q_vars])
        M = transition_power(p.p_cv_to_turn, p.p_turn_to_cv, dt / p.period)
        return F, np.ascontiguousarray(F.transpose(0, 2, 1)), Q, M

    def _matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        period = self.params.period
        if abs(dt - period) <= _DT_TOL * period:
            return self._nominal
        if dt != self._cache_dt:  # e.g. a sensor rate other than 1/period: compute once
            self._cache_dt, self._cache = dt, self._models(dt)
        return self._cache

    def _clear(self) -> None:
        self._t: float | None = None
        self._mu_s = (float(self._mu0[0]), float(self._mu0[1]))
        self._x[:] = 0.0
        self._P[:] = self.params.p0 * np.eye(4)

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
            Combined mean and covariance, mode probabilities and mode-conditioned moments at
            ``observation.t``. On a dropout the mode probabilities are the predicted ones
            (``mu @ Pi``). Before the first measurement: a vague prior at the centre of the
            world bounds with the initial mode probabilities.

        Raises
        ------
        ValueError
            If the stamp is earlier than the previous one (out-of-sequence readings).
        """
        t, z = float(observation.t), observation.z
        if self._t is None:
            if z is None:
                mean, cov = _prior_from_world(self._world, self.params.p0)
                return Estimate(
                    t=t,
                    mean=mean,
                    cov=cov,
                    labels=LABELS,
                    mode_probs=self._mu0.copy(),
                    mode_names=self.mode_names,
                    mode_means=np.stack([mean, mean]),
                    mode_covs=np.stack([cov, cov]),
                )
            self._t = t
            self._x[:, 0] = z[0]
            self._x[:, 1] = 0.0
            self._x[:, 2] = z[1]
            self._x[:, 3] = 0.0
            return self._estimate()
        dt = t - self._t
        if dt < 0:
            raise ValueError(f"observation at t={t} is earlier than the previous one ({self._t})")
        if dt > 0:
            self._predict(*self._matrices(dt))
            self._t = t
        if z is not None:
            self._correct(z)
        return self._estimate()

    def _predict(self, F: np.ndarray, Ft: np.ndarray, Q: np.ndarray, M: np.ndarray) -> None:
        # Two modes: scalar arithmetic for the probabilities is far cheaper than numpy calls.
        x, P, xm, Pm, tmp = self._x, self._P, self._xm, self._Pm, self._tmp
        mu0, mu1 = self._mu_s
        (m00, m01), (m10, m11) = M.tolist()
        # interaction: cbar_j = sum_i p_ij mu_i, omega_ij = p_ij mu_i / cbar_j
        c0 = m00 * mu0 + m10 * mu1
        c1 = m01 * mu0 + m11 * mu1
        w00, w10 = (m00 * mu0 / c0, m10 * mu1 / c0) if c0 > 0.0 else (1.0, 0.0)
        w01, w11 = (m01 * mu0 / c1, m11 * mu1 / c1) if c1 > 0.0 else (0.0, 1.0)
        wt = np.array([[w00, w10], [w01, w11]])  # wt[j, i] = omega_ij
        np.matmul(wt, x, out=xm)
        # mixed covariance sum_i omega_ij (P_i + d d^T) with d = x_i - x0_j; for two modes
        # the spread term is omega_0j omega_1j (x_0 - x_1)(x_0 - x_1)^T
        delta = x[0] - x[1]
        np.matmul(wt, P.reshape(2, 16), out=Pm.reshape(2, 16))
        Pm += np.array([w00 * w10, w01 * w11])[:, None, None] * (delta[:, None] * delta)
        # per-mode prediction, eq. (1a)
        np.matmul(F, xm[:, :, None], out=x[:, :, None])
        np.matmul(F, Pm, out=tmp)
        np.matmul(tmp, Ft, out=P)
        P += Q
        self._mu_s = (c0, c1)

    def _correct(self, z: np.ndarray) -> None:
        x, P = self._x, self._P
        PHt = P[:, :, _POS]  # (2, 4, 2) view
        S = PHt[:, _POS, :] + self._R  # (2, 2, 2)
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] ** 2  # S is symmetric
        Si = S[:, ::-1, ::-1] * self._adj_sign  # adjugate of a symmetric 2 x 2
        Si /= det[:, None, None]
        y = (np.asarray(z, dtype=float) - x[:, _POS])[:, :, None]  # innovations (2, 2, 1)
        K = PHt @ Si  # (2, 4, 2)
        x += (K @ y)[:, :, 0]
        P -= K @ PHt.transpose(0, 2, 1)
        P += P.transpose(0, 2, 1)
        P *= 0.5
        # log-likelihoods (the common -log(2 pi) cancels); mu_j ∝ cbar_j L_j
        (q0, q1) = (y.transpose(0, 2, 1) @ Si @ y).ravel().tolist()
        d0, d1 = det.tolist()
        l0 = -0.5 * (q0 + math.log(d0))
        l1 = -0.5 * (q1 + math.log(d1))
        top = max(l0, l1)
        mu0, mu1 = self._mu_s
        mu0 *= math.exp(l0 - top)
        mu1 *= math.exp(l1 - top)
        total = mu0 + mu1
        self._mu_s = (mu0 / total, mu1 / total)

    def _estimate(self) -> Estimate:
        x, P = self._x, self._P
        mu0, mu1 = self._mu_s
        mean = mu0 * x[0] + mu1 * x[1]
        delta = x[0] - x[1]
        cov = mu0 * P[0] + mu1 * P[1] + (mu0 * mu1) * (delta[:, None] * delta)
        return Estimate(
            t=self._t,
            mean=mean,
            cov=cov,
            labels=LABELS,
            mode_probs=np.array(self._mu_s),
            mode_names=self.mode_names,
            mode_means=x.copy(),
            mode_covs=P.copy(),
        )


@hookimpl
def hristudy_register_components(registry: Registry) -> None:
    """Register the shipped estimators."""
    registry.add(KalmanCV)
    registry.add(IMMEstimator)
