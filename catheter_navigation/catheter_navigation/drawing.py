"""A lumen's centreline as the drawings draw it (the console's page, the demo's figure, the evaluation's
outlines, RViz's markers); no rclpy.

A drawn centreline is as few of the scene's points as keep the drawing
within :data:`DRAW_TOLERANCE` of it (:func:`drawn_centreline`,
Douglas-Peucker); the page's tube along it is a ring at each of its points,
square to the local tangent (:func:`ring_extents`: how far it reaches); a
view's outline is the two walls ``r`` either side of the projected
centreline (:func:`outline`). Points are m in ``catheter_base``.
"""

import numpy as np

DRAW_TOLERANCE = 0.0001   # m: a drawn centreline (and its radius) stays this close to the scene's: < 0.2 px


def _point(p):
    return [round(float(x), 5) for x in p]


def _kept(rows, tolerance):
    """Indices of the rows (x, y, z, r) that Douglas-Peucker keeps: every dropped row lies within
    ``tolerance`` of the chord between the kept ones around it, in position and in radius."""
    keep = np.zeros(len(rows), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(rows) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        inner = rows[a + 1:b]
        chord = rows[b] - rows[a]
        # where along the chord a row lies, by its position alone (as the lumen's radius is interpolated)
        along = np.clip((inner[:, :3] - rows[a, :3]) @ chord[:3] / max(float(chord[:3] @ chord[:3]), 1e-30), 0.0, 1.0)
        off = np.abs(inner - (rows[a] + along[:, None] * chord))
        distance = np.maximum(np.linalg.norm(off[:, :3], axis=1), off[:, 3])
        worst = int(np.argmax(distance))
        if distance[worst] > tolerance:
            keep[a + 1 + worst] = True
            stack += [(a, a + 1 + worst), (a + 1 + worst, b)]
    return np.flatnonzero(keep)


def drawn_centreline(centreline, tolerance=DRAW_TOLERANCE, start=0.0):
    """A centreline as the page draws it: [[x, y, z, r], ...] m, as few of its points as keep
    the drawing within ``tolerance`` of it (a straight vessel stays two points; a curve sampled every
    millimetre keeps what its bends and tapers need); from arc length ``start`` (m) on (a branch's
    outline from its ostium)."""
    rows = np.column_stack([centreline.points, centreline.radii])
    if start > 0.0:
        beyond = centreline.arc > start + 1e-9
        first = np.concatenate([centreline.at(start), [centreline.radius_at(start)]])
        rows = np.vstack([first, rows[beyond]])
    return [_point(row) for row in rows[_kept(rows, tolerance)]]


def _tangents(points):
    """Unit tangents at a polyline's points: along the chord of the two neighbours (one at the ends)."""
    n = len(points)
    tangents = points[np.minimum(np.arange(n) + 1, n - 1)] - points[np.maximum(np.arange(n) - 1, 0)]
    return tangents / np.linalg.norm(tangents, axis=1)[:, None]


def circle(centre, normal, radius, n=48):
    """(n + 1, 3) m: a closed circle of ``radius`` about ``centre`` square to ``normal`` (a fenestration)."""
    normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    angles = np.linspace(0.0, 2 * np.pi, n + 1)
    return np.asarray(centre, dtype=float) + radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)


def outline(rows, right, up):
    """The silhouette of a tube along [[x, y, z, r], ...] in the view of unit ``right`` and ``up``
    axes: its two walls, each (N, 2) m, ``r`` either side of the projected centreline, square to it
    (exact for a straight tube at any tilt: a cylinder's silhouette in parallel projection is two lines
    at its radius from its projected axis). None when the tube is seen end-on (its outline a circle)."""
    rows = np.asarray(rows, dtype=float)
    flat = rows[:, :3] @ np.column_stack([right, up])
    steps = np.linalg.norm(np.diff(flat, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-6])   # a point seen behind the last one adds nothing
    flat, radii = flat[keep], rows[keep, 3]
    if len(flat) < 2:
        return None
    tangents = _tangents(flat)
    normals = np.column_stack([-tangents[:, 1], tangents[:, 0]])
    return flat + radii[:, None] * normals, flat - radii[:, None] * normals


def ring_extents(rows, axes=None):
    """(min, max), m, along each of ``axes`` (rows: unit directions; None: x, y, z) of the rings the
    page draws along a centreline [[x, y, z, r], ...]: a ring of radius r square to the tangent t
    reaches r * sqrt(1 - (t . u)^2) along u, so a tube's open end adds nothing along its axis."""
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    rows = np.asarray(rows, dtype=float)
    points, radii = rows[:, :3] @ axes.T, rows[:, 3]
    tangents = _tangents(rows[:, :3]) @ axes.T
    reach = radii[:, None] * np.sqrt(np.clip(1.0 - tangents ** 2, 0.0, 1.0))
    return (points - reach).min(axis=0), (points + reach).max(axis=0)

def patient_axes(scene):
    """(3, 3): the scene file's x, y, z (the patient's left, posterior, cranial) as unit rows in
    ``catheter_base``: the identity for an access from the groin; from above, catheter_base's z runs
    caudally, and a drawing that turns with these keeps the patient upright."""
    return np.asarray(scene.to_file_frame, dtype=float)[:3, :3]
