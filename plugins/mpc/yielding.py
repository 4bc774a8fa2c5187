"""Yield layer of the ``safe`` MPC preset: speed and separation monitoring on the first control.

A one-step safety filter (Wabersich & Zeilinger 2021, "A predictive safety filter for
learning-based control of constrained nonlinear dynamical systems", Automatica 129) whose
backup is braking, with the separation of ISO/TS 15066:2016 speed and separation monitoring
(clause 5.5.4, eq. 1; Marvel & Norcross 2017, "Implementing speed and separation monitoring in
collaborative robot workcells", Robot. Comput.-Integr. Manuf. 44):

    S_p = S_h + S_r + S_s + C + Z

The MPC's first control ``u = (a, w)`` holds for one control period ``dt`` (the robot's
reaction time ``T_r``: nothing changes it earlier), after which the robot can brake at
``a_lb`` to a stop in ``T_s = v_1 / |a_lb|`` over ``S_s = v_1^2 / (2 |a_lb|)``. The robot's
swept path is the segment ``p_0 -> p_1`` (eq. 5 over ``dt``) and the braking segment
``p_1 -> p_1 + S_s (cos th_1, sin th_1)``; so ``S_r + S_s`` are measured along it, not assumed.
The human is taken as able to **stop at any time** (no credit for walking away: the contacts
of the study happen where the human pauses at a destination and the estimate runs on past
it) and to approach at the estimated speed towards the robot: ``S_h = v_ha (dt + T_s)`` with
``v_ha = max(0, -n . v_h)``. ``C`` is the contact distance (the two radii plus
``contact_margin``) and ``Z = z sigma_n`` the estimate's position uncertainty along the
robot-human direction ``n`` (``sigma_n^2 = n' S n``, ``z = Phi^-1(1 - risk)``: the linear
chance constraint of Blackmore et al. 2011 and Zhu & Alonso-Mora 2019, projected on the only
direction that matters for the distance).

Known stopping places (the world's goals: the field's destinations, where the human pauses
and turns) near the estimate are hazards too: within ``|v_h| stop_lag + Z`` of the estimate
the human may already stand at one (the estimate overshoots a stop by about its speed times
the stop's detection lag) and walk off from it in any direction at its speed, so the path
must stay ``|v_h| (dt + T_s) + C`` from it (ISO's ``S_h`` with the human's speed towards the
robot taken as its full speed there). Elsewhere the human only walks on or stops.

The control is kept when the swept path stays ``S_h + C + Z`` from the estimated human (and
the goal hazards' distances from them); otherwise the layer intervenes minimally
(:func:`filter_control`): the largest acceleration that keeps them, else the hardest braking
that keeps ``v >= 0`` (the MPC's turn rate is kept, so the robot still turns the way its plan
avoids obstacles). That is the ISO protective stop, applied only when contact is possible
within the braking time; elsewhere the paper's tracking objective is untouched. Every
intervention is reported (``Action.info["yield"]``); written by hand because it is a few lines
of geometry no library offers in this form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from statistics import NormalDist

import numpy as np

from hristudy.core.types import Estimate

from .scene import Limits, label_indices

__all__ = [
    "Hazard",
    "YieldCheck",
    "brake_control",
    "check_control",
    "filter_control",
    "segment_distance",
]


@dataclass(frozen=True)
class Hazard:
    """The estimated human the yield layer keeps its separation from.

    Attributes
    ----------
    pos, vel : np.ndarray
        Estimated human position and velocity, shape (2,).
    cov : np.ndarray
        Position covariance of the estimate, shape (2, 2).
    contact : float
        ``C``: centre distance that counts as a contact (m).
    risk : float
        One-sided probability that the human lies farther than ``Z`` towards the robot.
    goals : np.ndarray, optional
        Known stopping places (the world's goals), shape (k, 2). Each within
        ``|v_h| stop_lag + Z`` of the estimate is also checked, as a human standing there who
        may walk off towards the robot: clearance ``|v_h| (dt + T_s) + C``.
    stop_lag : float
        How long (s) a stop may go unseen by the estimate (its overshoot is about
        ``|v_h| stop_lag``).
    """

    pos: np.ndarray
    vel: np.ndarray
    cov: np.ndarray
    contact: float
    risk: float
    goals: np.ndarray | None = None
    stop_lag: float = 0.0

    @cached_property
    def z(self) -> float:
        """``Phi^-1(1 - risk)``: the estimate's standard deviations in ``Z``."""
        return NormalDist().inv_cdf(1.0 - self.risk)

    @classmethod
    def from_estimate(
        cls,
        estimate: Estimate,
        contact: float,
        risk: float,
        goals: np.ndarray | None = None,
        stop_lag: float = 0.0,
    ) -> Hazard:
        """The hazard of a human estimate (layout named by ``estimate.labels``).

        Raises
        ------
        ValueError
            If the estimate has no covariance (it is not zero uncertainty).
        """
        if estimate.cov is None:
            raise ValueError("the yield layer needs the estimate's covariance (Estimate.cov)")
        ix, iv = label_indices(estimate, "x", "y"), label_indices(estimate, "vx", "vy")
        m = np.asarray(estimate.mean, float)
        cov = np.asarray(estimate.cov, float)[np.ix_(ix, ix)]
        return cls(m[ix], m[iv], cov, contact, risk, goals, stop_lag)


@dataclass(frozen=True)
class YieldCheck:
    """Outcome of :func:`check_control` for one candidate control.

    Attributes
    ----------
    clearance : float
        Smallest distance (m) from the estimated human to the robot's swept path.
    required : float
        ``S_h + C + Z`` (m): the clearance the control must keep.
    """

    clearance: float
    required: float

    @property
    def ok(self) -> bool:
        """The control keeps the protective separation."""
        return self.clearance >= self.required


def segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point ``q`` to the segment ``[a, b]`` (all shape (2,))."""
    ab = b - a
    den = float(ab @ ab)
    lam = 0.0 if den <= 1e-18 else min(max(float((q - a) @ ab) / den, 0.0), 1.0)
    return _norm(q - (a + lam * ab))


def _norm(x: np.ndarray) -> float:
    """``np.linalg.norm`` of a float vector: what it computes, ``sqrt(x . x)``, minus checks."""
    x = np.asarray(x, float)
    return math.sqrt(float(x.dot(x)))


class _Swept:
    """:func:`check_control` split into what the acceleration changes and what it does not.

    The path over ``dt``, the end heading, the human's approach speed and uncertainty and the
    distances from ``p_0 -> p_1`` are the same for every acceleration the bisection of
    :func:`filter_control` tries; they are computed once here, with the operations and
    values of the whole check, so :meth:`check` returns exactly what it would.
    """

    def __init__(
        self, robot: np.ndarray, w: float, hazard: Hazard, limits: Limits, dt: float
    ) -> None:
        x, y, th, v = (float(c) for c in robot[:4])
        p0 = np.array([x, y])
        self.p1 = p1 = p0 + v * dt * np.array([math.cos(th), math.sin(th)])  # eq. (5a)
        th1 = th + w * dt
        self.brake = brake = -float(limits.accel[0])
        if brake <= 0.0:
            raise ValueError("the yield layer needs a braking deceleration (accel lower bound < 0)")
        self.heading = np.array([math.cos(th1), math.sin(th1)])
        self.v, self.dt, self.contact = v, dt, hazard.contact
        self.human = human = hazard.pos
        self.first = segment_distance(human, p0, p1)
        rel = human - p0
        dist = _norm(rel)
        n = rel / dist if dist > 1e-9 else np.array([1.0, 0.0])  # robot -> human
        sigma_n = math.sqrt(max(float(n @ hazard.cov @ n), 0.0))
        self.approach = max(0.0, -float(n @ hazard.vel))
        self.z_sigma = hazard.z * sigma_n
        # known stopping places near the estimate: the human may stand there already (the
        # estimate overshoots a stop by about speed x detection lag) and walk off from it in
        # any direction, also back towards the robot, at its speed
        self.goals: list[tuple[np.ndarray, float]] = []
        self.speed = 0.0
        if hazard.goals is not None and len(hazard.goals):
            self.speed = speed = _norm(hazard.vel)
            reach = speed * hazard.stop_lag + self.z_sigma
            for g in np.asarray(hazard.goals, float).reshape(-1, 2):
                if _norm(g - human) > reach:
                    continue
                self.goals.append((g, segment_distance(g, p0, p1)))

    def check(self, a: float) -> YieldCheck:
        """The check of acceleration ``a`` (see :func:`check_control`)."""
        v1 = max(self.v + a * self.dt, 0.0)
        p1, brake = self.p1, self.brake
        stop = p1 + v1 * v1 / (2.0 * brake) * self.heading
        t_stop = v1 / brake
        clearance = min(self.first, segment_distance(self.human, p1, stop))
        required = self.approach * (self.dt + t_stop) + self.contact + self.z_sigma
        check = YieldCheck(clearance=clearance, required=required)
        if not self.goals:
            return check
        worst = check.clearance - check.required
        r_g = self.speed * (self.dt + t_stop) + self.contact  # the same for every goal
        for g, first in self.goals:
            c_g = min(first, segment_distance(g, p1, stop))
            if c_g - r_g < worst:
                worst, check = c_g - r_g, YieldCheck(clearance=c_g, required=r_g)
        return check


def check_control(
    robot: np.ndarray, u: np.ndarray, hazard: Hazard, limits: Limits, dt: float
) -> YieldCheck:
    """Protective separation (ISO/TS 15066 eq. 1) of control ``u`` held for ``dt``, then braking.

    Parameters
    ----------
    robot : np.ndarray
        ``(x, y, theta, v)`` at the control time.
    u : np.ndarray
        Candidate control ``(a, w)``.
    hazard : Hazard
        The estimated human (and the known stopping places near it).
    limits : Limits
        The robot's limits (``accel[0]`` is the braking deceleration ``a_lb < 0``).
    dt : float
        Control period (s): the time ``u`` holds.

    Returns
    -------
    YieldCheck
        The check of the hazard with the least slack (the estimated human or a goal).
    """
    a, w = float(u[0]), float(u[1])
    return _Swept(robot, w, hazard, limits, dt).check(a)


def brake_control(robot: np.ndarray, u: np.ndarray, limits: Limits, dt: float) -> np.ndarray:
    """The backup: hardest braking that keeps ``v >= 0``, the candidate's turn rate kept."""
    v = max(float(robot[3]), 0.0)
    return np.array([max(float(limits.accel[0]), -v / dt), float(u[1])])


def filter_control(
    robot: np.ndarray, u: np.ndarray, hazard: Hazard, limits: Limits, dt: float, iters: int = 30
) -> tuple[np.ndarray, int]:
    """The control nearest ``u`` that keeps the protective separation (minimal intervention).

    The path over ``dt`` does not depend on ``u`` (eq. 5a uses the speed at the start of the
    step); only the speed ``v_1`` and so the braking segment and time do, and both shrink as
    the acceleration falls. So the largest acceleration in ``[a_brake, a]`` whose check passes
    is found by bisection (the turn rate is kept); if even ``a_brake`` fails, the brake runs.

    Returns
    -------
    u : np.ndarray
        The control to apply.
    status : int
        0: ``u`` kept; 1: slowed to the largest safe acceleration; 2: no acceleration keeps
        the separation, braking (the human is closer than the path the robot cannot avoid).
    """

    swept = _Swept(robot, float(u[1]), hazard, limits, dt)  # all but the acceleration's part

    def ok(a: float) -> bool:
        return swept.check(a).ok

    if ok(float(u[0])):
        return np.asarray(u, float).copy(), 0
    brake = brake_control(robot, u, limits, dt)
    lo, hi = float(brake[0]), float(u[0])
    if lo >= hi or not ok(lo):
        return brake, 2
    for _ in range(iters):  # invariant: ok(lo), not ok(hi)
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return np.array([lo, float(u[1])]), 1
