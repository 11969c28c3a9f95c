"""Curved, tapering vessel centrelines for the generated and bundled anatomies. Numpy only, no rclpy.

Everything is in the scene file's frame (LPS: x the patient's left, y
posterior, z cranial; metres). A centreline is built from segments, each
straight or a circular arc turning the tangent towards a given direction
(``path``); a radius is then given per point (``rows``). ``branch_rows``
builds a branch from a point on its parent's centreline: straight at the
anatomists' distal angle (from the parent's tangent *below* the ostium)
through the ostium, then an arc that turns it further caudally.

``distal_angle`` and ``folds`` measure what a scene file says the way the
map model reads it (the ostium where the centreline leaves the parent's
lumen, the direction the chord of the first 10 mm past it), so that the
generator checks its own output without the map model.
"""

import math

import numpy as np

SPACING = 0.002              # m between the points of a built centreline
DIRECTION_CHORD = 0.010      # m past the ostium: the chord that gives a branch's direction


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rotate_towards(t, toward, angle):
    """``t`` (unit) turned by ``angle`` (rad) in the plane of ``t`` and ``toward``."""
    m = np.asarray(toward, dtype=float) - np.dot(toward, t) * t
    if np.linalg.norm(m) < 1e-12 or angle == 0.0:
        return t.copy()
    m = unit(m)
    return math.cos(angle) * t + math.sin(angle) * m


def path(start, direction, segments, spacing=SPACING):
    """Points (N, 3) of a curve from ``start`` along ``direction``.

    ``segments``: (length m, turn rad, toward (3,)) in order: a circular arc that turns the tangent by
    ``turn`` towards ``toward`` over ``length`` (straight for a zero turn). Points every ~``spacing``.
    """
    p, t = np.asarray(start, dtype=float), unit(direction)
    points = [p.copy()]
    for length, turn, toward in segments:
        if length <= 0.0:
            continue
        m = np.asarray(toward, dtype=float) - np.dot(toward, t) * t
        bending = turn != 0.0 and np.linalg.norm(m) > 1e-12
        m = unit(m) if bending else np.zeros(3)
        steps = max(1, int(math.ceil(length / spacing)))
        kappa = turn / length if bending else 0.0
        for k in range(1, steps + 1):
            s = length * k / steps
            if bending:
                q = p + (math.sin(kappa * s) * t + (1.0 - math.cos(kappa * s)) * m) / kappa
            else:
                q = p + s * t
            points.append(q)
        if bending:
            t = math.cos(turn) * t + math.sin(turn) * m
        p = points[-1].copy()
    return np.array(points)


def arc_lengths(points):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def at(points, s):
    """The point at arc length ``s`` of the polyline (clamped to its ends)."""
    arc = arc_lengths(points)
    return np.array([np.interp(s, arc, points[:, k]) for k in range(3)])


def tangent_at(points, s):
    """The unit tangent of the polyline at arc length ``s`` (of the segment holding it)."""
    arc = arc_lengths(points)
    k = int(np.clip(np.searchsorted(arc, s, side='right') - 1, 0, len(points) - 2))
    return unit(points[k + 1] - points[k])


def project(points, q):
    """(arc length, distance) of the point of the polyline nearest ``q``."""
    arc = arc_lengths(points)
    a, b = points[:-1], points[1:]
    d = b - a
    u = np.clip(np.einsum('ij,ij->i', q - a, d) / np.einsum('ij,ij->i', d, d), 0.0, 1.0)
    nearest = a + u[:, None] * d
    dist = np.linalg.norm(q - nearest, axis=1)
    k = int(np.argmin(dist))
    return float(arc[k] + u[k] * (arc[k + 1] - arc[k])), float(dist[k])


def rows(points, radius, decimals=5):
    """[[x, y, z, r], ...] rounded (0.01 mm): ``radius`` a function of arc length (m) or a number."""
    arc = arc_lengths(points)
    radii = [radius(s) if callable(radius) else radius for s in arc]
    out = [[round(float(c), decimals) for c in p] + [round(float(r), decimals)] for p, r in zip(points, radii)]
    deduplicated = [out[0]]
    for row in out[1:]:   # rounding may merge neighbours
        if row[:3] != deduplicated[-1][:3]:
            deduplicated.append(row)
    return deduplicated


def split(centreline_rows):
    a = np.asarray(centreline_rows, dtype=float)
    return a[:, :3], a[:, 3]


def inside(parent_rows, q):
    """Whether ``q`` is inside the lumen of ``parent_rows`` (the union of frusta and end spheres)."""
    points, radii = split(parent_rows)
    a, b = points[:-1], points[1:]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    u = np.clip(np.einsum('ij,ij->i', q - a, d) / (length ** 2), 0.0, 1.0)
    nearest = a + u[:, None] * d
    r = radii[:-1] + u * (radii[1:] - radii[:-1])
    return bool(np.any(np.linalg.norm(q - nearest, axis=1) <= r))


def ostium_arc(branch_rows_, parent_rows, step=0.0002):
    """m along the branch's centreline where it leaves the parent's lumen (None: never inside or never out)."""
    points, _ = split(branch_rows_)
    total = arc_lengths(points)[-1]
    if not inside(parent_rows, points[0]):
        return None
    s = 0.0
    while s <= total:
        if not inside(parent_rows, at(points, s)):
            return s
        s += step
    return None


def distal_angle(branch_rows_, parent_rows):
    """rad between the branch's direction (the chord of its first 10 mm past the ostium) and its
    parent's tangent pointing distally (towards the parent's first point) at the ostium."""
    points, _ = split(branch_rows_)
    parent, _ = split(parent_rows)
    s0 = ostium_arc(branch_rows_, parent_rows)
    if s0 is None:
        raise ValueError('the branch never leaves its parent\'s lumen')
    ostium = at(points, s0)
    direction = unit(at(points, s0 + DIRECTION_CHORD) - ostium)
    s_parent, _ = project(parent, ostium)
    distal = -tangent_at(parent, s_parent)
    return math.acos(float(np.clip(np.dot(direction, distal), -1.0, 1.0)))


def curvature_radii(points):
    """m: the radius of the circle through each interior point and its neighbours (inf where straight)."""
    a, b, c = points[:-2], points[1:-1], points[2:]
    ab, bc, ca = (np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1))
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    with np.errstate(divide='ignore'):
        return np.where(area2 > 1e-15, ab * bc * ca / (2.0 * np.maximum(area2, 1e-300)), np.inf)


def folds(centreline_rows):
    """The indices of the interior points where the lumen folds on itself: the radius is not below the
    centreline's local radius of curvature, or changes faster than the centreline advances."""
    points, radii = split(centreline_rows)
    bad = [k + 1 for k, rc in enumerate(curvature_radii(points)) if radii[k + 1] >= rc]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    bad += [k + 1 for k, (dr, ds) in enumerate(zip(np.diff(radii), steps)) if abs(dr) >= ds]
    return sorted(set(bad))


def branch_rows(parent_rows, height, azimuth, distal, radius, length, straight_past_ostium=0.0,
                caudal_turn=0.0, turn_length=0.015, spacing=SPACING):
    """A branch's centreline rows from its parent's centreline at arc length ``height`` (m).

    It leaves at ``distal`` (rad) from the parent's tangent pointing distally and at ``azimuth``
    (rad) about the parent's tangent from +x (the patient's left; +y, posterior, at +90 deg), runs
    straight ``straight_past_ostium`` m past the ostium, turns ``caudal_turn`` (rad) towards the
    parent's distal direction over ``turn_length`` m (at most 70 % of what is left), and ends
    ``length`` m past the ostium. The
    parent's tangent is taken where the ostium projects onto it (found by iterating), so that the
    measured distal angle is the one asked for.
    """
    parent, parent_radii = split(parent_rows)
    origin = at(parent, height)
    s_tangent = height
    for _ in range(4):
        t = tangent_at(parent, s_tangent)
        e1 = unit(np.array([1.0, 0.0, 0.0]) - t[0] * t) if abs(t[0]) < 0.9 else unit(
            np.array([0.0, 1.0, 0.0]) - t[1] * t)
        e2 = np.cross(t, e1)
        radial = math.cos(azimuth) * e1 + math.sin(azimuth) * e2
        direction = math.cos(distal) * (-t) + math.sin(distal) * radial
        # the ostium: along the straight start until outside the parent's lumen
        reach = 2.0 * float(np.max(parent_radii)) / max(math.sin(distal), 0.05) + 0.01
        trial = [[*(origin + reach * direction), radius]]
        s0 = ostium_arc([[*origin, radius]] + trial, parent_rows)
        if s0 is None:
            raise ValueError(f'a branch at {height} m never leaves its parent')
        s_new, _ = project(parent, origin + s0 * direction)
        if abs(s_new - s_tangent) < 1e-5:
            break
        s_tangent = s_new
    turn = min(caudal_turn, max(0.0, distal - math.radians(10.0)))   # never past 10 deg from the parent
    segments = [(s0 + straight_past_ostium, 0.0, -t)]
    rest = length - straight_past_ostium
    turn_length = min(turn_length, 0.7 * rest)   # a short branch turns over most of what is left
    if turn > 0.0 and turn_length > 2.0 * radius * turn:   # and no tighter than its lumen allows
        segments += [(turn_length, turn, -t), (rest - turn_length, 0.0, -t)]
    else:
        segments += [(rest, 0.0, -t)]
    return rows(path(origin, direction, segments, spacing), radius)
