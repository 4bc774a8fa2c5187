"""Unicycle model (paper eq. 5), robot limits and the human reference over the MPC horizon."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hristudy.core.types import Estimate, Prediction

try:  # the function np.interp calls for real data, without its Python wrapper (same values)
    from numpy._core.multiarray import interp as _interp
except ImportError:  # numpy < 2
    from numpy.core.multiarray import interp as _interp

__all__ = [
    "Limits",
    "chance_margin",
    "human_reference",
    "label_indices",
    "limits_from",
    "rollout",
    "world_limits",
]


@dataclass(frozen=True)
class Limits:
    """Actuator limits and body radii of the robot and the human."""

    accel: tuple[float, float]
    turn_rate: tuple[float, float]
    robot_radius: float
    human_radius: float


def _pair(value: Any) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not lo <= hi:
        raise ValueError(f"bounds must be (low, high) with low <= high, got {value!r}")
    return lo, hi


def world_limits(info: Mapping[str, Any], accel, turn_rate, robot_radius, human_radius) -> Limits:
    """Robot limits of ``world.info`` where it has them, else the given values (``greedy``)."""
    return Limits(
        accel=_pair(info.get("accel_bounds", accel)),
        turn_rate=_pair(info.get("turn_rate_bounds", turn_rate)),
        robot_radius=float(info.get("robot_radius", robot_radius)),
        human_radius=float(info.get("human_radius", human_radius)),
    )


DEFAULT_ACCEL = (-3.0, 1.0)  # REFERENCE A, when neither world nor planner gives bounds


def limits_from(
    info: Mapping[str, Any],
    accel: tuple[float | None, float | None],
    turn_rate_max: float,
    robot_radius: float,
    human_radius: float,
    source: str = "turn_rate_max",
) -> Limits:
    """Robot limits from the world, tightened by the planner's; looser is an error.

    The world (``world.info`` keys ``accel_bounds``, ``turn_rate_bounds``, ``robot_radius``,
    ``human_radius``) says what the robot can do. A planner value that is not None replaces
    the world's when it lies within it (a planner may choose to use less); outside it, the
    planner's value cannot take effect, and that is an error rather than a silent clip.

    Raises
    ------
    ValueError
        If a planner bound lies outside the world's (names ``source`` for the turn rate).
    """
    w_acc = info.get("accel_bounds")
    w_acc = _pair(w_acc) if w_acc is not None else None
    lo = accel[0] if accel[0] is not None else (w_acc or DEFAULT_ACCEL)[0]
    hi = accel[1] if accel[1] is not None else (w_acc or DEFAULT_ACCEL)[1]
    if w_acc is not None and (lo < w_acc[0] - 1e-12 or hi > w_acc[1] + 1e-12):
        raise ValueError(
            f"acceleration bounds ({lo:g}, {hi:g}) lie outside the world's accel_bounds "
            f"{w_acc}: they cannot take effect; widen the world's or leave accel_min/max unset"
        )
    turn = (-float(turn_rate_max), float(turn_rate_max))
    w_turn = info.get("turn_rate_bounds")
    if w_turn is not None:
        w_turn = _pair(w_turn)
        if turn[0] < w_turn[0] - 1e-12 or turn[1] > w_turn[1] + 1e-12:
            raise ValueError(
                f"{source} = {turn[1]:.4g} rad/s exceeds the world's turn_rate_bounds "
                f"({w_turn[0]:.4g}, {w_turn[1]:.4g}): it cannot take effect; widen the "
                "world's turn-rate bounds (e.g. world turn_rate_min/max) or lower it"
            )
    return Limits(
        accel=_pair((lo, hi)),
        turn_rate=turn,
        robot_radius=float(info.get("robot_radius", robot_radius)),
        human_radius=float(info.get("human_radius", human_radius)),
    )


def rollout(state: np.ndarray, controls: np.ndarray, dt: float) -> np.ndarray:
    """Integrate the unicycle of eq. (5) under piecewise-constant controls.

    Parameters
    ----------
    state : np.ndarray
        ``(x, y, theta, v)``, shape (4,).
    controls : np.ndarray
        ``(a, w)`` per step, shape (n, 2).
    dt : float
        Step (s).

    Returns
    -------
    np.ndarray
        States at steps ``0..n``, shape (n + 1, 4); the position update uses the heading and
        speed at the start of the step (5a), so the path between way points is straight.
    """
    n = len(controls)
    cos, sin = math.cos, math.sin
    x, y, th, v = np.asarray(state, float)[:4].tolist()
    flat = [x, y, th, v]
    for a, w in np.asarray(controls, float).tolist():  # scalar loop: cheap at N <= 50
        x, y = x + v * cos(th) * dt, y + v * sin(th) * dt
        th, v = th + w * dt, v + a * dt
        flat += (x, y, th, v)
    return np.array(flat).reshape(n + 1, 4)


def label_indices(estimate: Estimate, *names: str) -> list[int]:
    """Indices of ``names`` in the estimate's state (default layout ``x, vx, y, vy``).

    Raises
    ------
    ValueError
        If the estimate's labels lack one of ``names``.
    """
    labels = estimate.labels or ("x", "vx", "y", "vy")
    return [labels.index(name) for name in names]


_DEFAULT_LABELS = ("x", "vx", "y", "vy")


def _estimate_state(estimate: Estimate | None) -> tuple[np.ndarray, np.ndarray] | None:
    if estimate is None:
        return None
    m = np.asarray(estimate.mean, float)
    default = estimate.labels == _DEFAULT_LABELS or not estimate.labels
    if default and m.ndim == 1 and len(m) >= 4:
        return m[0:4:2], m[1:4:2]  # x, y and vx, vy of the default layout (read only)
    try:
        return m[label_indices(estimate, "x", "y")], m[label_indices(estimate, "vx", "vy")]
    except ValueError:
        return m[[0, 2]], m[[1, 3]]


def human_reference(
    t: float,
    prediction: Prediction,
    estimate: Estimate | None,
    horizon: int,
    dt: float,
    speed_from: str = "prediction",
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted human positions and speeds at the MPC stages ``t + i dt``, ``i = 0..horizon``.

    The prediction (and the estimate, at its own time) are interpolated linearly in time and
    extrapolated with the last (first) segment's velocity beyond their ends.

    Parameters
    ----------
    t : float
        Control time (s).
    prediction : Prediction
        ``mean`` (H, 2) at ``prediction.t + (k + 1) prediction.dt``.
    estimate : Estimate or None
        Human state estimate (layout named by ``labels``, default ``x, vx, y, vy``).
    horizon : int
        MPC horizon N.
    dt : float
        MPC step (s).
    speed_from : {"prediction", "estimate"}
        Human speed per stage from the differences of the predicted positions, or the
        estimate's velocity norm (constant over the horizon).

    Returns
    -------
    positions : np.ndarray
        Shape (horizon + 1, 2).
    speeds : np.ndarray
        Shape (horizon + 1,).
    """
    mean = np.asarray(prediction.mean, float)[:, :2]
    L = len(mean)
    # the prediction's times after one leading slot for the estimate's (np.concatenate of
    # the two, without converting a list)
    lead = np.empty(L + 1)
    times = lead[1:]
    np.multiply(prediction.dt, np.arange(1, L + 1), out=times)
    times += prediction.t
    est = _estimate_state(estimate)
    if est is not None and estimate.t < times[0] - 1e-9:
        lead[0] = estimate.t
        times = lead
        both = np.empty((L + 1, 2))  # np.vstack([est[0], mean])
        both[0], both[1:] = est[0], mean
        mean = both
    query = t + dt * np.arange(horizon + 1)
    if len(times) == 1:
        vel = est[1] if est is not None else np.zeros(2)
        pos = mean[0] + (query - times[0])[:, None] * vel
    else:
        pos = np.empty((len(query), 2))  # np.column_stack of the two interpolations
        pos[:, 0] = _interp(query, times, mean[:, 0], None, None)
        pos[:, 1] = _interp(query, times, mean[:, 1], None, None)
        # query rises with dt > 0: no stage before (after) the data iff the first (last)
        # is not, and the masks below would select nothing
        inside = dt > 0.0 and query[0] >= times[0] and query[-1] <= times[-1]
        if not inside:
            v_first = (mean[1] - mean[0]) / (times[1] - times[0])
            v_last = (mean[-1] - mean[-2]) / (times[-1] - times[-2])
            before, after = query < times[0], query > times[-1]
            pos[before] = mean[0] + (query[before] - times[0])[:, None] * v_first
            pos[after] = mean[-1] + (query[after] - times[-1])[:, None] * v_last
    if speed_from == "estimate" and est is not None:
        speeds = np.full(horizon + 1, float(np.hypot(*est[1])))
    elif horizon >= 1:
        # np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt: sqrt(dx^2 + dy^2), the two
        # squares added in the order norm's reduction adds them
        d = pos[1:] - pos[:-1]
        d *= d
        speeds = np.empty(len(d) + 1)
        steps = speeds[1:]
        np.add(d[:, 0], d[:, 1], out=steps)
        np.sqrt(steps, out=steps)
        steps /= dt
        speeds[0] = steps[0]
    else:
        speeds = np.zeros(1)
    return pos, speeds


def chance_margin(
    t: float,
    prediction: Prediction,
    estimate: Estimate | None,
    horizon: int,
    dt: float,
    risk: float,
    cap: float,
    contact: float,
    base: float,
) -> np.ndarray:
    """Per-stage safety addition of the chance constraint ``P(||p_r - p_h|| < contact) <= risk``.

    The predicted human position at stage ``i`` is Gaussian with covariance ``S_i`` (the
    prediction's, linearly interpolated in time; the estimate's at its own time). Bounding
    ``S_i <= lambda_max(S_i) I``, the probability that the human lies farther than ``r``
    from its mean is at most ``exp(-r^2 / (2 lambda_max))`` (Rayleigh tail), so keeping the
    robot ``contact + k sqrt(lambda_max)`` from the mean with ``k = sqrt(-2 ln risk)`` keeps
    the probability of a contact (bodies within ``contact``) at most ``risk``: a
    second-order-cone constraint made a deterministic distance with a per-stage margin (as in
    Blackmore's chance-constrained MPC and the ellipse inflation of Zhu & Alonso-Mora 2019).
    The safety rows already keep ``base`` (``d_s`` plus buffer), so the addition is what the
    chance constraint needs beyond that: zero while the human is well predicted, growing where
    the prediction is uncertain (mode mixture spread at turns, dropouts).

    Returns
    -------
    np.ndarray
        ``clip(contact + k sqrt(lambda_max(S_i)) - base, 0, cap)`` for stages ``0..horizon``,
        shape (horizon + 1,).
    """
    k = float(np.sqrt(-2.0 * np.log(risk)))
    out = np.zeros(horizon + 1)
    if prediction.cov is None:
        return out
    cov = np.asarray(prediction.cov, float)[:, :2, :2]
    times = prediction.t + prediction.dt * np.arange(1, len(cov) + 1)
    if estimate is not None and estimate.cov is not None and estimate.t < times[0] - 1e-9:
        idx = label_indices(estimate, "x", "y")
        c0 = np.asarray(estimate.cov, float)[np.ix_(idx, idx)]
        times = np.concatenate([[estimate.t], times])
        cov = np.concatenate([c0[None], cov])
    # largest eigenvalue of each symmetric 2 x 2 covariance, closed form
    a, b, c = cov[:, 0, 0], 0.5 * (cov[:, 0, 1] + cov[:, 1, 0]), cov[:, 1, 1]
    lam = 0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b**2)
    query = t + dt * np.arange(horizon + 1)
    lam_q = np.interp(query, times, lam)  # held constant beyond the prediction's ends
    need = contact + k * np.sqrt(np.maximum(lam_q, 0.0)) - base
    np.clip(need, 0.0, cap, out=out)
    return out
