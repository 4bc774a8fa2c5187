"""Goal lattice and mounting of paper 001's task generalisation (Section 5.3, Figure 7).

The lattice
-----------
The robot's goals lie on a vertical plane, divided into a 3 x 3 lattice whose height is
normalised to 1 (Section 5.3). A cell is ``(column, row)`` with ``column, row in {0, 1, 2}``;
its lattice coordinates are ``(u, v) = (column / 2, row / 2)``: ``v = 0`` is the bottom row,
``u`` grows along the table's +y axis (so the arm world's default goals, at y = -0.10, 0.10,
0.30 m in index order, are ``u = 0, 0.5, 1`` as the arm world's default ``goal_plane`` says).
In the table frame a cell is at::

    p(u, v) = centre + 2 s ((u - 0.5) e_y + (v - 0.5) e_z)

with ``centre`` the middle cell and ``s`` the spacing between neighbouring cells (m). The
defaults (``centre`` (1.00, 0.00, 0.33) m: on the authors' goal plane x = 1.00 m, 10 cm to
-y of their middle goal and 8 cm higher, where the straight reach from the start pose with the
DMP planners' truncated pseudo-inverse ends on every cell and keeps at least 12 deg from the
joint limits, while further to -y or lower the truncation leaves the lower-left cells short;
``s`` 0.15 m: goals 15 cm apart in a row, 21 cm on a diagonal, within the "around 20 cm" the
paper's Section 6 gives for the LWR 4's small workspace) are assumed; every cell is reachable
from the start pose within the joint limits
(``tests/plugins/arm/test_lattice.py``).

Configurations of Figure 7 (goals G1, G2, G3 in index order), from the paper's text: A a
horizontal line with G1 at its left end (G1's distances to G2 and G3 are 0.5 and 1, both at
0 deg), B a vertical line with G2 in the middle (G2 sees G1 at 90 and G3 at -90 deg), C a
diagonal (G2 sees G1 at 45 and G3 at -135 deg). The row of A and the layout of D are not in the
text: A is taken as the middle row, D as a triangle with G1 at the top centre and G2, G3 at
the bottom left and right, which matches Figure 8's description (G1's path bends upward, G2's
and G3's downward, to the left and right). Both are assumptions.

The mounting
------------
The paper's relative angle between human and robot is 0 deg with the robot on the human's
side of the task area and 180 deg on the opposite side. The arm world keeps the robot where
the authors' code mounts it (base at x = 1.6 m, reaching toward -x) in both cases, so its
reach does not change; what changes is where the observer watches from (:func:`eye_position`):

* 180 (opposite): the observer's eye is on the far side of the goal plane from the robot, at
  ``eye_180`` = (0.25, 0.00, 0.70) m: above the seated human's shoulders (the arm world's
  shoulder is at (0.30, -0.20, 0.45) m), facing the robot (assumed);
* 0 (same side): the eye is beside the robot, looking at the goal plane the way the robot
  reaches: ``eye_180`` turned by 180 deg about the vertical axis through the lattice centre,
  (1.75, 0.00, 0.70) m with the default centre (assumed).

Both eyes are 0.75 m from the goal plane. The observer perceives the flange in its view plane
(:func:`project_to_plane`): the point where the line of sight from the eye through the flange
meets the goal plane (a pinhole view whose image plane is the goal plane). The legibility
posterior is computed there, so the robot's motion in depth counts only through perspective,
and the same flange path looks different from the two sides (a path starting close to the eye
sweeps across more of the view). The observer's hand, its goals and the hand model are not
moved (they matter to the robot's safety layer, not to the observer's inference): a
simplification, as in the paper's VR set-up where the scene is drawn around the participant.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "CONFIGURATIONS",
    "DEFAULT_CENTRE",
    "DEFAULT_SPACING",
    "EYE_OPPOSITE",
    "cell_positions",
    "configuration_cells",
    "eye_position",
    "lattice_coordinates",
    "project_to_plane",
]

CONFIGURATIONS: dict[str, tuple[tuple[int, int], ...]] = {
    "A": ((0, 1), (1, 1), (2, 1)),  # horizontal line, middle row (row assumed)
    "B": ((1, 2), (1, 1), (1, 0)),  # vertical line, G1 on top
    "C": ((2, 2), (1, 1), (0, 0)),  # diagonal, G1 upper right
    "D": ((1, 2), (0, 0), (2, 0)),  # triangle (assumed from Figure 8's description)
}
"""Figure 7's goal configurations as ``(column, row)`` cells of G1, G2, G3 (module docstring)."""

DEFAULT_CENTRE: tuple[float, float, float] = (1.00, 0.00, 0.33)
"""Table-frame position of the middle cell (m), assumed (module docstring)."""

DEFAULT_SPACING: float = 0.15
"""Distance between neighbouring cells (m), assumed (module docstring)."""

EYE_OPPOSITE: tuple[float, float, float] = (0.25, 0.00, 0.70)
"""The observer's eye with the robot on the opposite side (m), assumed (module docstring)."""


def configuration_cells(config: str) -> tuple[tuple[int, int], ...]:
    """The cells of a Figure 7 configuration by name (``"A"``-``"D"``)."""
    try:
        return CONFIGURATIONS[config]
    except KeyError:
        raise ValueError(
            f"unknown goal configuration {config!r}; choose one of {sorted(CONFIGURATIONS)}"
        ) from None


def lattice_coordinates(cells: np.ndarray) -> np.ndarray:
    """Lattice coordinates ``(u, v) = (column, row) / 2`` of cells ``(n, 2)``."""
    c = np.asarray(cells, dtype=int).reshape(-1, 2)
    if ((c < 0) | (c > 2)).any():
        raise ValueError(f"lattice cells are (column, row) in 0..2, got {c.tolist()}")
    return c / 2.0


def cell_positions(cells: np.ndarray, centre: np.ndarray, spacing: float) -> np.ndarray:
    """Table-frame positions ``(n, 3)`` of cells (module docstring's ``p(u, v)``)."""
    uv = lattice_coordinates(cells)
    out = np.tile(np.asarray(centre, dtype=float), (len(uv), 1))
    out[:, 1] += 2.0 * spacing * (uv[:, 0] - 0.5)
    out[:, 2] += 2.0 * spacing * (uv[:, 1] - 0.5)
    return out


def eye_position(mounting_deg: float, centre: np.ndarray) -> np.ndarray:
    """The observer's eye for a mounting: 180 :data:`EYE_OPPOSITE`, 0 it turned about the
    vertical axis through ``centre`` by 180 deg."""
    eye = np.array(EYE_OPPOSITE, dtype=float)
    if mounting_deg == 180.0:
        return eye
    if mounting_deg == 0.0:
        c = np.asarray(centre, dtype=float)
        eye[:2] = 2.0 * c[:2] - eye[:2]
        return eye
    raise ValueError(f"mounting_deg must be 0 or 180, got {mounting_deg}")


def project_to_plane(points: np.ndarray, eye: np.ndarray, plane_x: float) -> np.ndarray:
    """Where the lines of sight from ``eye`` through ``points`` ``(..., 3)`` meet the plane
    ``x = plane_x`` (points on the plane stay where they are).

    Raises
    ------
    ValueError
        If a point is at the eye's depth (no line of sight meets the plane).
    """
    p = np.asarray(points, dtype=float)
    e = np.asarray(eye, dtype=float)
    depth = p[..., 0] - e[0]
    if np.any(np.abs(depth) < 1e-9):
        raise ValueError("a point at the eye's depth has no image on the goal plane")
    lam = (plane_x - e[0]) / depth
    return e + lam[..., None] * (p - e)
