"""The simulated observer of paper 001 (legible motion): simulator ``arm-observer``.

The participant watches the robot's end effector, infers which of the robot's goals it is
heading for, commits once confident, and after a reaction latency reaches for the matching
goal of its own (a wrong guess is possible). Across trials it learns what the robot's motion
to each goal looks like, so even a robot that never changes gets recognised sooner.

Goal inference (every simulator step ``t``, perceived flange position ``Q~_t``, start ``S``)
----------------------------------------------------------------------------------------
Dragan & Srinivasa's observer (Dragan, Lee & Srinivasa 2013, "Legibility and predictability
of robot motion", HRI, eq. 5-7, with Euclidean path length as the cost ``C`` and a
rationality ``beta``)::

    P(G | xi_{S->Q}) ∝ exp(-beta (C(xi_{S->Q}) + |Q - G|)) / exp(-beta |S - G|) P(G)

The path cost so far ``C(xi_{S->Q})`` is the same for every goal and cancels when
normalising, leaving ``log P(G) = beta (|S - G| - |Q - G|) + const`` (uniform prior). To
this the learned part adds a template likelihood (an assumption of ours, not in Dragan's
model)::

    log P(G | ...) += -w_G |Q~_t - m_G(t)|^2 / (2 s^2),   w_G = n_G / (n_G + n_half)

``m_G(t)`` is the mean flange path seen on earlier trials to goal ``G`` (time from the
trial's start), ``n_G`` how many such trials, ``n_half`` the trait ``memory_half`` and ``s``
the trait ``template_sd``. Before any trial every ``w_G`` is 0 (pure legibility inference).

Viewpoint: with the world's ``mounting_deg`` set (0 or 180), the observer sees from the
mounting's side (:mod:`.lattice`): ``Q~_t``, the start ``S``, the goals and the learned
templates are the points where the lines of sight from its eye (``observer_eye``, default
:func:`~.lattice.eye_position`) meet the goal plane ``x = lattice_centre[0]``, and the
posterior above is computed there. With ``mounting_deg`` unset they are the 3-D positions (the
posterior is then the same from every side).

Perception: ``Q~_t = Q_t + n_t`` with ``n_t`` a first-order autoregressive noise (stationary
SD ``perception_noise``, correlation time 0.2 s; assumed: people's estimate of a moving
point is noisy and smooth), from the world stream, so episodes stay reproducible.

Commitment and reach: once the flange has moved 1 cm from its start, the first step at which
``max_G P(G) >= confidence_threshold``, or, if that never happens, when the flange is within
3 cm of a goal (the robot's goal is then plain), or, with ``commit_at_rest`` > 0, once the
flange has rested (below 2 cm/s) for ``commit_at_rest`` s (the robot has stopped short of its
goal: the human guesses from what it saw), the observer commits to ``argmax P``;
``reaction_time`` later it starts a minimum-jerk reach (:class:`~.reach.MinimumJerkReach`,
mean speed ``reach_speed``) from its rest position to its own goal of the same index, dwells
``dwell_time`` and is done (it does not return).

Learning (``Simulator.learn``, the only place the observer's memory changes): after a trial
the flange path (``record.robot[:, 14:17]``) updates the template of the goal the flange
ended at (nearest goal to the last position; what the human sees): a running mean over at
most ``memory_trials`` trials (an exponential forgetting after that, so templates follow a
robot that adapts). ``learn()`` reports ``observed_goal`` and ``seen_g<i>`` (trials seen per
goal).

Per-step ``Truth.extra`` added: ``observer_posterior`` (n_goals,), ``observer_confidence``
(max posterior), ``observer_guess`` (-1 before the commitment), ``observer_committed`` (0/1).
The metric ``arm_observer`` turns them into prediction time, wrong prediction and human
motion time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np

from hristudy.core.components import Trait
from hristudy.core.params import ParameterError, ParamSchema, param
from hristudy.core.types import Participant, TrialOutcome, World

from .lattice import eye_position, project_to_plane
from .reach import (
    PHASES,
    REACH_TRAITS,
    HandState,
    MinimumJerkReach,
    RobotView,
    trait_value,
)
from .simulator import TRACKING_TRAITS, ArmParams, ArmSimulator, Point3

__all__ = ["OBSERVER_TRAITS", "ArmObserverSimulator", "GoalObserver", "ObserverParams"]

OBSERVER_TRAITS: dict[str, Trait] = {
    "rationality": Trait(
        doc="beta of the legibility posterior (1/m): how sharply distance gained toward a "
        "goal counts as evidence for it.",
        dist={"dist": "lognormal", "median": 20.0, "sigma": 0.25},
        source="assumed (Dragan & Srinivasa's beta is a free parameter; chosen so a straight "
        "reach of the LWR 4 is recognised after about half its path)",
        low=0.0,
    ),
    "confidence_threshold": Trait(
        doc="Posterior probability of the leading goal at which the observer commits.",
        dist={"dist": "normal", "mean": 0.7, "sd": 0.05, "low": 0.5, "high": 0.9},
        source="assumed",
        low=0.34,
        high=1.0,
    ),
    "perception_noise": Trait(
        doc="SD of the error of the perceived flange position per axis (m).",
        dist={"dist": "constant", "value": 0.01},
        source="assumed (of the order of a centimetre at about 1 m viewing distance)",
        low=0.0,
    ),
    "memory_half": Trait(
        doc="Trials to one goal after which the learned template has half its weight.",
        dist={"dist": "lognormal", "median": 15.0, "sigma": 0.3},
        source="assumed (chosen so a non-adaptive robot gets predicted a few percent faster "
        "over the 150 trials of a session, as the paper's 3.8 % / 4.5 %)",
        low=0.0,
    ),
    "template_sd": Trait(
        doc="Spread s of the learned template likelihood (m).",
        dist={"dist": "constant", "value": 0.08},
        source="assumed",
        low=1e-6,
    ),
}

_MEMORY_STEPS = 600  # template samples (6 s at 10 ms); later steps use the last one
_NOISE_TAU = 0.2  # s, correlation time of the perception noise
_PLAIN_DISTANCE = 0.03  # m: a flange this close to a goal makes the goal plain
_MOVED = 0.01  # m: the observer commits only once the flange has visibly moved
_REST_SPEED = 0.02  # m/s: a flange slower than this is at rest (commit_at_rest)
_EYE_OFF_PLANE = 0.05  # m: an eye on the goal plane sees no image of it


class ObserverParams(ArmParams):
    """Parameters of ``arm-observer``: the arm's, the human goals and the memory."""

    human_goals: list[Point3] = param(
        [],
        doc="The observer's own goals, one per robot goal (empty: each robot goal moved to "
        "x = 0.75 m on the table, in front of the human).",
    )
    memory_trials: int = param(
        50, ge=1, le=100000, doc="Trials over which a goal's template is a running mean."
    )
    commit_at_rest: float = param(
        0.0,
        ge=0.0,
        le=10.0,
        doc="Commit after the flange, having moved, rests this long (s) short of every goal "
        "(0: never; then a robot stalled off its goal leaves the observer waiting).",
    )
    observer_eye: Point3 | None = param(
        None,
        doc="The observer's eye (m) when mounting_deg is set, at least 5 cm off the goal plane "
        "(None: the mounting's, docs/plugins/arm.md).",
    )


class View:
    """The observer's view: lines of sight from ``eye`` onto the plane ``x = plane_x``."""

    def __init__(self, eye: np.ndarray, plane_x: float) -> None:
        self.eye = np.asarray(eye, dtype=float)
        self.plane_x = float(plane_x)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Image of ``points`` ``(..., 3)`` on the plane (:func:`~.lattice.project_to_plane`)."""
        return project_to_plane(points, self.eye, self.plane_x)


class GoalObserver:
    """Hand policy of the observer (see the module docstring).

    Parameters
    ----------
    traits : Mapping
        Participant traits (:data:`OBSERVER_TRAITS` and the reach traits).
    rest : array (3,)
        Hand rest position (already mirrored for handedness by the caller).
    human_goals : array (n, 3)
        The observer's own goal per robot goal (hand centre targets).
    templates, counts : arrays
        The learned flange paths ``(n, _MEMORY_STEPS, 3)`` and trials seen per goal (read only).
    shoulder, forearm_length : for the forearm's elbow end.
    view : View or None
        What the observer sees of a 3-D point (None: the point itself).
    """

    def __init__(
        self,
        traits: Mapping[str, Any],
        rest: np.ndarray,
        shoulder: np.ndarray,
        human_goals: np.ndarray,
        templates: np.ndarray,
        counts: np.ndarray,
        *,
        forearm_length: float,
        view: View | None = None,
        commit_at_rest: float = 0.0,
    ) -> None:
        def tr(name: str) -> float:
            table = OBSERVER_TRAITS if name in OBSERVER_TRAITS else REACH_TRAITS
            return float(trait_value(traits, name, table))

        self.beta = tr("rationality")
        self.threshold = tr("confidence_threshold")
        self.noise = tr("perception_noise")
        self.half = tr("memory_half")
        self.sd = tr("template_sd")
        self.speed = tr("reach_speed")
        self.reaction = tr("reaction_time")
        self.dwell = tr("dwell_time")
        if not (self.speed > 0 and self.sd > 0 and self.beta >= 0 and self.noise >= 0):
            raise ValueError("observer traits: reach_speed, template_sd > 0; others >= 0")
        self.rest = np.asarray(rest, dtype=float)
        self.shoulder = np.asarray(shoulder, dtype=float)
        self.human_goals = np.asarray(human_goals, dtype=float)
        self.templates = templates
        self.weights = counts / (counts + self.half) if self.half > 0 else np.ones_like(counts)
        self.forearm_length = forearm_length
        self.view = view
        self.commit_at_rest = float(commit_at_rest)

    def start(self, *, rng: np.random.Generator, world: World) -> None:
        """Reset the inference; the perception noise is drawn from ``rng`` (world stream)."""
        self.goals = np.asarray(world.goals, dtype=float)
        # the goals as the observer sees them (the same array without a view)
        self.seen_goals = self.goals if self.view is None else self.view(self.goals)
        if len(self.goals) != len(self.human_goals):
            raise ValueError(
                f"observer: {len(self.human_goals)} human goals for {len(self.goals)} robot goals"
            )
        self._rng = np.random.default_rng(int(rng.integers(2**63)))
        self._a = math.exp(-world.dt / _NOISE_TAU)
        self._n = self.noise * self._rng.standard_normal(3)
        self._start: np.ndarray | None = None
        self._k = 0
        self.guess = -1
        self.posterior = np.full(len(self.goals), 1.0 / len(self.goals))
        self._reach: MinimumJerkReach | None = None
        self._finished = False
        self._rest_since: float | None = None

    def infer(self, k: int, perceived: np.ndarray) -> np.ndarray:
        """Goal posterior at step ``k`` from the perceived flange position (module docstring;
        ``perceived`` already in the observer's view)."""
        assert self._start is not None
        goals = self.seen_goals
        logp = self.beta * (
            np.linalg.norm(self._start - goals, axis=1) - np.linalg.norm(perceived - goals, axis=1)
        )
        m = self.templates[:, min(k, _MEMORY_STEPS - 1)]
        logp -= self.weights * ((perceived - m) ** 2).sum(axis=1) / (2 * self.sd**2)
        p = np.exp(logp - logp.max())
        return p / p.sum()

    def step(self, t: float, robot: RobotView) -> HandState:
        """Perceive, infer, commit, reach."""
        k = self._k
        self._k += 1
        view = self.view
        if self._start is None:
            self._start = self._ee0 = np.array(robot.ee, dtype=float)
            if view is not None:
                self._start = view(self._start)
        if self.guess < 0:
            a = self._a
            self._n = a * self._n + math.sqrt(1 - a * a) * self.noise * self._rng.standard_normal(3)
            seen = robot.ee + self._n
            self.posterior = self.infer(k, seen if view is None else view(seen))
            plain = np.linalg.norm(self.goals - robot.ee, axis=1).min() <= _PLAIN_DISTANCE
            moved = float(np.linalg.norm(robot.ee - self._ee0)) >= _MOVED
            rested = False
            if self.commit_at_rest > 0.0:
                v = robot.ee_velocity
                if moved and float(np.sqrt(v @ v)) < _REST_SPEED:
                    self._rest_since = t if self._rest_since is None else self._rest_since
                    rested = t - self._rest_since >= self.commit_at_rest
                else:
                    self._rest_since = None
            if moved and (self.posterior.max() >= self.threshold or plain or rested):
                self.guess = int(self.posterior.argmax())
                target = self.human_goals[self.guess]
                duration = max(float(np.linalg.norm(target - self.rest)) / self.speed, 1e-3)
                self._reach = MinimumJerkReach(self.rest, target, duration, t + self.reaction)
        reach = self._reach
        if reach is None or t < reach.t0:
            pos, vel, phase = self.rest.copy(), np.zeros(3), PHASES.index("wait")
        elif t < reach.t_end:
            pos, vel = reach.state(t)
            phase = PHASES.index("reach")
        else:
            pos, vel, phase = reach.goal.copy(), np.zeros(3), PHASES.index("dwell")
            self._finished = t >= reach.t_end + self.dwell
        u = self.shoulder - pos
        elbow = pos + (self.forearm_length / math.sqrt(float(u @ u))) * u
        return HandState(pos, vel, elbow, phase, self.guess)

    @property
    def finished(self) -> bool:
        """True once the reach is over and the dwell time has passed."""
        return self._finished


class ArmObserverSimulator(ArmSimulator):
    """The ``arm`` world with the legibility observer as participant (module docstring)."""

    name: ClassVar[str] = "arm-observer"
    Params: ClassVar[type[ParamSchema]] = ObserverParams
    # world:goal-observer: a simulated human who infers the robot's goal, reported by the
    # arm_observer metric (prediction time, wrong prediction), which learning planners need
    provides: ClassVar[frozenset[str]] = ArmSimulator.provides | {"world:goal-observer"}
    traits: ClassVar[Mapping[str, Trait]] = {
        **{k: v for k, v in REACH_TRAITS.items() if k != "hand_offset"},
        **OBSERVER_TRAITS,
        **TRACKING_TRAITS,
    }
    learns: ClassVar[bool] = True

    @classmethod
    def validate_params(cls, params: Mapping[str, Any], where: str = "") -> ObserverParams:
        """The arm world's checks, then the observer's eye off the goal plane.

        Raises
        ------
        ParameterError
            With ``where.key: problem`` lines naming the offending key.
        """
        p = super().validate_params(params, where)
        plane_x = p.lattice_centre[0]
        if p.observer_eye is not None and abs(p.observer_eye[0] - plane_x) < _EYE_OFF_PLANE:
            where = cls.parameter_place(where)
            raise ParameterError(
                [
                    f"{where}.observer_eye: must be at least {_EYE_OFF_PLANE:g} m off the goal "
                    f"plane x = {plane_x:g}, got x = {p.observer_eye[0]:g}"
                ]
            )
        return p

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        p = self.params
        n = len(self._goals)
        if p.human_goals:
            hg = np.array(p.human_goals, dtype=float).reshape(-1, 3)
            if len(hg) != n:
                raise ValueError(f"arm-observer: {len(hg)} human_goals for {n} goals")
        else:
            hg = self._goals.copy()
            hg[:, 0] = 0.75
            if not (p.goal_config or p.goal_cells):
                hg[:, 2] = 0.0
            # on the lattice the goals' heights tell them apart: the human's goal keeps the
            # robot goal's height (a sphere in front of each robot goal, as in Figure 2)
        self.human_goals = hg
        self.view: View | None = None
        if p.mounting_deg is not None:
            centre = np.array(p.lattice_centre, dtype=float)
            eye = p.observer_eye or eye_position(p.mounting_deg, centre)
            self.view = View(np.array(eye, dtype=float), centre[0])
        self.templates = np.zeros((n, _MEMORY_STEPS, 3))
        self.counts = np.zeros(n)

    @classmethod
    def reports(cls, params: ParamSchema) -> Sequence[str]:
        """``observed_goal`` and ``seen_g<i>`` (trials seen per goal, after this one)."""
        return ("observed_goal", "seen_g*")

    def make_participant(self, participant: Participant) -> GoalObserver:
        """The observer, with a read-only view of the learned templates."""
        p = self.params
        hand = str(trait_value(participant.traits, "handedness", REACH_TRAITS))
        side = 1.0 if hand == "right" else -1.0
        mirror = np.array([1.0, side, 1.0])
        lift = np.array([0.0, 0.0, p.hand_radius])
        templates = self.templates.copy()
        templates.setflags(write=False)
        return GoalObserver(
            participant.traits,
            np.array(p.hand_rest) * mirror,
            np.array(p.shoulder) * mirror,
            self.human_goals + lift,
            templates,
            self.counts.copy(),
            forearm_length=p.forearm_length,
            view=self.view,
            commit_at_rest=p.commit_at_rest,
        )

    def _place(self) -> None:
        super()._place()
        obs = self._human
        extra = dict(self._truth.extra)
        extra["observer_posterior"] = obs.posterior.copy()
        extra["observer_confidence"] = float(obs.posterior.max())
        extra["observer_guess"] = float(obs.guess)
        extra["observer_committed"] = float(obs.guess >= 0)
        self._truth = replace(self._truth, extra=extra)

    def learn(self, outcome: TrialOutcome) -> dict[str, float]:
        """Update the template of the goal the flange ended at with this trial's path."""
        record = outcome.record
        ee = np.asarray(record.robot, dtype=float)[:, 14:17]
        path = np.empty((_MEMORY_STEPS, 3))
        n = min(len(ee), _MEMORY_STEPS)
        path[:n] = ee[:n]
        path[n:] = ee[n - 1]
        if self.view is not None:  # the template is what the observer saw
            path = self.view(path)
        g = int(np.linalg.norm(self._goals - ee[-1], axis=1).argmin())
        rate = 1.0 / min(self.counts[g] + 1.0, float(self.params.memory_trials))
        self.templates[g] += rate * (path - self.templates[g])
        self.counts[g] += 1.0
        return {"observed_goal": float(g)} | {
            f"seen_g{i}": float(c) for i, c in enumerate(self.counts)
        }
