"""Planar obstacle geometry for the obstacle constraints (paper eqs. 6i, 6j).

Every obstacle is described by its *support function* ``h_O(n) = max_{q in O} n . q``. For a
unit vector ``n`` the half-plane ``{p : n . p >= h_O(n) + m}`` is at distance ``>= m`` from
``O`` (every point of ``O`` has ``n . q <= h_O(n)``), whatever ``n`` is and whether or not ``O``
is convex. A segment ``[a, b]`` lies in that half-plane iff both end points do (the half-plane
is convex), so the way-point constraint (6i) and the segment constraint (6j) become two
linear rows with a common normal. The normal is chosen to maximise the separation

    g(n) = min(n . a, n . b) - h_O(n),

which for a convex obstacle equals the segment-obstacle distance when they are disjoint (and
minus the penetration depth otherwise); with ``n`` frozen the constraint ``g(n) >= m`` is a
linear lower bound of the true distance, tight at the linearisation point, so every QP iterate
that satisfies it keeps the margin exactly.

Balls and sectors share one parametrisation (a ball is a sector of span ``2 pi``) so all
obstacle-segment pairs are separated in one vectorised search; polygons use their vertices.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hristudy.core.types import Ball, Polygon, Sector

try:  # the ufunc np.clip calls, without np.clip's Python wrapper (same results, less overhead)
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip

__all__ = ["Shapes", "separation", "support"]


def _all(x: np.ndarray) -> bool:
    """``x.all()`` without the method's Python wrapper (the same reduction)."""
    return np.logical_and.reduce(x, axis=None)


TWO_PI = 2.0 * np.pi
_N_COARSE = 32  # coarse search over the normal angle, then golden-section refinement
_N_GOLDEN = 16
_GOLD = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class Shapes:
    """Obstacles in array form.

    Attributes
    ----------
    center : np.ndarray
        Sector/ball centres, shape (k, 2).
    radius : np.ndarray
        Radii, shape (k,).
    start : np.ndarray
        Start angles, shape (k,) (0 for balls).
    span : np.ndarray
        Angular spans ``end - start``, shape (k,) (``2 pi`` for balls).
    polygons : tuple[np.ndarray, ...]
        Polygon vertex arrays, each (n_i, 2).
    """

    center: np.ndarray
    radius: np.ndarray
    start: np.ndarray
    span: np.ndarray
    polygons: tuple[np.ndarray, ...] = ()

    @classmethod
    def from_obstacles(cls, obstacles: Sequence[object]) -> Shapes:
        """Convert ``World.obstacles`` (2-D balls, sectors, polygons); others are rejected."""
        centers, radii, starts, spans, polys = [], [], [], [], []
        for ob in obstacles:
            if isinstance(ob, Ball):
                centers.append(np.asarray(ob.center, float)[:2])
                radii.append(float(ob.radius))
                starts.append(0.0)
                spans.append(TWO_PI)
            elif isinstance(ob, Sector):
                centers.append(np.asarray(ob.center, float)[:2])
                radii.append(float(ob.radius))
                starts.append(float(ob.start))
                spans.append(min(float(ob.end - ob.start), TWO_PI))
            elif isinstance(ob, Polygon):
                polys.append(np.asarray(ob.vertices, float)[:, :2].copy())
            else:
                raise TypeError(f"unsupported obstacle type {type(ob).__name__}")
        return cls(
            np.reshape(np.array(centers, float), (-1, 2)),
            np.array(radii, float),
            np.array(starts, float),
            np.array(spans, float),
            tuple(polys),
        )

    @property
    def count(self) -> int:
        """Number of obstacles (sectors and balls first, then polygons)."""
        return len(self.radius) + len(self.polygons)

    def take(self, idx: np.ndarray) -> Shapes:
        """The obstacles ``idx`` (indices into ``0..count-1``, increasing) as a new ``Shapes``."""
        idx = np.asarray(idx, int)
        ks = len(self.radius)
        sec = idx[idx < ks]
        return Shapes(
            self.center[sec],
            self.radius[sec],
            self.start[sec],
            self.span[sec],
            tuple(self.polygons[j - ks] for j in idx[idx >= ks]),
        )

    @cached_property
    def _prep(self) -> _Prepared:
        """What :func:`separation` needs of these obstacles, computed once per ``Shapes``."""
        return _Prepared(self)


class _Prepared:
    """Per-obstacle constants of the closed forms: ball/sector split, sector edge points.

    The arrays are shaped for broadcasting against (obstacle, segment) pairs; the values are
    those the closed forms computed per pair before (same operations on the same numbers), so
    the results do not change.
    """

    def __init__(self, shapes: Shapes) -> None:
        ks = len(shapes.radius)
        self.ks = ks
        ball = shapes.span >= TWO_PI - 1e-12
        self.ball = np.flatnonzero(ball)
        self.sector = np.flatnonzero(~ball)
        self.ball_center = shapes.center[self.ball]
        self.ball_radius = shapes.radius[self.ball]
        j = self.sector
        c, r, st, sp = shapes.center[j], shapes.radius[j], shapes.start[j], shapes.span[j]
        self.c = c[:, None, :]  # (ks, 1, 2)
        self.r = r[:, None, None]
        self.start = st[:, None]
        self.span = sp[:, None]
        self.convex = (sp <= np.pi + 1e-12)[:, None]
        # edge end points as the per-pair code computed them (stride-0 broadcast, 2 columns)
        cb = np.broadcast_to(c[:, None, :], (len(j), 2, 2))
        rb = np.broadcast_to(r[:, None], (len(j), 2))
        stb = np.broadcast_to(st[:, None], (len(j), 2))
        spb = np.broadcast_to(sp[:, None], (len(j), 2))
        e1 = cb + rb[..., None] * np.stack([np.cos(stb), np.sin(stb)], -1)
        e2 = cb + rb[..., None] * np.stack([np.cos(stb + spb), np.sin(stb + spb)], -1)
        self.e1, self.e2 = e1[:, :1], e2[:, :1]  # (ks, 1, 2)
        self.verts = np.stack([np.broadcast_to(self.c, e1[:, :1].shape), self.e1, self.e2])
        # edge directions and squared lengths of _proj(p, c, e) (segment c -> e)
        self.d1, self.d2 = self.e1 - self.c, self.e2 - self.c
        d1x, d1y, d2x, d2y = self.d1[..., 0], self.d1[..., 1], self.d2[..., 0], self.d2[..., 1]
        self.den1 = np.maximum(d1x * d1x + d1y * d1y, 1e-300)
        self.den2 = np.maximum(d2x * d2x + d2y * d2y, 1e-300)
        self.support_args = (
            c.reshape(len(j), 1, 2), r.reshape(len(j), 1), st.reshape(len(j), 1),
            sp.reshape(len(j), 1),
        )  # fmt: skip
        # both edges at once (edge, point, sector, segment, xy) for the fused edge projections
        self.d12 = np.stack([self.d1, self.d2])[:, None]  # (2, 1, ks, 1, 2)
        self.den12 = np.stack([self.den1, self.den2])[:, None]  # (2, 1, ks, 1)
        self.all_convex = bool(self.convex.all())
        # support constants: centre as (xy, ks, 1) to multiply the stacked (cos, sin)
        self.c_t = np.ascontiguousarray(c.T[:, :, None])  # (2, ks, 1)
        self._pairs: dict[int, np.ndarray] = {}
        # ball and sector rows as slices where they are evenly spaced (cheaper assembly)
        self.ball_rows = _as_slice(self.ball)
        self.sector_rows = _as_slice(self.sector)
        # balls then sectors (True) or sectors then balls (False), each a run of consecutive
        # rows, no polygons: the rows are the two results one after the other; None: assemble
        # by index
        self.blocks: bool | None = None
        if not shapes.polygons and _is_run(self.ball) and _is_run(self.sector):
            self.blocks = bool(self.ball[0] < self.sector[0])

    def pairs(self, m: int) -> np.ndarray:
        """``arange(ks m)``, cached per ``m``."""
        out = self._pairs.get(m)
        if out is None:
            out = self._pairs[m] = np.arange(len(self.sector) * m)
        return out


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice when its entries rise by a fixed step (a cheaper index), else
    itself; indexing with either selects the same elements."""
    if len(idx) == 1:
        return slice(int(idx[0]), int(idx[0]) + 1)
    if len(idx) >= 2:
        step = int(idx[1] - idx[0])
        if step > 0 and np.array_equal(idx, idx[0] + step * np.arange(len(idx))):
            return slice(int(idx[0]), int(idx[-1]) + 1, step)
    return idx


def _is_run(idx: np.ndarray) -> bool:
    """``idx`` (rising) is a non-empty run of consecutive integers."""
    return len(idx) > 0 and isinstance(s := _as_slice(idx), slice) and s.step in (None, 1)


def _sector_support(center, radius, start, span, phi):
    """Support of sectors along angles ``phi``; all arguments broadcast together."""
    rel = np.mod(phi - start, TWO_PI)
    inside = rel <= span
    edge = np.maximum(np.cos(rel), np.cos(rel - span))
    arc = np.where(inside, 1.0, np.maximum(edge, 0.0))  # 0: the centre is the support point
    return center[..., 0] * np.cos(phi) + center[..., 1] * np.sin(phi) + radius * arc


def support(shapes: Shapes, phi: np.ndarray) -> np.ndarray:
    """Support function of every obstacle along the unit vectors at angles ``phi``.

    Parameters
    ----------
    shapes : Shapes
        The obstacles.
    phi : np.ndarray
        Angles, shape (k, ...) with ``k = shapes.count`` (one row per obstacle).

    Returns
    -------
    np.ndarray
        ``h_O(n(phi))``, same shape as ``phi``.
    """
    ks = len(shapes.radius)
    out = np.empty_like(phi, dtype=float)
    if ks:
        extra = (1,) * (phi.ndim - 1)
        out[:ks] = _sector_support(
            shapes.center.reshape(ks, *extra, 2),
            shapes.radius.reshape(ks, *extra),
            shapes.start.reshape(ks, *extra),
            shapes.span.reshape(ks, *extra),
            phi[:ks],
        )
    for j, verts in enumerate(shapes.polygons):
        p = phi[ks + j]
        out[ks + j] = np.max(
            verts[:, 0, None] * np.cos(p).ravel() + verts[:, 1, None] * np.sin(p).ravel(), axis=0
        ).reshape(p.shape)
    return out


def _gap(shapes: Shapes, a: np.ndarray, b: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """``g(n) = min(n.a, n.b) - h_O(n)`` for pairs (k, m) and angles (k, m, ...)."""
    c, s = np.cos(phi), np.sin(phi)
    extra = (None,) * (phi.ndim - 2)
    ax, ay = a[..., 0][(..., *extra)], a[..., 1][(..., *extra)]
    bx, by = b[..., 0][(..., *extra)], b[..., 1][(..., *extra)]
    return np.minimum(ax * c + ay * s, bx * c + by * s) - support(shapes, phi)


def separation(
    shapes: Shapes, a: np.ndarray, b: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Best separating half-plane between segments ``[a, b]`` and every obstacle.

    For convex sectors and balls disjoint from the segment the normal is the direction of
    the closest pair (closed form, exact); pairs that touch, intersect, involve a polygon or
    a non-convex sector (span > pi), or fail the closed form's self-check use a search over
    the normal's angle (coarse grid, then golden section).

    Parameters
    ----------
    shapes : Shapes
        The ``k`` obstacles.
    a, b : np.ndarray
        Segment end points, shape (m, 2); ``b=None`` means points (``b = a``).

    Returns
    -------
    normal : np.ndarray
        Unit normals, shape (k, m, 2), pointing from the obstacle towards the segment.
    offset : np.ndarray
        ``h_O(normal)``, shape (k, m): the obstacle lies in ``normal . q <= offset``.
    gap : np.ndarray
        ``min(normal . a, normal . b) - offset``, shape (k, m): the segment-obstacle
        distance for a convex obstacle (negative: penetration depth).
    """
    a = np.asarray(a, float)
    b = a if b is None else np.asarray(b, float)
    k, m = shapes.count, len(a)
    if k == 0 or m == 0:
        return np.zeros((k, m, 2)), np.zeros((k, m)), np.full((k, m), np.inf)
    prep = shapes._prep
    if prep.ks == 0:
        return _search(shapes, a, b)
    if len(prep.sector) == k:  # sectors only: no assembly
        normal, offset, gap, ok = _closed_form(prep, a, b)
    elif len(prep.ball) == k:
        normal, offset, gap, ok = _ball_form(prep.ball_center, prep.ball_radius, a, b)
    elif prep.blocks is not None:  # balls and sectors in two runs: stack their results
        ball = _ball_form(prep.ball_center, prep.ball_radius, a, b)
        sector = _closed_form(prep, a, b)
        first, second = (ball, sector) if prep.blocks else (sector, ball)
        normal, offset, gap, ok = (np.concatenate(pair) for pair in zip(first, second, strict=True))
    else:
        normal = np.zeros((k, m, 2))
        offset = np.zeros((k, m))
        gap = np.zeros((k, m))
        ok = np.zeros((k, m), bool)
        if len(prep.ball):
            j = prep.ball_rows
            normal[j], offset[j], gap[j], ok[j] = _ball_form(
                prep.ball_center, prep.ball_radius, a, b
            )
        if len(prep.sector):
            j = prep.sector_rows
            normal[j], offset[j], gap[j], ok[j] = _closed_form(prep, a, b)
    if not _all(ok):
        j = np.flatnonzero(~ok.all(axis=1))  # obstacles with a pair left to search
        n2, o2, g2 = _search(shapes.take(j), a, b)
        bad = ~ok[j]
        for arr, new in ((normal, n2), (offset, o2), (gap, g2)):
            sub = arr[j]
            sub[bad] = new[bad]
            arr[j] = sub
    return normal, offset, gap


def _ball_form(center: np.ndarray, radius: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Exact half-planes for discs: the normal from the centre to its closest segment point.

    The segment lies on the far side of the tangent line at its point ``q`` closest to the
    centre ``c`` (projection onto a convex set), so ``n = (q - c)/|q - c|`` separates with
    ``gap = |q - c| - r``; pairs with ``q = c`` (segment through the centre) are left to the
    search (``ok`` False). ``b is a`` (points): ``q = a``, the projection's exact result
    for a zero-length segment when no coordinate is zero (``a + 0 t`` is ``a``).
    """
    c = center[:, None, :]
    points = b is a and _all(a != 0.0)
    q = a[None] if points else _proj(c, a[None], b[None])
    rel = q - c
    sq = rel * rel
    d = np.add(sq[..., 0], sq[..., 1])
    np.sqrt(d, out=d)
    ok = d > 1e-9
    if _all(ok):  # no pair on a centre: the masks select nothing
        normal = rel / d[..., None]
    else:
        normal = rel / np.where(ok, d, 1.0)[..., None]
        normal[~ok] = (1.0, 0.0)
    offset = np.einsum("kmi,ki->km", normal, center)
    offset += radius[:, None]
    gap = np.einsum("kmi,mi->km", normal, a)
    if b is not a:
        np.minimum(gap, np.einsum("kmi,mi->km", normal, b), out=gap)
    gap -= offset
    return normal, offset, gap, ok


def _proj(p, s0, s1):
    """Closest points of segments ``[s0, s1]`` to ``p`` (all (..., 2))."""
    d = s1 - s0
    sq = d * d
    den = np.add(sq[..., 0], sq[..., 1])  # dx dx + dy dy
    np.maximum(den, 1e-300, out=den)
    pe = p - s0
    pe *= d
    t = np.add(pe[..., 0], pe[..., 1])  # ex dx + ey dy
    t /= den
    _clip(t, 0.0, 1.0, out=t)
    out = t[..., None] * d
    out += s0
    return out


def _closed_form(prep: _Prepared, a: np.ndarray, b: np.ndarray):
    """Closest-pair normals for sectors; ``ok`` marks pairs the formula certifies.

    The closest pair of a segment and a convex sector is among: an end point of the segment
    against the sector (its arc, or one of its two edges), a vertex of the sector (centre,
    edge ends) against the segment, and the segment point closest to the centre against the
    arc. All ten candidate pairs of all (sector, segment) pairs are evaluated in one array.

    Written for few numpy calls (each costs far more than its arithmetic at these sizes):
    x and y products in one call, both edges at once, buffers filled in place. Every element
    goes through the same operations in the same order as the plain per-candidate code
    (``tests/plugins/test_mpc_fast_paths.py`` compares them), so the results are identical.
    """
    ks, m = len(prep.sector), len(a)
    c, r = prep.c, prep.r
    # W = (A, B, SV): the segment's end points, then its points closest to the sector's
    # vertices (centre, edge ends); P = W[:3] = (A, B, SV[0]) are the points matched against
    # the sector
    W = np.empty((5, ks, m, 2))
    W[0] = a
    SV = W[2:]
    points = b is a and _all(a != 0.0)
    if points:  # zero-length segments: SV = a + 0 t = a exactly (no coordinate is zero)
        W[1:] = a
    else:
        W[1] = b
        d_ab = b - a
        sq = d_ab * d_ab
        den = np.add(sq[:, 0], sq[:, 1])
        np.maximum(den, 1e-300, out=den)
        pe = prep.verts - a
        pe *= d_ab
        t = np.add(pe[..., 0], pe[..., 1])
        t /= den
        _clip(t, 0.0, 1.0, out=t)
        np.multiply(t[..., None], d_ab, out=SV)
        np.add(a, SV, out=SV)
    P = W[:3]
    v = P - c
    vx, vy = v[..., 0], v[..., 1]
    dist = np.hypot(vx, vy)
    arc = r * v
    arc /= np.maximum(dist, 1e-300)[..., None]
    arc += c
    ang = np.arctan2(vy, vx)
    ang -= prep.start
    in_arc = np.mod(ang, TWO_PI) <= prep.span
    # Q[kind, point]: the sector's candidate for each point (arc or edge 1; edge 1; edge 2)
    Q = np.empty((3, 3, ks, m, 2))
    pv = v[None] * prep.d12  # (edge, point, ks, m, 2)
    t12 = np.add(pv[..., 0], pv[..., 1])
    t12 /= prep.den12
    _clip(t12, 0.0, 1.0, out=t12)
    np.multiply(t12[..., None], prep.d12, out=Q[1:])
    np.add(c, Q[1:], out=Q[1:])
    Q[0] = Q[1]
    np.copyto(Q[0], arc, where=in_arc[..., None])
    # differences of the ten pairs, in the order the argmin breaks ties by: A against the
    # three kinds, B against them, SV against the vertices, SV[0] against the arc/edge 1
    D = np.empty((10, ks, m, 2))
    np.subtract(W[:2, None], Q[:, :2].swapaxes(0, 1), out=D[:6].reshape(2, 3, ks, m, 2))
    np.subtract(SV, prep.verts, out=D[6:9])
    np.subtract(SV[0], Q[0, 2], out=D[9])
    d = np.hypot(D[..., 0], D[..., 1])
    best = d.argmin(axis=0).ravel()
    best *= ks * m
    best += prep.pairs(m)
    db = d.ravel().take(best).reshape(ks, m)
    normal = D.reshape(-1, 2).take(best, axis=0).reshape(ks, m, 2)
    normal /= np.maximum(db, 1e-300)[..., None]
    offset = _sector_support_prep(prep, np.arctan2(normal[..., 1], normal[..., 0]))
    s = W[:2] * normal
    s2 = np.add(s[..., 0], s[..., 1])  # n . a, n . b
    gap = np.minimum(s2[0], s2[1])
    gap -= offset
    # certified: disjoint, convex, and the half-plane's gap equals the candidate distance
    err = gap - db
    np.abs(err, out=err)
    tol = db + 1.0
    tol *= 1e-7
    ok = err <= tol
    ok &= db > 1e-9
    if not prep.all_convex:
        ok &= prep.convex
    return normal, offset, gap, ok


def _sector_support_prep(prep: _Prepared, phi: np.ndarray) -> np.ndarray:
    """:func:`_sector_support` of the prepared sectors, ``phi`` shape (ks, m); same values.

    The two edge cosines come from one ``np.cos`` call on a buffer holding both arguments,
    the centre's two terms from one product with the stacked ``(cos, sin)``.
    """
    _, r, start, span = prep.support_args
    rel2 = np.empty((2, *phi.shape))
    np.mod(phi - start, TWO_PI, out=rel2[0])
    np.subtract(rel2[0], span, out=rel2[1])
    cs = np.cos(rel2)
    arc = np.maximum(cs[0], cs[1])
    np.maximum(arc, 0.0, out=arc)
    np.copyto(arc, 1.0, where=rel2[0] <= span)  # inside: 1; else 0 = the centre
    trig = np.empty((2, *phi.shape))
    np.cos(phi, out=trig[0])
    np.sin(phi, out=trig[1])
    trig *= prep.c_t
    out = np.add(trig[0], trig[1])
    arc *= r
    out += arc
    return out


def _search(
    shapes: Shapes, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Separating half-planes by a search over the normal's angle (any obstacle)."""
    k, m = shapes.count, len(a)
    A = np.broadcast_to(a, (k, m, 2))
    B = np.broadcast_to(b, (k, m, 2))
    grid = np.linspace(0.0, TWO_PI, _N_COARSE, endpoint=False)
    coarse = _gap(shapes, A, B, np.broadcast_to(grid, (k, m, _N_COARSE)))
    best = grid[np.argmax(coarse, axis=-1)]
    step = TWO_PI / _N_COARSE
    lo, hi = best - step, best + step
    x1, x2 = hi - _GOLD * (hi - lo), lo + _GOLD * (hi - lo)
    f1, f2 = _gap(shapes, A, B, x1), _gap(shapes, A, B, x2)
    for _ in range(_N_GOLDEN):
        left = f1 > f2  # the maximum lies in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        xn = np.where(left, hi - _GOLD * (hi - lo), lo + _GOLD * (hi - lo))
        fn = _gap(shapes, A, B, xn)
        x1, x2 = np.where(left, xn, x2), np.where(left, x1, xn)
        f1, f2 = np.where(left, fn, f2), np.where(left, f1, fn)
    phi = 0.5 * (lo + hi)
    normal = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    offset = support(shapes, phi)
    gap = np.minimum(np.sum(normal * A, -1), np.sum(normal * B, -1)) - offset
    return normal, offset, gap
