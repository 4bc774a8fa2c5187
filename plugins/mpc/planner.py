"""``mpc``: the human-following model predictive controller of paper eq. (6)."""

from __future__ import annotations

import importlib.util
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import field_validator, model_validator

from hristudy.core.components import Planner
from hristudy.core.params import ParamSchema, param
from hristudy.core.registry import lazy_import
from hristudy.core.types import Action, Estimate, Participant, Prediction, Timing, World

from .geometry import Shapes, separation
from .qp import DIRECT
from .scene import Limits, chance_margin, human_reference, limits_from
from .sqp import Problem, Settings, UnicycleSQP
from .yielding import Hazard, brake_control, filter_control

# Used in .qp when solving; named here so the registry knows what ``mpc`` needs.
daqp = lazy_import("daqp", install="hristudy[field]")
osqp = lazy_import("osqp", install="hristudy[field]")
qpsolvers = lazy_import("qpsolvers", install="hristudy[field]")

__all__ = ["PRESETS", "MPCPlanner", "fallback_action"]

# Values per objective (REFERENCE A): "2014" = the 2014 course-project code, "2015" = follow-up.
# ``turn_rate_max`` must be within the world's turn-rate bounds (else reset raises).
PRESETS: dict[str, dict[str, Any]] = {
    "2014": {
        "w_position": 1.0,
        "w_speed": 0.2,
        "safety_distance": 2.0,
        "obstacle_margin": 2.0,
        "turn_rate_max": np.pi / 6,
        "comfort": "off",
    },
    "2015": {
        "w_position": 1.0,
        "w_speed": 2.0,
        "safety_distance": 1.0,
        "obstacle_margin": 1.0,
        "turn_rate_max": np.pi / 2,
        "comfort": "soft",
    },
}


# The planner preset "safe" (beyond the paper) on top of the objective's values.
SAFE: dict[str, Any] = {"safety_model": "fixed", "yield_model": "ssm"}
# What the preset "paper" resolves these to (the replication's MPC).
PAPER: dict[str, Any] = {"safety_model": "fixed", "yield_model": "off"}


def _preset(doc: str) -> str:
    return doc + " None: the objective's preset (see docs)."


class MPCParams(ParamSchema):
    """Parameters of :class:`MPCPlanner`."""

    preset: Literal["paper", "safe"] = param(
        "paper",
        doc="'paper': the replication's MPC; 'safe': beyond the paper, the paper's MPC with "
        "the yield layer on its first control (yield_model = 'ssm') by default.",
    )
    objective: Literal["2014", "2015"] = param(
        "2014",
        doc="Objective (6a): '2014' sum w1||p_r-p_h||^2 + w2(v_r-|v_h|)^2; "
        "'2015' sum w1| ||p_r-p_h||^2 - d_c^2 | + w2(v_r-v_h)^2.",
    )
    horizon: int = param(5, ge=1, le=50, doc="Prediction horizon N (steps).")
    dt: float = param(
        0.5, gt=0.0, le=5.0, doc="MPC step T (s); must equal the schedule's control period."
    )
    w_position: float | None = param(
        None, ge=0.0, doc=_preset("Weight w1 of the distance term (both: 1).")
    )
    w_speed: float | None = param(
        None, ge=0.0, doc=_preset("Weight w2 of the speed term (2014: 0.2, 2015: 2).")
    )
    w_input: float = param(
        1e-3, ge=0.0, doc="Weight of sum a^2 + w^2 (not in the paper; makes the optimum unique)."
    )
    safety_distance: float | None = param(
        None,
        ge=0.0,
        doc=_preset("Safety distance d_s to the human, eq. 6h (2014: 2 m, 2015: 1 m)."),
    )
    safety_buffer: float = param(
        0.5,
        ge=0.0,
        doc="Added to d_s in (6h) (m): the constraint is on the *predicted* human, whose "
        "estimate errs by 0.5-2 m at sharp turns; 0 = the paper's d_s exactly.",
    )
    safety_model: Literal["fixed", "chance"] | None = param(
        None,
        doc="None: the preset's ('paper': fixed, 'safe': chance). 'fixed': the distance "
        "d_s + safety_buffer at every stage; 'chance': at least the contact distance plus "
        "k sqrt(lambda_max(S_i)) of the predicted human covariance S_i, k = sqrt(-2 ln "
        "chance_risk): a contact has probability <= chance_risk per stage.",
    )
    chance_risk: float = param(
        0.03,
        gt=0.0,
        lt=1.0,
        doc="Risk per stage of the chance constraint (safety_model); 0.03 chosen on the "
        "closed-loop seeds 0..19 between 0.01 (less time in band) and 0.1 (a contact).",
    )
    contact_margin: float = param(
        0.1,
        ge=0.0,
        doc="Added to the two body radii: the distance the chance constraint "
        "treats as a contact (m).",
    )
    chance_stages: int = param(
        2,
        ge=1,
        le=50,
        doc="Stages 1..chance_stages get the chance constraint: those the robot reaches "
        "before the plan is renewed and it can react (later stages are re-planned).",
    )
    yield_model: Literal["off", "ssm"] | None = param(
        None,
        doc="None: the preset's ('paper': off, 'safe': ssm). 'ssm': the yield layer "
        "(mpc.yielding): the first control is kept only if, held for dt and followed by "
        "braking at a_lb, the robot's path keeps the ISO/TS 15066 protective separation from "
        "the estimated human (who may stop at any time); otherwise the robot brakes "
        "(Action.info 'yield').",
    )
    yield_risk: float = param(
        0.01,
        gt=0.0,
        lt=0.5,
        doc="Yield layer: one-sided probability that the human lies more than Z = "
        "Phi^-1(1 - yield_risk) sigma_n towards the robot (sigma_n: the estimate's position "
        "std along the robot-human direction); 0.01 chosen on the closed-loop seeds 0..19 "
        "(bench/bench_yield_risk.py; docs/plugins/planners-unicycle.md).",
    )
    yield_goals: bool = param(
        True,
        doc="Yield layer: the world's goals (known stopping places) near the estimate are "
        "hazards too, as a human standing there who may walk off towards the robot.",
    )
    yield_stop_lag: float = param(
        0.5,
        ge=0.0,
        le=10.0,
        doc="Yield layer: how long (s) a stop may go unseen by the estimate; goals within "
        "|v_h| yield_stop_lag + Z of the estimate are checked.",
    )
    chance_cap: float = param(
        2.0, ge=0.0, doc="Largest chance-constraint addition to the safety distance (m)."
    )
    obstacle_margin: float | None = param(
        None, ge=0.0, doc=_preset("Obstacle margin d_obs, eqs. 6i-6j (2014: 2 m, 2015: 1 m).")
    )
    comfort_distance: float = param(
        2.4, gt=0.0, doc="Comfort distance d_c (m) of the 2015 objective."
    )
    comfort: Literal["off", "hard", "soft"] | None = param(
        None,
        doc=_preset(
            "Comfort band constraint (6g) comfort_min <= ||p_r-p_h|| <= comfort_max: off, "
            "hard, or soft with an L1 penalty (2014: off; 2015: soft by default, 'hard' is the "
            "paper's (6g))."
        ),
    )
    comfort_min: float = param(1.2, ge=0.0, doc="Lower edge of the comfort band (m).")
    comfort_max: float = param(3.6, gt=0.0, doc="Upper edge of the comfort band (m).")
    comfort_penalty: float = param(
        100.0, ge=0.0, doc="Penalty per metre of band violation when comfort = 'soft'."
    )
    accel_min: float | None = param(
        None,
        le=0.0,
        doc="Lowest acceleration a_lb (m/s^2), eq. 6e. None: the world's (world.info "
        "accel_bounds; -3 if it has none). Must not be below the world's.",
    )
    accel_max: float | None = param(
        None,
        ge=0.0,
        doc="Highest acceleration a_ub (m/s^2), eq. 6e. None: the world's (1 if it has "
        "none). Must not exceed the world's.",
    )
    turn_rate_max: float | None = param(
        None,
        gt=0.0,
        doc=_preset(
            "Turn-rate bound |w| <= w_ub (rad/s), eq. 6f (pi/6, pi/2); must lie within the "
            "world's turn_rate_bounds, else reset fails (the preset could not take effect)."
        ),
    )
    robot_radius: float = param(
        0.0, ge=0.0, doc="Robot radius (m) if world.info has none; distances never below it."
    )
    human_radius: float = param(
        0.0, ge=0.0, doc="Human radius (m) if world.info has none; d_s >= the two radii."
    )
    human_speed: Literal["prediction", "estimate"] = param(
        "prediction",
        doc="Human speed v_h per stage: from the predicted positions, or the estimate's speed.",
    )
    solver: str = param(
        "daqp",
        doc="QP solver: 'daqp' (dense active set) or 'osqp' (ADMM), each through its own "
        "API, or another qpsolvers name.",
    )
    max_sqp_iters: int = param(15, ge=1, le=200, doc="SQP iterations per horizon at most.")
    sqp_tol: float = param(1e-4, gt=0.0, doc="SQP stops when no control changes by more.")
    sqp_rtol: float = param(
        1e-4,
        gt=0.0,
        doc="SQP also stops when an accepted step lowers the merit by less than this, "
        "relative to 1 + |merit|.",
    )
    qp_eps: float = param(
        1e-6, gt=0.0, doc="OSQP's absolute and relative tolerance; DAQP's primal tolerance."
    )
    qp_max_iter: int = param(4000, ge=10, doc="OSQP's iteration limit per QP.")
    sqp_damping: float = param(
        1e-3, ge=0.0, doc="Initial proximal weight on control steps (adapted, Levenberg-Marquardt)."
    )
    constraint_backoff: float = param(
        0.005, ge=0.0, doc="Tightening (m) of the distance rows so the roll-out keeps them."
    )
    check_tol: float = param(
        1e-3, gt=0.0, doc="Largest constraint violation (m) a roll-out may have to be accepted."
    )
    constraints: Literal["elastic", "hard"] = param(
        "elastic",
        doc="Distance constraints (6h-6j): 'elastic' (L1-penalised slacks: every QP is "
        "feasible; when no horizon keeps them the least-violating plan runs, so the robot "
        "moves out of a margin it is in) or 'hard' (the 2014 code: stage-1 check, fallback).",
    )
    violation_penalty: float = param(
        1e3,
        gt=0.0,
        doc="Cost per metre of violation of an elastic distance constraint (also the SQP "
        "merit's penalty); must exceed the constraint multipliers to be exact.",
    )
    stage1_tol: float = param(
        0.1,
        ge=0.0,
        doc="constraints = 'hard' only: violation (m) of the constraints at stage 1, which the "
        "current state fixes, beyond which every horizon is infeasible and the fallback runs.",
    )
    fallback: Literal["brake", "brake_turn"] = param(
        "brake",
        doc="When no plan is found (QP solver failure; 'hard': every horizon infeasible): "
        "'brake' (max deceleration, no turn) or 'brake_turn' (also turn away from the "
        "nearest obstacle or the human). Both turn away, and then move away, once stopped.",
    )
    warm_start: bool = param(True, doc="Start the SQP from the shifted previous solution.")

    @field_validator("solver")
    @classmethod
    def _known_solver(cls, value: str) -> str:
        if value in DIRECT:
            if importlib.util.find_spec(value) is None:
                raise ValueError(f"QP solver {value!r} is not installed: pip install {value}")
            return value
        import qpsolvers

        if value not in qpsolvers.available_solvers:
            raise ValueError(
                f"unknown QP solver {value!r}; installed: {sorted(qpsolvers.available_solvers)}"
            )
        return value

    @model_validator(mode="after")
    def _band(self) -> MPCParams:
        if self.comfort_min > self.comfort_max:
            raise ValueError(
                f"comfort_min ({self.comfort_min}) must be <= comfort_max ({self.comfort_max})"
            )
        return self

    def resolved(self, key: str) -> Any:
        """The value of ``key``, or its preset (``SAFE``, then the objective's) when None."""
        value = getattr(self, key)
        if value is not None:
            return value
        preset = SAFE if self.preset == "safe" else PAPER
        return preset[key] if key in preset else PRESETS[self.objective][key]


def fallback_action(
    robot: np.ndarray,
    limits: Limits,
    dt: float,
    turn_away: bool = False,
    threats: np.ndarray | None = None,
) -> np.ndarray:
    """Safe stop: the largest deceleration that keeps v >= 0, optionally turning away.

    Once stopped (``v = 0``) it turns on the spot away from the nearest threat and, when
    facing within 45 degrees of away, accelerates at half ``a_ub``: a fallback is never a
    permanent stop.

    Parameters
    ----------
    robot : np.ndarray
        ``(x, y, theta, v)``.
    limits : Limits
        Acceleration and turn-rate bounds.
    dt : float
        Control step (s).
    turn_away : bool
        Turn at the bound rate away from the nearest of ``threats``.
    threats : np.ndarray, optional
        Points to turn away from, shape (k, 2) (nearest obstacle points, the human).
    """
    x, y, th, v = (float(c) for c in robot[:4])
    a = max(limits.accel[0], -max(v, 0.0) / dt)
    w = 0.0
    stopped = v <= 1e-9
    if (turn_away or stopped) and threats is not None and len(threats):
        d = threats - np.array([x, y])
        near = d[np.argmin(np.linalg.norm(d, axis=1))]
        if stopped:
            # a stop must not be absorbing: turn on the spot to face away from the nearest
            # threat, and move off once facing (nearly) away
            err = (np.arctan2(-near[1], -near[0]) - th + np.pi) % (2 * np.pi) - np.pi
            w = float(np.clip(err / dt, *limits.turn_rate))
            if abs(err) < np.pi / 4:
                a = 0.5 * limits.accel[1]
        else:
            left = np.cos(th) * near[1] - np.sin(th) * near[0] > 0.0  # threat on the left
            w = limits.turn_rate[0] if left else limits.turn_rate[1]
    return np.array([a, w])


class MPCPlanner(Planner):
    """Human-following MPC (paper eq. 6) solved by sequential QP with OSQP.

    Each control step: predicted human positions and speeds are resampled at the MPC
    stages; the SQP solves horizon N with elastic distance constraints; if its plan violates
    them the horizon shrinks (N-1, ..., 2); if none keeps them the least-violating plan of
    horizon N runs (recovery: out of the margin first). The fallback (brake) runs only when
    no QP is solved. ``Action.info`` reports ``horizon``, ``fallback``, ``infeasible``,
    ``recovery``, ``violation`` (m), ``sqp_iters``, ``cost``, ``qp_retries`` (QPs that OSQP
    did not solve accurately at first and were re-solved from a cold start), ``qp_second``
    (QPs then handed to Clarabel) and ``qp_failures`` (QPs not solved even then: never taken
    as solved; the SQP stops and the next horizon, the recovery plan or the fallback runs).
    With the yield layer (preset ``safe``) also ``yield`` (the first control was slowed or
    braked to keep the protective separation, :mod:`.yielding`) and ``yield_brake`` (no
    acceleration kept it, or no estimate: the brake ran).
    """

    name: ClassVar[str] = "mpc"
    Params: ClassVar[type[ParamSchema]] = MPCParams
    requires: ClassVar[frozenset[str]] = frozenset({"robot:unicycle", "prediction:mean"})

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self._sqp: UnicycleSQP | None = None
        self._limits: Limits | None = None
        self._shapes = Shapes.from_obstacles(())
        self._previous: tuple[float, np.ndarray] | None = None
        self._via_qpsolvers = False  # tests route OSQP through qpsolvers with this
        self._safety_model = self.params.resolved("safety_model")
        self._yield = self.params.resolved("yield_model") == "ssm"
        self._goals: np.ndarray | None = None
        self.last_plan: np.ndarray | None = None
        """States (n + 1, 4) of the last accepted plan (None after a fallback)."""

    # -- episode ------------------------------------------------------------------------

    def reset(self, *, rng: np.random.Generator, participant: Participant, world: World) -> None:
        """Build the QP pattern for the world's obstacles and forget the warm start.

        Raises
        ------
        ValueError
            If a limit (preset or set) lies outside the world's: it could not take effect.
        """
        self._limits = self._limits_for(world.info)
        self._shapes = Shapes.from_obstacles(world.obstacles)
        goals = np.asarray(world.goals, float)
        goals = goals.reshape(-1, goals.shape[-1])[:, :2] if goals.size else np.zeros((0, 2))
        self._goals = goals if self.params.yield_goals else None
        self._sqp = UnicycleSQP(
            self.settings(), self._shapes, solver=self.params.solver,
            via_qpsolvers=self._via_qpsolvers,
        )  # fmt: skip
        self._previous = None
        self.last_plan = None

    def _limits_for(self, info) -> Limits:
        p = self.params
        source = "turn_rate_max" if p.turn_rate_max is not None else (
            f"turn_rate_max (the {p.objective} objective's preset)")  # fmt: skip
        return limits_from(
            info, (p.accel_min, p.accel_max), float(p.resolved("turn_rate_max")),
            p.robot_radius, p.human_radius, source=source,
        )  # fmt: skip

    @classmethod
    def timing_problems(cls, params: ParamSchema, timing: Timing) -> list[str]:
        """The MPC step ``dt`` must equal the control period (its plan's first control runs
        for one control period, and the warm start shifts by whole steps)."""
        if abs(params.dt - timing.control_period) > 1e-9 * max(params.dt, 1.0):
            return [
                f"dt = {params.dt:g} s differs from the schedule's control period "
                f"{timing.control_period:g} s (control_rate); set dt = 1 / control_rate"
            ]
        return []

    def settings(self) -> Settings:
        """The problem constants after presets, world limits and body radii."""
        p, lim = self.params, self._limits
        if lim is None:
            lim = self._limits_for({})
        return Settings(
            horizon=p.horizon,
            dt=p.dt,
            objective=p.objective,
            w_position=float(p.resolved("w_position")),
            w_speed=float(p.resolved("w_speed")),
            w_input=p.w_input,
            safety=max(float(p.resolved("safety_distance")), lim.robot_radius + lim.human_radius),
            margin=max(float(p.resolved("obstacle_margin")), lim.robot_radius),
            comfort=p.resolved("comfort"),
            comfort_band=(p.comfort_min, p.comfort_max),
            comfort_distance=p.comfort_distance,
            comfort_penalty=p.comfort_penalty,
            accel=lim.accel,
            turn_rate=lim.turn_rate,
            backoff=p.constraint_backoff,
            damping=p.sqp_damping,
            max_iters=p.max_sqp_iters,
            tol=p.sqp_tol,
            rtol=p.sqp_rtol,
            qp_eps=p.qp_eps,
            qp_max_iter=p.qp_max_iter,
            check_tol=p.check_tol,
            penalty=p.violation_penalty,
            elastic=p.constraints == "elastic",
            safety_buffer=p.safety_buffer,
        )

    # -- control step -------------------------------------------------------------------

    def problem(
        self, t: float, robot: np.ndarray, prediction: Prediction, estimate: Estimate | None
    ) -> Problem:
        """The MPC problem of one control step (human reference at the MPC stages)."""
        p = self.params
        human, speed = human_reference(
            t, prediction, estimate, p.horizon, p.dt, speed_from=p.human_speed
        )
        extra = None
        if self._safety_model == "chance":
            s = self._sqp.s
            extra = chance_margin(
                t, prediction, estimate, p.horizon, p.dt, p.chance_risk, p.chance_cap,
                contact=self._limits.robot_radius + self._limits.human_radius + p.contact_margin,
                base=s.safety_row,
            )  # fmt: skip
            extra[p.chance_stages + 1 :] = 0.0
        return Problem(np.array(robot[:4], float), human, speed, extra)

    def plan(
        self,
        t: float,
        robot: np.ndarray,
        prediction: Prediction | None,
        estimate: Estimate | None,
    ) -> Action:
        """Solve eq. (6) at time ``t`` and return the first control ``(a, w)``."""
        if self._sqp is None:
            raise RuntimeError("MPCPlanner.plan() called before reset()")
        if prediction is None or prediction.mean is None or len(prediction.mean) == 0:
            u = fallback_action(robot, self._limits, self.params.dt)
            self._sqp.qp.reset_counts()
            info = self._qp_counts(self._info(0, 1, 1, 0, np.nan))
            if self._yield:
                info["yield"] = info["yield_brake"] = 0.0  # the fallback brakes already
            return Action(u=u, info=info)
        prob = self.problem(t, robot, prediction, estimate)
        action = self.solve(t, prob)
        return self._yield_layer(robot, estimate, action) if self._yield else action

    def _yield_layer(self, robot: np.ndarray, estimate: Estimate | None, action: Action) -> Action:
        """Keep the control if it keeps the protective separation, else slow (``yield``)."""
        info = dict(action.info)
        lim = self._limits
        if estimate is None:  # nowhere to check against: brake, and say so
            info["yield"] = info["yield_brake"] = 1.0
            return Action(u=brake_control(robot, action.u, lim, self.params.dt), info=info)
        hazard = Hazard.from_estimate(
            estimate,
            contact=lim.robot_radius + lim.human_radius + self.params.contact_margin,
            risk=self.params.yield_risk,
            goals=self._goals,
            stop_lag=self.params.yield_stop_lag,
        )
        u, status = filter_control(robot, action.u, hazard, lim, self.params.dt)
        info["yield"] = float(status > 0)
        info["yield_brake"] = float(status == 2)
        return Action(u=u, info=info)

    def solve(self, t: float, prob: Problem) -> Action:
        """Shrinking-horizon SQP on ``prob``; recover (elastic) or fall back when infeasible.

        Horizons ``N, N-1, ...`` are tried until one keeps every distance constraint. With
        elastic constraints horizon 1 (which constrains nothing the controls change) is not
        tried: the least-violating plan of horizon ``N`` runs instead (``recovery``). The
        fallback runs only when no plan exists at all.
        """
        s = self._sqp.s
        N = s.horizon
        elastic = s.elastic
        self._sqp.qp.reset_counts()
        if not elastic and self._stage1_violation(prob) > self.params.stage1_tol:
            return self._fallback(prob, iters=0)
        starts = self._initial_guesses(t, prob)
        total = 0
        best = None  # least-violating solved plan of the full horizon
        last = 2 if elastic and N >= 2 else 1
        for n in range(N, last - 1, -1):
            res = None
            for U0 in starts:  # a cold start tries several guesses, keeps the best
                r = self._sqp.solve(prob, n, U0)
                total += r.iters
                if res is None or (r.ok, -r.violation, -r.cost) > (res.ok, -res.violation,
                                                                   -res.cost):  # fmt: skip
                    res = r
            if res.ok:
                return self._accept(t, res, n, int(n < N), 0, total)
            if n == N and np.isfinite(res.violation):
                best = res
            if np.isfinite(res.violation):
                starts = [res.controls]  # the shorter horizons start from the elastic plan
        if best is not None:
            return self._accept(t, best, N, 1, 1, total)
        return self._fallback(prob, iters=total)

    def _initial_guesses(self, t: float, prob: Problem) -> list[np.ndarray]:
        """The shifted previous plan; without one, coasting and a pursuit roll-out."""
        U = self._initial_controls(t)
        if U is not None:
            return [U]
        return [np.zeros((self.params.horizon, 2)), self._pursuit(prob)]

    def _pursuit(self, prob: Problem) -> np.ndarray:
        """Feasible first guess: turn towards the predicted human, approach its speed."""
        s, lim = self._sqp.s, self._limits
        N, dt = s.horizon, s.dt
        U = np.zeros((N, 2))
        x, y, th, v = (float(c) for c in prob.state)
        for i in range(N):
            hx, hy = prob.human[i + 1]
            err = (np.arctan2(hy - y, hx - x) - th + np.pi) % (2 * np.pi) - np.pi
            w = float(np.clip(err / dt, *lim.turn_rate))
            a = float(np.clip((prob.human_speed[i + 1] - v) / dt, *lim.accel))
            a = max(a, -v / dt)
            U[i] = a, w
            x, y = x + v * np.cos(th) * dt, y + v * np.sin(th) * dt
            th, v = th + w * dt, v + a * dt
        return U

    def _accept(self, t, res, n, infeasible, recovery, iters) -> Action:
        self._previous = (t, res.controls.copy())
        self.last_plan = res.states[: n + 1].copy()
        info = self._info(n, 0, infeasible, iters, res.cost, recovery, res.violation)
        return Action(u=res.controls[0].copy(), info=self._qp_counts(info))

    def _fallback(self, prob: Problem, iters: int) -> Action:
        self._previous = None
        self.last_plan = None
        threats = [prob.human[1]]
        if self._shapes.count:
            normal, _, gap = separation(self._shapes, prob.state[None, :2])
            # a point towards each obstacle (normals point from the obstacle to the robot)
            threats += list(prob.state[:2] - normal[:, 0] * np.maximum(gap[:, 0, None], 0.1))
        u = fallback_action(
            prob.state, self._limits, self.params.dt,
            turn_away=self.params.fallback == "brake_turn", threats=np.array(threats),
        )  # fmt: skip
        return Action(u=u, info=self._qp_counts(self._info(0, 1, 1, iters, np.nan)))

    def _qp_counts(self, info: dict) -> dict:
        qp = self._sqp.qp
        info["qp_retries"] = float(qp.n_retries)
        info["qp_failures"] = float(qp.n_failures)
        info["qp_second"] = float(qp.n_second)
        return info

    @staticmethod
    def _info(
        horizon: int,
        fallback: int,
        infeasible: int,
        iters: int,
        cost: float,
        recovery: int = 0,
        violation: float = np.nan,
    ) -> dict:
        return {
            "horizon": float(horizon),
            "fallback": float(fallback),
            "infeasible": float(infeasible),
            "recovery": float(recovery),
            "violation": float(violation),
            "sqp_iters": float(iters),
            "cost": float(cost),
        }

    def _initial_controls(self, t: float) -> np.ndarray | None:
        """The previous plan shifted to ``t`` (last control repeated), or None."""
        N, dt = self.params.horizon, self.params.dt
        if self.params.warm_start and self._previous is not None:
            t_prev, prev = self._previous
            shift = round((t - t_prev) / dt)
            if 0 <= shift < N:
                U = np.empty((N, 2))
                U[: N - shift] = prev[shift:]
                U[N - shift :] = prev[-1]
                return U
        return None

    def _stage1_violation(self, prob: Problem) -> float:
        """Violation of (6h-6j) at stage 1 and on segment 0, which no control changes."""
        s = self._sqp.s
        x, y, th, v = prob.state
        p1 = np.array([x + v * np.cos(th) * s.dt, y + v * np.sin(th) * s.dt])
        worst = prob.safety_rows(s.safety_row)[1] - float(np.linalg.norm(p1 - prob.human[1]))
        if self._shapes.count:
            _, _, gap = separation(self._shapes, prob.state[None, :2], p1[None])
            worst = max(worst, float(np.max(s.margin - gap)))
        return worst
