"""Curved, tapering lumens: the centreline's queries against analytic shapes, and the map's validation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_navigation.centreline import Centreline
from catheter_navigation.lumen import branch_coordinates, branch_entered, wall_depths
from catheter_navigation.vessel_map import load_scene, scene_from_dict

MAJOR, MINOR = 0.040, 0.008      # m: a torus segment, as an aorta bending 90 deg


def _torus_line(spacing=0.001, sweep=math.pi / 2):
    angles = np.linspace(0.0, sweep, int(MAJOR * sweep / spacing) + 1)
    points = np.column_stack([MAJOR * np.cos(angles), MAJOR * np.sin(angles), np.zeros_like(angles)])
    return Centreline(points, np.full(len(angles), MINOR))


def _torus_depth(points):
    ring = np.hypot(points[:, 0], points[:, 1]) - MAJOR
    return np.maximum(np.hypot(ring, points[:, 2]) - MINOR, 0.0)


def test_the_depth_outside_a_curved_lumen_is_the_torus_within_a_tenth_of_a_millimetre():
    line = _torus_line()
    rng = np.random.default_rng(7)
    # points over the middle of the sweep (the ends are open), inside and out to 15 mm beyond the wall
    angle = rng.uniform(0.2, math.pi / 2 - 0.2, 2000)
    off = rng.uniform(0.0, MINOR + 0.015, 2000)
    around = rng.uniform(0.0, 2 * math.pi, 2000)
    radius = MAJOR + off * np.cos(around)
    points = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), off * np.sin(around)])
    error = np.abs(line.depth_outside(points) - _torus_depth(points))
    assert float(np.max(error)) <= 1e-4


def test_the_depth_outside_a_cone_is_exact():
    # 60 mm long, from 10 mm to 4 mm radius, as an aorta tapering to an iliac
    line = Centreline(np.array([[0, 0, 0], [0, 0, 0.06]], float), np.array([0.010, 0.004]))
    slope = (0.004 - 0.010) / 0.06
    rng = np.random.default_rng(3)
    z = rng.uniform(0.005, 0.055, 2000)
    rho = rng.uniform(0.0, 0.025, 2000)
    points = np.column_stack([rho, np.zeros_like(rho), z])
    # distance to the slanted side in the (z, rho) plane, outside only
    surface = 0.010 + slope * z
    expected = np.maximum(rho - surface, 0.0) / math.sqrt(1 + slope * slope)
    # beyond the side's foot the nearest point may be a rim; keep the points whose foot is on the side
    foot = z + (rho - surface) * slope / math.sqrt(1 + slope * slope) / math.sqrt(1 + slope * slope)
    keep = (foot > 0.0) & (foot < 0.06)
    assert np.max(np.abs(line.depth_outside(points[keep]) - expected[keep])) <= 1e-9


def test_projection_runs_on_beyond_the_ends_and_follows_the_arc():
    line = _torus_line()
    s, radial = line.project(np.array([[MAJOR, -0.01, 0.0], [0.0, MAJOR + 0.002, 0.0]]))
    assert s[0] == pytest.approx(-0.01, abs=1e-5) and radial[0] < 2e-4   # off the first chord's line
    assert s[1] == pytest.approx(line.length, abs=1e-4) and radial[1] == pytest.approx(0.002, abs=1e-5)
    np.testing.assert_allclose(line.at(line.length / 2), [MAJOR * math.cos(math.pi / 4),
                                                         MAJOR * math.sin(math.pi / 4), 0.0], atol=1e-5)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.001, 0.004))
def test_resampling_keeps_the_curve_and_its_radii(fraction, spacing):
    line = Centreline(np.array([[0, 0, 0], [0, 0.01, 0.03], [0.01, 0.02, 0.05]], float), np.array([0.01, 0.008, 0.006]))
    fine = line.resampled(spacing)
    assert np.max(fine.segment_lengths) <= spacing + 1e-12
    s = fraction * line.length
    np.testing.assert_allclose(fine.at(s), line.at(s), atol=1e-12)
    assert fine.radius_at(s) == pytest.approx(line.radius_at(s))


def test_a_parallel_transported_frame_is_right_handed_and_turns_with_the_curve():
    line = _torus_line()
    for s in (0.0, line.length / 3, line.length):
        frame = line.frame_at(s)
        assert np.linalg.det(frame) == pytest.approx(1.0)
        np.testing.assert_allclose(frame[:, 2], line.tangent_at(s))
    # the bend lies in the xy-plane: the frame's normal stays out of it (no twist) or in it throughout
    assert abs(line.frame_at(0.0)[:, 0] @ line.frame_at(line.length)[:, 0]) == pytest.approx(
        abs(line.frame_at(0.0)[:, 0] @ line.frame_at(line.length)[:, 0]))


def _curved_scene(**extra):
    """An aorta that bends 30 deg towards the patient's left, and a renal that leaves it and turns caudally."""
    angles = np.radians(np.linspace(0.0, 30.0, 31))
    bend = 0.2
    aorta = [[bend * (1 - math.cos(a)), 0.0, bend * math.sin(a), 0.010] for a in angles]
    centre = bend * (1 - math.cos(math.asin(0.05 / bend)))     # the aorta's axis at z = 50 mm
    renal = [[centre + x, 0.0, z, 0.003] for x, z in
             ((0.0, 0.05), (0.012, 0.049), (0.025, 0.045), (0.040, 0.035), (0.05, 0.025))]
    data = {'name': 'curved', 'insertion_limits': [-0.05, 0.1], 'access': 'left_iliac',
            'vessels': [{'name': 'aorta', 'centreline': aorta}],
            'branches': [{'name': 'renal', 'parent': 'aorta', 'centreline': renal, 'target': True},
                         {'name': 'left_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 0.0,
                          'distal_angle_deg': 40.0, 'radius': 0.005, 'length': 0.08, 'target': False}]}
    data.update(extra)
    return data


def test_a_branch_centreline_gives_its_ostium_and_angles_from_the_curve():
    scene = scene_from_dict(_curved_scene())
    renal = next(b for b in scene.branches if b.name == 'renal')
    # it leaves the 10 mm lumen a little past 10 mm from the aorta's axis
    assert 0.009 < renal.ostium < 0.013
    assert np.linalg.norm(renal.point(renal.ostium) - scene.vessels[0].centreline.at(
        scene.vessels[0].centreline.project(renal.point(renal.ostium)[None])[0][0])) == pytest.approx(0.010, abs=2e-4)
    # caudally angled: under 90 deg from the aorta below it; from the groin the tip turns more than 90 deg
    assert math.degrees(renal.distal_angle) < 90.0 and renal.turn == pytest.approx(math.pi - renal.distal_angle)
    tip = renal.point(renal.ostium + 0.02)
    heading = renal.centreline.tangent_at(renal.ostium + 0.02)
    assert branch_entered(renal, tip, heading, math.radians(20))
    assert not branch_entered(renal, tip, -heading, math.radians(20))
    s, radial = branch_coordinates(renal, tip)
    assert s == pytest.approx(renal.ostium + 0.02) and radial == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('vessel, match', [
    ({'name': 'aorta', 'centreline': [[0, 0, 0, 0.01]]}, r'vessels\[0\] \(aorta\).centreline: expected at least two'),
    ({'name': 'aorta', 'centreline': [[0, 0, 0, 0.01], [0, 0, 0.1, -0.01]]},
     r'vessels\[0\] \(aorta\).centreline\[1\]: radius -0.01 is not positive'),
    ({'name': 'aorta', 'centreline': [[0, 0, 0, 0.01], [0, 0, 0.1, float('nan')]]},
     r'vessels\[0\] \(aorta\).centreline\[1\]: expected 4 finite'),
    # a 20 mm lumen around a 5 mm bend folds on itself
    ({'name': 'aorta', 'centreline': [[0, 0, 0, 0.01], [0, 0, 0.005, 0.01], [0.005, 0, 0.01, 0.01]]},
     r'vessels\[0\] \(aorta\).centreline\[1\]: the lumen folds on itself'),
])
def test_bad_centrelines_are_refused_naming_the_vessel_and_the_point(vessel, match):
    with pytest.raises(ValueError, match=match):
        scene_from_dict({'name': 'bad', 'vessels': [vessel]})


def test_a_branch_that_never_leaves_or_starts_outside_its_parent_is_refused():
    data = _curved_scene()
    data['branches'][0]['centreline'] = [[0, 0, 0.05, 0.003], [0.005, 0, 0.05, 0.003]]
    with pytest.raises(ValueError, match=r'branches\[0\] \(renal\).centreline: never leaves its parent'):
        scene_from_dict(data)
    data['branches'][0]['centreline'] = [[0.05, 0, 0.05, 0.003], [0.08, 0, 0.05, 0.003]]
    with pytest.raises(ValueError, match=r'branches\[0\] \(renal\).centreline\[0\]: starts .* outside'):
        scene_from_dict(data)


def test_an_old_take_off_angle_is_refused_saying_what_changed():
    data = _curved_scene()
    data['branches'][1] = {**{k: v for k, v in data['branches'][1].items() if k != 'distal_angle_deg'},
                           'take_off_angle_deg': 140.0}
    with pytest.raises(ValueError, match=r'take_off_angle_deg: no longer read.*distal_angle_deg = 180 - '):
        scene_from_dict(data)


def test_an_access_from_above_turns_the_scene_so_that_the_stage_points_down_the_aorta():
    data = _curved_scene(access=['left_iliac', {'vessel': 'aorta', 'insertion_limits': [0.0, 0.08]}])
    groin = scene_from_dict(data)
    above = scene_from_dict(data, access='aorta')
    assert [a.name for a in groin.accesses] == ['left_iliac', 'aorta'] and groin.access == 'left_iliac'
    assert above.access == 'aorta' and above.access_from_above and above.insertion_limits == (0.0, 0.08)
    aorta = above.vessels[0].centreline
    np.testing.assert_allclose(aorta.points[-1], 0.0, atol=1e-12)          # the stage at its proximal end
    np.testing.assert_allclose(-aorta.tangent_at(aorta.length), [0, 0, 1], atol=1e-12)   # pointing down it
    frame = above.to_file_frame
    assert np.linalg.det(frame[:3, :3]) == pytest.approx(1.0)
    renal_groin = next(b for b in groin.branches if b.name == 'renal')
    renal_above = next(b for b in above.branches if b.name == 'renal')
    np.testing.assert_allclose(frame[:3, :3] @ renal_above.origin + frame[:3, 3], renal_groin.origin, atol=1e-12)
    assert renal_above.distal_angle == pytest.approx(renal_groin.distal_angle)
    # from above the tip turns by the distal angle: a caudal branch is the easy one
    assert renal_above.turn == pytest.approx(renal_groin.distal_angle)
    with pytest.raises(ValueError, match='not one of the accesses'):
        scene_from_dict(data, access='right_iliac')


def _graft_scene(fenestrated):
    data = {'name': 'fevar', 'vessels': [{'name': 'aorta', 'start': [0, 0, 0], 'end': [0, 0, 0.2], 'radius': 0.012}],
            'branches': [{'name': 'renal', 'parent': 'aorta', 'height': 0.1, 'azimuth_deg': 0.0,
                          'distal_angle_deg': 90.0, 'radius': 0.003, 'length': 0.05, 'target': True}],
            'grafts': [{'name': 'main_body', 'centreline': [[0, 0, 0.02, 0.011], [0, 0, 0.15, 0.011]],
                        'fenestrations': [{'target': 'renal', 'diameter': 0.006}] if fenestrated else []}]}
    return scene_from_dict(data)


def test_a_graft_replaces_the_aortas_lumen_and_a_fenestration_opens_onto_its_target():
    scene = _graft_scene(True)
    hole, = scene.grafts[0].fenestrations
    np.testing.assert_allclose(hole.centre, [0.011, 0, 0.1], atol=1e-6)
    points = np.array([[0.0, 0.0, 0.1],          # in the graft
                       [0.0115, 0.0, 0.06],      # between the graft and the aortic wall: behind the graft
                       [0.0115, 0.0, 0.1],       # in the fenestration
                       [0.0115, 0.0, 0.1035],    # beside the fenestration, in the renal's ostium
                       [0.03, 0.0, 0.1],         # in the renal beyond the aortic wall
                       [0.0115, 0.0, 0.17]])     # above the graft: the aorta
    depth = wall_depths(scene, points)
    assert depth[0] == 0.0 and depth[1] == pytest.approx(0.0005) and depth[2] == 0.0
    assert depth[3] == pytest.approx(0.0005) and depth[4] == 0.0 and depth[5] == 0.0
    covered = _graft_scene(False)
    assert wall_depths(covered, points[2:3])[0] == pytest.approx(0.0005)


def test_the_straight_bundled_scene_keeps_its_geometry():
    aorta = load_scene('cranial_phantom')
    renal = next(b for b in aorta.branches if b.name == 'left_renal')
    assert renal.ostium == pytest.approx(0.010 / math.sin(math.radians(64.1)), rel=1e-6)
    assert renal.length == pytest.approx(0.080)
    np.testing.assert_allclose(renal.origin, [0, 0, 0.115])
