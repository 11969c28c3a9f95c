"""RViz markers of the catheter and its task scene (visualization_msgs, no rclpy).

Namespaces: ``scene`` (rings; vessels, branches and grafts as chains of
cylinders along their centrelines, each piece at the mean radius of its ends,
a branch from its ostium, a graft translucent white, its fenestrations as
rings; a reached target turns green), ``backbone`` (one line strip per segment, each its own colour) and
``tip`` (the tip frame's x, y, z axes as red, green, blue arrows). Every
marker is in ``catheter_base``.
"""

import numpy as np
from geometry_msgs.msg import Point, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from catheter_common.names import FRAME_BASE
from catheter_navigation.drawing import circle, drawn_centreline
from catheter_navigation.vessel_map import perpendicular_basis

SEGMENT_COLOURS = [(0.2, 0.4, 1.0), (1.0, 0.3, 0.2), (0.2, 0.8, 0.3), (0.9, 0.7, 0.1)]
BACKBONE_WIDTH = 0.002      # m: the 6 Fr catheter
TIP_AXIS_LENGTH = 0.01      # m
TARGET = (1.0, 0.6, 0.0, 0.6)
REACHED = (0.1, 0.9, 0.2, 0.7)
CONTEXT = (0.8, 0.3, 0.3, 0.15)
GRAFT = (0.92, 0.92, 0.92, 0.25)
FENESTRATION = (0.1, 0.9, 0.9, 1.0)
FENESTRATION_WIDTH = 0.0008   # m: a fenestration's ring
RING_POINTS = 48
# m: a lumen's chain of cylinders keeps within this of its centreline and radius. task_node sends the
# scene at its rate: a cylinder is a pose and a scale (a triangle-list tube of the bundled aaa_fevar at
# 0.1 mm was 8307 points, 200 kB and 67 ms of rclpy per message; these chains are 60-odd cylinders)
MARKER_TOLERANCE = 0.0005


def _colour(rgba):
    r, g, b, *a = rgba
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a[0]) if a else 1.0)


def _point(p):
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def quaternion_z_to(direction):
    """The rotation that turns +z onto ``direction`` (a cylinder marker's axis)."""
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    w = 1.0 + d[2]
    if w < 1e-12:  # pointing down -z: half a turn about x
        return Quaternion(x=1.0, y=0.0, z=0.0, w=0.0)
    q = np.array([-d[1], d[0], 0.0, w])
    q /= np.linalg.norm(q)
    return Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])


def _marker(namespace, identity, kind, stamp, colour):
    marker = Marker(ns=namespace, id=identity, type=kind, action=Marker.ADD)
    marker.header.frame_id = FRAME_BASE
    marker.header.stamp = stamp
    marker.pose.orientation.w = 1.0
    marker.color = _colour(colour)
    return marker


def chain(rows):
    """A lumen along [[x, y, z, r], ...] as cylinders: (start, end, radius) between neighbouring points,
    the radius the mean of the two ends' (exact for a straight, even vessel: one cylinder)."""
    rows = np.asarray(rows, dtype=float)
    return [(rows[i, :3], rows[i + 1, :3], float(rows[i:i + 2, 3].mean())) for i in range(len(rows) - 1)]


def _scene_geometry(scene):
    """What the scene's markers draw, computed once per scene (its geometry never changes, only which
    targets are reached): (name, kind, [(position, orientation, scale)]) of every vessel, branch (from
    its ostium) and graft, and (graft name, target, points) of every fenestration; cached on the scene."""
    cached = scene.__dict__.get('_marker_geometry')
    if cached is None:
        lines = ([(v.name, 'vessel', drawn_centreline(v.centreline, MARKER_TOLERANCE)) for v in scene.vessels]
                 + [(b.name, 'branch', drawn_centreline(b.centreline, MARKER_TOLERANCE, start=b.ostium))
                    for b in scene.branches]
                 + [(g.name, 'graft', drawn_centreline(g.centreline, MARKER_TOLERANCE)) for g in scene.grafts])
        lumens = []
        for name, kind, rows in lines:
            pieces = []
            for start, end, radius in chain(rows):
                pieces.append((_point((start + end) / 2), quaternion_z_to(end - start),
                               Vector3(x=2 * radius, y=2 * radius, z=float(np.linalg.norm(end - start)))))
            lumens.append((name, kind, pieces))
        holes = [(g.name, f.target, [_point(p) for p in circle(f.centre, f.normal, f.radius, RING_POINTS)])
                 for g in scene.grafts for f in g.fenestrations]
        cached = (lumens, holes)
        object.__setattr__(scene, '_marker_geometry', cached)
    return cached


def scene_markers(scene, stamp, reached=()):
    """Markers of the scene; targets named in ``reached`` are drawn green."""
    markers = []
    identity = 0
    for ring in scene.rings:
        marker = _marker('scene', identity, Marker.LINE_STRIP, stamp, REACHED if ring.name in reached else TARGET)
        marker.text = ring.name
        e1, e2 = perpendicular_basis(ring.normal)
        radius = (ring.inner_radius + ring.outer_radius) / 2
        angles = np.linspace(0.0, 2 * np.pi, RING_POINTS + 1)
        marker.points = [_point(ring.center + radius * (np.cos(a) * e1 + np.sin(a) * e2)) for a in angles]
        marker.scale.x = ring.outer_radius - ring.inner_radius
        markers.append(marker)
        identity += 1
    targets = {b.name for b in scene.branches if b.target}
    lumens, holes = _scene_geometry(scene)
    for name, kind, pieces in lumens:
        if kind == 'graft':
            colour = GRAFT
        else:
            colour = (REACHED if name in reached else TARGET) if name in targets else CONTEXT
        for position, orientation, scale in pieces:
            marker = _marker('scene', identity, Marker.CYLINDER, stamp, colour)
            marker.pose.position, marker.pose.orientation, marker.scale = position, orientation, scale
            marker.text = name
            markers.append(marker)
            identity += 1
    for graft, target, points in holes:
        marker = _marker('scene', identity, Marker.LINE_STRIP, stamp, FENESTRATION)
        marker.text = f'{graft}: {target}'
        marker.points = points
        marker.scale.x = FENESTRATION_WIDTH
        markers.append(marker)
        identity += 1
    return markers


def catheter_markers(points, points_per_segment, tip_pose, stamp):
    """The backbone (``points`` from the model, base to tip) and the tip frame."""
    points = np.asarray(points, dtype=float)
    markers = []
    n_segments = (len(points) - 1) // points_per_segment
    for k in range(n_segments):
        marker = _marker('backbone', k, Marker.LINE_STRIP, stamp, SEGMENT_COLOURS[k % len(SEGMENT_COLOURS)])
        marker.scale.x = BACKBONE_WIDTH
        marker.points = [_point(p) for p in points[k * points_per_segment:(k + 1) * points_per_segment + 1]]
        markers.append(marker)
    origin = tip_pose[:3, 3]
    for axis, colour in enumerate([(1, 0, 0), (0, 1, 0), (0, 0, 1)]):
        marker = _marker('tip', axis, Marker.ARROW, stamp, colour)
        marker.points = [_point(origin), _point(origin + TIP_AXIS_LENGTH * tip_pose[:3, axis])]
        marker.scale = Vector3(x=0.0008, y=0.0016, z=0.002)  # shaft and head diameters, head length
        markers.append(marker)
    return markers
