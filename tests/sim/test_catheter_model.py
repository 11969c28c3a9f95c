"""The MuJoCo model of the catheter (catheter_sim.physics.catheter_model) as built: its bodies, hinges,
tendons, actuators and walls, by name and count, and where PhysicsModel says they are. No ROS."""

import math

import mujoco
import numpy as np
import pytest

from catheter_navigation.vessel_map import load_scene, scene_from_dict
from catheter_navigation.access_path import AccessPath
from catheter_sim.physics.catheter_model import build_physics_model
from catheter_sim.physics.walls import wall_pieces


@pytest.fixture(scope='module')
def free_space(robot, properties):
    return build_physics_model(robot, properties)


def names(model, kind, ids):
    return [getattr(model, kind)(int(i)).name for i in ids]


def test_free_space_is_the_stage_carrying_a_link_per_joint_with_two_hinges_each(robot, properties, free_space):
    pm, model = free_space, free_space.model
    links = [math.ceil(s.length / properties.link_length - 1e-9) for s in robot.segments]   # 7 + 5
    n = sum(links)
    assert names(model, 'body', range(model.nbody)) == ['world', 'stage'] + [f'link_{b}' for b in range(n + 1)]
    assert names(model, 'body', pm.link_bodies) == [f'link_{b}' for b in range(n + 1)]
    assert list(model.body_parentid[pm.link_bodies]) == [model.body('stage').id] + list(pm.link_bodies[:-1])
    assert model.nmocap == 1 and model.body_mocapid[model.body('stage').id] == pm.stage_mocap == 0
    # the hinges at (m + 1/2) link lengths into each segment, EI / l each
    starts = np.concatenate([[0.0], np.cumsum([s.length for s in robot.segments])])
    expected_arc = np.concatenate([starts[k] + (np.arange(count) + 0.5) * s.length / count
                                   for k, (s, count) in enumerate(zip(robot.segments, links))])
    np.testing.assert_allclose(pm.chain.joint_arc, expected_arc, rtol=0, atol=1e-15)
    assert list(pm.chain.joint_segment) == [k for k, count in enumerate(links) for _ in range(count)]
    np.testing.assert_allclose(pm.chain.joint_share, [1.0 / links[k] for k in pm.chain.joint_segment])
    assert pm.chain.length == pytest.approx(starts[-1]) and len(pm.chain.shaft_arc) == 0
    assert names(model, 'jnt', range(model.njnt)) == [f'bend_{b}_{axis}' for b in range(1, n + 1) for axis in 'xy']
    assert np.all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    np.testing.assert_array_equal(model.jnt_axis, [[1, 0, 0], [0, 1, 0]] * n)
    assert list(model.jnt_bodyid) == [pm.link_bodies[b] for b in range(1, n + 1) for _ in 'xy']
    for j, segment in enumerate(pm.chain.joint_segment):
        k = properties.bending_stiffness(segment, robot.segments[segment].pitch_radius) / (
            robot.segments[segment].length / links[segment])
        np.testing.assert_allclose(model.jnt_stiffness[2 * j:2 * j + 2], k, rtol=1e-12)
    # a capsule per link touching walls only; the rigid shaft on the stage touches nothing
    assert names(model, 'geom', range(model.ngeom)) == ['shaft'] + [f'link_{b}' for b in range(n + 1)]
    assert list(model.geom_bodyid[pm.link_geoms]) == list(pm.link_bodies)
    assert list(model.geom_contype) == [0] + [1] * (n + 1) and not np.any(model.geom_conaffinity)
    assert pm.wall_names == {} and pm.shape_model.ngeom == model.ngeom


@pytest.mark.parametrize('tendons', ['inextensible', 'physical'])
def test_a_tendon_pair_per_rack_through_sites_either_side_of_each_joint_to_its_segments_tip(
        robot, properties, tendons):
    pm = build_physics_model(robot, properties, tendons=tendons)
    model = pm.model
    route_names = [f'{a.name}_{side}' for a in robot.actuators for side in 'ab']
    assert [r.name for r in pm.routes] == route_names
    assert names(model, 'tendon', range(model.ntendon)) == route_names
    assert names(model, 'actuator', range(model.nu)) == route_names
    assert list(model.actuator_trnid[:, 0]) == list(range(model.ntendon))
    assert np.all(model.actuator_trntype == mujoco.mjtTrn.mjTRN_TENDON)
    for i, route in enumerate(pm.routes):
        crossed = int(np.count_nonzero(pm.chain.joint_arc < route.end))
        assert model.tendon_num[i] == 2 + 2 * crossed   # 16 for the proximal segment's, 26 for the distal's
        wraps = range(model.tendon_adr[i], model.tendon_adr[i] + model.tendon_num[i])
        assert np.all(model.wrap_type[wraps] == mujoco.mjtWrap.mjWRAP_SITE)
        sites = model.wrap_objid[wraps]
        assert names(model, 'body', model.site_bodyid[sites[[0, -1]]]) == [
            'link_0', f'link_{crossed}']
        radius = robot.segments[robot.actuators[route.actuator].segment].pitch_radius
        np.testing.assert_allclose(np.hypot(*model.site_pos[sites[-1], :2].T), radius, rtol=1e-12)
    kp = properties.tendon_stiffness if tendons == 'physical' else properties.inextensible_stiffness
    assert pm.tendon_stiffness == kp
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], kp)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1:3], [[-kp, -kp * properties.joint_damping_time]] * 8)
    np.testing.assert_allclose(model.actuator_forcerange, [[-properties.max_tension, 0.0]] * 8)


def test_with_an_access_path_the_stage_pushes_a_shaft_of_hinged_links(robot, properties, free_space):
    access = AccessPath(load_scene('cranial_phantom'), properties.shaft_length)
    pm = build_physics_model(robot, properties, access=access)
    model = pm.model
    count = math.ceil(properties.shaft_length / properties.shaft_link_length - 1e-9)   # 5
    np.testing.assert_allclose(pm.chain.shaft_arc, properties.shaft_length / count * np.arange(1, count + 1))
    bending = names(free_space.model, 'body', free_space.link_bodies)
    assert names(model, 'body', pm.link_bodies) == [f'shaft_{i}' for i in range(count)] + bending
    assert names(model, 'jnt', range(2 * count)) == [
        f'{hinge}_{axis}' for hinge in [f'shaft_{i}' for i in range(1, count)] + ['shaft_end'] for axis in 'xy']
    assert model.njnt == 2 * count + free_space.model.njnt
    k = properties.body_bending_stiffness(robot.segments[0].pitch_radius) * count / properties.shaft_length
    np.testing.assert_allclose(model.jnt_stiffness[:2 * count], k, rtol=1e-12)
    assert 'shaft' not in names(model, 'geom', range(model.ngeom))   # no rigid shaft: the links are it
    assert np.all(model.geom_contype == 1) and pm.stage_mocap == 0


def test_the_walls_are_geoms_of_the_world_that_touch_the_links_only_and_are_named_by_their_wall(
        robot, properties, free_space):
    tube = scene_from_dict({'name': 'tube', 'vessels': [{'name': 'tube', 'start': [0, 0, 0],
                                                         'end': [0, 0, 0.02], 'radius': 0.01}]})
    pieces = wall_pieces(tube)
    pm = build_physics_model(robot, properties, pieces)
    model, shape = pm.model, pm.shape_model
    walls = sorted(pm.wall_names)
    assert walls == list(range(len(pieces))) and set(pm.wall_names.values()) == {'tube'}
    assert np.all(model.geom_bodyid[walls] == 0)
    assert np.all(model.geom_contype[walls] == 0) and np.all(model.geom_conaffinity[walls] == 1)
    assert np.all(model.geom_contype[pm.link_geoms] == 1) and np.all(model.geom_conaffinity[pm.link_geoms] == 0)
    np.testing.assert_allclose(model.geom_pos[walls], [piece.pos for piece in pieces], rtol=0, atol=1e-15)
    # the wall-less model poses the same bodies
    assert shape.ngeom == model.ngeom - len(pieces) == free_space.model.ngeom
    assert names(shape, 'body', range(shape.nbody)) == names(model, 'body', range(model.nbody))


def test_an_unknown_tendon_kind_names_the_argument(robot, properties):
    with pytest.raises(ValueError, match='tendons'):
        build_physics_model(robot, properties, tendons='elastic')
