"""Curved, tapering vessel centrelines for the generated and bundled anatomies. Numpy only, no rclpy.

Everything is in the scene file's frame (LPS: x the patient's left, y
posterior, z cranial; metres). A centreline is built from segments, each
straight or a circular arc turning the tangent towards a given direction
(``path``); a radius is then given per point (``rows``). ``branch_rows``
builds a branch from a point on its parent's centreline: straight at the
anatomists' distal angle (from the parent's tangent *below* the ostium)
through the ostium, then an arc that turns it further caudally.

The ostium and the angles are the map model's own (``Centreline``,
``vessel_map.leaving_arc``), so that what is built is what a scene file
then says.
"""

import math

import numpy as np

from catheter_navigation.centreline import Centreline
from catheter_navigation.vessel_map import leaving_arc

SPACING = 0.002              # m between the points of a built centreline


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


def arc_lengths(points):
    """m along the polyline ``points`` (N, 3) to each point (the map's own arc length)."""
    return Centreline(points, np.ones(len(points))).arc


def line(centreline_rows):
    """The Centreline of ``[[x, y, z, r], ...]`` (the map's own: its queries, its lumen)."""
    a = np.asarray(centreline_rows, dtype=float)
    return Centreline(a[:, :3], a[:, 3])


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
    parent = line(parent_rows)
    lumen = parent.extended()
    origin = parent.at(height)
    s_tangent = height
    for _ in range(4):
        t = parent.tangent_at(s_tangent)
        e1 = unit(np.array([1.0, 0.0, 0.0]) - t[0] * t) if abs(t[0]) < 0.9 else unit(
            np.array([0.0, 1.0, 0.0]) - t[1] * t)
        e2 = np.cross(t, e1)
        radial = math.cos(azimuth) * e1 + math.sin(azimuth) * e2
        direction = math.cos(distal) * (-t) + math.sin(distal) * radial
        # the ostium: along the straight start until outside the parent's lumen
        reach = 2.0 * float(np.max(parent.radii)) / max(math.sin(distal), 0.05) + 0.01
        probe = Centreline(np.array([origin, origin + reach * direction]), np.array([radius, radius]))
        s0 = leaving_arc(probe, lumen, f'a branch at {height} m', 'its parent')
        s_new, _ = parent.project(probe.at(s0)[None])
        if abs(float(s_new[0]) - s_tangent) < 1e-5:
            break
        s_tangent = float(s_new[0])
    turn = min(caudal_turn, max(0.0, distal - math.radians(10.0)))   # never past 10 deg from the parent
    segments = [(s0 + straight_past_ostium, 0.0, -t)]
    rest = length - straight_past_ostium
    turn_length = min(turn_length, 0.7 * rest)   # a short branch turns over most of what is left
    if turn > 0.0 and turn_length > 2.0 * radius * turn:   # and no tighter than its lumen allows
        segments += [(turn_length, turn, -t), (rest - turn_length, 0.0, -t)]
    else:
        segments += [(rest, 0.0, -t)]
    return rows(path(origin, direction, segments, spacing), radius)
