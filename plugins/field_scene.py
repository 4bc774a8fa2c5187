"""The ``field`` simulator's pymunk scene: static obstacle shapes and point queries.

Collision types and shape-filter categories are shared with :mod:`hristudy.plugins.field`.

Speed (the simulator asks for the nearest obstacle at every step): :meth:`_Scene.distance`
makes the same ``cpSpacePointQueryNearest`` call as pymunk's ``Space.point_query_nearest``,
on pymunk's own cffi handles, without building the result objects (a ``Vec2d`` pair, a
``PointQueryInfo`` and a shape lookup: most of that call's time); the numbers are pymunk's.
A pymunk without those private handles gets the public call, with the same numbers.
:meth:`_Scene.hit` first tests the point against a bounding disc of every obstacle shape
and asks pymunk only when a disc comes within reach: a point farther than the query range
plus :data:`_DISC_MARGIN` from every disc cannot have a shape in range, so the answer
(None) is the one pymunk would give.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from hristudy.core.registry import lazy_import

if TYPE_CHECKING:
    from .field import ObstacleSpec

pymunk = lazy_import("pymunk", install="hristudy[field]")

_ARC_STEPS_PER_QUARTER = 16  # polygon resolution of sectors (vertex overshoot 0.12 % of r)

# collision types and shape-filter categories
_ROBOT, _HUMAN, _OBSTACLE = 1, 2, 3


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


_DISC_MARGIN = 1e-6  # m: far above the rounding of pymunk's distances in a 1e4 m field


class _Scene:
    """The static obstacles of ``obstacles`` in a new pymunk space, with point queries.

    Attributes
    ----------
    space : pymunk.Space
        The space (the simulator adds its kinematic bodies to it).
    owner : dict
        Obstacle index of every static shape.
    """

    def __init__(self, obstacles: Sequence[ObstacleSpec]) -> None:
        self.space, self.owner = _static_space(obstacles)
        self.filter = pymunk.ShapeFilter(mask=1 << _OBSTACLE)
        self._discs = [_bounding_disc(shape) for shape in self.owner]
        try:  # pymunk's private cffi handles (pymunk 6.6-7.x); a pymunk without them: public API
            from pymunk._chipmunk_cffi import ffi, lib

            self._query = lib.cpSpacePointQueryNearest
            self._cp_space = self.space._space
            self._cp_filter = ffi.new("cpShapeFilter *", tuple(self.filter))[0]
            self._info = ffi.new("cpPointQueryInfo *")
        except (ImportError, AttributeError):
            self._query = None

    def distance(self, x: float, y: float, within: float = math.inf) -> float:
        """Distance from (x, y) to the nearest obstacle shape (negative inside one; inf when
        there are none), as ``space.point_query_nearest((x, y), inf, filter).distance``.

        ``within`` is a guess of the range, only for speed: pymunk then looks at the shapes
        in range only; when none is nearer than ``within`` the query is repeated unbounded.
        The nearest shape in range is the nearest of all, so the distance is the same.
        """
        query = self._query
        if query is None:
            return self._public_distance(x, y, within)
        space, info = self._cp_space, self._info
        if query(space, (x, y), within, self._cp_filter, info):
            return info.distance
        if within != math.inf and query(space, (x, y), math.inf, self._cp_filter, info):
            return info.distance
        return math.inf

    def _public_distance(self, x: float, y: float, within: float) -> float:
        """:meth:`distance` through pymunk's public ``point_query_nearest``."""
        info = self.space.point_query_nearest((x, y), within, self.filter)
        if info is None and within != math.inf:
            info = self.space.point_query_nearest((x, y), math.inf, self.filter)
        return info.distance if info is not None else math.inf

    def hit(self, x: float, y: float, within: float) -> Any:
        """The nearest obstacle shape within ``within`` of (x, y), or None (as pymunk's
        ``point_query_nearest``; pymunk is asked only when a bounding disc is in reach)."""
        reach = within + _DISC_MARGIN
        for cx, cy, r in self._discs:
            if math.hypot(x - cx, y - cy) - r <= reach:
                break
        else:
            return None
        info = self.space.point_query_nearest((x, y), within, self.filter)
        return info.shape if info is not None else None


def _bounding_disc(shape: Any) -> tuple[float, float, float]:
    """Centre and radius of a disc containing ``shape`` (a circle or polygon of the static
    body, whose local and world coordinates agree)."""
    if isinstance(shape, pymunk.Circle):
        return shape.offset.x, shape.offset.y, shape.radius
    verts = shape.get_vertices()
    cx = sum(v.x for v in verts) / len(verts)
    cy = sum(v.y for v in verts) / len(verts)
    return cx, cy, max(math.hypot(v.x - cx, v.y - cy) for v in verts) + shape.radius
