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

import math
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from hristudy.core.components import Simulator, Trait
from hristudy.core.hookspecs import hookimpl
from hristudy.core.params import ParameterError, ParamSchema, param
from hristudy.core.registry import lazy_import
from hristudy.core.types import Action, Ball, Participant, Sector, Truth, World

from .field_path import (
    _EPS,
    _TWO_PI,
    _Arc,
    _build_path,
    _LayoutError,
    _Line,
    _Pause,
    _piece_point,
    _Timeline,
)
from .field_scene import _HUMAN, _OBSTACLE, _ROBOT, _Scene

pymunk = lazy_import("pymunk", install="hristudy[field]")

__all__ = ["FieldSimulator", "ObstacleSpec"]

_PATH_CHECK_STEP = 0.2  # m: spacing of the path samples checked against obstacles
_BISECT_ITERS = 20
# pymunk steps are skipped while the robot is farther than this from any contact (_place);
# tests switch the skipping off to compare with stepping every time
_FAR_MARGIN = 0.05  # m
_SKIP_FAR_STEPS = True
_REACH = 1.0  # m: the nearest-obstacle query first looks this far beyond the last distance
_NOISE_BLOCK = 256  # readings' noise drawn at once (measure)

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


# FieldSimulator._layout's results by parameter set (JSON); a raised _LayoutError is not kept.
_LAYOUTS: dict[str, tuple[_Line | _Arc | _Pause, ...]] = {}
_LAYOUTS_KEPT = 64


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
        self._scene: _Scene | None = None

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
        where = cls.parameter_place(where)
        try:
            cls._layout(p)
        except _LayoutError as exc:
            raise ParameterError([f"{where}.{exc.key}: {exc}"]) from None
        return p

    @staticmethod
    def _layout(p: Any) -> tuple[_Line | _Arc | _Pause, ...]:
        """The human's path pieces of parameters ``p``, checked against the obstacles.

        A pure function of the parameters that takes milliseconds (the path is sampled
        against every obstacle), needed when the parameters are validated and again when a
        session builds its simulator: computed once per parameter set and process.
        """
        key = p.model_dump_json()
        pieces = _LAYOUTS.get(key)
        if pieces is None:
            pieces = tuple(FieldSimulator._checked_layout(p))
            if len(_LAYOUTS) >= _LAYOUTS_KEPT:
                _LAYOUTS.clear()
            _LAYOUTS[key] = pieces
        return pieces

    @staticmethod
    def _checked_layout(p: Any) -> list[_Line | _Arc | _Pause]:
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
        scene = _Scene(p.obstacles)
        for key, q, r in (
            ("human_start", p.human_start, p.human_radius),
            ("robot_start", p.robot_start[:2], p.robot_radius),
        ):
            hit = scene.hit(q[0], q[1], r)
            if hit is not None:
                raise _LayoutError(key, f"overlaps obstacle {scene.owner[hit]}")
        for piece in pieces:
            if isinstance(piece, _Pause):
                continue
            n = max(2, math.ceil(piece.length / _PATH_CHECK_STEP) + 1)
            for s in np.linspace(0.0, piece.length, n):
                hit = scene.hit(*_piece_point(piece, float(s)), p.human_radius)
                if hit is not None:
                    d = dests[min(piece.leg, len(dests) - 1)]
                    raise _LayoutError(
                        "destinations",
                        f"the human's path to destination {piece.leg} ({d[0]:g}, {d[1]:g}) "
                        f"runs into obstacle {scene.owner[hit]}; move the destination or the "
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
        self._noise: list[list[float]] = []  # scaled noise drawn ahead (measure)
        self._noise_next = 0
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
        self._limits = (  # read at every step
            p.accel_min,
            p.accel_max,
            p.turn_rate_min,
            p.turn_rate_max,
            p.max_speed,
            p.dt,
            p.robot_radius,
            p.stop_at_contact,
        )
        self._k = 0
        x, y, th, v = (float(q) for q in p.robot_start)
        self._robot = [x, y, th, v]
        self._obstacle_distance = math.inf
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
        self._scene = _Scene(p.obstacles)
        space = self._scene.space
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
        # beyond these centre distances pymunk cannot report a contact (see _place)
        self._far_obstacle = p.robot_radius + p.contact_tolerance + _FAR_MARGIN
        self._far_human = self._far_obstacle + p.human_radius

    def _place(self, step_dt: float) -> None:
        """Move the bodies to the current poses, let pymunk find contacts, cache the truth.

        pymunk is stepped only when it can report something: while no contact is in progress
        and the robot's contact disc is more than ``_FAR_MARGIN`` from every obstacle (the
        nearest-obstacle distance is measured anyway) and from the human's disc, a step would
        call no collision callback, so it is skipped (the bodies are moved at the next one).
        """
        t = self._k * self.params.dt
        hx, hy, hvx, hvy, leg = self._timeline.state(t)
        rx, ry = self._robot[0], self._robot[1]
        # the nearest obstacle is at most a step farther than it was (a guess for speed)
        distance = self._scene.distance(rx, ry, max(self._obstacle_distance, 0.0) + _REACH)
        self._obstacle_distance = distance
        touching = self._touching
        if not (
            _SKIP_FAR_STEPS
            and touching[_HUMAN] == 0
            and touching[_OBSTACLE] == 0
            and distance > self._far_obstacle
            and math.hypot(rx - hx, ry - hy) > self._far_human
        ):
            self._human_body.position = (hx, hy)
            self._robot_body.position = (rx, ry)
            # positions are set directly, so pymunk must not integrate velocities on top
            self._scene.space.step(max(step_dt, 1e-6))
        clearance = distance - self.params.robot_radius
        self._human_xy = (hx, hy)
        c_h = touching[_HUMAN] > 0
        c_o = touching[_OBSTACLE] > 0
        timeline = self._timeline
        # Truth(t, human, robot, collision, done, extra), positional: once a step
        self._truth = Truth(
            t,
            np.array([hx, hy]),
            np.array(self._robot),
            c_h or c_o,
            t >= timeline.t_end - _EPS,
            {
                "human_velocity": np.array([hvx, hvy]),
                "leg": float(leg),
                "turning": 1.0 if timeline.turning(t) else 0.0,
                "contact_human": 1.0 if c_h else 0.0,
                "contact_obstacle": 1.0 if c_o else 0.0,
                "contact_onsets": float(self._onsets),
                "obstacle_clearance": clearance,
            },
        )

    def truth(self) -> Truth:
        """Ground truth at the current time."""
        return self._truth

    def measure(self) -> np.ndarray:
        """Human position plus N(0, fix_noise_var I) noise drawn from ``sensor_rng``.

        The noise is drawn :data:`_NOISE_BLOCK` readings at a time: ``sensor_rng`` (this
        simulator's own stream) gives the same numbers in the same order as two at a time.
        """
        j = self._noise_next
        if j == len(self._noise):
            block = self._noise_sd * self._sensor_rng.standard_normal((_NOISE_BLOCK, 2))
            self._noise, j = block.tolist(), 0
        self._noise_next = j + 1
        nx, ny = self._noise[j]
        hx, hy = self._human_xy
        return np.array([hx + nx, hy + ny])

    def idle_action(self) -> Action:
        """Zero acceleration and zero turn rate."""
        return Action(np.zeros(2))

    def step(self, action: Action) -> None:
        """Apply ``action = [a, w]`` for one step (eq. 5a-5c), clipped to the bounds."""
        u = np.asarray(action.u, dtype=float)
        a, w = u.tolist() if u.shape == (2,) else (math.nan, math.nan)
        if not (math.isfinite(a) and math.isfinite(w)):
            raise ValueError(f"field: action must be 2 finite numbers [a, w], got {action.u!r}")
        a_lo, a_hi, w_lo, w_hi, v_max, dt, r, stop = self._limits
        a = min(max(a, a_lo), a_hi)  # eq. (6e)
        w = min(max(w, w_lo), w_hi)  # eq. (6f)
        x, y, th, v = self._robot
        nx = x + v * math.cos(th) * dt  # eq. (5a)
        ny = y + v * math.sin(th) * dt
        nv = min(max(v + a * dt, 0.0), v_max)  # eq. (5b), v >= 0
        nth = th + w * dt  # eq. (5c)
        # every point of the move is within its length of the start, whose distance to the
        # nearest obstacle _place measured: with a margin, no point of it can touch one
        clear = self._obstacle_distance - math.hypot(nx - x, ny - y) > r + 1e-6
        if stop and v > 0 and not clear:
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
        hit = self._scene.hit
        length = math.hypot(x1 - x0, y1 - y0)
        n = max(1, math.ceil(length / (0.5 * r)))
        lo = 0.0
        for j in range(1, n + 1):
            hi = j / n
            if hit(x0 + hi * (x1 - x0), y0 + hi * (y1 - y0), r) is None:
                lo = hi
                continue
            for _ in range(_BISECT_ITERS):
                mid = 0.5 * (lo + hi)
                if hit(x0 + mid * (x1 - x0), y0 + mid * (y1 - y0), r) is None:
                    lo = mid
                else:
                    hi = mid
            return lo
        return 1.0

    # -- pickling (pymunk spaces with Python callbacks do not pickle) -------------------------

    def __getstate__(self) -> dict[str, Any]:
        skip = {
            "_scene", "_human_body", "_robot_body", "_truth", "_timeline", "_sensor_rng", "_noise"
        }  # fmt: skip
        state = {k: v for k, v in self.__dict__.items() if k not in skip}
        state["_scene"] = None
        return state


@hookimpl
def hristudy_register_components(registry: Any) -> None:
    """Register the ``field`` simulator."""
    registry.add(FieldSimulator)
