"""The operator link between two "hosts": two network namespaces joined by a veth pair (needs root).

DDS stays on each namespace (the stack's default: loopback only); only link_node crosses, over
TLS with mutual authentication. The robot namespace runs dxl_emulator, driver_node,
kinematics_node, the robot's link_node and an observer (tests/reliability/observer.py, the
test's eyes there); the operator namespace runs the operator's link_node, joystick_node on a
fake pad and an observer of its own. A throwaway site of certificates is made for each test.

- Teleop works across the link; a cut link holds the racks within the command timeout and
  raises the robot link's ERROR; after the link returns nothing moves until a fresh press.
- A client without a certificate, one of another CA, plain TCP, a certificate of the right CA
  whose name may do nothing, and a viewer's each deliver 0 commands, while the operator is
  connected (so it is the security that stops them, not a closed gate); a capture on the veth
  holds no copy of a marker the operator's commands carry, which a plain TCP stream shows.
- The console on the operator's host (tests/link/console_client.py, its websocket from the
  operator's namespace) shows the robot's state at 20 Hz and the driver's handle, and its
  e-stop stops the driver on the robot's host.
"""

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from catheter_teleop.fake_pad import FakePad
from tests.link.linked import COMMAND_TIMEOUT, HEARTBEAT_PERIOD, link_params, make_test_site
from tests.reliability import observer
from tests.reliability.across_link import Observed, press_and_push
from tests.reliability.netns import ROBOT_ADDRESS
from tests.reliability.robot_graph import (HOLD_BOUND, KINEMATICS, METRES_PER_TICK, TRIGGERS_AT_REST,
                                           joystick_params, last_motion, start_robot)

HERE = Path(__file__).resolve().parent
PORT = 7447
ENDPOINT = f'tls/{ROBOT_ADDRESS}:{PORT}'
LINK_TIMEOUT = 30.0   # s for a side to see the other (about 1 s measured)
ERROR = 2             # DiagnosticStatus.ERROR, as the observer writes levels


def _link_status(observed, since=-float('inf')):
    """(time, level, message, values) of each ``link_node: link`` status an observer received."""
    return [(t, level, message, values) for t, statuses in observed.records('diagnostics', since)
            for name, level, message, values in statuses if name == 'link_node: link']


def _start_robot_side(graph, hosts, tmp_path, site, with_driver=True):
    robot_ns = hosts.prefix(hosts.robot)
    if with_driver:
        start_robot(graph, tmp_path, prefix=robot_ns)
        graph.start('kinematics_node', params=KINEMATICS, name='kinematics_node', prefix=robot_ns)
    graph.start('link_node', params=link_params('robot', site.hosts['robot'], f'tls/{ROBOT_ADDRESS}:{PORT}'),
                name='link_robot', prefix=robot_ns)
    seen = tmp_path / 'robot_side.jsonl'
    graph.start(sys.executable, args=[observer.__file__, str(seen), 'joint_states', 'rack_command',
                                      'bend_velocity', 'tip_velocity', 'diagnostics'],
                name='observer', prefix=robot_ns)
    return Observed(graph, seen)


def _start_operator_link(graph, hosts, tmp_path, site, name='link_operator'):
    operator_ns = hosts.prefix(hosts.operator)
    graph.start('link_node', params=link_params('operator', site.hosts['operator'], ENDPOINT), name=name,
                prefix=operator_ns)
    seen = tmp_path / f'{name}_side.jsonl'
    graph.start(sys.executable, args=[observer.__file__, str(seen), 'joint_states', 'diagnostics'],
                name=f'observer-{name}', prefix=operator_ns)
    return Observed(graph, seen)


def _teleop_ready(operator):
    """joystick_node has its pad, the link's bend_velocity subscription and a relayed catheter_state."""
    for _, statuses in operator.records('diagnostics'):
        for name, level, _, values in statuses:
            if (name == 'joystick_node: pad' and level == 0 and values.get('bend_velocity_subscribers', '0') != '0'
                    and values.get('catheter_state', 'none') != 'none'):
                return True
    return False


def test_teleop_across_the_link_holds_when_it_is_cut_and_resumes_only_on_a_fresh_press(two_hosts, graph, tmp_path):
    site, _ = make_test_site(tmp_path, ROBOT_ADDRESS)
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    try:
        robot = _start_robot_side(graph, two_hosts, tmp_path, site)
        operator = _start_operator_link(graph, two_hosts, tmp_path, site)
        robot.wait(lambda: robot.records('rack_command'), LINK_TIMEOUT, 'rack_command in the robot namespace')
        operator.wait(lambda: operator.records('joint_states'), LINK_TIMEOUT, 'joint_states relayed to the operator')
        graph.start('joystick_node', params=joystick_params(pad.path), name='joystick_node',
                    prefix=two_hosts.prefix(two_hosts.operator))
        operator.wait(lambda: _teleop_ready(operator), LINK_TIMEOUT, 'joystick_node ready across the link')

        start = robot.racks()
        pressed = time.monotonic()
        press_and_push(pad, +1)
        moved = robot.wait_moving(start, pressed)

        two_hosts.cut()
        cut, cut_stamp = time.monotonic(), time.time_ns()
        lost = robot.wait(lambda: [s for s in _link_status(robot, cut) if s[1] == ERROR], 10.0,
                          "the robot link's ERROR")[0]
        print(f'\nrobot link ERROR {lost[0] - cut:.3f} s after the cut ({lost[2]}; '
              f"{lost[3]['silent_ms_when_lost']} ms without a heartbeat, period {HEARTBEAT_PERIOD * 1000:g} ms)")
        time.sleep(COMMAND_TIMEOUT + 2.0)
        crossed = [s for _, _, s in robot.stamped('bend_velocity') if s > cut_stamp + COMMAND_TIMEOUT * 1e9]
        assert not crossed, f'{len(crossed)} commands reached the robot over a cut link'
        records = robot.records('joint_states', cut - 0.1)
        times, samples = [t for t, _ in records], [v for _, v in records]
        hold = last_motion(times, samples, cut, METRES_PER_TICK / 2) - cut
        print(f'last rack motion {hold:.3f} s after the cut')
        assert hold < COMMAND_TIMEOUT + HOLD_BOUND
        assert robot.still(cut + COMMAND_TIMEOUT + HOLD_BOUND, time.monotonic()) <= METRES_PER_TICK / 2

        # The operator still holds the deadman and the stick: the stream comes back, and is ignored.
        restored = time.monotonic()
        two_hosts.restore()
        back = robot.wait(lambda: robot.records('bend_velocity', restored), LINK_TIMEOUT,
                          'commands across the restored link')[0][0]
        time.sleep(1.5)
        assert robot.still(back, time.monotonic()) <= METRES_PER_TICK / 2, 'moved on restore without a press'
        print(f'link back: commands after {back - restored:.2f} s, racks held')

        held = robot.racks()
        pressed = time.monotonic()
        press_and_push(pad, -1)
        robot.wait_moving(held, pressed, sign=-np.sign(moved[0] - start[0]))
    finally:
        pad.unplug()


INTRUDERS = ('no-certificate', 'foreign-ca', 'plain-tcp', 'outsider', 'viewer')


def _capture(hosts, path):
    tcpdump = shutil.which('tcpdump')
    if tcpdump is None:
        pytest.skip('no tcpdump (apt-get install tcpdump; tools/install_test_packages.sh installs it)')
    capture = subprocess.Popen([*hosts.prefix(hosts.robot), tcpdump, '-i', hosts.robot_link, '-U', '-n',
                                '-Z', 'root', '-w', str(path)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 10.0
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert path.exists(), f'tcpdump did not start: {capture.stderr.read() if capture.poll() is not None else ""}'
    return capture


def _wait_captured(path, data, timeout):
    """Until the capture holds ``data`` (what tcpdump has not written yet would be lost at its stop)."""
    deadline = time.monotonic() + timeout
    while data not in path.read_bytes() and time.monotonic() < deadline:
        time.sleep(0.1)


def _plain_stream(hosts, marker):
    """The marker over plain TCP between the namespaces: what a capture shows of an unencrypted stream."""
    server = subprocess.Popen([*hosts.prefix(hosts.robot), sys.executable, '-c', (
        'import socket; s = socket.create_server(("0.0.0.0", 7448)); s.settimeout(10); c, _ = s.accept(); '
        'c.settimeout(10); [c.recv(65536) for _ in range(40)]')])
    client = f'''
import socket, time
deadline = time.monotonic() + 10
while True:
    try:
        c = socket.create_connection(("{ROBOT_ADDRESS}", 7448), timeout=1); break
    except OSError:
        if time.monotonic() > deadline: raise
        time.sleep(0.05)
for _ in range(20):
    c.sendall(b"{marker}"); time.sleep(0.01)
'''
    subprocess.run([*hosts.prefix(hosts.operator), sys.executable, '-c', client], check=True, timeout=30)
    server.wait(timeout=30)


def test_no_one_else_steers_and_the_wire_shows_nothing(two_hosts, graph, tmp_path):
    site, foreign = make_test_site(tmp_path, ROBOT_ADDRESS)
    robot = _start_robot_side(graph, two_hosts, tmp_path, site, with_driver=False)
    operator = _start_operator_link(graph, two_hosts, tmp_path, site)
    robot.wait(lambda: [s for s in _link_status(robot) if s[1] == 0], LINK_TIMEOUT, 'the operator connected')
    capture_file = tmp_path / 'veth.pcap'
    capture = _capture(two_hosts, capture_file)
    try:
        operator_ns = two_hosts.prefix(two_hosts.operator)
        tried = {}
        for k, way in enumerate(INTRUDERS):
            result = subprocess.run([*operator_ns, sys.executable, str(HERE / 'link_intruder.py'), way, ENDPOINT,
                                     str(tmp_path / 'site'), str(tmp_path / 'foreign'), '2', str(0.01 + k * 0.001)],
                                    capture_output=True, text=True, timeout=60)
            tried[way] = json.loads(result.stdout.strip().splitlines()[-1])
        print('\n' + '\n'.join(json.dumps(line) for line in tried.values()))
        assert {w for w, r in tried.items() if r['opened']} == {'outsider', 'viewer'}, tried   # TLS refused the rest
        assert all(tried[w]['puts'] > 50 for w in ('outsider', 'viewer'))
        time.sleep(1.0)
        delivered = [v for _, v in robot.records('tip_velocity')]
        assert not delivered, f'{len(delivered)} intruders\' commands reached the robot: {delivered[:3]}'

        # the operator's own command, with a marker in it, does cross, and not in the clear
        marker = 'MARKER-7f3a9c-in-the-frame-id'
        sent = time.monotonic()
        subprocess.run([*operator_ns, sys.executable, str(HERE / 'marker_sender.py'), marker, '3'],
                       check=True, timeout=60)
        robot.wait(lambda: robot.records('tip_velocity', sent), 10.0, "the operator's commands across")
        _plain_stream(two_hosts, 'PLAIN-' + marker)
        _wait_captured(capture_file, b'PLAIN-' + marker.encode(), 10.0)
    finally:
        capture.terminate()
        capture.wait(timeout=10)
    wire = capture_file.read_bytes()
    print(f'capture: {len(wire)} bytes; plain stream copies {wire.count(b"PLAIN-" + marker.encode())}')
    assert wire.count(b'PLAIN-' + marker.encode()) > 0, 'the capture saw nothing: it proves nothing'
    assert wire.count(marker.encode()) == wire.count(b'PLAIN-' + marker.encode()), \
        'the marker crossed the link in the clear'
    values = _link_status(robot)[-1][3]
    print(f"robot link: {values['commands_relayed']} commands relayed")


def test_the_console_on_the_operators_host_shows_the_robot_and_stops_it(two_hosts, graph, tmp_path):
    """The console beside the operator's link_node: the robot's state at the page's rate, the
    driver's handle in its panel, and its e-stop button stops the driver on the robot's host."""
    from catheter_bringup.graph import console_url
    site, _ = make_test_site(tmp_path, ROBOT_ADDRESS)
    robot = _start_robot_side(graph, two_hosts, tmp_path, site)
    operator = _start_operator_link(graph, two_hosts, tmp_path, site)
    operator.wait(lambda: operator.records('joint_states'), LINK_TIMEOUT, 'joint_states relayed to the operator')
    token = 'console-token-across-the-link-5d1e'
    token_file = tmp_path / 'console.token'
    token_file.write_text(token + '\n')
    token_file.chmod(0o600)
    operator_ns = two_hosts.prefix(two_hosts.operator)
    console = graph.start('catheter_console', args=['--port', '0', '--token-file', str(token_file)],
                          name='catheter_console', prefix=operator_ns)
    url = console_url(graph, console, timeout=60.0)
    result = subprocess.run([*operator_ns, sys.executable, str(HERE / 'console_client.py'), url, token, '4'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout.strip().splitlines()[-1])
    print(f'\nconsole across the link: {seen}')
    assert seen['rate'] > 15.0 and seen['insertion'] is not None, seen   # the robot's catheter_state, at 20 Hz
    assert seen['handle'] == 'enabled', seen                             # driver_node's diagnostics
    assert seen['answer'] and seen['answer']['ok'] and seen['estop_shown'], seen
    stopped = [values for _, _, _, values in _driver_status(robot) if values.get('state') == 'estop']
    assert stopped, "the robot's driver_node never reported the e-stop"
    assert token not in console.output()


def _driver_status(observed):
    return [(t, level, message, values) for t, statuses in observed.records('diagnostics')
            for name, level, message, values in statuses if name == 'driver_node: bus']
