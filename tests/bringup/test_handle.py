"""catheter_handle, end to end, against the servo emulator on a pseudo-terminal as its serial port.

The test is the person at the handle: it starts dxl_emulator (five XL330s:
four racks and the stage, as the demo's ``--hardware emulator``) and
catheter_handle on the emulator's link, calibrates and enables the driver
through its services, moves the racks with a fake pad, and stops the
command with SIGINT (or SIGTERM): every process of the graph must end, the
servos' torque must be off, and the bag must open with the session in it.
"""

import os
import pty
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from catheter_driver.dxl_emulator import send_command
from catheter_harness.domains import hold_this_domain
from catheter_teleop.fake_pad import AXIS_FULL, FakePad
from tests.harness import Probe

SERVO_IDS = ['1', '2', '3', '4', '5']   # four racks and the stage (the shared stage file's insertion_id)
DEADMAN, LX = 4, 0
START_TIMEOUT = 60.0   # s for the graph to come up on a busy 2-core machine
STOP_TIMEOUT = 30.0    # s for catheter_handle to stop every node (5 s grace each, in parallel)
ANNOUNCED_DOMAIN = re.compile(r'ROS domain (\d+)')
GRAPH_NODES = ['bag_record', 'driver_node', 'kinematics_node']   # and the teleop node
RECORDED = ['/bend_velocity', '/rack_command', '/joint_states', '/catheter_state']


def start_emulator(graph, tmp_path):
    link, control = tmp_path / 'ttyDXL', tmp_path / 'ttyDXL.sock'
    graph.start('dxl_emulator', args=['--ids', *SERVO_IDS, '--link', str(link), '--control', str(control)],
                name='dxl_emulator', ready=(link, control))
    return str(link), str(control)


def driver_params(tmp_path):
    """A lab's own driver file, as --driver-params takes it: here the demo's 0.5 s Bus Watchdog
    (a shared machine may stall a process for 100 ms, which would trip the default 0.1 s)."""
    path = tmp_path / 'driver.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'watchdog_timeout': 0.5}}}))
    return path


def start_handle(graph, tmp_path, link, *options, stdin=subprocess.DEVNULL):
    output = tmp_path / 'handle_output'
    handle = graph.start('catheter_handle', name='catheter_handle', stdin=stdin, args=[
        '--port', link, '--calibration-file', str(tmp_path / 'calibration.yaml'),
        '--driver-params', str(driver_params(tmp_path)), '--no-console', '--record',
        '--output-dir', str(output), *options])
    found = graph.wait_until(lambda: ANNOUNCED_DOMAIN.search(handle.output()), START_TIMEOUT,
                             'catheter_handle to say its ROS domain')
    return handle, int(found[1]), output


def wait_recorded(graph, output, topics):
    """Until bag_record has a publisher on each of ``topics``: what they send from then on is in the bag."""
    log = output / 'logs' / 'bag_record.log'
    graph.wait_until(lambda: all(re.search(rf'{topic}: [1-9]\d* publisher', log.read_text()) for topic in topics),
                     START_TIMEOUT, f'bag_record to hear {topics}')


def children_of(pid):
    """The pids whose parent is ``pid`` (from /proc)."""
    children = []
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if int(fields[1]) == pid:
            children.append(int(stat.parent.name))
    return children


def torque(control):
    return {k: servo['torque_enable'] for k, servo in send_command(control, 'snapshot')['servos'].items()}


def calibrate_and_enable(probe):
    """What the person does at a real handle, catheter_handle never by itself."""
    calibrated = probe.call(Trigger, 'calibrate', timeout=START_TIMEOUT)
    assert calibrated.success, calibrated.message
    enabled = probe.call(SetBool, 'enable', SetBool.Request(data=True), timeout=START_TIMEOUT)
    assert enabled.success, enabled.message


def stop_and_check(graph, handle, control, output, signum, teleop):
    """``signum`` to catheter_handle: it exits 0, and every node it started has ended; torque off;
    the bag readable. Returns the bag's message count per topic."""
    names = [*GRAPH_NODES, teleop]
    nodes = children_of(handle.pid)
    assert len(nodes) == len(names), (nodes, handle.output())
    handle.expect_exit = True
    graph.send_signal(handle, signum)
    assert handle.wait(timeout=STOP_TIMEOUT) == 0, handle.output()
    still = [pid for pid in nodes if Path(f'/proc/{pid}').exists()]
    assert not still, f'processes of the graph still running: {still}'
    for name in names:
        log = (output / 'logs' / f'{name}.log').read_text()
        assert 'Traceback' not in log, log
    assert 'safe state on exit: torque_off' in (output / 'logs' / 'driver_node.log').read_text()
    assert set(torque(control).values()) == {0}, torque(control)
    with AnyReader([output / 'session_bag']) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def test_the_handle_is_steered_with_a_pad_and_ctrl_c_stops_every_node_with_torque_off(graph, tmp_path):
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes={2: -AXIS_FULL, 5: -AXIS_FULL})   # the triggers at rest
    link, control = start_emulator(graph, tmp_path)
    handle, domain, output = start_handle(graph, tmp_path, link, '--input', 'gamepad', '--device', pad.path)
    assert 'never calibrates or enables' in handle.output()
    lock = hold_this_domain(domain)
    assert lock is None, f'catheter_handle does not hold its ROS domain {domain}'
    probe = Probe(domain, graph)
    try:
        states = probe.collect('joint_states', JointState)
        states.wait_for(timeout=START_TIMEOUT, what='the first joint_states')
        assert set(torque(control).values()) == {0}, 'torque on before anyone enabled the driver'
        calibrate_and_enable(probe)
        assert set(torque(control).values()) == {1}
        diagnostics = probe.collect('diagnostics', DiagnosticArray)
        diagnostics.wait_for(lambda m: any(s.name.endswith(': pad') and s.level == DiagnosticStatus.OK
                                           for s in m.status), timeout=START_TIMEOUT,
                             what='joystick_node has the pad')
        wait_recorded(graph, output, RECORDED)
        start = np.array(states.wait_for(timeout=5.0).position)
        pad.button(DEADMAN, True)
        probe.spin_for(0.3)   # the press's arming zeros, with the sticks at rest
        pad.axis(LX, -AXIS_FULL)
        states.wait_for(lambda m: np.max(np.abs(np.array(m.position) - start)) > 1e-4, timeout=20.0,
                        what='the racks moving while the deadman is held')
        pad.axis(LX, 0)
        pad.button(DEADMAN, False)
        probe.spin_for(0.5)
    finally:
        probe.close()
    counts = stop_and_check(graph, handle, control, output, signal.SIGINT, 'joystick_node')
    pad.unplug()
    assert counts.get('/bend_velocity', 0) > 0, counts   # the pad's commands, while the deadman was held
    for topic in ['/rack_command', '/joint_states', '/catheter_state']:
        assert counts.get(topic, 0) > 10, counts


def test_sigterm_stops_the_handle_as_ctrl_c_does(graph, tmp_path):
    """With the keyboard: catheter_handle on a terminal of its own, which keyboard_node reads."""
    primary, secondary = pty.openpty()
    try:
        link, control = start_emulator(graph, tmp_path)
        handle, domain, output = start_handle(graph, tmp_path, link, '--input', 'keyboard', stdin=secondary)
        probe = Probe(domain, graph)
        try:
            states = probe.collect('joint_states', JointState)
            states.wait_for(timeout=START_TIMEOUT, what='the first joint_states')
            calibrate_and_enable(probe)
            probe.wait_until(lambda: 'keyboard_node' in probe.node.get_node_names(), START_TIMEOUT,
                             'keyboard_node in the graph')
            wait_recorded(graph, output, ['/joint_states'])
            recorded_from = time.time()   # the driver stamps joint_states on the system clock
            states.wait_for(lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec > recorded_from + 0.3,
                            timeout=10.0, what='0.3 s of joint_states since bag_record heard them')
        finally:
            probe.close()
        counts = stop_and_check(graph, handle, control, output, signal.SIGTERM, 'keyboard_node')
        assert counts.get('/joint_states', 0) > 10, counts
    finally:
        os.close(secondary)
        os.close(primary)

