"""Tabletop arm simulator ``arm`` (dartpy): a 7-DOF arm, a tracked human hand, table goals.

Robot state and actions (``World.robot_type = "arm7"``)
-------------------------------------------------------
``Truth.robot`` (what planners get) is the 17-vector ``[q (7, rad), qdot (7, rad/s), p_ee (3,
m)]``, ``p_ee`` the flange position in the table frame. With ``action = "joint_velocity"``
(default) ``Action.u`` is 7 joint velocities (rad/s); with ``action = "ee_velocity"`` it is a
3-vector flange velocity (m/s) mapped by damped least squares ``qdot = J^T (J J^T + lambda^2
I)^{-1} v`` on dartpy's Jacobian. Either way the joint velocities are scaled down together to
the velocity limits (so an end-effector direction is kept), a joint at a position limit
cannot move further out (its velocity is zeroed and, for end-effector actions, the DLS is
solved again without it) and positions are clipped to the limits.

Kinematic mode integrates ``q += qdot dt``; dynamic mode steps a dartpy world with gravity,
joint damping and joint limits enforced, tracking the joint velocities by computed torque (see
:mod:`.scene`).

The world
---------
``World.goals`` are the task goals (n, 3) (the model's defaults or the ``goals`` parameter);
``World.bounds`` the table's extent (3, 2); ``World.obstacles`` the boxes' footprints
(polygons; the boxes themselves are ``info["boxes"]``); ``World.info`` documents the arm
(``arm``, ``dh``, ``base``, ``flange``, ``joint_lower``, ``joint_upper``,
``joint_velocity_limit``, ``start_q``, radii) for planners doing their own kinematics with
:mod:`.kinematics`, plus ``robot_goal`` (the flange's target this episode),
``goal_tolerance``, ``collision_distance``, ``action``, ``link_names``, ``hand_radius``,
``table_height``, ``table`` and ``boxes``.

``Truth.human`` is the hand centre (3,). ``Truth.collision`` is true while the least distance
between the arm (``collision_on = "arm"``) or the flange body (``"end_effector"``, paper
002's end-effector-to-hand threshold) and the human (hand sphere and forearm cylinder) is
below ``collision_distance``. ``Truth.extra``: ``min_distance`` (m), ``closest_link`` (index into
``link_names``), ``link_distances`` (per link), ``ee_distance`` (flange body to the human),
``hand_velocity`` (3,), ``ee_velocity`` (3,), ``human_phase`` (index into
:data:`~.reach.PHASES`), ``human_goal``, ``robot_goal_distance`` and ``robot_at_goal`` (0/1).
The episode is done once the participant has finished and the flange is within
``goal_tolerance`` of the robot goal. With ``robot_goal = -2`` the planner chooses the goal
(``info["robot_goal"]`` is None): ``robot_goal_distance`` is to the nearest goal and the flange
has arrived when it is within ``goal_tolerance`` of one at below 2 cm/s.

Goal lattice and mounting (paper 001 Section 5.3, :mod:`.lattice`)
-------------------------------------------------------------------
``goal_config = "A"`` .. ``"D"`` (Figure 7) or ``goal_cells = [[column, row], ...]`` puts the
goals on the cells of a 3 x 3 lattice on the vertical plane ``x = lattice_centre[0]``
(``lattice_centre``, ``lattice_spacing``); ``info["goal_plane"]`` is then their lattice
coordinates ``(column, row) / 2``. Without them the goals are ``goals`` (or the model's) and
``info["goal_plane"]`` is the ``goal_plane`` parameter (default a row 0, 0.5, 1, ... at height
0, which describes the LWR 4's default goals). ``mounting_deg`` (0: robot on the human's side,
180: opposite) is ``info["mounting_deg"]``; the robot stays where it is, and the
``arm-observer`` world watches from the mounting's side (:mod:`.lattice`). Left unset, the
world is exactly the one before these options existed: the seated human faces the robot across
the table, so ``info["mounting_deg"]`` is 180, and the observer infers from 3-D positions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import AfterValidator

from hristudy.core.components import Simulator, Trait
from hristudy.core.params import ParameterError, ParamSchema, param
from hristudy.core.types import Action, Participant, Polygon, Truth, World

from .lattice import (
    DEFAULT_CENTRE,
    DEFAULT_SPACING,
    cell_positions,
    configuration_cells,
    lattice_coordinates,
)
from .models import MODELS, ArmModel
from .reach import REACH_TRAITS, HandPolicy, ReachingParticipant, RobotView, trait_value

__all__ = ["TRACKING_TRAITS", "ArmParams", "ArmSimulator"]


def _point3(v: list[float]) -> list[float]:
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError("must be 3 finite numbers [x, y, z]")
    return v


Point3 = Annotated[list[float], AfterValidator(_point3)]

TRACKING_TRAITS: dict[str, Trait] = {
    "tracking_noise": Trait(
        doc="Standard deviation of the hand-tracking error per axis (m).",
        dist={"dist": "constant", "value": 0.005},
        source="assumed: between optical motion capture (about 1 mm; paper 001's 100 Hz "
        "system) and Kinect-style skeleton tracking of the hand (1-2 cm; paper 002's 30 Hz "
        "Kinect); set it per study",
    ),
    "tracking_dropout": Trait(
        doc="Probability that a hand reading is lost (occlusion), per reading.",
        dist={"dist": "constant", "value": 0.0},
        source="assumed (0: the schedule's dropout models random losses; raise it for a "
        "participant who is often occluded)",
    ),
}


class ArmParams(ParamSchema):
    """Parameters of the ``arm`` simulator."""

    model: Literal["lwr4", "wam"] = param("lwr4", doc="Arm model (see docs/plugins/arm.md).")
    dt: float = param(0.01, gt=0, le=0.1, doc="Simulator step (s): 0.01 for 001, 1/120 for 002.")
    action: Literal["joint_velocity", "ee_velocity"] = param(
        "joint_velocity", doc="Meaning of Action.u: 7 joint velocities or a 3-D flange velocity."
    )
    mode: Literal["kinematic", "dynamic"] = param(
        "kinematic", doc="Integrate joint velocities, or step a dartpy world (torque control)."
    )
    dls_damping: float = param(
        0.05, gt=0, le=1.0, doc="Damping lambda of the DLS map for ee_velocity actions (m)."
    )
    joint_damping: float = param(
        0.5, ge=0, le=100.0, doc="Dynamic mode: joint damping coefficient (N m s/rad)."
    )
    velocity_gain: float = param(
        50.0, gt=0, le=1e4, doc="Dynamic mode: gain of the joint-velocity tracking (1/s)."
    )
    goals: list[Point3] = param([], doc="Task goals [[x, y, z], ...] (empty: the model's).")
    robot_goal: int = param(
        -1,
        ge=-2,
        le=99,
        doc="Goal index the flange must reach (-1: drawn per episode; -2: the planner "
        "chooses, and the flange at rest within goal_tolerance of any goal has arrived).",
    )
    goal_plane: list[list[float]] = param(
        [],
        doc="Lattice coordinates (horizontal, vertical) of the goals for task "
        "generalisation (paper 001 Section 5.3; empty: a row 0, 0.5, 1, ... at height 0).",
    )
    mounting_deg: float | None = param(
        None,
        ge=0.0,
        le=180.0,
        doc="Robot-human relative mounting angle: 0 (robot on the human's side) or 180 deg "
        "(opposite); sets where arm-observer watches from (unset: info 180, the seated human "
        "facing the robot, and no viewpoint).",
    )
    goal_config: Literal["", "A", "B", "C", "D"] = param(
        "", doc="Goals on the lattice cells of a Figure 7 configuration of paper 001 ('': none)."
    )
    goal_cells: list[list[int]] = param(
        [], doc="Goals on these lattice cells [[column, row], ...], each 0..2 (empty: none)."
    )
    lattice_centre: Point3 = param(
        list(DEFAULT_CENTRE), doc="Table-frame position of the lattice's middle cell (m)."
    )
    lattice_spacing: float = param(
        DEFAULT_SPACING, gt=0.0, le=0.5, doc="Distance between neighbouring lattice cells (m)."
    )
    goal_tolerance: float = param(
        0.02, gt=0, le=1.0, doc="Flange within this of the robot goal counts as arrived (m)."
    )
    collision_distance: float = param(
        0.08, ge=0, le=1.0, doc="Human-arm distance below which a collision is counted (m)."
    )
    collision_on: Literal["arm", "end_effector"] = param(
        "arm", doc="Distance that counts for collisions: any link, or the flange body (002)."
    )
    hand_radius: float = param(0.045, gt=0, le=0.2, doc="Radius of the hand sphere (m).")
    forearm_radius: float = param(0.035, gt=0, le=0.2, doc="Radius of the forearm cylinder (m).")
    forearm_length: float = param(
        0.25, ge=0, le=0.6, doc="Forearm cylinder length (m); 0 leaves the forearm out."
    )
    hand_rest: Point3 = param([0.55, -0.2, 0.06], doc="Right hand's rest position (m).")
    shoulder: Point3 = param([0.30, -0.2, 0.45], doc="Right shoulder position (m).")
    reaches: int = param(1, ge=1, le=100, doc="Reach-and-return cycles of the participant.")
    start_delay: float = param(0.5, ge=0, le=60.0, doc="Time of the participant's cue (s).")
    human_goal: int = param(
        -1, ge=-1, le=99, doc="Goal index the human reaches for (-1: drawn per reach)."
    )


class ArmSimulator(Simulator):
    """Tabletop arm with a reaching human hand (see the module docstring)."""

    name: ClassVar[str] = "arm"
    Params: ClassVar[type[ParamSchema]] = ArmParams
    provides: ClassVar[frozenset[str]] = frozenset(
        {"robot:arm7", "measurement:position3d", "world:table3d"}
    )
    traits: ClassVar[Mapping[str, Trait]] = {**REACH_TRAITS, **TRACKING_TRAITS}

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        p = self.params
        self.model: ArmModel = MODELS[p.model]
        cells = _lattice_cells(p)
        if cells is not None:
            goals = cell_positions(cells, np.array(p.lattice_centre), p.lattice_spacing)
        else:
            goals = np.array(p.goals, dtype=float) if p.goals else self.model.goals.copy()
        self._goals = goals.reshape(-1, 3)
        self._plane = (
            lattice_coordinates(cells).tolist() if cells is not None else list(p.goal_plane)
        )
        self._build_scene()

    @classmethod
    def validate_params(cls, params: Mapping[str, Any], where: str = "") -> ParamSchema:
        """Validate the schema, then the goal indices against the number of goals.

        Raises
        ------
        ParameterError
            With ``where.key: problem`` lines naming the offending key.
        """
        p = super().validate_params(params, where)
        where = cls.parameter_place(where)
        problems = []
        if p.mounting_deg is not None and p.mounting_deg not in (0.0, 180.0):
            problems.append(f"{where}.mounting_deg: must be 0 or 180, got {p.mounting_deg:g}")
        if p.goal_config and p.goal_cells:
            problems.append(f"{where}.goal_cells: give goal_config or goal_cells, not both")
        lattice = bool(p.goal_config or p.goal_cells)
        for key in ("goals", "goal_plane"):
            if lattice and getattr(p, key):
                problems.append(f"{where}.{key}: the lattice (goal_config/goal_cells) sets it")
        bad = [c for c in p.goal_cells if len(c) != 2 or not all(0 <= v <= 2 for v in c)]
        if bad:
            problems.append(f"{where}.goal_cells: cells are [column, row] in 0..2, got {bad}")
        if problems:
            raise ParameterError(problems)
        cells = _lattice_cells(p)
        if cells is not None:
            n = len(cells)
        else:
            n = len(p.goals) if p.goals else len(MODELS[p.model].goals)
        problems = [
            f"{where}.{key}: must be -1 or a goal index < {n}, got {getattr(p, key)}"
            for key in ("robot_goal", "human_goal")
            if getattr(p, key) >= n
        ]
        if problems:
            raise ParameterError(problems)
        return p

    def _build_scene(self) -> None:
        from .scene import ArmScene  # imports dartpy

        p = self.params
        self._scene = ArmScene(
            self.model,
            p.hand_radius,
            p.forearm_radius,
            p.forearm_length,
            dynamic=p.mode == "dynamic",
            dt=p.dt,
            damping=p.joint_damping,
            velocity_gain=p.velocity_gain,
        )
        self._lower = self.model.joint_lower
        self._upper = self.model.joint_upper
        self._vmax = self.model.joint_velocity_limit
        self._lower_list = self._lower.tolist()
        self._upper_list = self._upper.tolist()
        self._inv_dt = 1.0 / self.params.dt
        self._lam2 = self.params.dls_damping**2 * np.eye(3)
        self._whole_arm = self.params.collision_on == "arm"

    @property
    def dt(self) -> float:
        """Simulator time step in seconds."""
        return self.params.dt

    # -- episode -------------------------------------------------------------------------

    def make_participant(self, participant: Participant) -> HandPolicy:
        """The participant's hand policy; override to simulate another kind of human."""
        p = self.params
        return ReachingParticipant(
            participant.traits,
            np.array(p.hand_rest),
            np.array(p.shoulder),
            forearm_length=p.forearm_length,
            hand_radius=p.hand_radius,
            reaches=p.reaches,
            start_delay=p.start_delay,
            goal_index=p.human_goal,
        )

    def reset(
        self,
        *,
        rng: np.random.Generator,
        sensor_rng: np.random.Generator,
        participant: Participant,
    ) -> World:
        """Start an episode: arm at its start pose, robot goal and participant from ``rng``."""
        p = self.params
        if self._scene is None or p.mode == "dynamic":
            # a fresh dartpy world per episode: its solver keeps state between steps (warm
            # starts, constraint impulses), so reusing it would make episodes differ
            self._build_scene()
        tr = participant.traits
        self._noise = float(trait_value(tr, "tracking_noise", self.traits))
        self._dropout = float(trait_value(tr, "tracking_dropout", self.traits))
        if not (self._noise >= 0 and 0 <= self._dropout <= 1):
            raise ValueError("traits: tracking_noise must be >= 0, tracking_dropout in [0, 1]")
        self._sensor_rng = sensor_rng
        self._any_goal = p.robot_goal == -2
        if self._any_goal:  # the planner chooses; arrival is judged against every goal
            g = -1
            self._robot_goal = None
        else:
            g = p.robot_goal if p.robot_goal >= 0 else int(rng.integers(len(self._goals)))
            self._robot_goal = self._goals[g].copy()
            self._robot_goal_list = self._robot_goal.tolist()
        self._robot_goal_index = g
        n = len(self._goals)
        plane = self._plane or [[0.5 * i, 0.0] for i in range(n)]
        if len(plane) != n:
            raise ValueError(f"arm: goal_plane has {len(plane)} rows for {n} goals")
        info = self.model.info() | {
            "robot_goal": None if self._robot_goal is None else self._robot_goal.copy(),
            "robot_goal_index": g,
            "goal_plane": [list(map(float, row)) for row in plane],
            # unset: the human faces the robot across the table (opposite, 180 deg)
            "mounting_deg": 180.0 if p.mounting_deg is None else float(p.mounting_deg),
            "goal_tolerance": p.goal_tolerance,
            "collision_distance": p.collision_distance,
            "action": p.action,
            "link_names": tuple(self._scene.names),
            "hand_radius": p.hand_radius,
            "table_height": 0.0,
            "table": {"x": list(_BOUNDS[0]), "y": list(_BOUNDS[1]), "height": 0.0},
            "boxes": self.model.boxes.tolist(),
        }
        world = World(
            robot_type="arm7",
            dt=p.dt,
            bounds=_BOUNDS.copy(),
            goals=self._goals.copy(),
            obstacles=tuple(_footprint(b) for b in self.model.boxes),
            info=info,
        )
        self._human = self.make_participant(participant)
        self._human.start(rng=rng, world=world)
        self._k = 0
        self._q = self.model.start_q.copy()
        self._qdot = np.zeros(self.model.n_joints)
        self._scene.set_state(self._q, self._qdot)
        self._ee_prev = self._scene.ee_position()
        self._limited = _at_limit(self._q, self._lower_list, self._upper_list)
        self._place()
        return world

    def _place(self) -> None:
        """Move the hand, measure distances and cache the truth of the current step."""
        p = self.params
        t = self._k * p.dt
        scene = self._scene
        ee = scene.ee_position()
        ee_vel = (ee - self._ee_prev) * self._inv_dt if self._k else np.zeros(3)
        # q and ee are fresh arrays every step (never mutated in place): no copies needed
        hand = self._human.step(t, RobotView(t, self._q, ee, ee_vel))
        scene.place_human(hand.position, hand.elbow)
        self._hand = hand
        dist = scene.link_distances()
        closest = int(dist.argmin())
        dmin = float(dist[closest])
        if self._any_goal:
            goal_dist = float(np.sqrt(((self._goals - ee) ** 2).sum(axis=1)).min())
            at_goal = goal_dist <= p.goal_tolerance and _norm3(ee_vel) < _REST_SPEED
        else:
            (ex, ey, ez), (gx, gy, gz) = ee.tolist(), self._robot_goal_list
            goal_dist = math.sqrt((ex - gx) ** 2 + (ey - gy) ** 2 + (ez - gz) ** 2)
            at_goal = goal_dist <= p.goal_tolerance
        self._truth = Truth(
            t=t,
            human=hand.position,
            robot=np.concatenate([self._q, self._qdot, ee]),
            collision=(dmin if self._whole_arm else float(dist[-1])) < p.collision_distance,
            done=self._human.finished and at_goal,
            extra={
                "min_distance": dmin,
                "closest_link": float(closest),
                "link_distances": dist,
                "ee_distance": float(dist[-1]),
                "hand_velocity": hand.velocity,
                "ee_velocity": ee_vel,
                "human_phase": float(hand.phase),
                "human_goal": float(hand.goal),
                "robot_goal_distance": goal_dist,
                "robot_at_goal": float(at_goal),
            },
        )
        self._ee_prev = ee

    def truth(self) -> Truth:
        """Ground truth at the current time."""
        return self._truth

    def measure(self) -> np.ndarray | None:
        """Hand position plus N(0, tracking_noise^2 I); None with probability tracking_dropout."""
        rng = self._sensor_rng
        z = self._truth.human + self._noise * rng.standard_normal(3)
        if self._dropout and rng.random() < self._dropout:
            return None
        return z

    def idle_action(self) -> Action:
        """Zero velocity."""
        return Action(np.zeros(3 if self.params.action == "ee_velocity" else 7))

    def joint_velocities(self, u: np.ndarray) -> np.ndarray:
        """Joint velocities of an action, within the velocity and position limits."""
        p = self.params
        q = self._q
        if p.action == "ee_velocity":
            if u.shape != (3,):
                raise ValueError(f"arm: an ee_velocity action is 3 numbers, got shape {u.shape}")
            J = self._scene.ee_jacobian()
            qdot = _dls(J, u, self._lam2)
            blocked = _blocked(q, qdot, self._lower, self._upper) if self._limited else None
            if blocked is not None:  # solve again without the joints held at a limit
                J[:, blocked] = 0.0
                qdot = _dls(J, u, self._lam2)
        else:
            if u.shape != (self.model.n_joints,):
                raise ValueError(
                    f"arm: a joint_velocity action is {self.model.n_joints} numbers, got {u.shape}"
                )
            qdot = u.copy()
        blocked = _blocked(q, qdot, self._lower, self._upper) if self._limited else None
        if blocked is not None:
            qdot[blocked] = 0.0
        over = float((np.abs(qdot) / self._vmax).max())
        if over > 1.0:
            qdot /= over
        return qdot

    def step(self, action: Action) -> None:
        """Apply ``action`` for one step (see the module docstring)."""
        p = self.params
        u = np.asarray(action.u, dtype=float)
        if not math.isfinite(u.sum()):  # NaN and inf propagate into the sum
            raise ValueError(f"arm: action must be finite, got {action.u!r}")
        qdot = self.joint_velocities(u)
        scene = self._scene
        if p.mode == "dynamic":
            scene.step_dynamic(qdot)
            self._q = scene.positions()
            self._qdot = scene.velocities()
        else:
            # np.minimum/np.maximum: np.clip's dispatch costs more than the arithmetic here
            q = np.minimum(np.maximum(self._q + qdot * p.dt, self._lower), self._upper)
            self._qdot = (q - self._q) * self._inv_dt
            self._q = q
            scene.set_positions(q)  # velocities matter to dartpy only in dynamic mode
        self._limited = _at_limit(self._q, self._lower_list, self._upper_list)
        self._k += 1
        self._place()

    # -- pickling: dartpy objects do not pickle; rebuild them ------------------------------

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_scene"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._build_scene()
        if "_q" in state:  # pickled mid-episode: restore the arm and the human shapes
            self._scene.set_state(self._q, self._qdot)
            self._scene.place_human(self._hand.position, self._hand.elbow)


def _lattice_cells(p: ArmParams) -> np.ndarray | None:
    """The goals' lattice cells (n, 2), or None when the goals are not on the lattice."""
    if p.goal_config:
        return np.array(configuration_cells(p.goal_config), dtype=int)
    if p.goal_cells:
        return np.array(p.goal_cells, dtype=int).reshape(-1, 2)
    return None


_REST_SPEED = 0.02  # m/s: with robot_goal = -2 the flange must be this slow to have arrived


def _norm3(v: np.ndarray) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


_BOUNDS = np.array([[0.0, 2.0], [-1.0, 1.0], [0.0, 1.5]])  # table top x, y and height range


def _footprint(box: np.ndarray) -> Polygon:
    """A box's footprint on the table, counter-clockwise (what top-view figures draw)."""
    cx, cy, _, sx, sy, _ = box
    hx, hy = sx / 2, sy / 2
    corners = [[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]]
    return Polygon(np.array(corners))


def _at_limit(q: np.ndarray, lower: list[float], upper: list[float]) -> bool:
    """Whether a joint is at a position limit (Python floats: cheaper than four ufuncs)."""
    return any(x <= lo or x >= hi for x, lo, hi in zip(q.tolist(), lower, upper, strict=True))


def _blocked(
    q: np.ndarray, qdot: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray | None:
    """Joints at a limit whose velocity points further out (None when there are none)."""
    blocked = ((q <= lower) & (qdot < 0)) | ((q >= upper) & (qdot > 0))
    return blocked if blocked.any() else None


def _dls(J: np.ndarray, v: np.ndarray, lam2: np.ndarray) -> np.ndarray:
    """``J^T (J J^T + lambda^2 I)^{-1} v`` by Cramer's rule on the symmetric 3 x 3 system.

    Cheaper than ``np.linalg.pinv`` of the 3 x 7 and than ``np.linalg.solve`` (whose call
    overhead dominates at this size); the damping keeps the system well conditioned.
    """
    (a, b, c), (_, d, e), (_, _, f) = (J @ J.T + lam2).tolist()
    v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    x = np.array(
        [
            (c00 * v0 + c01 * v1 + c02 * v2) / det,
            (c01 * v0 + c11 * v1 + c12 * v2) / det,
            (c02 * v0 + c12 * v1 + c22 * v2) / det,
        ]
    )
    return J.T @ x
