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
4. Optional obstacle guard. A turn rate is *admissible* when the next segment ``p1 -> p2``
   keeps the clearance ``min(margin, clearance of p1)`` from every obstacle: the margin, or,
   when the robot is already inside it (zero-order hold, a start inside), no closer than
   now. The guard takes the admissible turn rate nearest to the desired one, so a robot
   whose way to the human is blocked slides along the obstacle (the tangent direction is
   admissible) instead of stopping at it. If no turn rate is admissible at the desired
   acceleration it slows down only as much as needed (acceleration candidates from the
   desired one down to the hardest brake: a shorter segment turns more sharply); if none
   is admissible even then, it brakes and turns (on the spot once stopped) towards the
   admissible heading nearest the desired one. So a stop next to an obstacle is never
   permanent: once facing an admissible heading the robot starts again.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np

from hristudy.core.components import Planner
from hristudy.core.params import ParamSchema, param
from hristudy.core.types import Action, Estimate, Participant, Prediction, World

from .geometry import Shapes, separation
from .scene import Limits, human_reference, world_limits

__all__ = ["GreedyPlanner"]

_N_TURN_CANDIDATES = 13
_N_ACCEL_CANDIDATES = 5  # desired acceleration down to the hardest brake
_N_HEADINGS = 72  # headings searched when no turn rate of this step is admissible


def _clip(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` of one float, without numpy's call overhead.

    As numpy's clip: a tie keeps ``x`` (so its zero's sign), a NaN ``x`` stays NaN, a NaN
    bound gives NaN (``test_mpc_exact_rewrites`` compares them).
    """
    if lo != lo or hi != hi:
        return math.nan
    x = lo if lo > x else x
    return hi if hi < x else x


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
        self._subsets: dict[tuple[int, ...], Shapes] = {}
        self._use(self._limits, Shapes.from_obstacles(()))

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Take the robot limits and obstacles of the world."""
        p = self.params
        self._limits = world_limits(
            world.info, (p.accel_min, p.accel_max), (-p.turn_rate_max, p.turn_rate_max),
            p.robot_radius, p.human_radius,
        )  # fmt: skip
        self._use(self._limits, Shapes.from_obstacles(world.obstacles))

    def _use(self, limits: Limits, shapes: Shapes) -> None:
        """Take ``limits`` and the obstacles ``shapes``, with what the guard derives of them."""
        self._limits, self._shapes = limits, shapes
        span = shapes.span
        self._convex = (span <= np.pi + 1e-12) | (span >= 2 * np.pi - 1e-12)
        self._subsets = {}
        self._grid = np.linspace(*limits.turn_rate, _N_TURN_CANDIDATES)  # turn candidates
        self._polygons = np.arange(len(span), shapes.count)  # always kept by _near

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
        x, y, th, v = map(float, np.asarray(robot)[:4].tolist())
        p1 = np.array([x + v * np.cos(th) * dt, y + v * np.sin(th) * dt])
        if prediction is None or prediction.mean is None or len(prediction.mean) == 0:
            return Action(u=np.array([max(lim.accel[0], -v / dt), 0.0]), info={"guard": 1.0})
        human, speeds = human_reference(t, prediction, estimate, 1, dt, speed_from=p.human_speed)
        h1, v_h = human[1], float(speeds[1])

        to_h = h1 - p1
        d = math.sqrt(float(to_h.dot(to_h)))  # np.linalg.norm of a vector, without its checks
        d_s = max(p.safety_distance, lim.robot_radius + lim.human_radius)
        d_c = max(p.comfort_distance, d_s)
        if d <= d_s:
            v_des = 0.0
        elif d < d_c:
            v_des = v_h * (d - d_s) / (d_c - d_s)
        else:
            v_des = v_h + p.catchup_gain * (d - d_c)
        a = _clip(float((v_des - v) / dt), *lim.accel)
        a = max(a, -v / dt)
        heading = np.arctan2(to_h[1], to_h[0]) if d > 1e-9 else th
        err = (heading - th + np.pi) % (2 * np.pi) - np.pi
        w = _clip(float(err / dt), *lim.turn_rate)

        guard = 0.0
        if p.avoid_obstacles and self._shapes.count:
            a, w, guard = self._guard(p1, th, v, a, w, max(p.obstacle_margin, lim.robot_radius))
        return Action(u=np.array([a, w]), info={"guard": guard, "distance": d})

    def _guard(self, p1, th, v, a, w, margin) -> tuple[float, float, float]:
        """Keep the next segment ``p1 -> p2`` clear of obstacles (see module doc, step 4)."""
        lim, dt = self._limits, self.params.dt
        # the look-ahead of the last resort, also the longest segment any candidate below takes
        look = max((v + a * dt) * dt, 0.5 * margin, 0.1)
        shapes = self._near(p1, look, margin)
        if shapes is None:  # every segment is provably clear of every obstacle
            return a, w, 0.0
        cands = self._grid  # np.linspace(*lim.turn_rate, _N_TURN_CANDIDATES)
        cands = np.concatenate([[w], cands[np.argsort(np.abs(cands - w), kind="stable")]])
        _, _, g1 = separation(shapes, p1[None])
        need = np.minimum(margin, g1[:, 0]) - 1e-9  # per obstacle: margin, or no closer

        heads = th + cands * dt
        ends = np.empty((len(cands), 2))  # np.column_stack([np.cos(heads), np.sin(heads)])
        ends[:, 0], ends[:, 1] = np.cos(heads), np.sin(heads)
        starts = np.repeat(p1[None], len(cands), 0)

        def clearance(acc: float, shapes=shapes) -> np.ndarray:
            v1 = max(v + acc * dt, 0.0)
            _, _, gap = separation(shapes, starts, p1 + v1 * dt * ends)
            return gap

        def clearance_ok(acc: float) -> np.ndarray:
            return (clearance(acc) >= need[:, None]).all(axis=0)

        ok = clearance_ok(a)
        idx = np.flatnonzero(ok)
        if len(idx) and idx[0] == 0:
            return a, w, 0.0
        if len(idx):
            return a, float(cands[idx[0]]), 1.0
        # none at the desired acceleration: slow down only as much as needed (a shorter
        # segment turns more sharply)
        brake = max(lim.accel[0], -v / dt)
        for acc in np.linspace(a, brake, _N_ACCEL_CANDIDATES)[1:]:
            if v + acc * dt <= 1e-6:
                break  # standing still is "admissible" but gets nowhere: turn (below)
            idx = np.flatnonzero(clearance_ok(acc))
            if len(idx):
                return float(acc), float(cands[idx[0]]), 1.0
        # no admissible turn this step: brake and turn (on the spot once stopped) towards the
        # admissible heading nearest the desired one, judged on a look-ahead segment
        heads = th + w * dt + np.linspace(-np.pi, np.pi, _N_HEADINGS, endpoint=False)
        p2 = p1 + look * np.column_stack([np.cos(heads), np.sin(heads)])
        _, _, gap = separation(shapes, np.repeat(p1[None], len(heads), 0), p2)
        free = np.all(gap >= need[:, None], axis=0)
        if not free.any():
            # the least-bad turn rate by its slack against every obstacle, far ones included
            _, _, g1 = separation(self._shapes, p1[None])
            need = np.minimum(margin, g1[:, 0]) - 1e-9
            slack = np.min(clearance(brake, self._shapes) - need[:, None], axis=0)
            return brake, float(cands[int(np.argmax(slack))]), 1.0
        off = heads[free] - th  # turn needed to face each admissible heading
        off = (off + np.pi) % (2 * np.pi) - np.pi
        desired = (w * dt + np.pi) % (2 * np.pi) - np.pi
        err = (off - desired + np.pi) % (2 * np.pi) - np.pi
        target = off[int(np.argmin(np.abs(err)))]
        return brake, _clip(float(target / dt), *lim.turn_rate), 1.0

    def _near(self, p1: np.ndarray, reach: float, margin: float) -> Shapes | None:
        """The obstacles a segment from ``p1`` of length ``<= reach`` may come within
        ``margin`` of (None: none).

        A convex sector or ball lies in the disc of its radius around its centre, so every
        segment from ``p1`` of length ``<= reach`` is at least ``|p1 - c| - r - reach`` from
        it; where that exceeds ``margin`` by 1 cm the separation's gap (the exact distance
        for such disjoint pairs) clears every bound the guard checks, and leaving the
        obstacle out changes no decision. Non-convex sectors and polygons are always kept
        (their gap comes from a search, a lower bound only).
        """
        sh = self._shapes
        ks = len(sh.radius)
        if ks == 0:
            return sh
        gap = np.hypot(sh.center[:, 0] - p1[0], sh.center[:, 1] - p1[1]) - sh.radius
        keep = ~self._convex | (gap - reach < margin + 0.01)
        if keep.all():
            return sh
        idx = np.concatenate([np.flatnonzero(keep), self._polygons])
        if not len(idx):
            return None
        key = tuple(idx.tolist())
        sub = self._subsets.get(key)
        if sub is None:
            sub = self._subsets[key] = sh.take(idx)
        return sub
