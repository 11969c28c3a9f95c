"""RViz markers: well formed for every scene and configuration."""

import math

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.scoring.markers import (MARKER_TOLERANCE, catheter_markers, chain, quaternion_z_to,
                                               scene_markers)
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


@pytest.mark.parametrize('name', ['cranial_phantom', 'rings'])
def test_scene_markers_are_well_formed_with_unique_ids(name):
    scene = load_scene(name)
    markers = scene_markers(scene, stamp=Marker().header.stamp, reached={scene.targets[0]})
    assert len(markers) == len(scene.rings) + len(scene.vessels) + len(scene.branches)
    # a straight lumen stays one cylinder, as it was drawn before the centrelines
    assert [m.type for m in markers[len(scene.rings):]] == [Marker.CYLINDER] * (len(scene.vessels) + len(scene.branches))
    assert len({(m.ns, m.id) for m in markers}) == len(markers)
    for marker in markers:
        assert_well_formed(marker)


def _axis(marker):
    """A cylinder marker's axis: its two end points (m)."""
    q = marker.pose.orientation
    u, z = np.array([q.x, q.y, q.z]), np.array([0.0, 0.0, 1.0])
    direction = z + 2.0 * np.cross(u, np.cross(u, z) + q.w * z)
    centre = np.array([marker.pose.position.x, marker.pose.position.y, marker.pose.position.z])
    return centre - direction * marker.scale.z / 2, centre + direction * marker.scale.z / 2


def test_a_curved_scene_s_lumens_are_chains_of_cylinders_at_the_local_radius_the_graft_translucent():
    scene = curved_scene()
    markers = scene_markers(scene, stamp=Marker().header.stamp, reached={'left_renal'})
    holes = scene.grafts[0].fenestrations
    assert len({(m.ns, m.id) for m in markers}) == len(markers)
    lines = {v.name: v.centreline for v in scene.vessels + scene.branches + scene.grafts}
    for marker in markers:
        assert_well_formed(marker)
    for name, line in lines.items():
        pieces = [m for m in markers if m.text == name]
        assert pieces and all(m.type == Marker.CYLINDER for m in pieces), name
        for marker in pieces:   # each piece's axis on the centreline, its radius the local one
            ends = np.array(_axis(marker))
            s, radial = line.project(ends)
            assert radial.max() < MARKER_TOLERANCE + 1e-5, name
            assert marker.scale.x / 2 == pytest.approx(line.radius_at(s).mean(), abs=MARKER_TOLERANCE + 1e-5)
        if name == 'aorta':   # the bowed aorta: a chain, a few dozen pieces, not the file's 301 points
            assert 5 < len(pieces) < 40 and pieces[0].color.a < 0.5
    renal = next(b for b in scene.branches if b.name == 'left_renal')
    s, _ = renal.centreline.project(np.vstack([_axis(m) for m in markers if m.text == 'left_renal']))
    assert s.min() > renal.ostium - 2e-5   # from the ostium out (to the drawing's rounding), not inside the aorta
    assert next(m for m in markers if m.text == 'left_renal').color.g > 0.8   # reached: green
    graft = [m for m in markers if m.text == 'main_body']
    assert all(m.color.a < 0.5 and m.color.r > 0.8 for m in graft)
    for hole in holes:
        ring = next(m for m in markers if m.text == f'main_body: {hole.target}')
        assert ring.type == Marker.LINE_STRIP
        offsets = np.array([[p.x, p.y, p.z] for p in ring.points]) - hole.centre
        assert np.linalg.norm(offsets, axis=1) == pytest.approx(hole.radius)
        assert np.abs(offsets @ hole.normal).max() < 1e-9
    # the same markers again: the geometry is the scene's, computed once
    again = scene_markers(scene, stamp=Marker().header.stamp)
    assert [(m.id, m.pose.position) for m in again] == [(m.id, m.pose.position) for m in markers]


def test_a_chain_runs_point_to_point_at_the_mean_radius():
    pieces = chain([[0, 0, 0, 0.01], [0, 0, 0.05, 0.006], [0.01, 0, 0.09, 0.006]])
    assert len(pieces) == 2
    np.testing.assert_allclose(pieces[0][1], pieces[1][0])
    assert [r for *_, r in pieces] == pytest.approx([0.008, 0.006])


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
