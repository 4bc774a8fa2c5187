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


class Recorder:
    """Collects an episode's samples in lists; :meth:`finish` stacks them once."""

    def __init__(self) -> None:
        self.truths: list[Truth] = []
        self.readings: list[tuple[Observation, float]] = []
        self.estimates: list[Estimate] = []
        self.actions: list[tuple[float, Action]] = []
        self.predictions: list[Prediction] = []

    def finish(self, world: World, participant: Participant) -> EpisodeRecord:
        """Stack the samples into an :class:`EpisodeRecord`."""
        truths = self.truths
        extra_keys = truths[0].extra.keys() if truths else ()
        extra = {k: np.asarray([tr.extra[k] for tr in truths]) for k in extra_keys}
        dz = next((o.z.shape[0] for o, _ in self.readings if o.z is not None), 0)
        nan_row = np.full(dz, np.nan)
        est = self.estimates
        n = est[0].mean.shape[0] if est else 0
        has_modes = bool(est) and est[0].mode_probs is not None
        preds = self.predictions
        info_keys = sorted({k for _, a in self.actions for k in a.info})
        return EpisodeRecord(
            t=np.array([tr.t for tr in truths]),
            human=_stack([tr.human for tr in truths], (0, 0)),
            robot=_stack([tr.robot for tr in truths], (0, 0)),
            collision=np.array([tr.collision for tr in truths], dtype=bool),
            extra=extra,
            reading_t=np.array([o.t for o, _ in self.readings]),
            reading_z=_stack([nan_row if o.z is None else o.z for o, _ in self.readings], (0, dz)),
            reading_arrival=np.array([arrival for _, arrival in self.readings]),
            est_t=np.array([e.t for e in est]),
            est_mean=_stack([e.mean for e in est], (0, n)),
            est_cov=_stack([e.cov for e in est], (0, n, n)),
            est_mode_probs=np.array([e.mode_probs for e in est]) if has_modes else None,
            est_labels=est[0].labels if est else (),
            mode_names=est[0].mode_names if est else (),
            ctrl_t=np.array([t for t, _ in self.actions]),
            action=_stack([a.u for _, a in self.actions], (0, 0)),
            action_info={
                k: np.array([a.info.get(k, np.nan) for _, a in self.actions], dtype=float)
                for k in info_keys
            },
            pred_t=np.array([p.t for p in preds]),
            pred_dt=np.array([p.dt for p in preds]),
            pred_mean=_stack_optional([p.mean for p in preds]),
            pred_cov=_stack_optional([p.cov for p in preds]),
            goal_probs=_stack_optional([p.goal_probs for p in preds]),
            world=world,
            participant=participant,
            done=bool(truths and truths[-1].done),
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


def _stack(items: list[np.ndarray], empty_shape: tuple[int, ...]) -> np.ndarray:
    # np.array on a list of equal-shape arrays is several times faster than np.stack
    return np.array(items) if items else np.zeros(empty_shape)


def _stack_optional(items: list[Any]) -> np.ndarray | None:
    if not items or any(i is None for i in items):
        return None
    return np.array(items)
