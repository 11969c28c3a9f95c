"""Operator and robot on two "hosts" (tests/reliability/netns.py): the graph of the two-host
tests, and what the observers on each side recorded.

The robot namespace runs dxl_emulator, driver_node, kinematics_node and an observer (the
test's eyes there: tests/reliability/observer.py writes what it receives to a file); the
operator namespace runs joystick_node, reading the fake pad, and an observer of its own.
Discovery is limited to the link (SUBNET, the link being each namespace's only one, plus the
peer's address in ROS_STATIC_PEERS; UDP only).
"""

import sys
import time
from dataclasses import dataclass

import numpy as np

from tests.reliability import observer
from tests.reliability.netns import OPERATOR_ADDRESS, ROBOT_ADDRESS, dds_environment
from tests.reliability.robot_graph import (AXIS_FULL, DEADMAN, KINEMATICS, LX, METRES_PER_TICK, joystick_params,
                                           start_robot)

MOVED = 20 * METRES_PER_TICK
DISCOVERY_TIMEOUT = 30.0  # s (1-4 s measured)
# s after discovery: joystick_node's writer matches kinematics_node's reader too (1.7 s seen in CI)
MATCH_TIME = 3.0


class Observed:
    """What an observer (in either namespace) has written."""

    def __init__(self, graph, path):
        self.graph, self.path = graph, path

    def records(self, topic, since=-float('inf')):
        """(monotonic s, values) of ``topic`` received after ``since``."""
        return [(t, values) for t, name, values in observer.read(self.path) if name == topic and t > since]

    def stamped(self, topic, since=-float('inf')):
        """(monotonic s, values, header stamp ns) of ``topic`` received after ``since``."""
        return [(t, values, stamp) for t, name, values, stamp in observer.read(self.path, stamps=True)
                if name == topic and t > since]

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


def press_and_push(pad, direction):
    """A fresh deadman press with the left stick pushed fully to ``direction`` (+1/-1) in x."""
    pad.button(DEADMAN, False)
    time.sleep(0.1)
    pad.axis(LX, direction * AXIS_FULL)
    pad.button(DEADMAN, True)


@dataclass
class AcrossLink:
    """The running graph: each side's observations, kinematics_node's process."""

    robot: Observed
    operator: Observed
    kinematics: object
    discovery: float  # s from the robot running to the operator seeing it


def start_across_link(two_hosts, graph, tmp_path, pad,
                      robot_topics=('joint_states', 'rack_command', 'bend_velocity'),
                      operator_topics=('rack_command',), kinematics_params=None):
    """Start the robot, then joystick_node once the operator's side sees the robot, and wait
    until the robot's side sees joystick_node's publisher and the writers had time to match.

    The robot's observer subscribes ``robot_topics`` (bend_velocity among them: it counts
    joystick_node's publisher), the operator's ``operator_topics`` (rack_command among them:
    the link works both ways, the operator sees the robot's output)."""
    def robot_env(_):
        return dds_environment(OPERATOR_ADDRESS)

    def operator_env(_):
        return dds_environment(ROBOT_ADDRESS)
    robot_ns, operator_ns = two_hosts.prefix(two_hosts.robot), two_hosts.prefix(two_hosts.operator)
    start_robot(graph, tmp_path, prefix=robot_ns, env=robot_env(0))
    kinematics = graph.start('kinematics_node', params={**KINEMATICS, **(kinematics_params or {})},
                             name='kinematics_node', prefix=robot_ns, env=robot_env(1))
    seen = tmp_path / 'robot_side.jsonl'
    graph.start(sys.executable, args=[observer.__file__, str(seen), *robot_topics], name='observer',
                prefix=robot_ns, env=robot_env(2))
    graph.start(sys.executable, args=[observer.__file__, str(tmp_path / 'operator_side.jsonl'), *operator_topics],
                name='observer-operator', prefix=operator_ns, env=operator_env(0))
    robot = Observed(graph, seen)
    operator = Observed(graph, tmp_path / 'operator_side.jsonl')
    robot.wait(lambda: robot.records('rack_command'), 30.0, 'rack_command in the robot namespace')
    linking = time.monotonic()
    operator.wait(lambda: operator.records('rack_command'), DISCOVERY_TIMEOUT,
                  "the robot's rack_command seen by the operator")
    # Started last, when the robot answers.
    graph.start('joystick_node', params=joystick_params(pad.path), name='joystick_node',
                prefix=operator_ns, env=operator_env(1))
    robot.wait(lambda: any(v['bend_velocity'] >= 1 for _, v in robot.records('publishers')),
               DISCOVERY_TIMEOUT, "joystick_node's bend_velocity publisher seen from the robot")
    discovery = time.monotonic() - linking
    time.sleep(MATCH_TIME)
    return AcrossLink(robot, operator, kinematics, discovery)
