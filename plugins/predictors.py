"""Human-motion predictors over a horizon: CV extrapolation, IMM mode-weighted, ARMA.

All three return a :class:`~hristudy.core.types.Prediction` with ``mean`` (H, 2) positions
and ``cov`` (H, 2, 2), step ``k`` at ``t + (k + 1) * step`` where ``t`` is the control time.
When the estimate is older than ``t`` (sensor latency, dropouts) they first extrapolate from
``estimate.t`` to ``t`` with the same model.

- ``cv``: the paper's single-model extrapolation, eq. (9), with the covariance propagated
  through the constant-velocity model and its process noise (eqs. 1a, 2a, 2c-2d).
- ``imm``: the paper's IMM prediction, eq. (4): each mode's posterior is propagated with its
  own model, taken from ``Estimate.model`` (the estimator's :class:`~.estimators.MotionModel`,
  so the predictor never repeats the estimator's parameters), and the positions are combined
  with the mode probabilities. As in eq. (4a) the mode probabilities are the current ones
  ``mu_j(k)``, held fixed over the horizon (the paper neither re-mixes nor propagates them);
  ``mode_probs = "markov"`` propagates them through the transition matrix. The combined
  covariance is the moment-matched mixture ``sum_j mu_j (P_j + (x_j - x)(x_j - x)^T)``.
- ``arma``: the paper's future work. ARIMA(p, 1, q) with drift per coordinate on the recent
  estimated positions, resampled at the prediction step (statsmodels).

The ``cv`` and ``arma`` predictors' process noise of a step of ``dt`` seconds is
:func:`~.estimators.process_noise` (``q_sigma**2`` per nominal ``period``, scaled by
``dt / period``), the construction the estimators use.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections import deque
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np

from hristudy.core.components import Predictor
from hristudy.core.hookspecs import hookimpl
from hristudy.core.params import ParamSchema, param
from hristudy.core.types import Estimate, Participant, Prediction, World

from .estimators import LABELS, MotionModel, MotionNoiseParams, cv_matrix, process_noise

if TYPE_CHECKING:
    from hristudy.core.registry import Registry

__all__ = ["ARMAPredictor", "CVPredictor", "IMMPredictor"]

_POS = slice(0, 3, 2)  # x, y in LABELS order
_TIME_TOL = 1e-9


def _state_index(estimate: Estimate) -> np.ndarray | None:
    """Indices that reorder the estimate's state to ``(x, vx, y, vy)``; None if it is in order."""
    return _order(tuple(estimate.labels or LABELS))


@functools.lru_cache(maxsize=64)
def _order(labels: tuple[str, ...]) -> np.ndarray | None:
    try:
        idx = np.array([labels.index(name) for name in LABELS])
    except ValueError:
        raise ValueError(
            f"estimate labels {labels!r} lack one of {LABELS!r}; the predictors need a "
            "position-velocity estimate (estimate:position-velocity2d)"
        ) from None
    idx.flags.writeable = False  # shared by every caller
    return None if labels == LABELS else idx


def _reorder(estimate: Estimate) -> tuple[np.ndarray, np.ndarray]:
    """The estimate's mean (4,) and covariance (4, 4) in ``(x, vx, y, vy)`` order."""
    idx = _state_index(estimate)
    mean = np.asarray(estimate.mean, dtype=float)
    cov = np.asarray(estimate.cov, dtype=float)
    if idx is None:  # already in order: the arrays themselves (never written to)
        return mean, cov
    return mean[idx], cov[np.ix_(idx, idx)]


def _lead_time(estimate: Estimate, t: float) -> float:
    lead = t - estimate.t
    if lead < -_TIME_TOL:
        raise ValueError(f"estimate at t={estimate.t} is later than the control time t={t}")
    return max(lead, 0.0)


class _HorizonParams(MotionNoiseParams):
    step: float = param(0.5, gt=0, doc="Horizon step (s) (REFERENCE A: 0.5 s).")
    horizon: int = param(5, ge=1, le=10_000, doc="Number of horizon steps (REFERENCE A: 5).")


def _propagate(
    x: np.ndarray,
    P: np.ndarray,
    lead: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
    step: tuple[np.ndarray, np.ndarray, np.ndarray],
    horizon: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Propagate ``x`` (d,), ``P`` (d, d) or stacked modes (m, d), (m, d, d) over the lead,
    then ``horizon`` steps.

    ``lead`` (None: no lead step) and ``step`` are ``(F, F^T, Q)``, each (d, d) or (m, d, d)
    as ``P``. Returns the positions (horizon, [m,] 2) and their covariances
    (horizon, [m,] 2, 2). One mode is propagated as a plain vector and matrix (fewer numpy
    calls; the same BLAS products as a stack of one, bit for bit, tested).
    """
    F, Ft, Q = step
    one = x.ndim == 1
    if lead is not None:
        F_lead, Ft_lead, Q_lead = lead
        x = F_lead @ x if one else (F_lead @ x[:, :, None])[:, :, 0]
        P = F_lead @ P @ Ft_lead + Q_lead
    pos = np.empty((horizon, *x.shape[:-1], 2))
    Ps = np.empty((horizon, *x.shape[:-1], 2, 2))
    for k in range(horizon):
        x = F @ x if one else (F @ x[:, :, None])[:, :, 0]
        P = F @ P @ Ft + Q
        pos[k], Ps[k] = x[..., _POS], P[..., _POS, _POS]
    return pos, Ps


@functools.lru_cache(maxsize=64)  # a lead time takes the same few values all episode
def _cv_step(dt: float, q_var: float, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(F, F^T, Q)`` of the constant-velocity model over ``dt``, each (4, 4), read only
    (shared by every caller)."""
    F = cv_matrix(dt)
    Q = process_noise(dt, q_var, period)
    for a in (F, Q):
        a.flags.writeable = False
    return F, F.T, Q


class CVPredictor(Predictor):
    """Constant-velocity extrapolation, eq. (9), with covariance through the CV model.

    ``z(k+i+1) = z(k+i) + v(k+i) T``, ``v(k+i+1) = v(k+i)`` starting from the estimate
    (eqs. 9a-9d) with ``T = step``; ``P <- A_U P A_U^T + Bw Qw Bw^T`` per step.
    """

    name: ClassVar[str] = "cv"
    requires: ClassVar[frozenset[str]] = frozenset({"estimate:position-velocity2d"})
    provides: ClassVar[frozenset[str]] = frozenset({"prediction:mean", "prediction:cov"})

    class Params(_HorizonParams):
        pass

    def __init__(self, **params: object) -> None:
        super().__init__(**params)
        p = self.params
        self._step = _cv_step(p.step, p.q_sigma**2, p.period)

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Nothing to forget: the predictor is stateless."""

    def predict(self, estimate: Estimate, t: float) -> Prediction:
        """Extrapolate the estimate to ``t`` and over the horizon.

        Parameters
        ----------
        estimate : Estimate
            A position-velocity estimate (labels ``x, vx, y, vy`` in any order).
        t : float
            Control time (s), ``>= estimate.t``.

        Returns
        -------
        Prediction
            ``mean`` (horizon, 2) and ``cov`` (horizon, 2, 2).
        """
        p = self.params
        x, P = _reorder(estimate)
        lead = _lead_time(estimate, t)
        lead_step = _cv_step(lead, p.q_sigma**2, p.period)
        pos, Ps = _propagate(x, P, lead_step, self._step, p.horizon)
        return Prediction(t=float(t), dt=p.step, mean=pos, cov=Ps)


class IMMPredictor(Predictor):
    """IMM mode-weighted prediction, eq. (4), with the estimator's own motion model.

    Each mode's posterior (``Estimate.mode_means`` / ``mode_covs``) is propagated with the
    mode's model from ``Estimate.model`` (the :class:`~.estimators.MotionModel` the estimator
    filtered with: ``"cv"`` eq. 2a, ``"ct"`` eq. 2b, ``"ct-rate"`` the turn-rate state by the
    unscented transform), starting from the estimate (eq. 4b). The positions are combined
    with the mode probabilities (eq. 4a): held fixed over the horizon as in the paper
    (``mode_probs = "fixed"``), or propagated through the model's mode transition matrix
    (``"markov"``, beyond the paper: ``mu(k + i) = mu(k) Pi^(i step / period)``).
    The predictor has no model parameters of its own, so it cannot disagree with the estimator.
    """

    name: ClassVar[str] = "imm"
    requires: ClassVar[frozenset[str]] = frozenset(
        {"estimate:position-velocity2d", "estimate:modes"}
    )
    provides: ClassVar[frozenset[str]] = frozenset({"prediction:mean", "prediction:cov"})

    class Params(ParamSchema):
        step: float = param(0.5, gt=0, doc="Horizon step (s) (REFERENCE A: 0.5 s).")
        horizon: int = param(5, ge=1, le=10_000, doc="Number of horizon steps (REFERENCE A: 5).")
        mode_probs: Literal["fixed", "markov"] = param(
            "fixed",
            doc="Mode weights over the horizon: the current ones (eq. 4a) or propagated "
            "through the mode transition matrix.",
        )

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Nothing to forget: the predictor is stateless."""

    def predict(self, estimate: Estimate, t: float) -> Prediction:
        """Propagate every mode with ``estimate.model``, then combine (eq. 4a).

        Parameters
        ----------
        estimate : Estimate
            An estimate with ``mode_probs``, ``mode_means``, ``mode_covs`` and ``model`` (a
            :class:`~.estimators.MotionModel`), e.g. from ``imm``, ``imm3`` or ``imm-ukf``.
        t : float
            Control time (s), ``>= estimate.t``.

        Returns
        -------
        Prediction
            ``mean`` (horizon, 2) and ``cov`` (horizon, 2, 2) of the moment-matched mixture.
        """
        model = estimate.model
        if (
            estimate.mode_probs is None
            or estimate.mode_means is None
            or estimate.mode_covs is None
            or not isinstance(model, MotionModel)
        ):
            raise ValueError(
                "predictor 'imm' needs an estimate with mode probabilities, mode-conditioned "
                "moments and its motion model (estimate:modes, Estimate.model), e.g. from "
                "estimator 'imm'"
            )
        if tuple(estimate.mode_names or ()) != model.mode_names:
            raise ValueError(
                f"estimate modes {estimate.mode_names!r} differ from its model's "
                f"{model.mode_names!r}"
            )
        p = self.params
        mu = np.asarray(estimate.mode_probs, dtype=float)
        x = np.asarray(estimate.mode_means, dtype=float)  # read only: propagate() copies
        P = np.asarray(estimate.mode_covs, dtype=float)
        m = len(mu)
        lead = _lead_time(estimate, t)
        if model.linear:  # all modes at once (the same products as model.propagate's)
            lead_step = model.stacked_step(lead) if lead > 0.0 else None
            pos, Ps = _propagate(x, P, lead_step, model.stacked_step(p.step), p.horizon)
        else:
            pos, Ps = self._propagate_modes(model, x, P, lead)
        if p.mode_probs == "markov":
            M = model.mode_transition(p.step)
            weights = np.empty((p.horizon, m))
            w = mu @ model.mode_transition(lead) if lead > 0.0 else mu
            for k in range(p.horizon):
                w = w @ M
                weights[k] = w
        else:
            weights = mu[None].repeat(p.horizon, axis=0)  # far cheaper than np.broadcast_to
        mean = np.einsum("kj,kjd->kd", weights, pos)
        d = pos - mean[:, None, :]
        cov = np.einsum("kj,kjab->kab", weights, Ps) + np.einsum("kj,kja,kjb->kab", weights, d, d)
        return Prediction(t=float(t), dt=p.step, mean=mean, cov=cov)

    def _propagate_modes(
        self, model: MotionModel, x: np.ndarray, P: np.ndarray, lead: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each mode by ``model.propagate`` (any model, e.g. with an unscented mode)."""
        p = self.params
        m = len(x)
        pos = np.empty((p.horizon, m, 2))
        Ps = np.empty((p.horizon, m, 2, 2))
        for j in range(m):
            xj, Pj = x[j], P[j]
            if lead > 0.0:
                xj, Pj = model.propagate(j, xj, Pj, lead)
            for k in range(p.horizon):
                xj, Pj = model.propagate(j, xj, Pj, p.step)
                pos[k, j], Ps[k, j] = xj[_POS], Pj[_POS, _POS]
        return pos, Ps


class ARMAPredictor(Predictor):
    """ARIMA(p, 1, q) with drift per coordinate, on the recent estimated positions.

    The predictor keeps the estimated positions it is shown by :meth:`observe`, resamples
    the last ``window`` of them at the horizon step (linear interpolation, ending at the
    latest estimate) and models each coordinate as ARIMA(p, 1, q) with a drift term: an
    ARMA(p, q) on the displacement per step around a mean velocity. Differencing is needed
    because a walking person's position is not stationary (an ARMA on positions reverts to
    its mean, i.e. predicts stopping); the drift makes a straight walk extrapolate linearly.
    The forecast variance per coordinate, plus the estimate's position covariance, is the
    predicted covariance (coordinates independent).

    Parameters are re-estimated every ``refit_every`` calls of :meth:`predict` (Burg's method
    for pure AR models, the default; exact maximum likelihood, warm-started, with an MA part);
    in between the last parameters are applied to the current window.
    Until ``min(min_history, window)`` resampled points exist, or when a fit fails or forecasts a
    non-finite value, the prediction is the ``cv`` predictor's with the same step, horizon
    and noise; ``last_method`` says which was used and ``n_fallbacks`` counts the fallbacks.
    """

    name: ClassVar[str] = "arma"
    requires: ClassVar[frozenset[str]] = frozenset({"estimate:position-velocity2d"})
    provides: ClassVar[frozenset[str]] = frozenset({"prediction:mean", "prediction:cov"})

    class Params(_HorizonParams):
        ar_order: int = param(2, ge=0, le=5, doc="AR order p of the displacement model.")
        ma_order: int = param(
            0, ge=0, le=5, doc="MA order q of the displacement model (> 0: slower MLE fit)."
        )
        window: int = param(
            20, ge=5, le=1000, doc="Resampled history used for fitting (points at 'step')."
        )
        min_history: int = param(
            10, ge=3, le=1000, doc="Resampled points before ARMA replaces CV (capped at window)."
        )
        refit_every: int = param(5, ge=1, doc="Refit the parameters every this many predictions.")

    def __init__(self, **params: object) -> None:
        super().__init__(**params)
        p = self.params
        self._fallback = CVPredictor(
            step=p.step, horizon=p.horizon, period=p.period, q_sigma=p.q_sigma
        )
        self._span = (p.window + 1) * p.step
        self._min_points = min(p.min_history, p.window)
        self._clear()

    def _clear(self) -> None:
        self._history: deque[tuple[float, float, float]] = deque()
        self._fitted: list[np.ndarray] | None = None
        self._since_fit = 0
        self.last_method = ""
        self.n_fallbacks = 0

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Forget the history and the fitted parameters."""
        self._clear()

    def observe(self, estimate: Estimate) -> None:
        """Record the estimated position (drops what is older than the window needs)."""
        mean = _reorder(estimate)[0]
        t = float(estimate.t)
        if self._history and t <= self._history[-1][0]:
            if t < self._history[-1][0]:
                return  # out of order: ignore
            self._history.pop()
        self._history.append((t, float(mean[0]), float(mean[2])))
        while self._history and self._history[0][0] < t - self._span:
            self._history.popleft()

    def predict(self, estimate: Estimate, t: float) -> Prediction:
        """Forecast each coordinate over the horizon, or fall back to CV extrapolation.

        Parameters
        ----------
        estimate : Estimate
            The latest estimate (added to the history if :meth:`observe` did not see it).
        t : float
            Control time (s), ``>= estimate.t``.

        Returns
        -------
        Prediction
            ``mean`` (horizon, 2) and ``cov`` (horizon, 2, 2).
        """
        p = self.params
        lead = _lead_time(estimate, t)
        if not self._history or self._history[-1][0] < estimate.t:
            self.observe(estimate)
        grid = self._resampled(float(estimate.t))
        forecast = None
        if grid is not None and len(grid) >= self._min_points:
            forecast = self._forecast(grid, lead)
        if forecast is None:
            self.last_method = "cv"
            self.n_fallbacks += 1
            return self._fallback.predict(estimate, t)
        self.last_method = "arma"
        mean, var = forecast
        cov_est = _reorder(estimate)[1][_POS, _POS]
        cov = np.zeros((p.horizon, 2, 2))
        cov[:, 0, 0], cov[:, 1, 1] = var[:, 0], var[:, 1]
        return Prediction(t=float(t), dt=p.step, mean=mean, cov=cov + cov_est)

    def _resampled(self, anchor: float) -> np.ndarray | None:
        p = self.params
        times = np.fromiter((h[0] for h in self._history), float, len(self._history))
        n = min(p.window, math.floor((anchor - times[0]) / p.step + _TIME_TOL) + 1)
        if n < 2:
            return None
        grid_t = anchor - p.step * np.arange(n - 1, -1, -1)
        xy = np.array([(h[1], h[2]) for h in self._history])
        return np.column_stack([np.interp(grid_t, times, xy[:, i]) for i in range(2)])

    def _forecast(self, grid: np.ndarray, lead: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Mean and variance (horizon, 2) at lead + (k+1) step past the last grid point."""
        p = self.params
        refit = self._fitted is None or self._since_fit + 1 >= p.refit_every
        self._since_fit = 0 if refit else self._since_fit + 1
        n_ahead = p.horizon + math.ceil(lead / p.step - _TIME_TOL)
        # forecast points are at offsets 1..n_ahead steps; offset 0 is the last grid point
        offsets = lead / p.step + np.arange(1, p.horizon + 1)
        steps = np.arange(n_ahead + 1)
        mean, var = np.empty((p.horizon, 2)), np.empty((p.horizon, 2))
        params = []
        for i in range(2):
            series = grid[:, i] - grid[-1, i]  # relative positions: better conditioned
            if np.ptp(np.diff(series)) < 1e-9:
                self._fitted = None  # (nearly) constant velocity: CV is exact, ARMA degenerate
                return None
            last = None if self._fitted is None else self._fitted[i]
            stored = None if refit else last
            result = _arima(series, p.ar_order, p.ma_order, stored, n_ahead, start=last)
            if result is None:
                self._fitted = None
                return None
            f_mean, f_var, fitted = result
            params.append(fitted)
            mean[:, i] = np.interp(offsets, steps, np.r_[0.0, f_mean]) + grid[-1, i]
            var[:, i] = np.interp(offsets, steps, np.r_[0.0, f_var])
        self._fitted = params
        return mean, var


def _arima(
    series: np.ndarray,
    p: int,
    q: int,
    params: np.ndarray | None,
    n_ahead: int,
    start: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Forecast ``n_ahead`` steps of ARIMA(p, 1, q) with drift; fit first if ``params`` is None.

    Pure AR models (``q == 0``) are fitted by Burg's method on the demeaned displacements
    (drift = their mean): closed form, fast and always stationary. With an MA part the fit is
    statsmodels' exact maximum likelihood, warm-started from ``start``. Either way the forecast
    and its variance come from the state-space model of the levels with those parameters.
    """
    from statsmodels.tsa.arima.model import ARIMA  # heavy import, only when used

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if params is None:
                params = _fit(series, p, q, start)
            model = ARIMA(series, order=(p, 1, q), trend="t")
            result = model.filter(params, cov_type="none")
            forecast = result.get_forecast(n_ahead)
            f_mean = np.asarray(forecast.predicted_mean, dtype=float)
            f_var = np.asarray(forecast.var_pred_mean, dtype=float)
    except Exception:  # any statsmodels failure (singular fit, bad start) -> CV fallback
        return None
    if not (np.all(np.isfinite(f_mean)) and np.all(np.isfinite(f_var))):
        return None
    return f_mean, f_var, np.asarray(params, dtype=float)


def _fit(series: np.ndarray, p: int, q: int, start: np.ndarray | None) -> np.ndarray:
    """Parameters ``[drift, ar..., ma..., sigma2]`` of ARIMA(p, 1, q) with drift."""
    from statsmodels.tsa.arima.model import ARIMA

    if q == 0:
        steps = np.diff(series)
        drift = float(steps.mean())
        if p == 0:
            return np.array([drift, float(np.var(steps))])
        ar = ARIMA(steps - drift, order=(p, 0, 0), trend="n").fit(method="burg")
        return np.r_[drift, ar.params]
    model = ARIMA(series, order=(p, 1, q), trend="t")
    return np.asarray(model.fit(start_params=start, cov_type="none").params, dtype=float)


@hookimpl
def hristudy_register_components(registry: Registry) -> None:
    """Register the shipped predictors."""
    registry.add(CVPredictor)
    registry.add(IMMPredictor)
    registry.add(ARMAPredictor)
