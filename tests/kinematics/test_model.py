"""Robot description, forward kinematics, Jacobian and tendon map (no ROS)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_kinematics import robot as robot_module
from catheter_kinematics.model import CatheterModel, bend_coefficients, segment_transform


@pytest.fixture(scope='module')
def model():
    return CatheterModel(robot_module.default())


def _rot_z(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def _rot_y(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _integrated_backbone(robot, q, links=4000):
    """Tip pose by chaining many short straight links in (theta, phi) form.

    Independent of the model's closed form: each link advances along its
    local z, then turns by kappa ds about the bending axis, with elementary
    rotations only. Midpoint rule: the link direction is taken half-way
    through its turn.
    """
    R = np.eye(3)
    p = np.zeros(3)
    for k, seg in enumerate(robot.segments):
        R = R @ _rot_z(seg.offset)
        u, v = q[2 * k], q[2 * k + 1]
        theta, phi = math.hypot(u, v), math.atan2(v, u)
        ds = seg.length / links
        half = _rot_z(phi) @ _rot_y(theta / links / 2) @ _rot_z(-phi)
        for _ in range(links):
            R = R @ half
            p = p + R[:, 2] * ds
            R = R @ half
    return R, p


def _random_configurations(model, rng, count):
    limits = np.repeat(model.max_bend, 2)
    return [rng.uniform(-1, 1, model.n_dof) * limits / math.sqrt(2) for _ in range(count)]


def _special_configurations(model):
    n = model.n_dof
    out = [np.zeros(n)]
    for size in (1e-12, 1e-7, 1e-3, 0.0999, 0.1, 0.1001):
        q = np.zeros(n)
        q[0] = size
        q[-1] = -size / 2
        out.append(q)
    return out


# -- robot description ----------------------------------------------------

def test_default_robot_is_the_design():
    robot = robot_module.default()
    assert robot.actuator_names == ('rack_1', 'rack_2', 'rack_3', 'rack_4')
    assert [a.segment for a in robot.actuators] == [0, 0, 1, 1]
    assert math.degrees(robot.segments[1].offset) == pytest.approx(45.0)
    assert [math.degrees(s.max_bend) for s in robot.segments] == pytest.approx([38.0, 36.0])
    assert all(a.travel == 0.030 for a in robot.actuators)


@pytest.mark.parametrize('change, message', [
    ({'segment_lengths': [0.07, -0.05]}, r'segment_lengths\[1\]'),
    ({'segment_lengths': [0.07, float('nan')]}, r'segment_lengths\[1\].*not finite'),
    ({'bend_limits': [0.5, 4.0]}, r'bend_limits\[1\]'),
    ({'bend_limits': [0.5]}, r'bend_limits: 1 values for 2 segments'),
    ({'actuator_names': ['a', 'a', 'b', 'c']}, r'actuator_names: duplicate'),
    ({'actuator_segments': [1, 1, 2, 3]}, r'actuator_segments\[3\]'),
    ({'actuator_segments': [1, 1, 2, 1.5]}, r'actuator_segments\[3\]'),
    ({'actuator_directions': [1, 1, 0, 1]}, r'actuator_directions\[2\]'),
    ({'actuator_angles': [0.0, math.pi, 0.0, 1.0]}, r'actuator_angles: segment_1 needs two'),
    ({'transmission_gains': [1, 1, 1, 0]}, r'transmission_gains\[3\]'),
    ({'backlash': [0, 0, 0.04, 0]}, r'backlash\[2\]'),
    ({'bend_carryover': [1.0, 0.0]}, r'bend_carryover\[0\]'),
    ({'bend_carryover': [0.5, 0.2]}, r'bend_carryover\[1\]: the distal segment'),
    ({'rack_travel': 0.0}, r'rack_travel\[0\]'),
    ({'rack_speed_limit': [0.001, 0.001, 0.001]}, r'rack_speed_limit: 3 values for 4 actuators'),
    ({'pitch_radii': 'wide'}, r'pitch_radii: expected a list of numbers'),
    ({'segment_lenghts': [0.1]}, r'unknown robot field.*segment_lenghts'),
])
def test_bad_description_is_refused_naming_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        robot_module.from_dict(change)


def test_three_segments_from_a_dict():
    robot = robot_module.from_dict({
        'segment_lengths': [0.05, 0.04, 0.03], 'segment_offsets': [0.0, 0.3, 0.6],
        'pitch_radii': 0.0008, 'bend_limits': [0.6, 0.6, 0.6],
        'actuator_names': [f'r{i}' for i in range(6)],
        'actuator_segments': [1, 1, 2, 2, 3, 3],
        'actuator_angles': [0.0, 1.5707963, 0.0, 1.5707963, 0.0, 1.5707963],
        'actuator_directions': [1, -1, 1, -1, 1, 1], 'transmission_gains': 1.0,
        'backlash': 0.0, 'rack_travel': 0.03, 'rack_speed_limit': 0.001})
    assert robot.n_segments == 3 and robot.n_actuators == 6


# -- forward kinematics -------------------------------------------------------

def test_forward_kinematics_matches_an_integrated_backbone(model):
    rng = np.random.default_rng(1)
    for q in _random_configurations(model, rng, 3) + _special_configurations(model)[:3]:
        R_ref, p_ref = _integrated_backbone(model.robot, q, links=1500)
        tip = model.forward_kinematics(q)[-1]  # the last segment's own frame
        np.testing.assert_allclose(tip[:3, 3], p_ref, atol=1e-7)
        np.testing.assert_allclose(tip[:3, :3], R_ref, atol=1e-6)
        np.testing.assert_allclose(model.tip_pose(q)[:3, :3],
                                   R_ref @ _rot_z(-model.offsets.sum()), atol=1e-6)


def test_straight_pose_is_exact(model):
    tip = model.tip_pose(np.zeros(model.n_dof))
    # catheter_tip: the offsets turned back, so straight it is the base frame lifted
    np.testing.assert_allclose(tip[:3, :3], np.eye(3), atol=1e-16)
    assert np.array_equal(tip[:3, 3], [0.0, 0.0, model.lengths.sum()])


def test_segment_transform_is_smooth_across_the_series_switch():
    # theta^2 on both sides of the switch to the closed form (1e-2)
    for s in (1e-2 * (1 - 1e-9), 1e-2 * (1 + 1e-9)):
        theta = math.sqrt(s)
        exact = [math.sin(theta) / theta, (1 - math.cos(theta)) / s,
                 (math.cos(theta) - math.sin(theta) / theta) / (2 * s),
                 (math.sin(theta) / theta - 2 * (1 - math.cos(theta)) / s) / (2 * s)]
        # the closed form itself loses ~1e-11 to cancellation here
        np.testing.assert_allclose(bend_coefficients(s), exact, rtol=1e-10)
    below, above = (bend_coefficients(1e-2 * f) for f in (1 - 1e-12, 1 + 1e-12))
    np.testing.assert_allclose(below, above, rtol=0, atol=1e-12)


@pytest.mark.parametrize('u, v', [(1e-9, 0.0), (0.0, -1e-6), (0.05, 0.05), (0.3, -0.6), (-1.2, 0.4)])
def test_segment_rotation_is_rz_ry_rz(u, v):
    theta, phi = math.hypot(u, v), math.atan2(v, u)
    T = segment_transform(u, v, 0.05)
    np.testing.assert_allclose(T[:3, :3], _rot_z(phi) @ _rot_y(theta) @ _rot_z(-phi), atol=1e-15)


def test_translation_equals_the_papers_equation_3():
    rng = np.random.default_rng(3)
    for _ in range(20):
        kappa, length, phi = rng.uniform(0.5, 30), rng.uniform(0.01, 0.1), rng.uniform(-math.pi, math.pi)
        theta = kappa * length
        alpha = (1 - math.cos(theta)) / kappa
        beta = math.sin(theta) / kappa
        T = segment_transform(theta * math.cos(phi), theta * math.sin(phi), length)
        np.testing.assert_allclose(T[:3, 3], [alpha * math.cos(phi), alpha * math.sin(phi), beta],
                                   rtol=1e-12, atol=1e-15)


def test_both_segments_at_their_limits_in_one_plane_turn_the_tip_74_degrees(model):
    theta_1, theta_2 = model.max_bend
    offset_2 = model.offsets[1]
    # segment 2's frame is turned by +45 deg: bend it at -45 deg in its own frame
    q = np.array([theta_1, 0.0, theta_2 * math.cos(-offset_2), theta_2 * math.sin(-offset_2)])
    tip_axis = model.tip_pose(q)[:3, 2]
    assert math.degrees(math.acos(tip_axis[2])) == pytest.approx(74.0, abs=1e-9)
    assert tip_axis[1] == pytest.approx(0.0, abs=1e-15)


def test_backbone_points_run_from_base_to_tip_with_the_arc_length(model):
    rng = np.random.default_rng(4)
    for q in _random_configurations(model, rng, 3) + [np.zeros(model.n_dof)]:
        points = model.backbone_points(q, points_per_segment=200, insertion=0.01)
        assert points.shape == (2 * 200 + 1, 3)
        np.testing.assert_allclose(points[0], [0, 0, 0.01])
        np.testing.assert_allclose(points[-1], model.tip_pose(q, insertion=0.01)[:3, 3], atol=1e-15)
        chord_length = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
        assert chord_length == pytest.approx(model.lengths.sum(), rel=1e-5)


# -- Jacobian -------------------------------------------------------------------

def test_jacobian_matches_central_differences(model):
    rng = np.random.default_rng(5)
    step = 1e-6
    for q in _random_configurations(model, rng, 10) + _special_configurations(model):
        J = model.tip_jacobian(q)
        numeric = np.column_stack([
            (model.tip_pose(q + step * e)[:3, 3] - model.tip_pose(q - step * e)[:3, 3]) / (2 * step)
            for e in np.eye(model.n_dof)])
        np.testing.assert_allclose(J, numeric, atol=1e-9)


def test_jacobian_at_straight_has_no_axial_row(model):
    J = model.tip_jacobian(np.zeros(model.n_dof))
    assert np.all(J[2] == 0.0)
    # bending segment 1 moves the tip by (l1 / 2 + l2) per rad
    assert J[0, 0] == pytest.approx(model.lengths[0] / 2 + model.lengths[1])


# -- tendon map -----------------------------------------------------------------

def test_tendon_map_round_trip(model):
    rng = np.random.default_rng(6)
    for q in _random_configurations(model, rng, 10):
        racks = model.racks_from_configuration(q)
        np.testing.assert_allclose(model.configuration_from_racks(racks), q, atol=1e-12)
    racks = rng.uniform(-1e-3, 1e-3, model.robot.n_actuators)
    np.testing.assert_allclose(
        model.racks_from_configuration(model.configuration_from_racks(racks)), racks, atol=1e-15)


def _tendon_path_length(segment_length, u, v, radius, angle, points=2000):
    """Length of a tendon at (radius, angle) of the cross section along one bent segment."""
    fractions = np.linspace(0, 1, points)
    offset = radius * np.array([math.cos(angle), math.sin(angle), 0.0])
    path = []
    for f in fractions:
        T = segment_transform(f * u, f * v, f * segment_length)
        path.append(T[:3, 3] + T[:3, :3] @ offset)
    return np.linalg.norm(np.diff(np.array(path), axis=0), axis=1).sum()


def test_distal_racks_compensate_a_proximal_bend(model):
    robot = model.robot
    u1, v1 = 0.4, -0.25
    q = np.array([u1, v1, 0.0, 0.0])
    racks = model.racks_from_configuration(q)
    seg1 = robot.segments[0]
    for i, act in enumerate(robot.actuators):
        # where this actuator's first tendon sits in segment 1's frame
        angle = act.angle + (robot.segments[1].offset if act.segment == 1 else 0.0)
        shortening = seg1.length - _tendon_path_length(seg1.length, u1, v1, seg1.pitch_radius, angle)
        assert racks[i] == pytest.approx(shortening, rel=1e-5), act.name
    # and the distal segment stays straight
    np.testing.assert_allclose(model.configuration_from_racks(racks)[2:], 0.0, atol=1e-12)
    assert np.all(np.abs(racks[2:]) > 1e-5)  # they did move


def test_gain_and_direction_scale_the_racks():
    base = CatheterModel(robot_module.default())
    changed = CatheterModel(robot_module.from_dict(
        {'transmission_gains': [0.5, 1.0, 1.0, 1.0], 'actuator_directions': [1, -1, 1, 1]}))
    q = np.array([0.2, 0.3, -0.1, 0.05])
    ratio = changed.racks_from_configuration(q) / base.racks_from_configuration(q)
    np.testing.assert_allclose(ratio, [2.0, -1.0, 1.0, 1.0])


def test_a_gain_scales_its_own_segment_and_not_the_path_through_the_proximal_one():
    base = CatheterModel(robot_module.default())
    changed = CatheterModel(robot_module.from_dict({'transmission_gains': [1.0, 1.0, 0.25, 0.25]}))
    proximal = np.array([0.2, 0.3, 0.0, 0.0])   # the distal racks follow it: geometry, at 1
    np.testing.assert_allclose(changed.racks_from_configuration(proximal), base.racks_from_configuration(proximal))
    distal = np.array([0.0, 0.0, -0.1, 0.05])
    np.testing.assert_allclose(changed.racks_from_configuration(distal), 4.0 * base.racks_from_configuration(distal))


def test_carryover_bends_the_proximal_segment_with_the_distal_one():
    carried = CatheterModel(robot_module.from_dict({'bend_carryover': [0.6, 0.0]}))
    base = CatheterModel(robot_module.default())
    q = np.array([0.1, -0.2, 0.3, 0.1])
    # the proximal pairs hold what segment 1 does not take on from segment 2 (turned by the offset)
    offset = base.offsets[1]
    c, s = math.cos(offset), math.sin(offset)
    held = q.copy()
    held[:2] -= 0.6 * np.array([[c, -s], [s, c]]) @ q[2:]
    np.testing.assert_allclose(carried.racks_from_configuration(q), base.racks_from_configuration(held), atol=1e-15)
    np.testing.assert_allclose(carried.configuration_from_racks(carried.racks_from_configuration(q)), q, atol=1e-12)


def test_quaternion_from_rotation_round_trips():
    from catheter_kinematics.model import quaternion_from_rotation
    rng = np.random.default_rng(8)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, math.pi)
        x, y, z, w = quaternion_from_rotation(segment_transform(0, 0, 1)[:3, :3])
        assert (x, y, z, w) == (0.0, 0.0, 0.0, 1.0)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        x, y, z, w = quaternion_from_rotation(R)
        np.testing.assert_allclose([x, y, z], math.sin(angle / 2) * axis, atol=1e-12)
        assert w == pytest.approx(math.cos(angle / 2), abs=1e-12)


def test_bend_plane_is_zero_when_straight_and_in_the_half_open_interval():
    from catheter_kinematics.model import CatheterModel
    from catheter_kinematics.robot import default
    model = CatheterModel(default())
    planes = model.bend_planes(np.array([-0.0, 0.0, -0.0, -0.0]))
    assert planes.tolist() == [0.0, 0.0]
    assert model.bend_planes(np.array([-0.1, -0.0, -0.1, 0.0])).tolist() == [np.pi, np.pi]


def test_quaternions_of_many_rotations_at_once_are_those_of_each():
    from catheter_kinematics.model import (quaternion_from_rotation, quaternions_from_rotations,
                                           rotation_from_quaternion)
    rng = np.random.default_rng(0)
    unit = rng.normal(size=(500, 4))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    rotations = np.array([rotation_from_quaternion(*q) for q in unit])
    # and the half turns, where the trace alone would divide by zero
    rotations = np.concatenate([rotations, [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]),
                                            np.diag([-1.0, -1, 1])]])
    expected = np.array([quaternion_from_rotation(R) for R in rotations])
    np.testing.assert_allclose(quaternions_from_rotations(rotations), expected, atol=1e-12)


def test_rotation_from_quaternion_inverts_quaternion_from_rotation_and_a_pose_refuses_no_rotation():
    from catheter_kinematics.model import (pose_from_quaternion, quaternion_from_rotation,
                                           rotation_from_quaternion)
    q = np.array([0.1, -0.3, 0.5, 0.8])
    q /= np.linalg.norm(q)
    np.testing.assert_allclose(quaternion_from_rotation(rotation_from_quaternion(*q)), q, atol=1e-12)
    pose = pose_from_quaternion([0.01, 0.02, 0.03], q * 1.0005)          # rounded: normalised
    np.testing.assert_allclose(pose[:3, :3], rotation_from_quaternion(*q), atol=1e-12)
    assert pose[:3, 3].tolist() == [0.01, 0.02, 0.03]
    with pytest.raises(ValueError, match='no unit quaternion'):
        pose_from_quaternion([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='not finite'):
        pose_from_quaternion([math.nan, 0.0, 0.0], q)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-0.01, 0.01), min_size=4, max_size=4), st.floats(0.0, 5e-4),
       st.lists(st.floats(0.05, 1.0), min_size=4, max_size=4))
def test_the_pretension_band_is_odd_increasing_invertible_and_never_makes_a_rack_go_further(racks, stretch, gains):
    from catheter_kinematics.robot import DEFAULTS, from_dict
    model = CatheterModel(from_dict({**DEFAULTS, 'pretension_stretch': [stretch] * 4, 'transmission_gains': gains}))
    x = np.array(racks)
    loads = model.tendon_loads(x)
    np.testing.assert_allclose(model.racks_from_loads(loads), x, atol=1e-15)
    np.testing.assert_array_equal(model.tendon_loads(-x), -loads)
    assert np.all(np.abs(loads) >= np.abs(x)) and np.all(np.sign(loads) == np.sign(x))
    # increasing and continuous: a small step of the rack is a small step of the load, the same way
    step = 1e-7
    change = model.tendon_loads(x + step) - loads
    assert np.all(change > 0) and np.all(change <= step * 2.0 / (1.0 + np.array(gains)) + 1e-12)
    np.testing.assert_allclose(model.configuration_from_racks(model.racks_from_configuration(
        model.configuration_from_racks(x))), model.configuration_from_racks(x), atol=1e-12)


def test_no_pretension_stretch_or_an_ideal_gain_leaves_the_racks_as_they_are():
    from catheter_kinematics.robot import DEFAULTS, from_dict
    x = np.array([3e-4, -1e-4, 2e-3, 0.0])
    for values in ({}, {'pretension_stretch': [1e-4] * 4}):   # gains 1: inextensible
        model = CatheterModel(from_dict({**DEFAULTS, **values}))
        assert np.array_equal(model.tendon_loads(x), x)
    banded = CatheterModel(from_dict({**DEFAULTS, 'pretension_stretch': [1e-4] * 4, 'transmission_gains': 0.2}))
    # within the band (w = e 1.2 / 0.8 = 0.15 mm) 2 / 1.2 of the rack; beyond, the rack plus e
    np.testing.assert_allclose(banded.tendon_loads(x), [4e-4, -1e-4 / 0.6, 2.1e-3, 0.0])
