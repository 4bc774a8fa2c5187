"""The human's route in the ``field`` simulator: straight legs, arcs around circles, pauses.

:func:`_build_path` turns the destinations into geometric pieces (lines, arcs and pauses at
sharp turns); :class:`_Timeline` gives the human's position, velocity and leg at a time for one
participant's walking speed, pause and gait sway. See :mod:`hristudy.plugins.field` for the
model.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_TWO_PI = 2.0 * math.pi
_SWAY_TAPER = 1.0  # m: sway fades out over this distance next to sharp turns
_EPS = 1e-9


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
        for a, b in self.turn_intervals:  # noqa: SIM110 - called every step, any() is slower
            if a - _EPS <= t <= b + _EPS:
                return True
        return False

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
