"""Unicycle model (paper eq. 5), robot limits and the human reference over the MPC horizon."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hristudy.core.types import Estimate, Prediction

__all__ = ["Limits", "human_reference", "limits_from", "rollout"]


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


def limits_from(info: Mapping[str, Any], accel, turn_rate, robot_radius, human_radius) -> Limits:
    """Robot limits: the simulator's ``world.info`` when present, else the planner's values."""
    return Limits(
        accel=_pair(info.get("accel_bounds", accel)),
        turn_rate=_pair(info.get("turn_rate_bounds", turn_rate)),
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
    out = np.empty((n + 1, 4))
    out[0] = state[:4]
    for i in range(n):
        x, y, th, v = out[i]
        out[i + 1] = (
            x + v * np.cos(th) * dt,
            y + v * np.sin(th) * dt,
            th + controls[i, 1] * dt,
            v + controls[i, 0] * dt,
        )
    return out


def _estimate_state(estimate: Estimate | None) -> tuple[np.ndarray, np.ndarray] | None:
    if estimate is None:
        return None
    labels = estimate.labels or ("x", "vx", "y", "vy")
    idx = {name: i for i, name in enumerate(labels)}
    m = np.asarray(estimate.mean, float)
    try:
        pos = np.array([m[idx["x"]], m[idx["y"]]])
        vel = np.array([m[idx["vx"]], m[idx["vy"]]])
    except KeyError:
        pos, vel = m[[0, 2]], m[[1, 3]]
    return pos, vel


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
    times = prediction.t + prediction.dt * np.arange(1, len(mean) + 1)
    est = _estimate_state(estimate)
    if est is not None and estimate.t < times[0] - 1e-9:
        times = np.concatenate([[estimate.t], times])
        mean = np.vstack([est[0], mean])
    query = t + dt * np.arange(horizon + 1)
    if len(times) == 1:
        vel = est[1] if est is not None else np.zeros(2)
        pos = mean[0] + (query - times[0])[:, None] * vel
    else:
        pos = np.column_stack([np.interp(query, times, mean[:, j]) for j in range(2)])
        v_first = (mean[1] - mean[0]) / (times[1] - times[0])
        v_last = (mean[-1] - mean[-2]) / (times[-1] - times[-2])
        before, after = query < times[0], query > times[-1]
        pos[before] = mean[0] + (query[before] - times[0])[:, None] * v_first
        pos[after] = mean[-1] + (query[after] - times[-1])[:, None] * v_last
    if speed_from == "estimate" and est is not None:
        speeds = np.full(horizon + 1, float(np.hypot(*est[1])))
    else:
        steps = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
        speeds = np.concatenate([steps[:1], steps]) if len(steps) else np.zeros(1)
    return pos, speeds
