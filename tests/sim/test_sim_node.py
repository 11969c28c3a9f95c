"""sim_node as a process: follows rack_command, refuses bad commands, fails fast on bad parameters."""

import math

import numpy as np

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_msgs.msg import ContactState
from catheter_navigation.vessel_map import load_scene
from catheter_sim.physics.properties import physics_path

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
RATE = 50.0
MAX_SPEED = 0.01  # m/s


def rack_command(positions, names=NAMES):
    return JointState(name=list(names), position=[float(p) for p in positions])


@pytest.fixture
def sim(graph, probe):
    process = graph.start('sim_node', params={'rate': RATE, 'max_speed': MAX_SPEED})
    states = probe.collect('joint_states', JointState)
    commands = probe.publisher('rack_command', JointState)
    states.wait_for(timeout=20.0, what='the first joint_states')
    probe.wait_for_subscribers('rack_command')
    return process, states, commands


def test_publishes_all_racks_at_zero_at_the_fixed_rate(sim, probe):
    _, states, _ = sim
    states.clear()
    probe.spin_for(1.0)
    assert len(states.messages) >= 0.5 * RATE  # a loaded machine may drop some; never none
    first = states.messages[0]
    assert list(first.name) == NAMES
    assert list(first.position) == [0.0] * 4
    assert len(first.velocity) == len(first.effort) == 4
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in states.messages]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_racks_follow_the_command_at_the_speed_limit(sim, probe):
    _, states, commands = sim
    commands.publish(rack_command([0.004, -0.002, 0.0, 0.001]))
    reached = states.wait_for(lambda m: abs(m.position[0] - 0.004) < 1e-9, timeout=5.0,
                              what='rack_1 at 4 mm')
    assert list(reached.position) == pytest.approx([0.004, -0.002, 0.0, 0.001], abs=1e-9)
    # Every step between two samples respects the speed limit (stamps from the node clock).
    for a, b in zip(states.messages, states.messages[1:]):
        dt = (b.header.stamp.sec - a.header.stamp.sec) + 1e-9 * (b.header.stamp.nanosec - a.header.stamp.nanosec)
        for pa, pb in zip(a.position, b.position):
            assert abs(pb - pa) <= MAX_SPEED * max(dt, 5.0 / RATE) + 1e-12


@pytest.mark.parametrize('bad, reason', [
    (rack_command([math.nan, 0, 0, 0]), 'not finite'),
    (rack_command([math.inf, 0, 0, 0]), 'not finite'),
    (JointState(name=NAMES, position=[0.001, 0.0, 0.0]), '4 names but 3 positions'),
    (rack_command([0.001, 0, 0, 0], names=['rack_1', 'rack_2', 'rack_3', 'rack_9']), 'unknown names'),
    (rack_command([0.001, 0, 0, 0], names=['rack_1', 'rack_1', 'rack_3', 'rack_4']), 'duplicate names'),
    (rack_command([0.001, 0, 0], names=['rack_1', 'rack_2', 'rack_3']), 'missing names'),
], ids=['nan', 'inf', 'wrong-length', 'unknown-name', 'duplicate-name', 'missing-name'])
def test_bad_command_is_refused_and_the_racks_hold(sim, probe, bad, reason):
    process, states, commands = sim
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    commands.publish(rack_command([0.002, 0, 0, 0]))
    states.wait_for(lambda m: abs(m.position[0] - 0.002) < 1e-9, timeout=5.0)
    commands.publish(bad)
    warning = diagnostics.wait_for(
        lambda m: any(s.level == DiagnosticStatus.WARN and reason in s.message for s in m.status),
        timeout=5.0, what=f'a WARN diagnostic saying {reason!r}')
    assert warning is not None
    states.clear()
    probe.spin_for(0.3)
    assert states.messages and all(abs(m.position[0] - 0.002) < 1e-9 for m in states.messages)
    assert reason in process.output()
    # Still obeys the next good command.
    commands.publish(rack_command([0.0, 0, 0, 0]))
    states.wait_for(lambda m: abs(m.position[0]) < 1e-9, timeout=5.0)


def test_starts_from_initial_positions(graph, probe):
    graph.start('sim_node', params={'initial_positions': [0.001, -0.001, 0.002, 0.0]})
    states = probe.collect('joint_states', JointState)
    first = states.wait_for(timeout=20.0)
    assert list(first.position) == pytest.approx([0.001, -0.001, 0.002, 0.0])


@pytest.mark.parametrize('params, named', [
    ({'rate': 0.0}, 'rate'),
    ({'max_speed': 'fast'}, 'max_speed'),
    ({'actuator_names': ['rack_1', 'rack_1']}, 'actuator_names'),
    ({'initial_positions': [0.0, 0.0]}, 'initial_positions'),
])
def test_bad_parameter_fails_fast_naming_it(graph, params, named):
    process = graph.start('sim_node', params=params, expect_exit=True)
    assert process.wait(timeout=20.0) != 0
    assert named in process.output()


def test_sigint_stops_it_cleanly(graph, probe):
    process = graph.start('sim_node')
    probe.collect('joint_states', JointState).wait_for(timeout=20.0)
    assert graph.stop(process) == 0


def test_estop_holds_until_enable_and_enable_restarts_from_where_the_racks_are(sim, probe):
    _, states, commands = sim
    commands.publish(rack_command([0.004, 0, 0, 0]))
    states.wait_for(lambda m: m.position[0] > 0.001, timeout=5.0)
    stopped = probe.call(Trigger, 'estop')
    assert stopped.success
    held = states.wait_for(timeout=2.0).position[0]
    probe.spin_for(0.3)
    assert states.latest.position[0] == pytest.approx(held, abs=MAX_SPEED / RATE)   # at most one step after
    commands.publish(rack_command([-0.004, 0, 0, 0]))                                # ignored while stopped
    probe.spin_for(0.3)
    assert states.latest.position[0] == pytest.approx(held, abs=MAX_SPEED / RATE)
    assert probe.call(SetBool, 'enable', SetBool.Request(data=True)).success
    commands.publish(rack_command([0.0, 0, 0, 0]))
    states.wait_for(lambda m: abs(m.position[0]) < 1e-9, timeout=5.0)
    assert probe.call(Trigger, 'clear_fault').success


def test_command_latency_delays_the_motion(graph, probe):
    graph.start('sim_node', params={'rate': RATE, 'command_latency': 0.5})
    states = probe.collect('joint_states', JointState)
    commands = probe.publisher('rack_command', JointState)
    states.wait_for(timeout=20.0)
    probe.wait_for_subscribers('rack_command')
    commands.publish(rack_command([0.001, 0, 0, 0]))
    sent = states.latest.header.stamp
    moved = states.wait_for(lambda m: m.position[0] > 0.0, timeout=5.0)
    delay = (moved.header.stamp.sec - sent.sec) + 1e-9 * (moved.header.stamp.nanosec - sent.nanosec)
    assert delay >= 0.5 - 1.0 / RATE


def test_insertion_stage_is_commanded_and_reported_beside_the_racks(graph, probe):
    graph.start('sim_node', params={'rate': RATE, 'insertion_joint': 'insertion',
                                    'insertion_limits': [-0.01, 0.02], 'insertion_max_speed': 0.05})
    states = probe.collect('joint_states', JointState)
    commands = probe.publisher('rack_command', JointState)
    first = states.wait_for(timeout=20.0)
    assert list(first.name) == NAMES + ['insertion']
    probe.wait_for_subscribers('rack_command')
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    commands.publish(JointState(name=NAMES + ['insertion'], position=[0.0, 0.0, 0.0, 0.0, 0.05]))
    diagnostics.wait_for(lambda m: any('insertion 0.05 m not in [-0.01, 0.02] m' in s.message
                                       for s in m.status), timeout=5.0,
                         what='the refusal of a stage beyond its own travel')
    assert states.latest.position[4] == 0.0                # refused whole: nothing moved
    commands.publish(JointState(name=NAMES + ['insertion'], position=[0.0, 0.0, 0.0, 0.0, 0.02]))
    at_limit = states.wait_for(lambda m: m.position[4] >= 0.02 - 1e-12, timeout=5.0)
    assert at_limit.position[4] == pytest.approx(0.02)
    commands.publish(rack_command([0.001, 0, 0, 0]))        # racks only: the stage stays
    moved = states.wait_for(lambda m: m.position[0] >= 0.001 - 1e-12, timeout=5.0)
    assert moved.position[4] == pytest.approx(0.02)


# -- the physics backend (backend: mujoco) -----------------------------------

def test_physics_backend_publishes_the_physical_shape_and_its_diagnostics(graph, probe):
    graph.start('sim_node', params={'backend': 'mujoco', 'scene': 'cranial_phantom', 'insertion_joint': 'insertion'})
    tips = probe.collect('tip_pose', PoseStamped)
    backbones = probe.collect('backbone', Path)
    contacts = probe.collect('contact_state', ContactState)
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    tip = tips.wait_for(timeout=30.0, what='the first tip_pose')
    assert tip.header.frame_id == 'catheter_base'
    # up the left iliac, straight, insertion 0: the bending section's base at the bifurcation, leaning
    # on the right wall of the aorta with its 70 + 50 mm
    position = tip.pose.position
    assert math.hypot(position.x, position.y) < 0.010 and position.z == pytest.approx(0.12, abs=0.003)
    backbone = backbones.wait_for(timeout=5.0)
    stage_position = backbone.poses[0].pose.position
    iliac = next(b for b in load_scene('cranial_phantom').branches if b.name == 'left_iliac')
    along = np.array([stage_position.x, stage_position.y, stage_position.z]) - iliac.origin
    # the stage on the iliac's axis; 5 shaft links, then the bending section's 12, then the tip
    assert np.linalg.norm(along - np.dot(along, iliac.direction) * iliac.direction) < 1e-6
    assert len(backbone.poses) == 19
    state = contacts.wait_for(timeout=5.0)    # at most the shaft resting in the iliac's bend
    assert state.max_force < 0.5 and {c.wall for c in state.contacts} <= {'left_iliac', 'aorta'}
    status = diagnostics.wait_for(lambda m: any(s.name == 'sim_node: physics' for s in m.status), timeout=10.0)
    physics = next(s for s in status.status if s.name == 'sim_node: physics')
    assert physics.level == DiagnosticStatus.OK
    assert 'real_time_factor' in {v.key for v in physics.values}


def test_physics_backend_reports_the_tip_as_a_noisy_tracker_at_its_own_rate(graph, probe):
    """tip_pose at 40 Hz from 100 Hz steps, with 1 mm of noise: never ahead of the tracker's grid, each
    sample stamped at a step, and scattered about the straight tip of free space by about the noise."""
    graph.start('sim_node', params={'backend': 'mujoco', 'rate': 100.0, 'tip_pose_rate': 40.0,
                                    'tip_pose_noise': [0.001, 0.0], 'tip_pose_seed': 3})
    tips = probe.collect('tip_pose', PoseStamped)
    states = probe.collect('joint_states', JointState)
    tips.wait_for(lambda m: len(tips.messages) >= 40, timeout=30.0, what='40 tip_pose samples')
    first = Time.from_msg(tips.messages[0].header.stamp).nanoseconds
    stamps = [(Time.from_msg(m.header.stamp).nanoseconds - first) * 1e-9 for m in tips.messages]
    steps = sorted({(Time.from_msg(m.header.stamp).nanoseconds - first) * 1e-9 for m in states.messages})
    assert set(stamps[5:30]) <= set(steps)
    # On the tracker's 25 ms grid, whose origin the test does not know (the first sample it saw may
    # not be the tracker's first): each sample is taken at the first step at or after a tick, so
    # some grid phase puts a tick after the step before every sample and at or before the sample.
    # The latest such phase is a sample's own (mod 25 ms); 1 us: the tracker's float seconds.
    before = [max((s for s in steps if s < t), default=-math.inf) for t in stamps]

    def ticks_fit(phase):
        return all((t - phase + 1e-6) % 0.025 - 1e-6 < t - b for t, b in zip(stamps, before))
    assert any(ticks_fit(t % 0.025) for t in stamps), 'a sample not at the first step after a tick'
    x = [m.pose.position.x for m in tips.messages]
    assert 0.0005 < np.std(x) < 0.002


def test_physics_backend_bends_the_catheter_against_the_aorta_wall(graph, probe):
    # racks at about kinematics_node's rack_speed_limit (1 mm/s), not the servo's 50 mm/s
    graph.start('sim_node', params={'backend': 'mujoco', 'scene': 'cranial_phantom', 'rate': RATE, 'max_speed': 0.002})
    tips = probe.collect('tip_pose', PoseStamped)
    contacts = probe.collect('contact_state', ContactState)
    commands = probe.publisher('rack_command', JointState)
    tips.wait_for(timeout=30.0)
    probe.wait_for_subscribers('rack_command')
    # both segments to about 38 / 36 deg towards +x: in free space the tip would be 40 mm out,
    # the aorta's lumen is 10 mm
    commands.publish(rack_command([0.0005, 0.0, 0.0008, -0.00013]))
    touching = contacts.wait_for(lambda m: any(c.wall == 'aorta' and c.position.z > 0.05 for c in m.contacts),
                                 timeout=20.0, what="a contact on the aorta's wall")
    assert touching.max_penetration < 0.001
    for contact in touching.contacts:   # the normal points from the wall into the catheter: inwards
        if contact.wall == 'aorta' and contact.position.z > 0.05:   # above the iliac's bend
            assert contact.normal.x * contact.position.x + contact.normal.y * contact.position.y < 0.0
    probe.spin_for(1.0)
    assert tips.latest.pose.position.x < 0.010       # held inside by the wall


@pytest.mark.parametrize('params, named', [
    ({'backend': 'bullet'}, 'backend'),
    ({'backend': 'mujoco', 'scene': 'no_such_scene'}, 'scene'),
    ({'backend': 'mujoco', 'scene': 'cranial_phantom', 'access': 'right_renal'}, "parameter 'access'"),
    ({'backend': 'mujoco', 'tendons': 'rubber'}, 'tendons'),
])
def test_bad_physics_parameter_fails_fast_naming_it(graph, params, named):
    process = graph.start('sim_node', params=params, expect_exit=True)
    assert process.wait(timeout=30.0) == 2
    assert named in process.output()


def test_bad_physical_property_stops_it_with_exit_code_2_naming_the_field(graph, tmp_path):
    data = yaml.safe_load(physics_path().read_text())
    data['tendons']['pretension'] = -1.0
    bad = tmp_path / 'physics.yaml'
    bad.write_text(yaml.safe_dump(data))
    process = graph.start('sim_node', params={'backend': 'mujoco', 'physics_file': str(bad)}, expect_exit=True)
    assert process.wait(timeout=30.0) == 2
    assert 'tendons.pretension' in process.output()
