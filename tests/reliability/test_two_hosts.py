"""Operator and robot on two hosts: two network namespaces joined by a veth pair.

The robot namespace runs dxl_emulator, driver_node, kinematics_node and an observer (the
test's eyes there: tests/reliability/observer.py writes what it receives to a file); the
operator namespace runs joystick_node, reading the fake pad. Discovery is limited to the
link (SUBNET, the link being each namespace's only one, plus the peer's address in
ROS_STATIC_PEERS; UDP only). Teleop works
end to end across it; cutting the link makes the robot hold within the command timeout;
restoring it resumes nothing until a fresh deadman press.
"""

import sys
import time
from pathlib import Path

import numpy as np


from tests.reliability import observer
from tests.reliability.netns import OPERATOR_ADDRESS, ROBOT_ADDRESS, dds_environment
from tests.reliability.robot_graph import (AXIS_FULL, COMMAND_TIMEOUT, DEADMAN, HOLD_BOUND, KINEMATICS, LX, METRES_PER_TICK,
                         TRIGGERS_AT_REST, joystick_params, last_motion, start_robot)

from tests.teleop.fake_pad import FakePad

MOVED = 20 * METRES_PER_TICK
DISCOVERY_TIMEOUT = 30.0  # s (1-4 s measured)


class RobotSide:
    """What the observer in the robot namespace has written."""

    def __init__(self, graph, path):
        self.graph, self.path = graph, path

    def records(self, topic, since=-float('inf')):
        return [(t, values) for t, name, values in observer.read(self.path) if name == topic and t > since]

    def wait(self, condition, timeout, what):
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            self.graph.check_alive()
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out after {timeout} s waiting for {what}\n{self.graph.report()}')
            time.sleep(0.05)

    def racks(self):
        """The newest measured racks (joint_states, m)."""
        return np.array(self.wait(lambda: self.records('joint_states'), 10.0, 'joint_states')[-1][1])

    def wait_moving(self, start, since, sign=None, timeout=15.0):
        def moved():
            for _, values in self.records('joint_states', since):
                delta = values[0] - start[0]
                if abs(delta) >= MOVED and (sign is None or np.sign(delta) == sign):
                    return values
            return None
        return np.array(self.wait(moved, timeout, 'the racks moving'))

    def still(self, since, until):
        samples = [v for t, v in self.records('joint_states', since) if t <= until]
        assert samples, 'no joint_states in the window'
        return float(np.ptp(np.array(samples), axis=0).max())


def _press_and_push(pad, direction):
    pad.button(DEADMAN, False)
    time.sleep(0.1)
    pad.axis(LX, direction * AXIS_FULL)
    pad.button(DEADMAN, True)


def test_teleop_across_a_link_holds_when_it_is_cut_and_resumes_only_on_a_fresh_press(
        two_hosts, graph, tmp_path):
    def robot_env(_):
        return dds_environment(OPERATOR_ADDRESS)

    def operator_env(_):
        return dds_environment(ROBOT_ADDRESS)
    robot_ns, operator_ns = two_hosts.prefix(two_hosts.robot), two_hosts.prefix(two_hosts.operator)
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    try:
        start_robot(graph, tmp_path, prefix=robot_ns, env=robot_env(0))
        kinematics = graph.start('kinematics_node', params=KINEMATICS, name='kinematics_node',
                                 prefix=robot_ns, env=robot_env(1))
        seen = tmp_path / 'robot_side.jsonl'
        graph.start(sys.executable, args=[observer.__file__, str(seen), 'joint_states', 'rack_command',
                                          'bend_velocity'], name='observer', prefix=robot_ns, env=robot_env(2))
        # The operator's side watches the robot's rack_command: the link works both ways.
        graph.start(sys.executable, args=[observer.__file__, str(tmp_path / 'operator_side.jsonl'),
                                          'rack_command'], name='observer-operator', prefix=operator_ns,
                    env=operator_env(0))
        robot = RobotSide(graph, seen)
        operator = RobotSide(graph, tmp_path / 'operator_side.jsonl')
        robot.wait(lambda: robot.records('rack_command'), 30.0, 'rack_command in the robot namespace')
        linking = time.monotonic()
        operator.wait(lambda: operator.records('rack_command'), DISCOVERY_TIMEOUT,
                      "the robot's rack_command seen by the operator")
        # Started last, when the robot answers.
        graph.start('joystick_node', params=joystick_params(pad.path), name='joystick_node',
                    prefix=operator_ns, env=operator_env(1))
        robot.wait(lambda: any(v['bend_velocity'] >= 1 for _, v in robot.records('publishers')),
                   DISCOVERY_TIMEOUT, "joystick_node's bend_velocity publisher seen from the robot")
        print(f'\ndiscovery across the link: {time.monotonic() - linking:.1f} s')
        time.sleep(3.0)  # joystick_node's writer matches kinematics_node's reader too (1.7 s seen in CI)

        start = robot.racks()
        pressed = time.monotonic()
        _press_and_push(pad, +1)
        moved = robot.wait_moving(start, pressed)

        cut = time.monotonic()
        two_hosts.cut()
        time.sleep(COMMAND_TIMEOUT + 2.0)
        arrived = robot.records('bend_velocity', cut + 0.1)
        assert not arrived, f'{len(arrived)} commands crossed a cut link (shared memory?)'
        assert not operator.records('rack_command', cut + 0.1), 'rack_command crossed a cut link'
        records = robot.records('joint_states', cut - 0.1)   # one read: the file grows
        times, samples = [t for t, _ in records], [v for _, v in records]
        hold = last_motion(times, samples, cut, METRES_PER_TICK / 2) - cut
        print(f'\nHOLD after the link cut (ip link set {two_hosts.operator_link} down): '
              f'last rack motion {hold:.3f} s after the cut')
        assert hold < COMMAND_TIMEOUT + HOLD_BOUND
        held_since = cut + COMMAND_TIMEOUT + HOLD_BOUND
        assert robot.still(held_since, time.monotonic()) <= METRES_PER_TICK / 2

        # The operator still holds the deadman and the stick: the stream comes back, and is ignored.
        restored = time.monotonic()
        two_hosts.restore()
        back = robot.wait(lambda: robot.records('bend_velocity', restored), 30.0,
                          'commands across the restored link')[0][0]
        time.sleep(1.5)
        assert robot.still(back, time.monotonic()) <= METRES_PER_TICK / 2, 'moved on restore without a press'
        assert 'holding, ignored bend_velocity' in kinematics.output()
        print(f'link restored: commands back after {back - restored:.2f} s, racks held')

        held = robot.racks()
        sign = -np.sign(moved[0] - start[0])
        pressed = time.monotonic()
        _press_and_push(pad, -1)
        robot.wait_moving(held, pressed, sign=sign)
    finally:
        pad.unplug()
