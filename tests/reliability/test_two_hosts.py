"""Operator and robot on two hosts: two network namespaces joined by a veth pair.

The robot namespace runs dxl_emulator, driver_node, kinematics_node and an observer (the
test's eyes there: tests/reliability/observer.py writes what it receives to a file); the
operator namespace runs joystick_node, reading the fake pad. Discovery is limited to the
link (SUBNET, the link being each namespace's only one, plus the peer's address in
ROS_STATIC_PEERS; UDP only). Teleop works
end to end across it; cutting the link makes the robot hold within the command timeout;
restoring it resumes nothing until a fresh deadman press.
"""

import time

import numpy as np

from catheter_teleop.fake_pad import FakePad
from tests.reliability.across_link import press_and_push, start_across_link
from tests.reliability.robot_graph import COMMAND_TIMEOUT, HOLD_BOUND, METRES_PER_TICK, TRIGGERS_AT_REST, last_motion


def test_teleop_across_a_link_holds_when_it_is_cut_and_resumes_only_on_a_fresh_press(
        two_hosts, graph, tmp_path):
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    try:
        link = start_across_link(two_hosts, graph, tmp_path, pad)
        robot, operator, kinematics = link.robot, link.operator, link.kinematics
        print(f'\ndiscovery across the link: {link.discovery:.1f} s')

        start = robot.racks()
        pressed = time.monotonic()
        press_and_push(pad, +1)
        moved = robot.wait_moving(start, pressed)

        two_hosts.cut()
        # The link is down from here on. A sample stamped later must not arrive (across the
        # namespaces' shared /dev/shm, say); one sent before may still be read after the cut
        # by an observer the loaded machine kept waiting, so arrival times do not tell.
        cut, cut_stamp = time.monotonic(), time.time_ns()
        time.sleep(COMMAND_TIMEOUT + 2.0)
        crossed = [s for _, _, s in robot.stamped('bend_velocity') if s > cut_stamp]
        assert not crossed, f'{len(crossed)} commands crossed a cut link (shared memory?)'
        assert not [s for _, _, s in operator.stamped('rack_command') if s > cut_stamp], \
            'rack_command crossed a cut link'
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
        press_and_push(pad, -1)
        robot.wait_moving(held, pressed, sign=sign)
    finally:
        pad.unplug()
