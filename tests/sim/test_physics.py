"""The physical catheter (catheter_sim.physics), without ROS: validation against the kinematics,
the paper's bench, no escape through the aorta's walls, determinism, failures recovered, never
frozen under direct rack and stage commands at any speed, and the racks' pull bounded by the servo.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings, strategies as st

from catheter_navigation.lumen import wall_depths
from catheter_navigation.vessel_map import load_scene, scene_from_dict
from catheter_sim.physics import validation
from catheter_sim.physics.properties import physics_path, properties_from_dict
from catheter_sim.physics.simulation import PhysicalCatheter

FREE_SPACE_CONFIGURATIONS = 20
TIP_TOLERANCE = 0.002                 # m, inextensible tendons against constant curvature
HEADING_TOLERANCE = math.radians(3.0)
WALL_DEPTH_LIMIT = 0.001              # m: the task rule, "no point more than 1 mm into a wall"


@pytest.fixture(scope='module')
def free_space(robot, properties):
    return PhysicalCatheter(robot, properties)


@pytest.fixture(scope='module')
def aorta(robot, properties):
    scene = load_scene('cranial_phantom')
    return PhysicalCatheter(robot, properties, scene)


def test_free_space_tip_follows_the_constant_curvature_model_with_inextensible_tendons(free_space):
    errors = np.array([validation.tip_errors(free_space, q) for q in
                       validation.random_configurations(free_space.kinematics, FREE_SPACE_CONFIGURATIONS)])
    print(f'\ninextensible tendons, {len(errors)} configurations: tip error max {1000 * errors[:, 0].max():.2f} '
          f'mean {1000 * errors[:, 0].mean():.2f} mm; heading max {math.degrees(errors[:, 1].max()):.2f} '
          f'mean {math.degrees(errors[:, 1].mean()):.2f} deg')
    assert errors[:, 0].max() <= TIP_TOLERANCE
    assert errors[:, 1].max() <= HEADING_TOLERANCE


def test_physical_tendons_fall_short_of_the_model_reported(robot, properties):
    """The physical tendon stiffness: reported, not asserted (the kinematics' gains calibrate it)."""
    physical = PhysicalCatheter(robot, properties, tendons='physical')
    errors = np.array([validation.tip_errors(physical, q) for q in
                       validation.random_configurations(physical.kinematics, FREE_SPACE_CONFIGURATIONS)])
    print(f'\nphysical tendons ({properties.tendon_stiffness:g} N/m): tip error max {1000 * errors[:, 0].max():.1f} '
          f'mean {1000 * errors[:, 0].mean():.1f} mm; heading max {math.degrees(errors[:, 1].max()):.1f} deg')
    for name, q in validation.benchtop_configurations(physical.kinematics).items():
        print(f'  {name}: {math.degrees(validation.tip_angle(physical, q)):.1f} deg')
    assert np.all(np.isfinite(errors))


def test_benchtop_bends_at_the_bend_limits(free_space):
    """The paper's bench: segment 2 alone 35 deg, both in one plane 72 deg; the model's limits give 36 and 74."""
    angles = {name: math.degrees(validation.tip_angle(free_space, q))
              for name, q in validation.benchtop_configurations(free_space.kinematics).items()}
    print(f'\nbenchtop, inextensible tendons: {angles}')
    assert angles['segment 2 alone'] == pytest.approx(36.0, abs=1.5)
    assert angles['both in one plane'] == pytest.approx(74.0, abs=2.0)


def test_same_inputs_give_the_same_outputs(free_space):
    q = validation.random_configurations(free_space.kinematics, 5, seed=3)[-1]
    first = validation.settle(free_space, q)
    second = validation.settle(free_space, q)
    assert np.array_equal(first.backbone_points, second.backbone_points)
    assert np.array_equal(first.rack_forces, second.rack_forces)


def test_a_step_that_goes_wrong_is_recovered_and_never_shows_a_nan(free_space):
    validation.settle(free_space, np.array([0.2, 0.0, 0.0, 0.3]))
    good = free_space.engine.backbone_points().copy()
    free_space.engine.data.qvel[3] = math.nan
    sample = free_space.step(np.zeros(4), 0.0, 0.01)
    assert not sample.healthy and 'not finite' in sample.recovery and not sample.fault
    assert free_space.engine.recoveries == 1
    assert np.all(np.isfinite(sample.backbone_points)) and np.all(np.isfinite(sample.tip_pose))
    assert np.allclose(sample.backbone_points, good, atol=1e-6)
    assert free_space.step(np.zeros(4), 0.0, 0.01).healthy   # and it goes on from there


def test_bad_inputs_are_not_applied(free_space):
    free_space.engine.reset()
    before = free_space.engine.data.ctrl.copy()
    sample = free_space.step([math.nan, 0.0, 0.0, 0.0], math.inf, 0.01)
    assert np.array_equal(free_space.engine.data.ctrl, before)
    assert np.all(np.isfinite(sample.backbone_points))


@pytest.mark.parametrize('section, key, value, named', [
    ('catheter', 'youngs_modulus', -1.0, 'catheter.youngs_modulus'),
    ('catheter', 'stiffness_reduction', [0.5], 'catheter.stiffness_reduction'),
    ('tendons', 'stiffness', 'stiff', 'tendons.stiffness'),
    ('simulation', 'solref', [0.001, 1.0], 'simulation.solref'),
    ('catheter', 'inner_diameter', 0.003, 'catheter.inner_diameter'),
])
def test_a_bad_property_names_its_field(section, key, value, named):
    import yaml
    data = yaml.safe_load(physics_path().read_text())
    data[section][key] = value
    with pytest.raises(ValueError, match=named.replace('.', r'\.')):
        properties_from_dict(data, 2)


# Random teleop in the aorta: bend rates and insertion rates held for a while each, the
# racks from kinematics' tendon map of the integrated (limited) configuration, as
# kinematics_node makes them.
teleop_phases = st.lists(
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
              st.floats(-1.0, 1.0), st.floats(0.1, 1.0)),
    min_size=2, max_size=6)


# No shrinking: a session costs seconds; the failing example is printed as generated.
@pytest.mark.slow
@settings(max_examples=8, deadline=None, derandomize=True, phases=[Phase.generate],
          suppress_health_check=[HealthCheck.too_slow])
@given(phases=teleop_phases, start=st.floats(0.0, 1.0))
def test_random_teleop_never_escapes_the_aorta(aorta, phases, start):
    kinematics = aorta.kinematics
    low, high = aorta.scene.insertion_limits
    travel = np.array([a.travel for a in aorta.robot.actuators])
    q = np.zeros(kinematics.n_dof)
    insertion = low + start * (high - low)
    aorta.engine.reset(insertion)
    dt, bend_rate, insertion_rate = 0.01, 0.5, 0.01
    for *rates, insertion_share, duration in phases:
        for _ in range(int(duration / dt)):
            q = kinematics.within_bend_limits(q + bend_rate * dt * np.asarray(rates[:4]))
            insertion = float(np.clip(insertion + insertion_rate * dt * insertion_share, low, high))
            racks = kinematics.racks_from_configuration(q)
            assert np.all(np.abs(racks) <= travel)
            sample = aorta.step(racks, insertion, dt)
            assert sample.healthy, sample.recovery
            assert np.all(np.isfinite(sample.backbone_points))
            depth = float(np.max(wall_depths(aorta.scene, sample.backbone_points)))
            assert depth <= WALL_DEPTH_LIMIT, f'backbone {1000 * depth:.2f} mm into a wall at insertion {insertion}'


# Direct commands, as a user's own controller, a homing move or a replayed bag sends them to
# sim_node: no kinematics_node, no bend limits, the racks anywhere within their travel.
SURFACE_DEPTH_LIMIT = 0.001   # m: the catheter's surface (centreline plus its radius) beyond a lumen wall
STRAIGHT_TOLERANCE = 0.002    # m: the tip after straightening, from where it is straight
DEFAULT_RACK_SPEED = 0.05     # m/s: sim_node's max_speed default
FASTEST_RACK_SPEED = 0.1      # m/s
STAGE_SPEED = 0.01            # m/s: sim_node's insertion_max_speed default
STEP_TIME = 0.01              # s per call, as sim_node at 100 Hz
PLAIN_WALL_AZIMUTH = math.radians(225.0)   # between the branches: aortic wall and nothing else


@pytest.fixture(scope='module')
def straight_reference(aorta):
    """The tip pose of the catheter driven straight from the start to the stage's lowest position."""
    aorta.engine.reset()
    drive = validation.DirectDrive(aorta, DEFAULT_RACK_SPEED, STAGE_SPEED, aorta.scene.insertion_limits)
    return drive.straighten(aorta.scene.insertion_limits[0])


def assert_never_frozen(aorta, drive, record, straight_reference):
    assert record.finite, 'a NaN got out'
    assert not record.fault, record.fault
    assert record.surface_depth <= SURFACE_DEPTH_LIMIT, f'surface {1000 * record.surface_depth:.2f} mm into a wall'
    tip = drive.straighten(aorta.scene.insertion_limits[0])
    error = float(np.linalg.norm(tip[:3, 3] - straight_reference[:3, 3]))
    assert error <= STRAIGHT_TOLERANCE, f'straightened, the tip stays {1000 * error:.1f} mm from straight'


direct_commands = st.lists(
    st.tuples(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),   # racks, share of the reach
              st.sampled_from([0.02, 0.05, 0.2, 1.0]),                  # reach: share of the travel
              st.floats(0.0, 1.0),                                      # stage, share of its range
              st.floats(0.1, 1.0)),                                     # s held
    min_size=1, max_size=3)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True, phases=[Phase.generate],
          suppress_health_check=[HealthCheck.too_slow])
@given(commands=direct_commands, rack_speed=st.floats(0.001, FASTEST_RACK_SPEED))
def test_random_direct_commands_never_go_deep_never_freeze_never_nan(aorta, straight_reference, commands,
                                                                      rack_speed):
    low, high = aorta.scene.insertion_limits
    travel = np.array([a.travel for a in aorta.robot.actuators])
    aorta.engine.reset()
    drive = validation.DirectDrive(aorta, rack_speed, STAGE_SPEED, (low, high))
    record = None
    for racks, reach, stage_share, duration in commands:
        # the stage within the lower half of its range: the way back down stays a few seconds
        record = drive.run(np.asarray(racks) * reach * travel, low + stage_share * (high - low) / 2, duration,
                           record)
    print(f'\n{rack_speed * 1000:.0f} mm/s: surface {1000 * record.surface_depth:.2f} mm, '
          f'{record.tendon_force:.1f} N, {record.recovered} recovered')
    assert_never_frozen(aorta, drive, record, straight_reference)


@pytest.mark.slow
@pytest.mark.parametrize('rack_speed', [DEFAULT_RACK_SPEED, FASTEST_RACK_SPEED])
@pytest.mark.parametrize('bend', ['proximal', 'both'])
def test_full_bends_pushed_into_plain_wall(aorta, straight_reference, rack_speed, bend):
    """A full bend towards aortic wall between the branches, racks commanded directly."""
    kinematics = aorta.kinematics
    thetas = kinematics.max_bend * (np.array([1.0, 0.0]) if bend == 'proximal' else 1.0)
    racks = kinematics.racks_from_configuration(kinematics.bend_towards(thetas, PLAIN_WALL_AZIMUTH))
    aorta.engine.reset()
    drive = validation.DirectDrive(aorta, rack_speed, STAGE_SPEED, aorta.scene.insertion_limits)
    record = drive.run(racks, 0.0, 2.0)
    current_limit = aorta.properties.current_limit
    print(f'\n{bend} at {rack_speed * 1000:.0f} mm/s: surface {1000 * record.surface_depth:.2f} mm, contact '
          f'{record.contact_force:.2f} N, tendon {record.tendon_force:.1f} N, effort {record.effort:.2f} A, '
          f'{record.recovered} recovered')
    assert record.effort <= current_limit
    assert record.tendon_force <= aorta.properties.max_tension * (1.0 + 1e-9)
    assert_never_frozen(aorta, drive, record, straight_reference)


@pytest.mark.slow
def test_a_wall_that_stops_a_bend_stalls_the_racks_at_the_current_limit(robot, properties):
    """In a lumen barely wider than the catheter no bend fits: the racks pull what the servo can, no more."""
    narrow = scene_from_dict({'name': 'narrow', 'vessels': [
        {'name': 'tube', 'start': [0.0, 0.0, -0.01], 'end': [0.0, 0.0, 0.2], 'radius': 0.0025}]})
    catheter = PhysicalCatheter(robot, properties, narrow)
    kinematics = catheter.kinematics
    racks = kinematics.racks_from_configuration(kinematics.bend_towards(kinematics.max_bend, 0.0))
    drive = validation.DirectDrive(catheter, DEFAULT_RACK_SPEED, STAGE_SPEED, (0.0, 0.1))
    record = drive.run(racks, 0.0, 2.0)
    print(f'\nnarrow tube: tendon {record.tendon_force:.1f} N, effort {record.effort:.3f} A, '
          f'surface {1000 * record.surface_depth:.2f} mm')
    assert record.effort == pytest.approx(properties.current_limit, rel=0.02)
    assert record.tendon_force <= properties.max_tension * (1.0 + 1e-9)
    assert record.surface_depth <= SURFACE_DEPTH_LIMIT and not record.fault
    tip = drive.straighten(0.0)
    assert np.linalg.norm(tip[:3, 3] - kinematics.tip_pose(np.zeros(4))[:3, 3]) <= STRAIGHT_TOLERANCE


@pytest.mark.slow
def test_the_shaft_comes_up_the_access_iliac_and_the_stage_pushes_it_in_and_out(aorta, properties):
    catheter = aorta   # the bundled aorta is entered as in the phantom: up its left iliac artery
    scene = catheter.scene
    iliac = next(b for b in scene.branches if b.name == scene.access)   # straight: its axis from the bifurcation
    low, high = scene.insertion_limits
    shaft_links = len(catheter.model.chain.shaft_arc)
    catheter.engine.reset(low)
    start = catheter.step(np.zeros(4), low, STEP_TIME)
    base = start.backbone_points[shaft_links]
    # the bending section's base 90 mm down the iliac, settled on its wall; the stage further down it
    along = float(np.dot(base - iliac.origin, iliac.direction))
    assert along == pytest.approx(-low, abs=0.002)
    assert np.linalg.norm(base - iliac.origin - along * iliac.direction) < iliac.radius - properties.radius
    assert np.dot(start.backbone_points[0] - iliac.origin, iliac.direction) > -low + 0.1
    drive = validation.DirectDrive(catheter, DEFAULT_RACK_SPEED, STAGE_SPEED, (low, high), start=low)
    record = drive.run(np.zeros(4), high, (high - low) / STAGE_SPEED + 1.0)
    print(f'\nup the iliac: surface {1000 * record.surface_depth:.2f} mm, contact {record.contact_force:.2f} N, '
          f'{record.recovered} recovered')
    assert record.finite and not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    points = drive.sample.backbone_points
    assert len(points) == shaft_links + catheter.n_links + 2      # the shaft, the base, every joint, the tip
    # the shaft bends from the iliac into the aorta: its links lie along both, inside the lumen
    assert np.dot(points[0] - iliac.origin, iliac.direction) > 0.01   # the stage still in the iliac
    assert points[shaft_links][2] > 0.05                             # the bending section in the aorta
    record = drive.run(np.zeros(4), low, (high - low) / STAGE_SPEED + 1.0)
    assert not record.fault and record.surface_depth <= SURFACE_DEPTH_LIMIT
    back = drive.sample.backbone_points[shaft_links]
    along = float(np.dot(back - iliac.origin, iliac.direction))        # pulled back down the iliac, in it
    assert along == pytest.approx(-low, abs=0.005)
    assert np.linalg.norm(back - iliac.origin - along * iliac.direction) < iliac.radius


def test_a_shaft_too_short_for_the_scene_names_the_field(robot, properties):
    import dataclasses
    import yaml
    from catheter_common.config_files import config_file
    data = yaml.safe_load(config_file('catheter_navigation', 'scene_cranial_phantom.yaml').read_text())
    data.update(access='left_iliac', insertion_limits=[-0.05, 0.2])
    with pytest.raises(ValueError, match=r'shaft\.length'):
        PhysicalCatheter(robot, dataclasses.replace(properties, shaft_length=0.1), scene_from_dict(data))


def _pull_and_bend(catheter, rack, displacements, settle=0.6):
    """Per displacement of one rack (the others at 0), settled: (its pull N, the tip's angle rad)."""
    catheter.engine.reset()
    out = []
    for x in displacements:
        racks = np.zeros(catheter.robot.n_actuators)
        racks[rack] = x
        for _ in range(int(settle / 0.01)):
            sample = catheter.step(racks, 0.0, 0.01)
        out.append((sample.rack_forces[rack], math.acos(np.clip(sample.tip_pose[2, 2], -1.0, 1.0))))
    return np.array(out)


@pytest.mark.parametrize('rack', [0, 2])
def test_physical_tendons_bend_further_the_further_the_rack_pulls(robot, properties, rack):
    """No snap-through: far beyond the racks that bend an ideal catheter to its limits (0.5 mm), as a
    stretching tendon needs them, the pull and the bend keep rising with the rack. (The tendons' targets
    were the chain's lengths in the pose the racks imply: at 3.5 mm of segment 2's rack, 270 deg of
    bend, a joint's chord closed up and the bend fell back to straight by 7 mm.)"""
    catheter = PhysicalCatheter(robot, properties, tendons='physical')
    pulls, angles = _pull_and_bend(catheter, rack, np.arange(1, 9) * 1e-3).T
    print(f'\nrack_{rack + 1} 1..8 mm: pull {np.round(pulls, 2).tolist()} N, '
          f'tip {np.round(np.degrees(angles), 1).tolist()} deg')
    assert np.all(np.diff(pulls) > 0.5) and np.all(np.diff(angles) > math.radians(3.0))


def test_physical_bend_is_the_same_with_finer_links_and_closer_sites(robot, properties):
    """Not an artefact of the chain: 5 mm links or sites 0.2 mm from the joints bend alike (within 3 deg
    at a 60 deg tip, segment 2's rack at 4 mm)."""
    import dataclasses
    reference = _pull_and_bend(PhysicalCatheter(robot, properties, tendons='physical'), 2, [0.002, 0.004])
    for catheter in (PhysicalCatheter(robot, properties, tendons='physical', link_length=0.005),
                     PhysicalCatheter(robot, dataclasses.replace(properties, tendon_site_offset=0.0002),
                                      tendons='physical')):
        other = _pull_and_bend(catheter, 2, [0.002, 0.004])
        np.testing.assert_allclose(other[:, 1], reference[:, 1], atol=math.radians(3.0))
        np.testing.assert_allclose(other[:, 0], reference[:, 0], rtol=0.05)


def test_a_calibrated_description_drives_the_same_physical_catheter(robot, properties):
    """The racks move the tendons by the geometry: the kinematics' calibrated transmission (gains,
    carryover, play) describes the physical tendons, it does not change them."""
    import dataclasses
    from catheter_kinematics.robot import RobotDescription
    calibrated = RobotDescription(
        tuple(dataclasses.replace(s, carryover=0.6 if i == 0 else 0.0) for i, s in enumerate(robot.segments)),
        tuple(dataclasses.replace(a, gain=0.17, backlash=0.0002) for a in robot.actuators))
    first = _pull_and_bend(PhysicalCatheter(robot, properties, tendons='physical'), 2, [0.003])
    second = _pull_and_bend(PhysicalCatheter(calibrated, properties, tendons='physical'), 2, [0.003])
    np.testing.assert_array_equal(first, second)
