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
    task : Mapping[str, np.ndarray]
        The task state (``Truth.task``) at every step, each (N, ...).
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
    task: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Simulated time of the episode (s)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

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
        out.update({f"task.{k}": v for k, v in self.task.items()})
        out.update({f"info.{k}": v for k, v in self.action_info.items()})
        out.update(self.series)
        return out


class _Rows:
    """Rows of one recorded quantity in a buffer allocated at the first row.

    Copying each sample into a preallocated array (instead of keeping every per-step object
    alive) keeps the episode loop's memory flat and makes :meth:`Recorder.finish` free. The
    buffer is ``np.empty`` (untouched pages cost nothing when an episode ends early); rows
    given as None are remembered and set to NaN at the end.
    """

    __slots__ = ("data", "missing")

    def __init__(self) -> None:
        self.data: np.ndarray | None = None
        self.missing: list[int] = []

    def put(self, i: int, value: Any, capacity: int) -> None:
        if value is None:
            self.missing.append(i)
            return
        data = self.data
        if data is None:
            value = np.asarray(value, dtype=float)
            data = self.data = np.empty((capacity, *value.shape))
        data[i] = value

    def array(self, n: int, row_shape: tuple[int, ...] = ()) -> np.ndarray:
        """The first ``n`` rows (NaN where a row was None)."""
        if self.data is None:
            return np.full((n, *row_shape), np.nan)
        out = self.data[:n]
        if self.missing:
            out[self.missing] = np.nan
        return out

    def complete(self, n: int) -> np.ndarray | None:
        """The first ``n`` rows, or None when a row was None or none was recorded."""
        return None if self.missing or self.data is None or n == 0 else self.data[:n]


class _Named:
    """Rows of named quantities (``Truth.extra``, ``Truth.task``); a key absent at a step is
    NaN there.

    The episode loop gives the same keys at every step, so after a step that gave every known
    key with a value, the next step whose keys are the same (in the same order) is copied
    straight into the buffers; any other step (a new or missing key, a None) takes the
    general path, which gives the same rows.
    """

    __slots__ = ("_buffers", "_keys", "rows")

    def __init__(self) -> None:
        self.rows: dict[str, _Rows] = {}
        self._keys: tuple[str, ...] | None = None
        self._buffers: list[np.ndarray] = []

    def put(self, values: Mapping[str, Any], i: int, capacity: int) -> None:
        keys = tuple(values)
        if keys == self._keys:
            for data, value in zip(self._buffers, values.values(), strict=True):
                if value is None:  # a NaN row, remembered as missing: the general path
                    break
                data[i] = value
            else:
                return
        rows = self.rows
        for key, value in values.items():
            row = rows.get(key)
            if row is None:  # a key first seen now: NaN before
                row = rows[key] = _Rows()
                row.missing.extend(range(i))
            row.put(i, value, capacity)
        if len(values) != len(rows):  # a key not given this step: NaN now
            for key, row in rows.items():
                if key not in values:
                    row.missing.append(i)
        buffers = [rows[k].data for k in keys]
        complete = len(keys) == len(rows) and all(b is not None for b in buffers)
        self._keys, self._buffers = (keys, buffers) if complete else (None, [])


class Recorder:
    """Collects an episode's samples into buffers sized for the episode.

    Parameters
    ----------
    steps, readings, controls : int
        Upper bounds of the numbers of simulator steps, readings and control steps.
    """

    def __init__(self, steps: int, readings: int, controls: int) -> None:
        self.capacity = {"truth": steps, "reading": readings, "control": controls}
        self.n_truth = self.n_reading = self.n_estimate = self.n_control = self.n_prediction = 0
        self.t = np.empty(steps)
        self.collision = np.zeros(steps, dtype=bool)
        self.human, self.robot = _Rows(), _Rows()
        self._extra, self._task = _Named(), _Named()
        self.done = False
        self.reading_t, self.reading_arrival = np.empty(readings), np.empty(readings)
        self.reading_z = _Rows()
        self.est_t = np.empty(readings)
        self.est_mean, self.est_cov, self.est_modes = _Rows(), _Rows(), _Rows()
        self.first_estimate: Estimate | None = None
        self.ctrl_t = np.empty(controls)
        self.action = _Rows()
        self.info: list[Mapping[str, float]] = []
        self.pred_t, self.pred_dt = np.empty(controls), np.empty(controls)
        self.pred_mean, self.pred_cov, self.goal_probs = _Rows(), _Rows(), _Rows()

    @property
    def extra(self) -> dict[str, _Rows]:
        """Rows of ``Truth.extra`` by name."""
        return self._extra.rows

    @property
    def task(self) -> dict[str, _Rows]:
        """Rows of ``Truth.task`` by name."""
        return self._task.rows

    def add_truth(self, truth: Truth) -> None:
        """Record one simulator step's ground truth."""
        i, cap = self.n_truth, self.capacity["truth"]
        self.t[i] = truth.t
        self.collision[i] = truth.collision
        self.human.put(i, truth.human, cap)
        self.robot.put(i, truth.robot, cap)
        extra, task = truth.extra, truth.task
        if extra or self._extra.rows:
            self._extra.put(extra, i, cap)
        if task or self._task.rows:
            self._task.put(task, i, cap)
        self.done = truth.done
        self.n_truth = i + 1

    def add_reading(self, observation: Observation, arrival: float) -> None:
        """Record a reading delivered to the estimator at ``arrival``."""
        i = self.n_reading
        self.reading_t[i] = observation.t
        self.reading_arrival[i] = arrival
        self.reading_z.put(i, observation.z, self.capacity["reading"])  # None: a NaN row
        self.n_reading = i + 1

    def add_estimate(self, estimate: Estimate) -> None:
        """Record an estimate."""
        i, cap = self.n_estimate, self.capacity["reading"]
        if i == 0:
            self.first_estimate = estimate
        self.est_t[i] = estimate.t
        self.est_mean.put(i, estimate.mean, cap)
        self.est_cov.put(i, estimate.cov, cap)
        self.est_modes.put(i, estimate.mode_probs, cap)
        self.n_estimate = i + 1

    def add_prediction(self, prediction: Prediction) -> None:
        """Record a prediction."""
        i, cap = self.n_prediction, self.capacity["control"]
        self.pred_t[i] = prediction.t
        self.pred_dt[i] = prediction.dt
        self.pred_mean.put(i, prediction.mean, cap)
        self.pred_cov.put(i, prediction.cov, cap)
        self.goal_probs.put(i, prediction.goal_probs, cap)
        self.n_prediction = i + 1

    def add_action(self, t: float, action: Action) -> None:
        """Record the action in force after control step ``t``."""
        i = self.n_control
        self.ctrl_t[i] = t
        self.action.put(i, action.u, self.capacity["control"])
        self.info.append(action.info)
        self.n_control = i + 1

    def finish(self, world: World, participant: Participant) -> EpisodeRecord:
        """The recorded episode as an :class:`EpisodeRecord` (views of the buffers)."""
        first = self.first_estimate
        dim = first.mean.shape[0] if first is not None else 0
        nt, nr, ne = self.n_truth, self.n_reading, self.n_estimate
        nc, npred = self.n_control, self.n_prediction
        info_keys = sorted({k for info in self.info for k in info})
        return EpisodeRecord(
            t=self.t[:nt],
            human=self.human.array(nt, (0,)),
            robot=self.robot.array(nt, (0,)),
            collision=self.collision[:nt],
            extra={k: v.array(nt) for k, v in self.extra.items()},
            task={k: v.array(nt) for k, v in self.task.items()},
            reading_t=self.reading_t[:nr],
            reading_z=self.reading_z.array(nr, (0,)),
            reading_arrival=self.reading_arrival[:nr],
            est_t=self.est_t[:ne],
            est_mean=self.est_mean.array(ne, (dim,)),
            est_cov=self.est_cov.array(ne, (dim, dim)),
            est_mode_probs=self.est_modes.complete(ne),
            est_labels=first.labels if first is not None else (),
            mode_names=first.mode_names if first is not None else (),
            ctrl_t=self.ctrl_t[:nc],
            action=self.action.array(nc, (0,)),
            action_info={
                k: np.array([info.get(k, np.nan) for info in self.info], dtype=float)
                for k in info_keys
            },
            pred_t=self.pred_t[:npred],
            pred_dt=self.pred_dt[:npred],
            pred_mean=self.pred_mean.complete(npred),
            pred_cov=self.pred_cov.complete(npred),
            goal_probs=self.goal_probs.complete(npred),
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
