"""The lumens of a scene along their centrelines, and how far a point lies outside them; no rclpy.

The scene's geometry as the walls are built around it (``physics.walls``)
and as the task rule measures a physical catheter against it
(``tasks``: no backbone point more than 1 mm into a wall). Every query is
vectorised over points ((M, 3) m, catheter_base).
"""

from dataclasses import dataclass

import math

import numpy as np

from catheter_navigation.centreline import Centreline

# past a branch's far end its lumen goes on and spreads (the organ it feeds): no wall stands within
# this half-angle of its end tangent
FAR_END_CONE = math.radians(45.0)


@dataclass(frozen=True, eq=False)
class Lumen:
    """A vessel's, a branch's or a graft's lumen."""
    name: str
    centreline: Centreline
    kind: str                 # 'vessel', 'branch' or 'graft'
    parent: str = ''          # a branch's parent vessel


def scene_lumens(scene):
    """Every vessel, branch and graft of ``scene`` as a Lumen: vessels first, grafts last. Cached on the scene."""
    cached = scene.__dict__.get('_lumens')
    if cached is None:
        cached = tuple([Lumen(v.name, v.centreline, 'vessel') for v in scene.vessels]
                       + [Lumen(b.name, b.centreline, 'branch', b.parent) for b in scene.branches]
                       + [Lumen(g.name, g.centreline, 'graft') for g in scene.grafts])
        object.__setattr__(scene, '_lumens', cached)
    return cached


def graft_hosts(scene, graft):
    """The lumens ``graft`` lies in: every vessel, and each branch it runs into past the ostium (an iliac).
    Cached on the scene (every wall_depths call asks)."""
    cache = scene.__dict__.get('_graft_hosts')
    if cache is None:
        cache = {}
        object.__setattr__(scene, '_graft_hosts', cache)
    if graft.name not in cache:
        cache[graft.name] = _graft_hosts(scene, graft)
    return cache[graft.name]


def _graft_hosts(scene, graft):
    branches = {b.name: b for b in scene.branches}
    hosts = []
    for lumen in scene_lumens(scene):
        if lumen.kind == 'vessel':
            hosts.append(lumen)
        elif lumen.kind == 'branch':
            branch = branches[lumen.name]
            s, radial = branch.centreline.project(graft.centreline.points)
            inside = (s > branch.ostium + branch.radius) & (radial < branch.centreline.radius_at(s))
            if np.any(inside):
                hosts.append(lumen)
    return tuple(hosts)


def _open_lumens(scene):
    """The vessels' and branches' Lumens, cached on the scene."""
    cached = scene.__dict__.get('_open_lumens')
    if cached is None:
        cached = tuple(lumen for lumen in scene_lumens(scene) if lumen.kind != 'graft')
        object.__setattr__(scene, '_open_lumens', cached)
    return cached


def wall_depths(scene, points, clearance=0.0):
    """How far (m) each point ((N, 3) m, catheter_base) is outside every lumen.

    0 inside some vessel's or branch's lumen, beyond a vessel's end planes
    or in the cone past a branch's far end (no wall stands there), or
    outside every lumen's extent along its centreline (open space); else
    the distance beyond the nearest lumen's surface. A graft takes the place
    of the lumens it lies in over its length: a point there outside the
    graft's lumen is as deep as it is beyond the graft's wall, but for the
    channel through a fenestration (the target's lumen within the
    fenestration's radius). ``clearance`` (m) narrows every lumen by that
    much: with the catheter's radius, the depths of its surface around
    centreline points.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    lumens = _open_lumens(scene)
    # one lumen at a time: a query's arrays grow with the lumen's segments, and padding every lumen to
    # the longest one in a single pass cost more than it saved
    signed = np.empty((len(points), len(lumens)))
    radial = np.empty((len(points), len(lumens)))
    depth = np.full(len(points), np.inf)
    for i, lumen in enumerate(lumens):
        line = lumen.centreline
        signed[:, i] = line.signed_distances(points)
        s, radial[:, i] = line.project(points)
        within = (s >= 0.0) & (s <= line.length)
        # no wall stands beyond an open end: the space past a vessel's end planes, and past a
        # branch's far end its lumen going on and spreading (a cone; a branch's near end is inside its
        # parent). The whole half-space past the far end would take in what lies that way, such as the
        # upper aorta past an inferior mesenteric that leaves upwards.
        if lumen.kind == 'vessel':
            beyond = ~within
        else:
            past = s - line.length
            beyond = (past > 0.0) & (radial[:, i] <= line.radii[-1] + past * math.tan(FAR_END_CONE))
        outside = np.maximum(signed[:, i] + clearance, 0.0)
        depth = np.minimum(depth, np.where(within, outside, np.where(beyond, 0.0, np.inf)))
    depth = np.where(np.isinf(depth), 0.0, depth)
    index = {lumen.name: i for i, lumen in enumerate(lumens)}
    for graft in scene.grafts:
        line = graft.centreline
        along, _ = line.project(points)
        beyond_graft = np.maximum(line.signed_distances(points) + clearance, 0.0)
        covered = (along >= 0.0) & (along <= line.length) & (beyond_graft > 0.0)
        if not np.any(covered):
            continue
        hosts = [index[host.name] for host in graft_hosts(scene, graft)]
        in_host = np.any(signed[:, hosts] <= 0.0, axis=1)
        channel = np.zeros(len(points), dtype=bool)
        for hole in graft.fenestrations:
            target = index[hole.target]
            channel |= (signed[:, target] + clearance <= 0.0) & (radial[:, target] <= hole.radius - clearance)
        blocked = covered & (in_host | (depth > 0.0)) & ~channel
        depth = np.where(blocked, np.maximum(depth, beyond_graft), depth)
    return depth


def wall_depth(scene, point):
    """How far (m) one point (m, catheter_base) is outside every lumen (see :func:`wall_depths`)."""
    return float(wall_depths(scene, np.asarray(point, dtype=float).reshape(1, 3))[0])


def heading_error(heading, direction):
    """Angle (rad) between the tip heading and a unit axis."""
    cosine = float(np.dot(heading, direction) / np.linalg.norm(heading))
    return math.acos(max(-1.0, min(1.0, cosine)))


def branch_coordinates(branch, point):
    """(s, radial) m of a point (catheter_base): arc length along the branch's centreline from its origin
    (on along the end tangents beyond its ends), and distance off it."""
    s, radial = branch.centreline.project(np.asarray(point, dtype=float).reshape(1, 3))
    return float(s[0]), float(radial[0])


def branch_entered(branch, tip, heading, tolerance):
    """True when the tip is in the branch's lumen, past its ostium, heading along it (its local tangent).

    ``tip`` (m) and ``heading`` (the tip frame's z axis) are in catheter_base.
    """
    s, radial = branch_coordinates(branch, tip)
    return (branch.ostium <= s <= branch.ostium + branch.length
            and radial <= float(branch.centreline.radius_at(s))
            and heading_error(heading, branch.centreline.tangent_at(s)) <= tolerance)

