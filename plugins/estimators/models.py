"""Motion models of the human (paper eqs. 1-2; REFERENCE A) as immutable, picklable objects.

An estimator describes the models it filters with by a :class:`MotionModel` and puts it in
``Estimate.model``; the IMM predictor propagates the mode posteriors with exactly that object,
so estimator and predictor cannot disagree about turn rates, noise or mode switching (as
Stone Soup passes one transition model to its predictor and updater).

Modes (:class:`Mode`), state ``(x, vx, y, vy)`` or, with a turn-rate state, ``(x, vx, y, vy, w)``:

- ``"cv"``: uniform motion, eq. (2a);
- ``"ct"``: coordinated turn with a fixed turn rate, eq. (2b);
- ``"ct-rate"``: coordinated turn whose rate is the fifth state (the 2015 follow-up's
  IMM-UKF), nonlinear: propagated by the unscented transform (:func:`unscented_propagate`).

Noise: ``q_var`` is the variance of each velocity increment over one nominal ``period``,
``Q(dt) = Bw(dt) (q_var dt / period) Bw(dt)^T`` (eqs. 1a, 2c-2d), and the turn-rate state
(if any) gains ``rate_var * dt / period``. The mode transition matrix ``Pi`` is per period; a
step of ``dt`` uses ``Pi ** (dt / period)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = [
    "LABELS",
    "LABELS_RATE",
    "Mode",
    "MotionModel",
    "cv_matrix",
    "noise_gain",
    "process_noise",
    "sigma_weights",
    "transition_power",
    "turn_matrix",
    "unscented_propagate",
]

LABELS: tuple[str, ...] = ("x", "vx", "y", "vy")
LABELS_RATE: tuple[str, ...] = ("x", "vx", "y", "vy", "w")
_STEP_CACHE = 256  # entries of MotionModel's per-(mode, dt) matrix cache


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


def _matrix_power(pi: np.ndarray, s: float) -> np.ndarray:
    """``pi ** s`` for a row-stochastic matrix and real ``s >= 0`` (rows renormalised)."""
    if len(pi) == 2:
        return transition_power(float(pi[0, 1]), float(pi[1, 0]), s)
    if abs(s - round(s)) < 1e-12:
        out = np.linalg.matrix_power(pi, round(s))
    else:
        from scipy.linalg import fractional_matrix_power

        out = np.real(fractional_matrix_power(pi, s))
    out = np.clip(out, 0.0, None)
    return out / out.sum(axis=1, keepdims=True)


@lru_cache(maxsize=64)
def sigma_weights(n: int, alpha: float, beta: float, kappa: float) -> tuple:
    """Van der Merwe's scaled sigma-point weights ``(c, Wm, Wc)`` for dimension ``n``.

    ``lambda = alpha^2 (n + kappa) - n``, ``c = n + lambda``; points ``x +- sqrt(c) L_i``
    with ``L`` the Cholesky factor of ``P``; ``Wm_0 = lambda / c``, ``Wc_0 = Wm_0 + 1 -
    alpha^2 + beta``, the other ``2n`` weights ``1 / (2c)`` (as filterpy's
    ``MerweScaledSigmaPoints``).
    """
    lam = alpha**2 * (n + kappa) - n
    c = n + lam
    wm = np.full(2 * n + 1, 0.5 / c)
    wc = wm.copy()
    wm[0] = lam / c
    wc[0] = lam / c + 1.0 - alpha**2 + beta
    return c, wm, wc


_EPS = float(np.finfo(float).eps)


def _sinc(u: np.ndarray) -> np.ndarray:
    """``np.sinc(u)`` for a float array by numpy's own operations (``pi u``, ``eps`` for 0,
    ``sin(y) / y``), bit for bit, without its dispatch and ``finfo`` overhead (tested)."""
    y = np.pi * u
    y = np.where(y, y, _EPS)
    return np.sin(y) / y


def _ct_rate_step(X: np.ndarray, dt: float) -> np.ndarray:
    """Coordinated turn with the rate as fifth state, eq. (2b) with ``w = X[:, 4]``."""
    vx, vy, w = X[:, 1], X[:, 3], X[:, 4]
    wt = w * dt
    s, c = np.sin(wt), np.cos(wt)
    s_w = dt * _sinc(wt / np.pi)
    c_w = dt * np.sin(wt / 2.0) * _sinc(wt / (2.0 * np.pi))
    out = np.empty_like(X)
    out[:, 0] = X[:, 0] + s_w * vx - c_w * vy
    out[:, 1] = c * vx - s * vy
    out[:, 2] = X[:, 2] + c_w * vx + s_w * vy
    out[:, 3] = s * vx + c * vy
    out[:, 4] = w
    return out


def unscented_propagate(
    x: np.ndarray, P: np.ndarray, f, dt: float, Q: np.ndarray, weights: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """Unscented transform of ``(x, P)`` through ``f(X, dt)`` (rows = points), plus ``Q``."""
    c, wm, wc = weights
    n = len(x)
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:  # round-off made P indefinite: symmetric square root
        vals, vecs = np.linalg.eigh(0.5 * (P + P.T))
        L = vecs * np.sqrt(np.clip(vals, 0.0, None))
    S = math.sqrt(c) * L.T  # rows are the scaled columns of L
    X = np.empty((2 * n + 1, n))
    X[0] = x
    X[1 : n + 1] = x + S
    X[n + 1 :] = x - S
    Y = f(X, dt)
    mean = wm @ Y
    D = Y - mean
    cov = (D.T * wc) @ D + Q
    return mean, 0.5 * (cov + cov.T)


@dataclass(frozen=True)
class Mode:
    """One motion model of an estimator.

    Attributes
    ----------
    name : str
        Mode name, e.g. ``"cv"``, ``"turn"``, ``"left"``.
    kind : {"cv", "ct", "ct-rate"}
        Uniform motion (eq. 2a), coordinated turn with ``turn_rate`` (eq. 2b), or coordinated
        turn with the rate as fifth state.
    q_var : float
        Velocity-increment variance per period (m^2/s^2).
    turn_rate : float
        Fixed turn rate of ``"ct"`` (rad/s, positive = counter-clockwise).
    rate_var : float
        Turn-rate increment variance per period ((rad/s)^2) of the fifth state (any kind in
        a five-state model: a ``"cv"`` mode keeps the rate unchanged and unused).
    """

    name: str
    kind: str
    q_var: float
    turn_rate: float = 0.0
    rate_var: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("cv", "ct", "ct-rate"):
            raise ValueError(f"unknown mode kind {self.kind!r}")

    @property
    def linear(self) -> bool:
        """True if the transition is a matrix (everything but ``"ct-rate"``)."""
        return self.kind != "ct-rate"

    def matrix(self, dt: float, dim: int) -> np.ndarray:
        """Transition matrix of a linear mode for a ``dim``-state (4 or 5) model."""
        F = cv_matrix(dt) if self.kind == "cv" else turn_matrix(self.turn_rate, dt)
        if dim == 4:
            return F
        out = np.eye(dim)
        out[:4, :4] = F
        return out

    def noise(self, dt: float, period: float, dim: int) -> np.ndarray:
        """Process noise ``Q(dt)`` for a ``dim``-state model."""
        Q = process_noise(dt, self.q_var, period)
        if dim == 4:
            return Q
        out = np.zeros((dim, dim))
        out[:4, :4] = Q
        out[4, 4] = self.rate_var * dt / period
        return out


@dataclass(frozen=True)
class MotionModel:
    """The motion models an estimator filters with (the object in ``Estimate.model``).

    Attributes
    ----------
    labels : tuple of str
        State layout of every mode (``LABELS`` or ``LABELS_RATE``).
    period : float
        Nominal period (s) of the noise variances and of ``transition``.
    modes : tuple of Mode
        The models, in the order of ``Estimate.mode_probs``.
    transition : tuple of tuple of float
        Per-period mode transition matrix ``Pi[i][j] = P(mode j | mode i)``.
    unscented : tuple of float
        ``(alpha, beta, kappa)`` of the unscented transform used for nonlinear modes.
    """

    labels: tuple[str, ...]
    period: float
    modes: tuple[Mode, ...]
    transition: tuple[tuple[float, ...], ...] = ((1.0,),)
    unscented: tuple[float, float, float] = (1e-3, 2.0, 0.0)
    _pi: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pi = np.array(self.transition, dtype=float)
        m = len(self.modes)
        if pi.shape != (m, m) or np.any(pi < 0) or not np.allclose(pi.sum(axis=1), 1.0):
            raise ValueError(f"transition must be a row-stochastic {m} x {m} matrix, got {pi}")
        if len(self.labels) not in (4, 5) or self.labels[:4] != LABELS:
            raise ValueError(f"labels must be {LABELS} or {LABELS_RATE}, got {self.labels}")
        if any(not mode.linear for mode in self.modes) and len(self.labels) != 5:
            raise ValueError("a 'ct-rate' mode needs the five-state layout (x, vx, y, vy, w)")
        object.__setattr__(self, "_pi", pi)
        # per-(mode, dt) F, F^T and Q (a pure function of dt) built once instead of per step;
        # bounded (lead times vary), not pickled, and not a field (not part of the value)
        object.__setattr__(self, "_steps", {})

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_steps"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        object.__setattr__(self, "__dict__", {**state, "_steps": {}})

    def _step(self, j: int, dt: float) -> tuple:
        """Mode ``j``'s ``(F, F^T, Q)`` for ``dt`` (``F`` None for a nonlinear mode), cached."""
        out = self._steps.get((j, dt))
        if out is None:
            mode = self.modes[j]
            F = mode.matrix(dt, self.dim) if mode.linear else None
            out = self._keep((j, dt), F, mode.noise(dt, self.period, self.dim))
        return out

    def stacked_step(self, dt: float) -> tuple:
        """All modes' ``(F, F^T, Q)`` for ``dt``, each (m, d, d), cached; only for all-linear
        models. ``F^T`` is the transposed view of ``F``, so each mode's products see the very
        operands of :meth:`propagate` (stacked matmul is the per-mode one, bit for bit)."""
        out = self._steps.get(("stacked", dt))
        return out if out is not None else self._keep(("stacked", dt), *self.linear_matrices(dt))

    def _keep(self, key: tuple, F: np.ndarray | None, Q: np.ndarray) -> tuple:
        """Store ``(F, F^T, Q)`` read only (shared by every caller) in the bounded cache."""
        for a in (F, Q):
            if a is not None:
                a.flags.writeable = False
        out = (F, None if F is None else np.swapaxes(F, -1, -2), Q)
        if len(self._steps) >= _STEP_CACHE:
            self._steps.clear()
        self._steps[key] = out
        return out

    @property
    def dim(self) -> int:
        """State dimension (4 or 5)."""
        return len(self.labels)

    @property
    def mode_names(self) -> tuple[str, ...]:
        """Names of the modes."""
        return tuple(m.name for m in self.modes)

    def mode_transition(self, dt: float) -> np.ndarray:
        """``Pi ** (dt / period)``: mode transition over ``dt`` seconds."""
        return _matrix_power(self._pi, dt / self.period)

    def linear_matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Stacked ``F`` (m, d, d) and ``Q`` (m, d, d); only for all-linear models."""
        F = np.stack([m.matrix(dt, self.dim) for m in self.modes])
        Q = np.stack([m.noise(dt, self.period, self.dim) for m in self.modes])
        return F, Q

    @property
    def linear(self) -> bool:
        """True if every mode is linear."""
        return all(m.linear for m in self.modes)

    def propagate(
        self, j: int, x: np.ndarray, P: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Predict mode ``j``'s mean ``x`` (d,) and covariance ``P`` (d, d) by ``dt`` seconds."""
        F, Ft, Q = self._step(j, dt)
        if F is not None:
            return F @ x, F @ P @ Ft + Q
        return unscented_propagate(
            x, P, _ct_rate_step, dt, Q, sigma_weights(self.dim, *self.unscented)
        )
