"""The gamepad drives the simulated handle: joystick_node (device file) + kinematics_node + sim_node."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState

from catheter_teleop.fake_pad import AXIS_FULL, FakePad

DEADMAN, LX, LY = 4, 0, 1
RATE = 50.0  # Hz, every node: light on a shared machine


def racks(message):
    return np.array(message.position)


@pytest.mark.parametrize('mode', ['bend', 'tip'])
def test_holding_the_deadman_and_pushing_a_stick_moves_the_racks_and_release_stops_them(
        graph, probe, tmp_path, mode):
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes={2: -AXIS_FULL, 5: -AXIS_FULL})
    graph.start('sim_node', params={'rate': RATE})
    states = probe.collect('joint_states', JointState)
    states.wait_for(timeout=20.0, what='the first joint_states')
    graph.start('kinematics_node', params={'rate': RATE})
    graph.start('joystick_node', params={'rate': RATE, 'device': pad.path, 'initial_mode': mode,
                                         'initial_speed_step': 2})
    diagnostics = probe.collect('diagnostics', DiagnosticArray)
    diagnostics.wait_for(lambda m: any(s.name.endswith(': pad') and s.level == DiagnosticStatus.OK
                                       for s in m.status), timeout=20.0, what='joystick_node has the pad')
    probe.wait_for_subscribers('tip_velocity', timeout=20.0)
    start = racks(states.wait_for(timeout=5.0))

    pad.axis(LX, -AXIS_FULL)  # stick left, without the deadman: nothing moves
    probe.spin_for(0.5)
    assert np.allclose(racks(states.wait_for(timeout=5.0)), start, atol=1e-9)

    pad.button(DEADMAN, True)
    states.wait_for(lambda m: np.max(np.abs(racks(m) - start)) > 2e-5, timeout=10.0,
                    what='the racks moving while the deadman is held')

    pad.button(DEADMAN, False)
    probe.spin_for(0.5)  # the zero, and the racks catching up with the last command
    settled = racks(states.wait_for(timeout=5.0))
    probe.spin_for(0.5)
    assert np.allclose(racks(states.wait_for(timeout=5.0)), settled, atol=1e-7), 'released, yet moving'
    pad.unplug()
