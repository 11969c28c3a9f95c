"""RViz markers: well formed for every scene and configuration."""

import math

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.scoring.markers import (TUBE_SIDES, catheter_markers, quaternion_z_to, scene_markers,
                                               tube_triangles)
from tests.console.curved_scene import curved_scene


def assert_well_formed(marker):
    assert marker.header.frame_id == 'catheter_base'
    q = marker.pose.orientation
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-9)
    assert 0.0 < marker.color.a <= 1.0
    values = [marker.pose.position.x, marker.pose.position.y, marker.pose.position.z,
              marker.scale.x, marker.scale.y, marker.scale.z] + [c for p in marker.points for c in (p.x, p.y, p.z)]
    assert all(math.isfinite(v) for v in values)
    if marker.type in (Marker.LINE_STRIP, Marker.ARROW):
        assert marker.scale.x > 0 and len(marker.points) >= 2
    if marker.type == Marker.CYLINDER:
        assert min(marker.scale.x, marker.scale.y, marker.scale.z) > 0
    if marker.type == Marker.TRIANGLE_LIST:
        assert marker.scale.x == marker.scale.y == marker.scale.z == 1.0
        assert len(marker.points) > 0 and len(marker.points) % 3 == 0


@pytest.mark.parametrize('name', ['aorta', 'rings'])
def test_scene_markers_are_well_formed_with_unique_ids(name):
    scene = load_scene(name)
    markers = scene_markers(scene, stamp=Marker().header.stamp, reached={scene.targets[0]})
    assert len(markers) == len(scene.rings) + len(scene.vessels) + len(scene.branches)
    tubes = [m for m in markers if m.type == Marker.TRIANGLE_LIST]
    assert len(tubes) == len(scene.vessels) + len(scene.branches)
    assert all(len(m.points) == 6 * TUBE_SIDES for m in tubes)   # a straight lumen: one ring at each end
    assert len({(m.ns, m.id) for m in markers}) == len(markers)
    for marker in markers:
        assert_well_formed(marker)


def _xyz(points):
    return np.array([[p.x, p.y, p.z] for p in points])


def test_a_curved_scene_s_lumens_are_tubes_at_the_local_radius_the_graft_translucent_its_holes_rings():
    scene = curved_scene()
    markers = scene_markers(scene, stamp=Marker().header.stamp)
    holes = scene.grafts[0].fenestrations
    assert len(markers) == len(scene.vessels) + len(scene.branches) + len(scene.grafts) + len(holes)
    assert len({(m.ns, m.id) for m in markers}) == len(markers)
    by_name = {m.text: m for m in markers}
    lines = {v.name: v.centreline for v in scene.vessels + scene.branches + scene.grafts}
    for name, line in lines.items():
        marker = by_name[name]
        assert_well_formed(marker)
        assert marker.type == Marker.TRIANGLE_LIST
        s, radial = line.project(_xyz(marker.points))
        assert np.abs(radial - line.radius_at(s)).max() < 0.0005, name   # the wall, at the local radius
        assert len(marker.points) < 6 * TUBE_SIDES * 40, name   # a few dozen rings, not the file's 301 points
    branch = next(b for b in scene.branches if b.name == 'left_renal')
    s, _ = branch.centreline.project(_xyz(by_name['left_renal'].points))
    assert s.min() > branch.ostium - 0.0005   # from the ostium out, not inside the aorta
    assert by_name['main_body'].color.a < 0.5 and by_name['main_body'].color.r > 0.8
    for hole in holes:
        ring = by_name[f'main_body: {hole.target}']
        assert_well_formed(ring)
        offsets = _xyz(ring.points) - hole.centre
        assert np.linalg.norm(offsets, axis=1) == pytest.approx(hole.radius)
        assert np.abs(offsets @ hole.normal).max() < 1e-9


def test_a_tube_s_triangles_close_around_its_axis():
    triangles = tube_triangles([[0, 0, 0, 0.01], [0, 0, 0.05, 0.005]], sides=8).reshape(-1, 3, 3)
    assert len(triangles) == 2 * 8
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    assert np.all(np.linalg.norm(normals, axis=1) > 0)   # none degenerate
    radii = np.linalg.norm(triangles[..., :2], axis=2)
    assert np.allclose(radii[triangles[..., 2] == 0], 0.01) and np.allclose(radii[triangles[..., 2] > 0], 0.005)


@pytest.mark.parametrize('q', [np.zeros(4), np.array([0.3, -0.2, 0.0, 0.5]), np.array([1e-12, 0, 0, -1e-12])])
def test_catheter_markers_draw_each_segment_and_the_tip_frame(q):
    model = CatheterModel(default())
    points = model.backbone_points(q, 8, insertion=0.01)
    tip = model.forward_kinematics(q, 0.01)[-1]
    markers = catheter_markers(points, 8, tip, Marker().header.stamp)
    backbone = [m for m in markers if m.ns == 'backbone']
    assert len(backbone) == 2 and all(len(m.points) == 9 for m in backbone)
    assert backbone[0].color != backbone[1].color
    # consecutive segments meet, and the last point is the tip
    assert backbone[0].points[-1] == backbone[1].points[0]
    assert [backbone[1].points[-1].x, backbone[1].points[-1].y, backbone[1].points[-1].z] == pytest.approx(tip[:3, 3])
    assert len([m for m in markers if m.ns == 'tip']) == 3
    for marker in markers:
        assert_well_formed(marker)


@pytest.mark.parametrize('direction', [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.4, 0.5]])
def test_cylinder_orientation_turns_z_onto_the_axis(direction):
    q = quaternion_z_to(direction)
    u = np.array([q.x, q.y, q.z])
    z = np.array([0.0, 0.0, 1.0])
    rotated = z + 2.0 * np.cross(u, np.cross(u, z) + q.w * z)
    np.testing.assert_allclose(rotated, np.asarray(direction) / np.linalg.norm(direction), atol=1e-12)
