"""The lumens of a scene as straight tubes, and how far a point lies outside them; no rclpy.

The scene's geometry as the walls are built around it (``physics.walls``)
and as the task rule measures a physical catheter against it
(``tasks``: no backbone point more than 1 mm into a wall).
"""

from dataclasses import dataclass

import math

import numpy as np


@dataclass(frozen=True)
class Tube:
    """A vessel or a branch as one straight lumen: ``start + s * axis``, s in [0, length]."""
    name: str
    start: np.ndarray
    axis: np.ndarray
    radius: float
    length: float
    open_beyond_ends: bool     # a vessel: its lumen continues beyond its open ends
    parent: str = ''


def scene_tubes(scene):
    """Every vessel and branch of ``scene`` as a Tube: vessels first."""
    found = [Tube(v.name, np.asarray(v.start, float), v.axis, v.radius,
                  float(np.linalg.norm(v.end - v.start)), True) for v in scene.vessels]
    found += [Tube(b.name, np.asarray(b.origin, float), np.asarray(b.direction, float), b.radius,
                   b.ostium + b.length, False, b.parent) for b in scene.branches]
    return found


def wall_depths(scene, points, clearance=0.0):
    """How far (m) each point ((N, 3) m, catheter_base) is outside every lumen.

    0 inside some vessel's or branch's lumen, beyond a vessel's end planes
    or in the 45 deg cone past a branch's far end (no wall stands there), or
    outside every tube's axial extent (open space); else the distance beyond
    the nearest tube's lumen surface. ``clearance`` (m) narrows every lumen
    by that much: with the catheter's radius, the depths of its surface
    around centreline points.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    depth = np.full(len(points), np.inf)
    for tube in scene_tubes(scene):
        rel = points - tube.start
        s = rel @ tube.axis
        radial = np.linalg.norm(rel - s[:, None] * tube.axis, axis=1)
        within = (s >= 0.0) & (s <= tube.length)
        outside = np.maximum(radial - (tube.radius - clearance), 0.0)
        # no wall stands beyond an open end: the space past a vessel's end planes, and past a
        # branch's far end its lumen going on and spreading (the organ it feeds: a 45 deg cone;
        # a branch's near end is inside its parent). The whole half-space past the far end would
        # take in what lies that way, such as the upper aorta past an inferior mesenteric that
        # leaves upwards.
        if tube.open_beyond_ends:
            beyond = (s < 0.0) | (s > tube.length)
        else:
            beyond = (s > tube.length) & (radial <= tube.radius + (s - tube.length))
        tube_depth = np.where(within, outside, np.where(beyond, 0.0, np.inf))
        depth = np.minimum(depth, tube_depth)
    return np.where(np.isinf(depth), 0.0, depth)


def wall_depth(scene, point):
    """How far (m) one point (m, catheter_base) is outside every lumen (see :func:`wall_depths`)."""
    return float(wall_depths(scene, np.asarray(point, dtype=float).reshape(1, 3))[0])


def heading_error(heading, direction):
    """Angle (rad) between the tip heading and a unit axis."""
    cosine = float(np.dot(heading, direction) / np.linalg.norm(heading))
    return math.acos(max(-1.0, min(1.0, cosine)))


def branch_coordinates(branch, point):
    """(s, radial) m of a point (catheter_base): along the branch's axis from its origin, and off it."""
    offset = np.asarray(point, dtype=float) - branch.origin
    s = float(np.dot(offset, branch.direction))
    return s, float(np.linalg.norm(offset - s * branch.direction))


def branch_entered(branch, tip, heading, tolerance):
    """True when the tip is in the branch's lumen, past its ostium, heading along it.

    ``tip`` (m) and ``heading`` (the tip frame's z axis) are in catheter_base.
    """
    s, radial = branch_coordinates(branch, tip)
    return (branch.ostium <= s <= branch.ostium + branch.length and radial <= branch.radius
            and heading_error(heading, branch.direction) <= tolerance)
