"""``greedy``: the reactive baseline of the human-accompanying paper (Sec. IV-B.3).

"With the reactive method, the robot uses one-step prediction of human position and heads
for it while keeping the safe and comfortable distance from the human and matching up with
the human speed." Concretely, at each control step:

1. ``h1``: the human position predicted one step ``dt`` ahead; ``p1``: where the robot will
   be after this step (eq. 5a, fixed by its current heading and speed).
2. Turn towards ``h1`` from ``p1``: ``w = clip(wrap(atan2(h1 - p1) - theta) / dt)``.
3. Speed: match the predicted human speed ``v_h`` when ``||h1 - p1|| >= d_c``, slow down
   linearly to 0 between ``d_c`` and ``d_s``, stop inside ``d_s``; an optional catch-up
   gain adds ``k (d - d_c)`` beyond ``d_c`` (0 by default: pure speed matching).
   ``a = clip((v_des - v) / dt)``, never making ``v`` negative.
4. Optional obstacle guard: if the next segment ``p1 -> p2`` would come closer than the
   margin to an obstacle, take the admissible turn rate nearest to the desired one; if none
   is admissible, brake and take the turn rate with the most clearance.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np

from hristudy.core.components import Planner
from hristudy.core.params import ParamSchema, param
from hristudy.core.types import Action, Estimate, Participant, Prediction, World

from .geometry import Shapes, separation
from .scene import Limits, human_reference, limits_from

__all__ = ["GreedyPlanner"]

_N_TURN_CANDIDATES = 13


class GreedyParams(ParamSchema):
    """Parameters of :class:`GreedyPlanner`."""

    dt: float = param(0.5, gt=0.0, le=5.0, doc="Control step and one-step prediction (s).")
    safety_distance: float = param(2.0, ge=0.0, doc="Safety distance d_s (m): stop inside it.")
    comfort_distance: float = param(
        2.4, gt=0.0, doc="Comfort distance d_c (m): match the human speed beyond it."
    )
    catchup_gain: float = param(
        0.0, ge=0.0, doc="Extra speed per metre beyond d_c (1/s); 0 = pure speed matching."
    )
    accel_min: float = param(-3.0, le=0.0, doc="Lowest acceleration (m/s^2) if world has none.")
    accel_max: float = param(1.0, ge=0.0, doc="Highest acceleration (m/s^2) if world has none.")
    turn_rate_max: float = param(
        np.pi / 6, gt=0.0, doc="Turn-rate bound |w| (rad/s) if world.info has none."
    )
    robot_radius: float = param(0.0, ge=0.0, doc="Robot radius (m) if world.info has none.")
    human_radius: float = param(0.0, ge=0.0, doc="Human radius (m) if world.info has none.")
    obstacle_margin: float = param(2.0, ge=0.0, doc="Clearance (m) of the obstacle guard.")
    avoid_obstacles: bool = param(True, doc="Apply the one-step obstacle guard.")
    human_speed: Literal["prediction", "estimate"] = param(
        "prediction", doc="Human speed from the predicted positions or the estimate."
    )


class GreedyPlanner(Planner):
    """Reactive one-step follower: head for the predicted human, match the human speed."""

    name: ClassVar[str] = "greedy"
    Params: ClassVar[type[ParamSchema]] = GreedyParams
    requires: ClassVar[frozenset[str]] = frozenset({"robot:unicycle", "prediction:mean"})

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        p = self.params
        self._limits = Limits(
            (p.accel_min, p.accel_max), (-p.turn_rate_max, p.turn_rate_max),
            p.robot_radius, p.human_radius,
        )  # fmt: skip
        self._shapes = Shapes.from_obstacles(())

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Take the robot limits and obstacles of the world."""
        p = self.params
        self._limits = limits_from(
            world.info, (p.accel_min, p.accel_max), (-p.turn_rate_max, p.turn_rate_max),
            p.robot_radius, p.human_radius,
        )  # fmt: skip
        self._shapes = Shapes.from_obstacles(world.obstacles)

    def plan(
        self,
        t: float,
        robot: np.ndarray,
        prediction: Prediction | None,
        estimate: Estimate | None,
    ) -> Action:
        """Return ``(a, w)`` for control time ``t``."""
        p, lim = self.params, self._limits
        dt = p.dt
        x, y, th, v = (float(c) for c in robot[:4])
        p1 = np.array([x + v * np.cos(th) * dt, y + v * np.sin(th) * dt])
        if prediction is None or prediction.mean is None or len(prediction.mean) == 0:
            return Action(u=np.array([max(lim.accel[0], -v / dt), 0.0]), info={"guard": 1.0})
        human, speeds = human_reference(t, prediction, estimate, 1, dt, speed_from=p.human_speed)
        h1, v_h = human[1], float(speeds[1])

        to_h = h1 - p1
        d = float(np.linalg.norm(to_h))
        d_s = max(p.safety_distance, lim.robot_radius + lim.human_radius)
        d_c = max(p.comfort_distance, d_s)
        if d <= d_s:
            v_des = 0.0
        elif d < d_c:
            v_des = v_h * (d - d_s) / (d_c - d_s)
        else:
            v_des = v_h + p.catchup_gain * (d - d_c)
        a = float(np.clip((v_des - v) / dt, *lim.accel))
        a = max(a, -v / dt)
        heading = np.arctan2(to_h[1], to_h[0]) if d > 1e-9 else th
        err = (heading - th + np.pi) % (2 * np.pi) - np.pi
        w = float(np.clip(err / dt, *lim.turn_rate))

        guard = 0.0
        if p.avoid_obstacles and self._shapes.count:
            a, w, guard = self._guard(p1, th, v, a, w, max(p.obstacle_margin, lim.robot_radius))
        return Action(u=np.array([a, w]), info={"guard": guard, "distance": d})

    def _guard(self, p1, th, v, a, w, margin) -> tuple[float, float, float]:
        """Keep the next segment ``p1 -> p2`` clear of obstacles (see module doc, step 4)."""
        lim, dt = self._limits, self.params.dt
        cands = np.linspace(*lim.turn_rate, _N_TURN_CANDIDATES)
        cands = np.concatenate([[w], cands[np.argsort(np.abs(cands - w))]])

        def clearance(acc: float) -> np.ndarray:
            v1 = v + acc * dt
            heads = th + cands * dt
            p2 = p1 + v1 * dt * np.column_stack([np.cos(heads), np.sin(heads)])
            _, _, gap = separation(self._shapes, np.repeat(p1[None], len(cands), 0), p2)
            return np.min(gap, axis=0)

        gap = clearance(a)
        ok = np.flatnonzero(gap >= margin)
        if len(ok) and ok[0] == 0:
            return a, w, 0.0
        if len(ok):
            return a, float(cands[ok[0]]), 1.0
        brake = max(lim.accel[0], -v / dt)
        gap = clearance(brake)
        return brake, float(cands[int(np.argmax(gap))]), 1.0
