"""2-D field simulator ``field`` (pymunk): a walking human, a unicycle robot, static obstacles.

The default layout is the scene of the human-accompanying robot paper (``seeds/000_*``,
REFERENCE A): a 100 m x 100 m field, five destinations the human visits in order, three
semicircles of radius 20 m on the field's edges and a circle of radius 3.33 m that the human
rounds on a 5 m radius arc. The robot is a unicycle integrated by eq. (5).

Physics and contacts
--------------------
Obstacles are static pymunk shapes (a sector becomes convex polygons of at most a quarter
turn each, circumscribing the true arc, so the shape never misses a point of the sector).
Human and robot are kinematic bodies moved to their poses every step; pymunk's collision
handlers (``space.on_collision``) report robot-obstacle and robot-human contacts. The robot's
contact shape is ``robot_radius + contact_tolerance``, so a robot stopped exactly at a
surface is still reported as touching it. With ``stop_at_contact`` the commanded motion is cut
at the first point where the robot's disc would enter an obstacle (found along the step by
pymunk point queries, sampled at most every half robot radius, then bisected) and the speed
drops to 0: the robot never passes through an obstacle. Human-robot contacts are reported but
do not stop either: the human follows a script and does not react to the robot.

The human
---------
The human walks straight lines between destinations at the participant's walking speed,
turns on the spot at each destination after a pause, and rounds a circular obstacle on an arc
of ``arc_radius`` when a destination lies within ``arc_radius + rounding_margin`` of its
centre (the destination is passed at the arc's closest point, without a pause). A straight
leg that would hit a circular obstacle detours around it on the same arc radius. On top of
the path the human sways sideways (gait sway), tapered to zero within 1 m of the start and of
sharp turns so that the human stands exactly on each destination.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from hristudy.core.components import Simulator, Trait
from hristudy.core.hookspecs import hookimpl
from hristudy.core.params import ParameterError, ParamSchema, param
from hristudy.core.registry import lazy_import
from hristudy.core.types import Action, Ball, Participant, Sector, Truth, World

pymunk = lazy_import("pymunk", install="hristudy[field]")

__all__ = ["FieldSimulator", "ObstacleSpec"]

_TWO_PI = 2.0 * math.pi
_SWAY_TAPER = 1.0  # m: sway fades out over this distance next to sharp turns
_ARC_STEPS_PER_QUARTER = 16  # polygon resolution of sectors (vertex overshoot 0.12 % of r)
_PATH_CHECK_STEP = 0.2  # m: spacing of the path samples checked against obstacles
_BISECT_ITERS = 20
_EPS = 1e-9

# collision types and shape-filter categories
_ROBOT, _HUMAN, _OBSTACLE = 1, 2, 3
_OBSTACLE_FILTER = None  # pymunk.ShapeFilter(mask=1 << _OBSTACLE), made at first use

# REFERENCE A (2014 code)
_DESTINATIONS = [[30.0, 20.0], [76.7, 10.0], [70.0, 43.3], [83.3, 76.7], [6.7, 86.7]]
_OBSTACLES = [
    {"kind": "sector", "center": [100.0, 33.0], "radius": 20.0, "start": 0.5 * math.pi,
     "end": 1.5 * math.pi},
    {"kind": "sector", "center": [65.0, 100.0], "radius": 20.0, "start": math.pi,
     "end": 2.0 * math.pi},
    {"kind": "sector", "center": [0.0, 65.0], "radius": 20.0, "start": -0.5 * math.pi,
     "end": 0.5 * math.pi},
    {"kind": "circle", "center": [73.3, 13.3], "radius": 3.33},
]  # fmt: skip


def _check_len(value: list[float], n: int, what: str) -> list[float]:
    if len(value) != n:
        raise ValueError(f"must have {n} entries {what}")
    if not all(math.isfinite(v) for v in value):
        raise ValueError("entries must be finite")
    return value


def _point2(v: list[float]) -> list[float]:
    return _check_len(v, 2, "[x, y]")


Point2 = Annotated[list[float], AfterValidator(_point2)]


class ObstacleSpec(BaseModel):
    """One obstacle of the study file: ``{kind="sector"|"circle", center, radius, start, end}``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["sector", "circle"] = Field(description="Obstacle shape.")
    center: Point2 = Field(description="Centre [x, y] (m).")
    radius: float = Field(gt=0, le=1e4, description="Radius (m).")
    start: float | None = Field(
        None, ge=-4 * math.pi, le=4 * math.pi, description="Sector start (rad)."
    )
    end: float | None = Field(
        None, ge=-4 * math.pi, le=4 * math.pi, description="Sector end (rad)."
    )

    @model_validator(mode="after")
    def _angles(self) -> ObstacleSpec:
        given = {k for k in ("start", "end") if getattr(self, k) is not None}
        if self.kind == "circle" and given:
            raise ValueError("a circle takes no start/end (use kind='sector')")
        if self.kind == "sector":
            if given != {"start", "end"}:
                raise ValueError("a sector needs start and end (rad)")
            if not 0 < self.end - self.start <= _TWO_PI + _EPS:
                raise ValueError(
                    f"a sector needs 0 < end - start <= 2 pi, got start={self.start:g}, "
                    f"end={self.end:g}"
                )
        return self

    def to_core(self) -> Ball | Sector:
        """The obstacle as a :mod:`hristudy.core.types` shape."""
        c = np.array(self.center, dtype=float)
        if self.kind == "circle":
            return Ball(c, self.radius)
        return Sector(c, self.radius, self.start, self.end)


# -------------------------------------------------------------------------------- human path


@dataclass(frozen=True)
class _Line:
    p0: tuple[float, float]
    u: tuple[float, float]  # unit direction
    length: float
    taper0: bool  # starts at a corner (sway tapers to 0 there)
    taper1: bool
    leg: int
    turning: bool = False


@dataclass(frozen=True)
class _Arc:
    center: tuple[float, float]
    radius: float
    beta0: float
    sdir: int  # +1 counter-clockwise, -1 clockwise
    length: float
    leg: int
    turning: bool = True


@dataclass(frozen=True)
class _Pause:
    at: tuple[float, float]
    leg: int  # the destination walked to next
    turning: bool = True


def _tangent_angle(p: np.ndarray, c: np.ndarray, r: float, sdir: int, entering: bool) -> float:
    """Angle on circle (c, r) of the tangent point from/to external point ``p``."""
    d = p - c
    alpha = math.acos(r / math.hypot(*d))
    phi = math.atan2(d[1], d[0])
    return phi + sdir * alpha if entering else phi - sdir * alpha


def _sweep(beta0: float, beta1: float, sdir: int) -> float:
    return (sdir * (beta1 - beta0)) % _TWO_PI


def _line(a: np.ndarray, b: np.ndarray, taper0: bool, taper1: bool, leg: int) -> _Line:
    d = b - a
    length = float(math.hypot(*d))
    u = (float(d[0] / length), float(d[1] / length)) if length > 0 else (1.0, 0.0)
    return _Line((float(a[0]), float(a[1])), u, length, taper0, taper1, leg)


def _arc(c: np.ndarray, r: float, beta0: float, sweep: float, sdir: int, leg: int) -> _Arc:
    return _Arc((float(c[0]), float(c[1])), r, beta0, sdir, r * sweep, leg)


def _seg_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[float, float]:
    """Distance from ``c`` to segment ab and the projection parameter in [0, 1]."""
    d = b - a
    lam = float(np.clip(np.dot(c - a, d) / max(np.dot(d, d), _EPS), 0.0, 1.0))
    return float(np.linalg.norm(a + lam * d - c)), lam


class _LayoutError(ValueError):
    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(message)


def _build_path(
    start: np.ndarray,
    dests: np.ndarray,
    circles: Sequence[tuple[np.ndarray, float]],
    arc_radius: float,
    rounding_margin: float,
    human_radius: float,
) -> list[_Line | _Arc | _Pause]:
    """Geometric pieces of the human's route (pauses are placeholders at sharp turns)."""
    n = len(dests)
    rounded: dict[int, int] = {}  # destination index -> circle index
    for i in range(n - 1):
        for j, (c, rc) in enumerate(circles):
            if np.linalg.norm(dests[i] - c) <= arc_radius + rounding_margin:
                if arc_radius < rc + human_radius:
                    raise _LayoutError(
                        "arc_radius",
                        f"must be >= circle radius + human radius = {rc + human_radius:g} to "
                        f"round obstacle {j} at destination {i}, got {arc_radius:g}",
                    )
                rounded[i] = j
                break
    for i in rounded:
        if i + 1 in rounded:
            raise _LayoutError(
                "destinations",
                f"destinations {i} and {i + 1} both lie next to a circular obstacle; the human "
                "cannot round two circles in a row",
            )

    pieces: list[_Line | _Arc | _Pause] = []

    def straight(a: np.ndarray, b: np.ndarray, ta: bool, tb: bool, leg: int) -> None:
        # detour around the first circular obstacle the leg would hit
        hits = []
        for c, rc in circles:
            dist, lam = _seg_distance(a, b, c)
            if dist < rc + human_radius and 0 < lam < 1:
                hits.append((lam, c, rc))
        if not hits:
            pieces.append(_line(a, b, ta, tb, leg))
            return
        _, c, rc = min(hits, key=lambda h: h[0])
        r = max(arc_radius, rc + human_radius)
        if min(np.linalg.norm(a - c), np.linalg.norm(b - c)) <= r:
            raise _LayoutError(
                "destinations",
                f"the leg to destination {leg} passes a circular obstacle at "
                f"({c[0]:g}, {c[1]:g}) too closely to detour on a {r:g} m arc",
            )
        options = []
        for sdir in (1, -1):
            b0 = _tangent_angle(a, c, r, sdir, entering=True)
            b1 = _tangent_angle(b, c, r, sdir, entering=False)
            options.append((_sweep(b0, b1, sdir), sdir, b0, b1))
        sweep, sdir, b0, b1 = min(options)
        p_in = c + r * np.array([math.cos(b0), math.sin(b0)])
        p_out = c + r * np.array([math.cos(b1), math.sin(b1)])
        pieces.append(_line(a, p_in, ta, False, leg))
        pieces.append(_arc(c, r, b0, sweep, sdir, leg))
        pieces.append(_line(p_out, b, False, tb, leg))

    prev = start
    i = 0
    while i < n:
        if i in rounded:
            c, _ = circles[rounded[i]]
            b, nxt = dests[i], dests[i + 1]
            r = arc_radius
            for what, p in (("previous point", prev), ("next destination", nxt)):
                if np.linalg.norm(p - c) <= r + _EPS:
                    raise _LayoutError(
                        "destinations",
                        f"destination {i} is rounded on the arc around ({c[0]:g}, {c[1]:g}), "
                        f"but the {what} lies inside that {r:g} m arc",
                    )
            psi = math.atan2(b[1] - c[1], b[0] - c[0])
            options = []
            for sdir in (1, -1):
                b0 = _tangent_angle(prev, c, r, sdir, entering=True)
                b1 = _tangent_angle(nxt, c, r, sdir, entering=False)
                sweep = _sweep(b0, b1, sdir)
                to_dest = _sweep(b0, psi, sdir)
                options.append((to_dest > sweep, sweep, sdir, b0, b1, to_dest))
            _, sweep, sdir, b0, b1, to_dest = min(options)
            if to_dest > sweep:  # destination not passed on either arc: visit at the entry
                to_dest = 0.0
            p_in = c + r * np.array([math.cos(b0), math.sin(b0)])
            p_out = c + r * np.array([math.cos(b1), math.sin(b1)])
            pieces.append(_line(prev, p_in, True, False, i))
            if to_dest > 0:
                pieces.append(_arc(c, r, b0, to_dest, sdir, i))
            pieces.append(_arc(c, r, b0 + sdir * to_dest, sweep - to_dest, sdir, i + 1))
            last = i + 1 == n - 1
            pieces.append(_line(p_out, nxt, False, True, i + 1))
            if not last:
                pieces.append(_Pause((float(nxt[0]), float(nxt[1])), i + 2))
            prev = nxt
            i += 2
            continue
        straight(prev, dests[i], True, True, i)
        if i < n - 1:
            pieces.append(_Pause((float(dests[i][0]), float(dests[i][1])), i + 1))
        prev = dests[i]
        i += 1
    return pieces


def _piece_point(piece: _Line | _Arc | _Pause, s: float) -> tuple[float, float]:
    if isinstance(piece, _Pause):
        return piece.at
    if isinstance(piece, _Line):
        return piece.p0[0] + s * piece.u[0], piece.p0[1] + s * piece.u[1]
    beta = piece.beta0 + piece.sdir * s / piece.radius
    return (
        piece.center[0] + piece.radius * math.cos(beta),
        piece.center[1] + piece.radius * math.sin(beta),
    )


class _Timeline:
    """The human's motion in time for one participant: position and velocity at ``t``."""

    def __init__(
        self,
        pieces: list[_Line | _Arc | _Pause],
        speed: float,
        pause: float,
        sway_amp: float,
        sway_freq: float,
        sway_phase: float,
        turn_window: float,
    ):
        self.pieces = pieces
        self.speed = speed
        self.amp = sway_amp
        self.omega = _TWO_PI * sway_freq
        self.phase = sway_phase
        self.t0: list[float] = []
        self.tau0: list[float] = []  # walking time (pauses excluded), drives the sway phase
        self.dur: list[float] = []
        maneuvers: list[tuple[float, float]] = []
        t = tau = 0.0
        for p in pieces:
            d = pause if isinstance(p, _Pause) else p.length / speed
            self.t0.append(t)
            self.tau0.append(tau)
            self.dur.append(d)
            if p.turning:
                maneuvers.append((t, t + d))
            t += d
            if not isinstance(p, _Pause):
                tau += d
        self.t_end = t
        merged: list[list[float]] = []
        for a, b in maneuvers:
            if merged and a <= merged[-1][1] + turn_window + _EPS:
                merged[-1][1] = b
            else:
                merged.append([a, b])
        self.turn_intervals = [(a, b + turn_window) for a, b in merged]
        last = pieces[-1]
        self.end_point = _piece_point(last, 0.0 if isinstance(last, _Pause) else last.length)

    def turning(self, t: float) -> bool:
        return any(a - _EPS <= t <= b + _EPS for a, b in self.turn_intervals)

    def state(self, t: float) -> tuple[float, float, float, float, int]:
        """Position (x, y), velocity (vx, vy) and leg index at time ``t``."""
        if t >= self.t_end - _EPS:
            return (*self.end_point, 0.0, 0.0, self.pieces[-1].leg)
        k = max(bisect.bisect_right(self.t0, t) - 1, 0)
        while self.dur[k] == 0.0 and k + 1 < len(self.pieces):  # skip zero pauses
            k += 1
        p = self.pieces[k]
        if isinstance(p, _Pause):
            return (*p.at, 0.0, 0.0, p.leg)
        dt = t - self.t0[k]
        v = self.speed
        s = v * dt
        arg = self.omega * (self.tau0[k] + dt) + self.phase
        w = self.amp * math.sin(arg)  # lateral offset to the left of travel
        w_dot = self.amp * self.omega * math.cos(arg)
        if isinstance(p, _Line):
            taper, taper_dot = 1.0, 0.0
            if p.taper0 and s < taper * _SWAY_TAPER:
                taper, taper_dot = s / _SWAY_TAPER, v / _SWAY_TAPER
            if p.taper1 and p.length - s < taper * _SWAY_TAPER:
                taper, taper_dot = (p.length - s) / _SWAY_TAPER, -v / _SWAY_TAPER
            ux, uy = p.u
            off = w * taper
            off_dot = w_dot * taper + w * taper_dot
            x = p.p0[0] + s * ux - off * uy
            y = p.p0[1] + s * uy + off * ux
            return x, y, v * ux - off_dot * uy, v * uy + off_dot * ux, p.leg
        beta = p.beta0 + p.sdir * s / p.radius
        cb, sb = math.cos(beta), math.sin(beta)
        rho = p.radius - p.sdir * w  # left of travel is inwards on a ccw arc
        beta_dot = p.sdir * v / p.radius
        vx = -rho * beta_dot * sb - p.sdir * w_dot * cb
        vy = rho * beta_dot * cb - p.sdir * w_dot * sb
        return p.center[0] + rho * cb, p.center[1] + rho * sb, vx, vy, p.leg


# ------------------------------------------------------------------------------- pymunk scene


def _obstacle_shapes(body: pymunk.Body, obstacles: Sequence[ObstacleSpec]) -> list[list]:
    """pymunk shapes per obstacle (sectors as convex polygons circumscribing the arc)."""
    out = []
    for ob in obstacles:
        c = ob.center
        if ob.kind == "circle":
            out.append([pymunk.Circle(body, ob.radius, (c[0], c[1]))])
            continue
        span = ob.end - ob.start
        n_pieces = max(1, math.ceil(span / (0.5 * math.pi) - 1e-9))
        shapes = []
        for k in range(n_pieces):
            a0 = ob.start + span * k / n_pieces
            a1 = ob.start + span * (k + 1) / n_pieces
            n_seg = max(2, math.ceil(_ARC_STEPS_PER_QUARTER * (a1 - a0) / (0.5 * math.pi)))
            half = 0.5 * (a1 - a0) / n_seg
            r_out = ob.radius / math.cos(half)  # edges tangent to the true arc
            verts = [(c[0], c[1])]
            # end vertices on the true radius along the sector's straight edges
            verts.append((c[0] + ob.radius * math.cos(a0), c[1] + ob.radius * math.sin(a0)))
            for j in range(n_seg):
                a = a0 + (2 * j + 1) * half
                verts.append((c[0] + r_out * math.cos(a), c[1] + r_out * math.sin(a)))
            verts.append((c[0] + ob.radius * math.cos(a1), c[1] + ob.radius * math.sin(a1)))
            shapes.append(pymunk.Poly(body, verts))
        out.append(shapes)
    return out


def _static_space(obstacles: Sequence[ObstacleSpec]) -> tuple[pymunk.Space, dict[Any, int]]:
    space = pymunk.Space()
    owner: dict[Any, int] = {}
    for j, shapes in enumerate(_obstacle_shapes(space.static_body, obstacles)):
        for shape in shapes:
            shape.collision_type = _OBSTACLE
            shape.filter = pymunk.ShapeFilter(categories=1 << _OBSTACLE)
            owner[shape] = j
            space.add(shape)
    return space, owner


def _nearest(space: pymunk.Space, p: tuple[float, float], within: float):
    global _OBSTACLE_FILTER
    _OBSTACLE_FILTER = _OBSTACLE_FILTER or pymunk.ShapeFilter(mask=1 << _OBSTACLE)
    return space.point_query_nearest(p, within, _OBSTACLE_FILTER)


# ------------------------------------------------------------------------------- simulator


class FieldParams(ParamSchema):
    """Parameters of the ``field`` simulator (defaults: REFERENCE A, 2014 code)."""

    dt: float = param(0.05, gt=0, le=1.0, doc="Simulator time step (s).")
    width: float = param(100.0, gt=0, le=1e4, doc="Field extent along x (m).")
    height: float = param(100.0, gt=0, le=1e4, doc="Field extent along y (m).")
    destinations: list[Point2] = param(
        _DESTINATIONS, doc="Destinations [[x, y], ...] the human visits in order (m)."
    )
    obstacles: list[ObstacleSpec] = param(
        _OBSTACLES, doc="Static obstacles: {kind='sector'|'circle', center, radius, start, end}."
    )
    human_start: Point2 = param([10.0, 3.33], doc="Human start [x, y] (m).")
    robot_start: list[float] = param(
        [6.67, 3.33, 0.0, 1.0], doc="Robot start [x, y, theta (rad), v (m/s)]."
    )
    arc_radius: float = param(
        5.0, gt=0, le=1e3, doc="Radius of the human's arc around circles (m)."
    )
    rounding_margin: float = param(
        1.0, ge=0, le=1e3, doc="Destinations within arc_radius + this of a circle are rounded (m)."
    )
    human_radius: float = param(0.3, gt=0, le=5.0, doc="Radius of the human's disc (m).")
    robot_radius: float = param(0.3, gt=0, le=5.0, doc="Radius of the robot's disc (m).")
    accel_min: float = param(-3.0, le=0, ge=-100.0, doc="Lower acceleration bound a_lb (m/s^2).")
    accel_max: float = param(1.0, ge=0, le=100.0, doc="Upper acceleration bound a_ub (m/s^2).")
    turn_rate_min: float = param(
        -math.pi / 6, le=0, ge=-100.0, doc="Lower turn-rate bound w_lb (rad/s)."
    )
    turn_rate_max: float = param(
        math.pi / 6, ge=0, le=100.0, doc="Upper turn-rate bound w_ub (rad/s)."
    )
    max_speed: float = param(
        math.inf, gt=0, doc="Robot speed cap (m/s); the paper has none (v >= 0 only)."
    )
    stop_at_contact: bool = param(
        True, doc="Cut the robot's motion at obstacle contact and set its speed to 0."
    )
    contact_tolerance: float = param(
        0.01, ge=0, le=0.5, doc="Gap below which the robot counts as touching (m)."
    )
    turn_window: float = param(
        2.0, ge=0, le=60.0, doc="The 'turning' flag stays on this long after a turn ends (s)."
    )

    @field_validator("destinations")
    @classmethod
    def _dests(cls, v: list[list[float]]) -> list[list[float]]:
        if not v:
            raise ValueError("needs at least one destination")
        return v

    @field_validator("robot_start")
    @classmethod
    def _rstart(cls, v: list[float]) -> list[float]:
        _check_len(v, 4, "[x, y, theta, v]")
        if v[3] < 0:
            raise ValueError("the start speed v must be >= 0")
        return v


def _central(dist: Mapping[str, Any]) -> float:
    kind = dist["dist"]
    if kind == "constant":
        return float(dist["value"])
    if kind == "normal":
        return float(np.clip(dist["mean"], dist.get("low", -np.inf), dist.get("high", np.inf)))
    if kind == "uniform":
        return 0.5 * (dist["low"] + dist["high"])
    if kind == "lognormal":
        return float(dist["median"])
    return float(dist["values"][0])


class FieldSimulator(Simulator):
    """Human-accompanying scene of ``seeds/000_*`` on a 2-D field with pymunk contacts.

    Robot state ``[x, y, theta, v]`` (theta unwrapped, as integrated by eq. 5c); action
    ``[a, w]`` (m/s^2, rad/s), clipped to the bounds. Measurement: the human position plus
    Gaussian noise. ``Truth.extra``: ``human_velocity`` (2,), ``leg`` (index of the
    destination walked to), ``turning`` (1 on the arc, during pauses at sharp turns, and
    ``turn_window`` s after either), ``contact_human`` and ``contact_obstacle`` (0/1),
    ``contact_onsets`` (contacts begun so far) and ``obstacle_clearance`` (gap between the
    robot's disc and the nearest obstacle, m).
    """

    name: ClassVar[str] = "field"
    Params: ClassVar[type[ParamSchema]] = FieldParams
    provides: ClassVar[frozenset[str]] = frozenset(
        {"robot:unicycle", "measurement:position2d", "world:obstacles2d"}
    )
    traits: ClassVar[Mapping[str, Trait]] = {
        "walking_speed": Trait(
            doc="Walking speed along the path (m/s).",
            dist={"dist": "normal", "mean": 1.5, "sd": 0.15, "low": 1.0, "high": 2.0},
            source="mean: REFERENCE A (2014 code, 1.5 m/s); SD assumed, of the order of the "
            "between-adult SD of comfortable gait speed (Bohannon 1997, Age Ageing 26:15-19)",
            low=0.1,
            high=3.0,
        ),
        "fix_noise_var": Trait(
            doc="Variance of the position-fix noise, per coordinate (m^2).",
            dist={"dist": "constant", "value": 2.0},
            source="REFERENCE A (2014 code: simulated fix noise variance 2 m^2)",
            low=0.0,
        ),
        "pause_duration": Trait(
            doc="Time the human stands at a destination before turning and walking on (s).",
            dist={"dist": "uniform", "low": 0.0, "high": 1.0},
            source="assumed (the paper's human does not stop; constant 0 replicates it)",
            low=0.0,
        ),
        "sway_amplitude": Trait(
            doc="Amplitude of the lateral gait sway about the path (m).",
            dist={"dist": "normal", "mean": 0.02, "sd": 0.005, "low": 0.0, "high": 0.05},
            low=0.0,
            source="assumed, after mediolateral centre-of-mass excursions of about 4 cm "
            "peak-to-peak at 1.5 m/s (Orendurff et al. 2004, J Rehabil Res Dev 41:829-834)",
        ),
        "sway_frequency": Trait(
            doc="Frequency of the lateral sway, one period per stride (Hz).",
            dist={"dist": "normal", "mean": 0.95, "sd": 0.08, "low": 0.6, "high": 1.3},
            low=0.0,
            source="assumed (stride frequency at a cadence of about 115 steps/min)",
        ),
    }

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        p = self.params
        self._pieces = self._layout(p)
        self._obstacles = tuple(ob.to_core() for ob in p.obstacles)
        self._space: pymunk.Space | None = None

    # -- validation ----------------------------------------------------------------------

    @classmethod
    def validate_params(cls, params: Mapping[str, Any], where: str = "") -> ParamSchema:
        """Validate the schema, then the layout (path clear of obstacles, starts free).

        Raises
        ------
        ParameterError
            With ``where.key: problem`` lines naming the offending key.
        """
        p = super().validate_params(params, where)
        where = where or f"{cls.kind} {cls.name!r}"
        try:
            cls._layout(p)
        except _LayoutError as exc:
            raise ParameterError([f"{where}.{exc.key}: {exc}"]) from None
        return p

    @staticmethod
    def _layout(p: Any) -> list[_Line | _Arc | _Pause]:
        dests = np.array(p.destinations, dtype=float)
        start = np.array(p.human_start, dtype=float)
        circles = [(np.array(o.center, float), o.radius) for o in p.obstacles if o.kind == "circle"]
        for key, pts in (("destinations", dests), ("human_start", start[None])):
            for i, q in enumerate(pts):
                if not (0 <= q[0] <= p.width and 0 <= q[1] <= p.height):
                    name = f"destination {i}" if key == "destinations" else "the start"
                    raise _LayoutError(key, f"{name} ({q[0]:g}, {q[1]:g}) lies outside the field")
        prev = start
        for i, d in enumerate(dests):
            if np.linalg.norm(d - prev) < _EPS:
                raise _LayoutError("destinations", f"destination {i} equals the previous point")
            prev = d
        pieces = _build_path(start, dests, circles, p.arc_radius, p.rounding_margin, p.human_radius)
        space, owner = _static_space(p.obstacles)
        for key, q, r in (
            ("human_start", p.human_start, p.human_radius),
            ("robot_start", p.robot_start[:2], p.robot_radius),
        ):
            hit = _nearest(space, (q[0], q[1]), r)
            if hit is not None:
                raise _LayoutError(key, f"overlaps obstacle {owner[hit.shape]}")
        for piece in pieces:
            if isinstance(piece, _Pause):
                continue
            n = max(2, math.ceil(piece.length / _PATH_CHECK_STEP) + 1)
            for s in np.linspace(0.0, piece.length, n):
                hit = _nearest(space, _piece_point(piece, float(s)), p.human_radius)
                if hit is not None:
                    d = dests[min(piece.leg, len(dests) - 1)]
                    raise _LayoutError(
                        "destinations",
                        f"the human's path to destination {piece.leg} ({d[0]:g}, {d[1]:g}) "
                        f"runs into obstacle {owner[hit.shape]}; move the destination or the "
                        "obstacle",
                    )
        return pieces

    # -- episode -------------------------------------------------------------------------

    @property
    def dt(self) -> float:
        """Simulator time step in seconds."""
        return self.params.dt

    def _trait(self, traits: Mapping[str, Any], name: str) -> float:
        value = traits.get(name)
        if value is None:
            value = _central(self.traits[name].dist)
        value = float(value)
        if not (math.isfinite(value) and value >= 0) or (name == "walking_speed" and value <= 0):
            bound = "> 0" if name == "walking_speed" else ">= 0"
            raise ValueError(f"participant trait {name!r} must be finite and {bound}, got {value}")
        return value

    def reset(
        self,
        *,
        rng: np.random.Generator,
        sensor_rng: np.random.Generator,
        participant: Participant,
    ) -> World:
        """Start an episode: place human and robot, draw the sway phase from ``rng``."""
        p = self.params
        tr = participant.traits
        self._noise_sd = math.sqrt(self._trait(tr, "fix_noise_var"))
        self._sensor_rng = sensor_rng
        self._timeline = _Timeline(
            self._pieces,
            speed=self._trait(tr, "walking_speed"),
            pause=self._trait(tr, "pause_duration"),
            sway_amp=self._trait(tr, "sway_amplitude"),
            sway_freq=self._trait(tr, "sway_frequency"),
            sway_phase=float(rng.uniform(0.0, _TWO_PI)),
            turn_window=p.turn_window,
        )
        self._build_space()
        self._k = 0
        x, y, th, v = (float(q) for q in p.robot_start)
        self._robot = [x, y, th, v]
        self._place(0.0)
        return World(
            robot_type="unicycle",
            dt=p.dt,
            bounds=np.array([[0.0, p.width], [0.0, p.height]]),
            goals=np.array(p.destinations, dtype=float),
            obstacles=self._obstacles,
            info={
                "accel_bounds": (p.accel_min, p.accel_max),
                "turn_rate_bounds": (p.turn_rate_min, p.turn_rate_max),
                "max_speed": p.max_speed,
                "robot_radius": p.robot_radius,
                "human_radius": p.human_radius,
                "human_start": np.array(p.human_start, dtype=float),
                "robot_start": np.array(p.robot_start, dtype=float),
            },
        )

    def _build_space(self) -> None:
        p = self.params
        space, _ = _static_space(p.obstacles)
        self._human_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        human = pymunk.Circle(self._human_body, p.human_radius)
        human.collision_type = _HUMAN
        human.filter = pymunk.ShapeFilter(categories=1 << _HUMAN)
        self._robot_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        robot = pymunk.Circle(self._robot_body, p.robot_radius + p.contact_tolerance)
        robot.collision_type = _ROBOT
        robot.sensor = True  # contacts are reported, never resolved by the solver
        robot.filter = pymunk.ShapeFilter(categories=1 << _ROBOT)
        space.add(self._human_body, human, self._robot_body, robot)
        self._touching = {_HUMAN: 0, _OBSTACLE: 0}
        self._onsets = 0

        def begin(arb: pymunk.Arbiter, _space: pymunk.Space, other: int) -> None:
            arb.process_collision = False
            if self._touching[_HUMAN] + self._touching[_OBSTACLE] == 0:
                self._onsets += 1
            self._touching[other] += 1

        def separate(arb: pymunk.Arbiter, _space: pymunk.Space, other: int) -> None:
            self._touching[other] = max(0, self._touching[other] - 1)

        for other in (_HUMAN, _OBSTACLE):
            space.on_collision(_ROBOT, other, begin=begin, separate=separate, data=other)
        self._space = space

    def _place(self, step_dt: float) -> None:
        """Move the bodies to the current poses, let pymunk find contacts, cache the truth."""
        t = self._k * self.params.dt
        hx, hy, hvx, hvy, leg = self._timeline.state(t)
        self._human_body.position = (hx, hy)
        self._robot_body.position = (self._robot[0], self._robot[1])
        # positions are set directly, so pymunk must not integrate velocities on top
        self._space.step(max(step_dt, 1e-6))
        r = self.params.robot_radius
        hit = _nearest(self._space, (self._robot[0], self._robot[1]), math.inf)
        self._obstacle_distance = hit.distance if hit is not None else math.inf
        clearance = hit.distance - r if hit is not None else math.inf
        c_h = self._touching[_HUMAN] > 0
        c_o = self._touching[_OBSTACLE] > 0
        self._truth = Truth(
            t=t,
            human=np.array([hx, hy]),
            robot=np.array(self._robot),
            collision=c_h or c_o,
            done=t >= self._timeline.t_end - _EPS,
            extra={
                "human_velocity": np.array([hvx, hvy]),
                "leg": float(leg),
                "turning": float(self._timeline.turning(t)),
                "contact_human": float(c_h),
                "contact_obstacle": float(c_o),
                "contact_onsets": float(self._onsets),
                "obstacle_clearance": clearance,
            },
        )

    def truth(self) -> Truth:
        """Ground truth at the current time."""
        return self._truth

    def measure(self) -> np.ndarray:
        """Human position plus N(0, fix_noise_var I) noise drawn from ``sensor_rng``."""
        return self._truth.human + self._noise_sd * self._sensor_rng.standard_normal(2)

    def idle_action(self) -> Action:
        """Zero acceleration and zero turn rate."""
        return Action(np.zeros(2))

    def step(self, action: Action) -> None:
        """Apply ``action = [a, w]`` for one step (eq. 5a-5c), clipped to the bounds."""
        p = self.params
        u = np.asarray(action.u, dtype=float)
        a, w = u.tolist() if u.shape == (2,) else (math.nan, math.nan)
        if not (math.isfinite(a) and math.isfinite(w)):
            raise ValueError(f"field: action must be 2 finite numbers [a, w], got {action.u!r}")
        a = min(max(a, p.accel_min), p.accel_max)  # eq. (6e)
        w = min(max(w, p.turn_rate_min), p.turn_rate_max)  # eq. (6f)
        x, y, th, v = self._robot
        dt = p.dt
        nx = x + v * math.cos(th) * dt  # eq. (5a)
        ny = y + v * math.sin(th) * dt
        nv = min(max(v + a * dt, 0.0), p.max_speed)  # eq. (5b), v >= 0
        nth = th + w * dt  # eq. (5c)
        # every point of the move is within its length of the start, whose distance to the
        # nearest obstacle _place measured: with a margin, no point of it can touch one
        clear = self._obstacle_distance - math.hypot(nx - x, ny - y) > p.robot_radius + 1e-6
        if p.stop_at_contact and v > 0 and not clear:
            frac = self._free_fraction(x, y, nx, ny)
            if frac < 1.0:
                nx, ny = x + frac * (nx - x), y + frac * (ny - y)
                nv = 0.0
        self._robot = [nx, ny, nth, nv]
        self._k += 1
        self._place(dt)

    def _free_fraction(self, x0: float, y0: float, x1: float, y1: float) -> float:
        """Largest fraction of the move (x0, y0) -> (x1, y1) keeping the robot off obstacles."""
        r = self.params.robot_radius
        space = self._space
        length = math.hypot(x1 - x0, y1 - y0)
        n = max(1, math.ceil(length / (0.5 * r)))
        lo = 0.0
        for j in range(1, n + 1):
            hi = j / n
            if _nearest(space, (x0 + hi * (x1 - x0), y0 + hi * (y1 - y0)), r) is None:
                lo = hi
                continue
            for _ in range(_BISECT_ITERS):
                mid = 0.5 * (lo + hi)
                if _nearest(space, (x0 + mid * (x1 - x0), y0 + mid * (y1 - y0)), r) is None:
                    lo = mid
                else:
                    hi = mid
            return lo
        return 1.0

    # -- pickling (pymunk spaces with Python callbacks do not pickle) -------------------------

    def __getstate__(self) -> dict[str, Any]:
        skip = {"_space", "_human_body", "_robot_body", "_truth", "_timeline", "_sensor_rng"}
        state = {k: v for k, v in self.__dict__.items() if k not in skip}
        state["_space"] = None
        return state


@hookimpl
def hristudy_register_components(registry: Any) -> None:
    """Register the ``field`` simulator."""
    registry.add(FieldSimulator)
