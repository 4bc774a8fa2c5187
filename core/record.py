"""Time series recorded by the scheduler during an episode, for metrics and storage."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .types import (
    Action,
    Ball,
    Estimate,
    Observation,
    Participant,
    Polygon,
    Prediction,
    Sector,
    Truth,
    World,
)

__all__ = ["EpisodeRecord", "Recorder"]


@dataclass(frozen=True)
class EpisodeRecord:
    """Everything an episode produced, as arrays with the time on the first axis.

    Attributes
    ----------
    t, human, robot, collision : np.ndarray
        Ground truth at every simulator step: times (N,), human (N, dh), robot (N, dr),
        contact flags (N,).
    extra : Mapping[str, np.ndarray]
        The simulator's further truth quantities, each (N, ...).
    reading_t, reading_z, reading_arrival : np.ndarray
        Sensor readings: stamp (R,), measurement (R, dz) with NaN rows for dropped readings,
        time delivered to the estimator (R,).
    est_t, est_mean, est_cov : np.ndarray
        Estimates after every delivered reading: (M,), (M, n), (M, n, n).
    est_mode_probs : np.ndarray | None
        Mode probabilities (M, k), when the estimator has modes.
    ctrl_t, action : np.ndarray
        Control times (K,) and actions (K, du).
    action_info : Mapping[str, np.ndarray]
        Planner diagnostics per control step (K,); NaN where a step did not report a key.
    pred_t, pred_dt, pred_mean, pred_cov, goal_probs : np.ndarray | None
        Predictions made at control steps: times (P,), horizon steps (P,), means (P, H, d),
        covariances (P, H, d, d), goal probabilities (P, G).
    world, participant : World, Participant
        The episode's world and participant.
    done : bool
        Whether the simulator reported the task finished (else the time limit ended it).
    """

    t: np.ndarray
    human: np.ndarray
    robot: np.ndarray
    collision: np.ndarray
    extra: Mapping[str, np.ndarray]
    reading_t: np.ndarray
    reading_z: np.ndarray
    reading_arrival: np.ndarray
    est_t: np.ndarray
    est_mean: np.ndarray
    est_cov: np.ndarray
    est_mode_probs: np.ndarray | None
    est_labels: tuple[str, ...]
    mode_names: tuple[str, ...]
    ctrl_t: np.ndarray
    action: np.ndarray
    action_info: Mapping[str, np.ndarray]
    pred_t: np.ndarray
    pred_dt: np.ndarray
    pred_mean: np.ndarray | None
    pred_cov: np.ndarray | None
    goal_probs: np.ndarray | None
    world: World
    participant: Participant
    done: bool
    series: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Simulated time of the episode (s)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def estimate_at_truth_times(self) -> np.ndarray:
        """Index into the estimates of the latest one at or before each truth time (-1: none).

        Returns
        -------
        np.ndarray
            Integer array (N,).
        """
        return np.searchsorted(self.est_t, self.t, side="right") - 1

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat ``name -> array`` mapping for storage (``np.savez``)."""
        out: dict[str, np.ndarray] = {
            "t": self.t,
            "human": self.human,
            "robot": self.robot,
            "collision": self.collision,
            "reading_t": self.reading_t,
            "reading_z": self.reading_z,
            "reading_arrival": self.reading_arrival,
            "est_t": self.est_t,
            "est_mean": self.est_mean,
            "est_cov": self.est_cov,
            "ctrl_t": self.ctrl_t,
            "action": self.action,
            "pred_t": self.pred_t,
            "pred_dt": self.pred_dt,
        }
        optional = {
            "est_mode_probs": self.est_mode_probs,
            "pred_mean": self.pred_mean,
            "pred_cov": self.pred_cov,
            "goal_probs": self.goal_probs,
        }
        out.update({k: v for k, v in optional.items() if v is not None})
        out["world.bounds"] = np.asarray(self.world.bounds, dtype=float)
        out["world.goals"] = np.asarray(self.world.goals, dtype=float)
        out["world.obstacles"] = np.array(json.dumps([_shape(o) for o in self.world.obstacles]))
        out.update({f"extra.{k}": v for k, v in self.extra.items()})
        out.update({f"info.{k}": v for k, v in self.action_info.items()})
        out.update(self.series)
        return out


class _Samples:
    """One recorded quantity, written row by row into a preallocated array.

    Copying each sample into a buffer (instead of keeping the per-step objects alive) keeps
    the episode loop's memory flat; ``None`` samples become NaN rows.
    """

    __slots__ = ("capacity", "data", "missing", "n")

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.data: np.ndarray | None = None
        self.missing: list[int] = []
        self.n = 0

    def add(self, value: Any) -> None:
        if value is None:
            self.missing.append(self.n)
        else:
            if self.data is None:
                value = np.asarray(value, dtype=float)
                self.data = np.empty((self.capacity, *value.shape))
            self.data[self.n] = value
        self.n += 1

    def array(self, row_shape: tuple[int, ...] = ()) -> np.ndarray:
        """The rows recorded so far (NaN where a sample was None)."""
        if self.data is None:
            return np.full((self.n, *row_shape), np.nan)
        out = self.data[: self.n]
        if self.missing:
            out[self.missing] = np.nan
        return out

    def complete(self) -> np.ndarray | None:
        """The rows, or None when any sample was None (or none was recorded)."""
        return None if self.missing or self.data is None else self.data[: self.n]


class Recorder:
    """Collects an episode's samples into buffers sized for the episode.

    Parameters
    ----------
    steps, readings, controls : int
        Upper bounds of the numbers of simulator steps, readings and control steps.
    """

    def __init__(self, steps: int, readings: int, controls: int) -> None:
        self.t: list[float] = []
        self.human, self.robot = _Samples(steps), _Samples(steps)
        self.collision: list[bool] = []
        self.extra: dict[str, _Samples] = {}
        self.done = False
        self.reading_t: list[float] = []
        self.reading_arrival: list[float] = []
        self.reading_z = _Samples(readings)
        self.est_t: list[float] = []
        self.est_mean, self.est_cov = _Samples(readings), _Samples(readings)
        self.est_modes = _Samples(readings)
        self.first_estimate: Estimate | None = None
        self.ctrl_t: list[float] = []
        self.action = _Samples(controls)
        self.info: list[Mapping[str, float]] = []
        self.pred_t: list[float] = []
        self.pred_dt: list[float] = []
        self.pred_mean, self.pred_cov = _Samples(controls), _Samples(controls)
        self.goal_probs = _Samples(controls)
        self._steps = steps

    def add_truth(self, truth: Truth) -> None:
        """Record one simulator step's ground truth."""
        self.t.append(truth.t)
        self.human.add(truth.human)
        self.robot.add(truth.robot)
        self.collision.append(truth.collision)
        self.done = truth.done
        for key, value in truth.extra.items():
            samples = self.extra.get(key)
            if samples is None:
                samples = self.extra[key] = _Samples(self._steps)
            samples.add(value)

    def add_reading(self, observation: Observation, arrival: float) -> None:
        """Record a reading delivered to the estimator at ``arrival``."""
        self.reading_t.append(observation.t)
        self.reading_z.add(observation.z)
        self.reading_arrival.append(arrival)

    def add_estimate(self, estimate: Estimate) -> None:
        """Record an estimate."""
        if self.first_estimate is None:
            self.first_estimate = estimate
        self.est_t.append(estimate.t)
        self.est_mean.add(estimate.mean)
        self.est_cov.add(estimate.cov)
        self.est_modes.add(estimate.mode_probs)

    def add_prediction(self, prediction: Prediction) -> None:
        """Record a prediction."""
        self.pred_t.append(prediction.t)
        self.pred_dt.append(prediction.dt)
        self.pred_mean.add(prediction.mean)
        self.pred_cov.add(prediction.cov)
        self.goal_probs.add(prediction.goal_probs)

    def add_action(self, t: float, action: Action) -> None:
        """Record the action in force after control step ``t``."""
        self.ctrl_t.append(t)
        self.action.add(action.u)
        self.info.append(action.info)

    def finish(self, world: World, participant: Participant) -> EpisodeRecord:
        """The recorded episode as an :class:`EpisodeRecord`."""
        first = self.first_estimate
        n = first.mean.shape[0] if first is not None else 0
        info_keys = sorted({k for info in self.info for k in info})
        return EpisodeRecord(
            t=np.array(self.t),
            human=self.human.array((0,)),
            robot=self.robot.array((0,)),
            collision=np.array(self.collision, dtype=bool),
            extra={k: v.array() for k, v in self.extra.items()},
            reading_t=np.array(self.reading_t),
            reading_z=self.reading_z.array((0,)),
            reading_arrival=np.array(self.reading_arrival),
            est_t=np.array(self.est_t),
            est_mean=self.est_mean.array((n,)),
            est_cov=self.est_cov.array((n, n)),
            est_mode_probs=self.est_modes.complete(),
            est_labels=first.labels if first is not None else (),
            mode_names=first.mode_names if first is not None else (),
            ctrl_t=np.array(self.ctrl_t),
            action=self.action.array((0,)),
            action_info={
                k: np.array([info.get(k, np.nan) for info in self.info], dtype=float)
                for k in info_keys
            },
            pred_t=np.array(self.pred_t),
            pred_dt=np.array(self.pred_dt),
            pred_mean=self.pred_mean.complete(),
            pred_cov=self.pred_cov.complete(),
            goal_probs=self.goal_probs.complete(),
            world=world,
            participant=participant,
            done=self.done,
        )


def _shape(obstacle: Ball | Sector | Polygon) -> dict[str, Any]:
    """An obstacle as a JSON-ready mapping (stored with the series, drawn by figures)."""
    if isinstance(obstacle, Ball):
        return {
            "kind": "ball",
            "center": list(map(float, obstacle.center)),
            "radius": float(obstacle.radius),
        }
    if isinstance(obstacle, Sector):
        return {
            "kind": "sector",
            "center": list(map(float, obstacle.center)),
            "radius": float(obstacle.radius),
            "start": float(obstacle.start),
            "end": float(obstacle.end),
        }
    return {"kind": "polygon", "vertices": np.asarray(obstacle.vertices, float).tolist()}
