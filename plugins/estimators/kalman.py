"""The single-model constant-velocity Kalman filter and the parameters all estimators share.

The human-accompanying robot paper (``seeds/000_*``): the state is ``(x, vx, y, vy)``
(eq. 1a), only the position is measured (eqs. 1b, 3a-3b). The IMMs are in :mod:`.imm`, the
motion models in :mod:`.models`.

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
from typing import ClassVar

import numpy as np

from hristudy.core.components import Estimator
from hristudy.core.params import ParamSchema, param
from hristudy.core.types import Estimate, Observation, Participant, World

from .models import LABELS, Mode, MotionModel, cv_matrix, process_noise

__all__ = ["KalmanCV", "MotionNoiseParams", "TurnModelParams"]

_POS = slice(0, 3, 2)  # x and y in LABELS (indices 0, 2): the measurement matrix C, eq. (3a)
# Stamps within this relative distance of the nominal period reuse the precomputed matrices.
_DT_TOL = 1e-9


def prior_from_world(
    world: World | None, p0: float, dim: int = 4, rate_p0: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Vague prior before the first measurement: centre of the bounds, uniform-sized spread."""
    mean = np.zeros(dim)
    var = np.full(dim, p0)
    if dim == 5:
        var[4] = rate_p0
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
        self._nominal = (self._F, self._F.T, self._Q)
        self._cache_dt, self._cache = -1.0, self._nominal
        self._R = p.meas_var * np.eye(2)
        self._R_list = self._R.ravel().tolist()
        self._world: World | None = None
        self.model = MotionModel(LABELS, p.period, (Mode("cv", "cv", p.q_sigma**2),))
        """The motion model filtered with (also in every ``Estimate.model``)."""
        self._clear()

    def _clear(self) -> None:
        self._t: float | None = None
        self._x = np.zeros(4)
        self._P = self.params.p0 * np.eye(4)

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Forget the previous episode (the filter is deterministic; ``rng`` is unused)."""
        self._world = world
        self._clear()

    def _matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(F, F^T, Q)`` for a step of ``dt``: the nominal ones, or built once per new dt."""
        p = self.params
        if abs(dt - p.period) <= _DT_TOL * p.period:
            return self._nominal
        if dt != self._cache_dt:
            F = cv_matrix(dt)
            self._cache_dt, self._cache = dt, (F, F.T, process_noise(dt, p.q_sigma**2, p.period))
        return self._cache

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
                mean, cov = prior_from_world(self._world, self.params.p0)
                return Estimate(t=t, mean=mean, cov=cov, labels=LABELS, model=self.model)
            self._t = t
            self._x = np.array([z[0], 0.0, z[1], 0.0], dtype=float)
            self._P = self.params.p0 * np.eye(4)
            return self._estimate()
        dt = t - self._t
        if dt < 0:
            raise ValueError(f"observation at t={t} is earlier than the previous one ({self._t})")
        if dt > 0:
            F, Ft, Q = self._matrices(dt)
            self._x = F @ self._x
            self._P = F @ self._P @ Ft + Q
            self._t = t
        if z is not None:
            self._correct(np.asarray(z, dtype=float))
        return self._estimate()

    def _correct(self, z: np.ndarray) -> None:
        # the 2 x 2 innovation covariance S = C P C^T + R and its closed-form inverse in Python
        # floats: the same operations, in the same order, as the array form
        # [[S11, -S01], [-S10, S00]] / det
        x, P = self._x, self._P
        z0, z1 = z.tolist()
        r00, r01, r10, r11 = self._R_list
        (s00, s01), (s10, s11) = P[_POS, _POS].tolist()
        s00, s01, s10, s11 = s00 + r00, s01 + r01, s10 + r10, s11 + r11
        det = s00 * s11 - s01 * s10
        Si = np.array([s11 / det, -s01 / det, -s10 / det, s00 / det]).reshape(2, 2)
        x0, _, x2, _ = x.tolist()
        PHt = P[:, _POS]
        K = PHt @ Si
        self._x = x + K @ np.array([z0 - x0, z1 - x2])
        P = P - K @ PHt.T
        self._P = 0.5 * (P + P.T)

    def _estimate(self) -> Estimate:
        return Estimate(
            t=self._t, mean=self._x.copy(), cov=self._P.copy(), labels=LABELS, model=self.model
        )
