"""Walls along curved and tapering centrelines, a graft with a fenestration, and the access along the curves:
no piece in a lumen, no gap a catheter could pass, a catheter pushed into them held, the chain laid along the
access path (from the groin up a curved iliac, and from above down the aorta)."""

import math

import mujoco
import numpy as np
import pytest

from catheter_navigation.lumen import branch_coordinates, scene_lumens, wall_depths
from catheter_navigation.vessel_map import scene_from_dict
from catheter_sim.physics import validation
from catheter_navigation.access_path import AccessPath
from catheter_sim.physics.simulation import PhysicalCatheter
from catheter_sim.physics.walls import (WallSettings, access_wall_name, check_walls, quaternion_matrix,
                                        wall_pieces, walls_model)

CATHETER_DIAMETER = 0.002   # m, 6 Fr
SURFACE_DEPTH_LIMIT = 0.001  # m: the catheter's surface beyond a lumen wall (as test_physics)
RACK_SPEED = 0.05           # m/s: sim_node's max_speed default
STAGE_SPEED = 0.01          # m/s: sim_node's insertion_max_speed default


def arc_rows(centre_of_turn, start, turn, radius, step=0.006):
    """[x, y, z, r] rows along a circle in the x-z plane from ``start`` (heading +z), turning towards +x."""
    count = max(2, math.ceil(centre_of_turn * turn / step))
    angles = np.linspace(0.0, turn, count + 1)
    return [[start[0] + centre_of_turn * (1.0 - math.cos(a)), start[1], start[2] + centre_of_turn * math.sin(a),
             radius] for a in angles]


# m of straight lumen before a bend: the catheter, straight from catheter_base's origin, lies in it
LEAD = 0.13


def torus_scene():
    """A 10 mm lumen turning 90 deg on a 60 mm radius (a torus segment) after LEAD of straight lumen."""
    rows = [[0.0, 0.0, -0.03, 0.010]] + arc_rows(0.06, (0.0, 0.0, LEAD), math.pi / 2.0, 0.010)
    return scene_from_dict({'name': 'torus', 'vessels': [{'name': 'curved', 'centreline': rows}]})


def tight_scene():
    """A 5 mm lumen (an iliac's) turning 120 deg on a 15 mm radius after LEAD of straight lumen."""
    rows = [[0.0, 0.0, -0.03, 0.005]] + arc_rows(0.015, (0.0, 0.0, LEAD), math.radians(120.0), 0.005, 0.003)
    return scene_from_dict({'name': 'tight', 'vessels': [{'name': 'tight', 'centreline': rows}]})


def sac_radius(z):
    """An aneurysm sac: 10 mm, growing to 27 mm over 25 mm from z = 60 mm, 27 mm for 30 mm, back over 25 mm."""
    grow = np.clip((z - 0.06) / 0.025, 0.0, 1.0) - np.clip((z - 0.115) / 0.025, 0.0, 1.0)
    return 0.010 + 0.017 * (1.0 - np.cos(math.pi * grow)) / 2.0


def sac_scene():
    zs = np.arange(-0.02, 0.2001, 0.005)
    rows = [[0.0, 0.0, float(z), float(sac_radius(z))] for z in zs]
    return scene_from_dict({'name': 'sac', 'vessels': [{'name': 'aorta', 'centreline': rows}]})


def graft_scene():
    """A 12 mm aorta lined by a 10 mm graft from z = 30 mm to 170 mm, fenestrated for a level renal at 100 mm."""
    return scene_from_dict({
        'name': 'graft',
        'vessels': [{'name': 'aorta', 'start': [0, 0, -0.02], 'end': [0, 0, 0.22], 'radius': 0.012}],
        'branches': [{'name': 'renal', 'parent': 'aorta', 'height': 0.12, 'azimuth_deg': 0.0,
                      'distal_angle_deg': 90.0, 'radius': 0.004, 'length': 0.05, 'target': True}],
        'grafts': [{'name': 'main_body', 'centreline': [[0, 0, 0.03, 0.010], [0, 0, 0.17, 0.010]],
                    'fenestrations': [{'target': 'renal', 'diameter': 0.008}]}]})


def from_above_data(curved_iliac=False):
    """An aorta with a renal, an SMA and both iliacs; the groin's left iliac (curved if asked) or from above."""
    if curved_iliac:   # leaving 40 deg off the aorta's axis below, curving down on an 80 mm radius to 5 deg
        rows, point, heading = [[0.0, 0.0, 0.0, 0.005]], np.zeros(3), math.radians(40.0)
        for _ in range(55):
            heading = max(math.radians(5.0), heading - 0.002 / 0.08)
            point = point + 0.002 * np.array([math.sin(heading), 0.0, -math.cos(heading)])
            rows.append([*map(float, point), 0.005])
        left = {'name': 'left_iliac', 'parent': 'aorta', 'target': False, 'centreline': rows}
    else:
        left = {'name': 'left_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 0.0,
                'distal_angle_deg': 40.5, 'radius': 0.005, 'length': 0.10, 'target': False}
    return {
        'name': 'above', 'insertion_limits': [-0.09, 0.12],
        'access': ['left_iliac', {'vessel': 'aorta', 'insertion_limits': [0.0, 0.12]}],
        'vessels': [{'name': 'aorta', 'centreline': [[0, 0, 0, 0.010], [0, 0, 0.10, 0.010], [0.01, 0.0, 0.20, 0.010],
                                                     [0.03, 0.0, 0.28, 0.011]]}],
        'branches': [
            {'name': 'left_renal', 'parent': 'aorta', 'height': 0.10, 'azimuth_deg': 0.0, 'distal_angle_deg': 110.0,
             'radius': 0.003, 'length': 0.06, 'target': True},
            {'name': 'superior_mesenteric', 'parent': 'aorta', 'height': 0.12, 'azimuth_deg': -90.0,
             'distal_angle_deg': 40.0, 'radius': 0.0035, 'length': 0.06, 'target': True},
            left,
            {'name': 'right_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 180.0,
             'distal_angle_deg': 40.5, 'radius': 0.005, 'length': 0.10, 'target': False}]}


SCENES = {'torus': torus_scene, 'tight': tight_scene, 'sac': sac_scene, 'graft': graft_scene,
          'above': lambda: scene_from_dict(from_above_data(), access='aorta')}


@pytest.fixture(scope='module')
def built():
    cache = {}

    def get(name):
        if name not in cache:
            scene = SCENES[name]()
            cache[name] = scene, wall_pieces(scene)
        return cache[name]
    return get


def contained(pieces, points):
    """Whether each point lies inside some piece."""
    centres = np.array([p.pos for p in pieces])
    rotations = np.array([quaternion_matrix(p.quat) for p in pieces])
    halves = np.array([p.size for p in pieces])
    reach = np.linalg.norm(halves, axis=1)
    inside = np.zeros(len(points), bool)
    for i, point in enumerate(points):
        near = np.nonzero(np.linalg.norm(centres - point, axis=1) < reach)[0]
        local = np.einsum('nji,nj->ni', rotations[near], point - centres[near])
        inside[i] = bool(np.any(np.all(np.abs(local) < halves[near], axis=1)))
    return inside


def near_wall_points(scene, count, rng, margin=5e-5):
    """Random points in every lumen, most within 1 mm of its surface, kept where no wall stands (wall depth 0
    with ``margin`` m to spare)."""
    points = []
    for lumen in scene_lumens(scene):
        line = lumen.centreline
        s = rng.uniform(0.0, line.length, count)
        tangent = line.tangent_at(s)
        e1 = np.cross(tangent, rng.normal(size=(count, 3)))
        e1 /= np.linalg.norm(e1, axis=1)[:, None]
        e2 = np.cross(tangent, e1)
        phi = rng.uniform(0.0, 2.0 * math.pi, count)
        depth = np.where(rng.uniform(size=count) < 0.8, rng.uniform(0.0, 0.001, count),
                         rng.uniform(0.0, 1.0, count) * line.radius_at(s))
        rho = np.maximum(line.radius_at(s) - depth, 0.0)
        points.append(line.at(s) + rho[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    points = np.concatenate(points)
    return points[wall_depths(scene, points, clearance=margin) == 0.0]


@pytest.mark.parametrize('name', ['torus', 'tight', 'sac', 'graft', 'above'])
def test_no_piece_stands_where_the_lumens_are_free_and_no_gap_lets_a_catheter_out(built, name):
    scene, pieces = built(name)
    rng = np.random.default_rng(11)
    points = near_wall_points(scene, 1500, rng)
    assert len(points) > 1000 * len(scene_lumens(scene))
    inside = contained(pieces, points)
    assert not np.any(inside), f'{np.count_nonzero(inside)} free points inside a piece, e.g. {points[inside][0]}'
    check_walls(scene, pieces, CATHETER_DIAMETER)


def test_a_hole_on_the_outside_of_the_bend_is_named(built):
    scene, pieces = built('torus')
    # the outer side of the bend (away from its centre at x = 60 mm) about 45 deg round it
    middle = np.array([0.06 * (1.0 - math.cos(math.pi / 4.0)), 0.0, LEAD + 0.06 * math.sin(math.pi / 4.0)])
    outward = middle - np.array([0.06, 0.0, 0.0])
    outward /= np.linalg.norm(outward)
    holed = [p for p in pieces if np.linalg.norm(np.asarray(p.pos) - (middle + 0.012 * outward)) > 0.008]
    assert len(holed) < len(pieces)
    with pytest.raises(ValueError, match=r'^curved: gap of \d+\.\d mm at \d+ mm along it'):
        check_walls(scene, holed, CATHETER_DIAMETER)


def test_rings_follow_the_curve_without_twist_and_tilt_with_the_sac(built):
    scene, pieces = built('torus')
    line = scene.vessels[0].centreline
    rotations = np.array([quaternion_matrix(p.quat) for p in pieces])
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-9)
    # every stave's long axis along the centreline's tangent where it stands (no taper here)
    s, _ = line.project(np.array([p.pos for p in pieces]))
    along = np.abs(np.einsum('ni,ni->n', rotations[:, :, 2], line.tangent_at(np.clip(s, 0.0, line.length))))
    assert np.min(along) > math.cos(math.radians(6.0))
    # a ring's first stave sits at the same side of the bend in every ring (parallel transport: y stays y)
    first = rotations[::WallSettings().staves, :, 0]
    assert np.all(np.abs(first[:, 1]) > 0.999) or np.all(np.abs(first[:, 1]) < 1e-6)
    scene, pieces = built('sac')
    rotations = np.array([quaternion_matrix(p.quat) for p in pieces])
    z = np.array([p.pos[2] for p in pieces])
    growing = (z > 0.065) & (z < 0.08)
    tilt = np.degrees(np.arccos(np.abs(rotations[growing, 2, 2])))   # the staves' long axes off the aorta's
    assert np.min(tilt) > 15.0 and np.max(tilt) < 50.0


def test_a_ray_through_the_fenestration_meets_no_wall_and_beside_it_the_graft(built):
    scene, pieces = built('graft')
    model, data = walls_model(pieces)
    names = [p.wall for p in pieces]
    geom = np.zeros(1, np.int32)
    branch = scene.branches[0]
    hit = mujoco.mj_ray(model, data, branch.origin, branch.direction, None, True, -1, geom)
    assert hit < 0 or hit > branch.ostium + branch.length
    beside = branch.origin + np.array([0.0, 0.0, 0.006])   # 6 mm above the hole's centre: outside its 3.5 mm
    hit = mujoco.mj_ray(model, data, beside, branch.direction, None, True, -1, geom)
    assert names[geom[0]] == 'main_body' and hit == pytest.approx(0.010, abs=0.0005)


@pytest.fixture(scope='module')
def graft_catheter(robot, properties, built):
    return PhysicalCatheter(robot, properties, built('graft')[0])


def test_a_catheter_bent_against_the_graft_is_held_and_through_the_fenestration_it_passes(graft_catheter):
    catheter = graft_catheter
    kinematics = catheter.kinematics
    # the tip bent fully away from the fenestration, pushed against the graft's wall at the servos' speed
    away = kinematics.racks_from_configuration(kinematics.bend_towards(kinematics.max_bend, math.pi))
    catheter.engine.reset(0.0)
    drive = validation.DirectDrive(catheter, RACK_SPEED, STAGE_SPEED, (0.0, 0.06))
    record = drive.run(away, 0.02, 2.5)
    print(f'\nagainst the graft: surface {1000 * record.surface_depth:.2f} mm, contact {record.contact_force:.2f} N')
    assert record.finite and not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    walls = {c.wall for c in drive.sample.contacts}
    assert walls == {'main_body'}
    tip = drive.sample.tip_pose[:3, 3]
    assert math.hypot(tip[0], tip[1]) < 0.010   # still in the graft's lumen
    # bent fully towards the fenestration 30 mm under it, then pushed up 18 mm: the tip goes out through it
    towards = kinematics.racks_from_configuration(kinematics.bend_towards(kinematics.max_bend, 0.0))
    catheter.engine.reset(-0.03)
    drive = validation.DirectDrive(catheter, RACK_SPEED, STAGE_SPEED, (-0.03, 0.06), start=-0.03)
    record = drive.run(towards, -0.03, 2.5)
    record = drive.run(towards, -0.012, 3.0, record)
    print(f'through the fenestration: surface {1000 * record.surface_depth:.2f} mm')
    assert record.finite and not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    renal = catheter.scene.branches[0]
    along, off_axis = branch_coordinates(renal, drive.sample.tip_pose[:3, 3])
    assert along > 0.012 + 0.001 and off_axis < renal.radius   # past the graft's wall, in the renal's lumen


@pytest.mark.slow   # a physical chain on curved walls: 4-6 s
def test_from_above_the_chain_lies_down_the_aorta_and_only_its_upper_part_is_the_access(robot, properties, built):
    scene, pieces = built('above')
    assert scene.access_from_above and access_wall_name(scene) == 'aorta_access'
    assert {p.wall for p in pieces} >= {'aorta', 'aorta_access', 'left_renal'}
    # the access part: above the highest ostium (the SMA's, 120 mm up the aorta from the bifurcation)
    access = AccessPath(scene, properties.shaft_length)
    sma = next(b for b in scene.branches if b.name == 'superior_mesenteric')
    sma_down = float(access.path.project(sma.point(sma.ostium)[None, :])[0][0] - access.zero)
    upper = [access.path.project(np.array([p.pos]))[0][0] - access.zero for p in pieces if p.wall == 'aorta_access']
    assert max(upper) < sma_down - 2 * sma.radius + 0.004
    catheter = PhysicalCatheter(robot, properties, scene)
    low, high = scene.insertion_limits
    assert (low, high) == (0.0, 0.12) and catheter.access.highest_insertion() >= high
    catheter.engine.reset(0.05)
    points = catheter.engine.backbone_points()
    # laid along the path: the stage behind the aorta's proximal end, the base 50 mm down it, the tip further
    position, rotation = access.stage_pose(0.05)
    np.testing.assert_allclose(catheter.engine.data.mocap_pos[0], position, atol=1e-12)
    np.testing.assert_allclose(quaternion_matrix(catheter.engine.data.mocap_quat[0]), rotation, atol=1e-9)
    np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-9)   # down the aorta: catheter_base +z
    assert np.allclose(points[0], [0.0, 0.0, 0.05 - properties.shaft_length], atol=1e-9)
    s, off = access.path.project(points)
    assert np.max(off) < 0.004 and np.all(np.diff(s) > 0.0)
    base = points[len(catheter.model.chain.shaft_arc)]
    assert float(s[len(catheter.model.chain.shaft_arc)] - access.zero) == pytest.approx(0.05, abs=0.003)
    assert np.max(wall_depths(scene, points, clearance=properties.radius)) <= SURFACE_DEPTH_LIMIT
    assert base[2] > 0.04
    drive = validation.DirectDrive(catheter, RACK_SPEED, STAGE_SPEED, (low, high), start=0.05)
    record = drive.run(np.zeros(4), 0.10, 6.0)
    assert record.finite and not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    s, _ = access.path.project(drive.sample.backbone_points[len(catheter.model.chain.shaft_arc)][None, :])
    assert float(s[0] - access.zero) == pytest.approx(0.10, abs=0.005)


@pytest.mark.slow   # a physical chain on curved walls: 4-6 s
def test_from_the_groin_the_path_follows_a_curved_iliac_into_the_aorta(robot, properties):
    scene = scene_from_dict(from_above_data(curved_iliac=True))
    assert scene.access == 'left_iliac' and not scene.access_from_above
    access = AccessPath(scene, properties.shaft_length)
    iliac = next(b for b in scene.branches if b.name == 'left_iliac')
    # the path behind the bend lies on the iliac's centreline, past it on the aorta's, smooth in between
    behind = access.point(np.linspace(-0.09, -0.03, 7))
    _, off = iliac.centreline.project(behind)
    assert np.max(off) < 1e-9
    np.testing.assert_allclose(access.point(np.array([0.05, 0.09])), [[0, 0, 0.05], [0, 0, 0.09]], atol=1e-9)
    tangents = access.tangent_at(np.linspace(-0.04, 0.04, 161))   # through the bend
    assert np.max(np.degrees(np.arccos(np.clip(np.einsum('ij,ij->i', tangents[1:], tangents[:-1]), -1, 1)))) < 2.0
    catheter = PhysicalCatheter(robot, properties, scene)
    catheter.engine.reset(-0.05)
    points = catheter.engine.backbone_points()
    assert np.max(wall_depths(scene, points, clearance=properties.radius)) <= SURFACE_DEPTH_LIMIT
    assert np.max(access.path.project(points)[1]) < 0.008   # settled onto the walls, in the 10 mm aorta
    drive = validation.DirectDrive(catheter, RACK_SPEED, STAGE_SPEED, scene.insertion_limits, start=-0.05)
    record = drive.run(np.zeros(4), 0.03, 9.0)
    print(f'\nup the curved iliac: surface {1000 * record.surface_depth:.2f} mm, contact {record.contact_force:.2f} N')
    assert record.finite and not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    base = drive.sample.backbone_points[len(catheter.model.chain.shaft_arc)]
    assert base[2] == pytest.approx(0.03, abs=0.005)


@pytest.mark.parametrize('name, insertion, azimuth', [('torus', 0.05, 0.0), ('sac', 0.03, 0.5),
                                                      ('tight', 0.03, math.pi)])
def test_a_catheter_pushed_into_a_curved_wall_is_held(robot, properties, built, name, insertion, azimuth):
    scene = built(name)[0]
    catheter = PhysicalCatheter(robot, properties, scene)
    kinematics = catheter.kinematics
    racks = kinematics.racks_from_configuration(kinematics.bend_towards(kinematics.max_bend, azimuth))
    drive = validation.DirectDrive(catheter, RACK_SPEED, STAGE_SPEED, (0.0, 0.06))
    record = drive.run(racks, insertion, 2.0 + insertion / STAGE_SPEED)
    print(f'\n{name}: surface {1000 * record.surface_depth:.2f} mm, contact {record.contact_force:.2f} N, '
          f'{record.recovered} recovered')
    assert record.finite and not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    assert record.contact_force > 0.0


@pytest.mark.parametrize('name', ['graft', 'above'])
def test_the_physics_wall_check_decides_as_wall_depths_does(built, name):
    from catheter_sim.physics.engine import WallCheck
    scene = built(name)[0]
    check = WallCheck(scene, 0.001, SURFACE_DEPTH_LIMIT)
    rng = np.random.default_rng(5)
    escapes = 0
    for _ in range(400):   # random wiggly chains of 25 points over the scene
        start = rng.uniform([-0.01, -0.01, -0.05], [0.01, 0.01, 0.25])   # most in a lumen, some out of it
        points = start + np.cumsum(rng.normal(scale=0.003, size=(25, 3)), axis=0)
        full = float(np.max(wall_depths(scene, points, clearance=0.001)))
        fast = check.depth(points)
        assert (fast > SURFACE_DEPTH_LIMIT) == (full > SURFACE_DEPTH_LIMIT) and fast >= full - 1e-12
        if full <= SURFACE_DEPTH_LIMIT:
            assert fast == pytest.approx(full, abs=1e-12)
        escapes += full > SURFACE_DEPTH_LIMIT
    assert 20 < escapes < 390   # both decisions met
