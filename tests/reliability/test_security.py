"""Who may steer the catheter: DDS-Security is not in the wheels, so the default keeps the
graph on this machine, and every entry point takes the domain as a parameter.

- The Fast DDS of the PyPI wheels is built without DDS-Security (evidence in the binaries),
  and a node asked for enforced security refuses to start rather than run open.
- With nothing set, a node's discovery stays on this machine: an intruder on another host
  (another network namespace, linked by a veth pair) with the most open settings, and the
  robot's address in its ROS_STATIC_PEERS, can neither read joint_states nor publish
  tip_velocity into the graph. The same intruder does both once the robot opts in to that
  link: the test would see an open door.
- ``--domain-id N`` works on every ROS entry point and docs/operations.md says so.
"""

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from catheter_link.certs import make_site
from tests.harness import DomainAllocator
from tests.reliability import observer
from tests.reliability.netns import OPERATOR_ADDRESS, ROBOT_ADDRESS, dds_environment

REPOSITORY = Path(__file__).resolve().parents[2]
VENV_LIB = Path(sys.prefix) / 'lib'
INTRUDER = Path(__file__).with_name('intruder.py')
WATCH = 6.0  # s an intruder gets: two of Fast DDS's 3 s participant announcements


def _library(name):
    found = sorted(VENV_LIB.glob(f'{name}.so*'))
    assert found, f'no {name} in {VENV_LIB}'
    return found[0].read_bytes()


def test_the_fast_dds_of_the_wheels_has_no_dds_security():
    """If a wheel ever ships the plugins, this fails: then provide an enforced SROS2 setup."""
    fastdds = _library('libfastrtps')
    for plugin in (b'builtin.PKI-DH', b'builtin.Access-Permissions', b'builtin.AES-GCM-GMAC'):
        assert plugin not in fastdds, plugin
    assert b'but security is disabled' in fastdds  # its message for a secured peer's tokens
    rmw = _library('librmw_fastrtps_shared_cpp')
    assert b"This Fast DDS version doesn't have the security libraries" in rmw


def test_a_node_asked_for_enforced_security_refuses_to_start(graph, tmp_path):
    enclave = tmp_path / 'keystore' / 'enclaves' / 'catheter'
    enclave.mkdir(parents=True)
    for name in ('identity_ca.cert.pem', 'cert.pem', 'key.pem', 'permissions_ca.cert.pem',
                 'governance.p7s', 'permissions.p7s'):
        (enclave / name).write_text('placeholder: the middleware refuses before reading it\n')
    node = graph.start('sim_node', ros_args=['--enclave', '/catheter'], expect_exit=True, env={
        'ROS_SECURITY_KEYSTORE': str(tmp_path / 'keystore'), 'ROS_SECURITY_ENABLE': 'true',
        'ROS_SECURITY_STRATEGY': 'Enforce'})
    assert node.wait(timeout=60.0) != 0
    assert "doesn't have the security libraries" in node.output()


def _read(path, topic, since=-float('inf')):
    return [(t, v) for t, name, v in observer.read(path) if name == topic and t > since]


def _wait(graph, condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        graph.check_alive()
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}\n{graph.report()}')
        time.sleep(0.05)


def _robot_and_intruder(graph, hosts, tmp_path, robot_env, tag):
    """sim_node + kinematics_node + an observer in the robot namespace, the intruder in the other."""
    robot = hosts.prefix(hosts.robot)
    seen, stolen = tmp_path / f'robot-{tag}.jsonl', tmp_path / f'intruder-{tag}.jsonl'
    graph.start('sim_node', params={'rate': 50.0}, name=f'sim_node-{tag}', prefix=robot, env=robot_env)
    graph.start('kinematics_node', params={'rate': 50.0}, name=f'kinematics_node-{tag}', prefix=robot,
                env=robot_env)
    graph.start(sys.executable, args=[observer.__file__, str(seen), 'joint_states', 'rack_command'],
                name=f'observer-{tag}', prefix=robot, env=robot_env)
    _wait(graph, lambda: _read(seen, 'rack_command'), 30.0, 'the robot running')
    # the most open settings an intruder can choose, and the robot's address
    intruder_env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': ROBOT_ADDRESS,
                    'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    intruder = graph.start(sys.executable, args=[str(INTRUDER), str(stolen)], name=f'intruder-{tag}',
                           prefix=hosts.prefix(hosts.operator), env=intruder_env)
    return seen, stolen, intruder


def _moved(seen, since):
    samples = [v for _, v in _read(seen, 'joint_states', since)]
    return float(np.ptp(np.array(samples), axis=0).max()) if len(samples) > 1 else 0.0


def test_by_default_a_node_on_another_host_can_neither_read_joint_states_nor_publish_tip_velocity(
        two_hosts, graph, tmp_path):
    # What a user gets who sets nothing: catheter_common.discovery.apply_discovery_default decides.
    default_env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': '', 'ROS_STATIC_PEERS': ''}
    seen, stolen, intruder = _robot_and_intruder(graph, two_hosts, tmp_path, default_env, 'default')
    started = time.monotonic()
    time.sleep(WATCH)
    assert _read(stolen, 'reach'), 'the intruder did not run'
    assert not _read(stolen, 'joint_states'), 'an intruder read joint_states'
    assert all(r['tip_velocity_subscribers'] == 0 and r['joint_states_publishers'] == 0
               for _, r in _read(stolen, 'reach')), 'an intruder found the graph'
    assert _moved(seen, started) == 0.0, 'the racks moved'
    graph.kill(intruder)

    # Positive control: the robot opts in to the link; the same intruder now reads and steers.
    for process in list(graph.processes):
        graph.stop(process)
    seen, stolen, intruder = _robot_and_intruder(graph, two_hosts, tmp_path,
                                                 dds_environment(OPERATOR_ADDRESS), 'opted-in')
    started = time.monotonic()
    _wait(graph, lambda: _read(stolen, 'joint_states'), 20.0, 'the intruder reading an opted-in robot')
    _wait(graph, lambda: _moved(seen, started) > 1e-5, 20.0, 'the intruder steering an opted-in robot')


def _udp_addresses(pid):
    """Local IPv4 addresses of the UDP sockets process ``pid`` holds (from /proc/net/udp)."""
    inodes = set()
    for fd in Path(f'/proc/{pid}/fd').iterdir():
        target = os.readlink(fd) if fd.is_symlink() else ''
        if target.startswith('socket:['):
            inodes.add(target[len('socket:['):-1])
    addresses = set()
    for line in Path(f'/proc/{pid}/net/udp').read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            address = bytes.fromhex(fields[1].split(':')[0])[::-1]  # little-endian hex
            addresses.add('.'.join(str(b) for b in address))
    return addresses


def test_by_default_a_node_binds_only_loopback_and_uses_no_shared_memory(graph, probe):
    """The loopback profile, not rmw_fastrtps's LOCALHOST: that one binds 0.0.0.0 and adds
    shared memory, whose publish() blocks while it opens the port of a peer that just
    started or died (stalls of 0.3-2 s that tripped the servos' watchdog)."""
    node = graph.start('sim_node', params={'rate': 50.0},
                       env={'ROS_AUTOMATIC_DISCOVERY_RANGE': '', 'ROS_STATIC_PEERS': ''})
    probe.wait_for_publishers('joint_states', timeout=30.0)  # discovered: its transports are up
    assert _udp_addresses(node.pid) == {'127.0.0.1'}
    shared = [line for line in Path(f'/proc/{node.pid}/maps').read_text().splitlines()
              if '/dev/shm/fastrtps' in line]  # Fast DDS's segments and ports
    assert not shared, shared[:3]


# How each ROS entry point is started for a few seconds (dxl_emulator is no ROS node).
def _entry_points():
    scripts = {}
    for setup in sorted(REPOSITORY.glob('catheter_*/setup.py')):
        for name, target in re.findall(r"'(\w+) = ([\w.]+:\w+)'", setup.read_text()):
            scripts[name] = target
    return scripts


def test_every_entry_point_takes_the_domain_as_a_parameter_and_the_docs_say_so(graph, probe, tmp_path):
    scripts = _entry_points()
    assert {'kinematics_node', 'driver_node', 'joystick_node', 'sim_node'} <= set(scripts)
    link, control = str(tmp_path / 'ttyDXL'), str(tmp_path / 'dxl.sock')
    graph.start('dxl_emulator', args=['--link', link, '--control', control], name='dxl_emulator',
                ready=(link, control))
    primary, secondary = os.openpty()  # keyboard_node reads a terminal
    golden = REPOSITORY / 'tests' / 'replay' / 'golden' / 'tip_mode'
    operator = make_site(tmp_path / 'site', {'robot': ['127.0.0.1'], 'operator': []}).hosts['operator']
    with socket.socket() as unused:   # a port no robot listens on
        unused.bind(('127.0.0.1', 0))
        no_robot = f'tls/127.0.0.1:{unused.getsockname()[1]}'
    how = {  # entry point: (arguments before --domain-id, parameters, node name)
        'kinematics_node': ([], {}, 'kinematics_node'),
        'driver_node': ([], {'port': link, 'calibration_file': str(tmp_path / 'c.yaml')}, 'driver_node'),
        'joystick_node': ([], {'device': str(tmp_path / 'no_pad')}, 'joystick_node'),
        'keyboard_node': ([], {}, 'keyboard_node'),
        'sim_node': ([], {}, 'sim_node'),
        'task_node': ([], {}, 'task_node'),
        'scripted_operator': ([], {}, 'scripted_operator'),
        'navigator_node': ([], {}, 'navigator'),
        'bag_record': (['-o', str(tmp_path / 'bag')], {}, 'bag_record'),
        'catheter_console': (['--port', '0'], {}, 'catheter_console'),   # any free port: on loopback
        'bag_play': ([str(golden), '--start-paused'], {}, 'bag_play'),
        # no tip_pose comes (sim_node's kinematic backend): it waits, and drives nothing
        'calibrate_transmission': (['--timeout', '300'], {}, 'calibrate_transmission'),
        # an operator's link to a robot that never answers: it waits, and relays nothing
        'link_node': ([], {'role': 'operator', 'endpoint': no_robot, 'tls_ca': str(operator.ca),
                           'tls_certificate': str(operator.certificate), 'tls_key': str(operator.key)},
                      'link_node'),
    }
    # the servos' side of the wire; make eval and the scene importer run no ROS
    not_ros = {'dxl_emulator', 'catheter_eval', 'import_scene', 'make_certs'}
    heavy = {'catheter_demo', 'catheter_handle'}  # start a whole graph: their --help must offer --domain-id
    assert set(scripts) == set(how) | not_ros | heavy, 'a new entry point: say here how to start it'

    # The environment names another domain: --domain-id must win.
    other_domain, lock = DomainAllocator().acquire()
    try:
        for name, (args, params, _) in how.items():
            graph.start(name, args=[*args, '--domain-id', str(graph.domain_id)], params=params, name=name,
                        env={'ROS_DOMAIN_ID': str(other_domain)},
                        stdin=secondary if name == 'keyboard_node' else subprocess.DEVNULL)
        expected = {node for _, _, node in how.values()}
        probe.wait_until(lambda: expected <= set(probe.node.get_node_names()), 60.0,
                         f'nodes {sorted(expected)} in domain {graph.domain_id} '
                         f'(seen: {sorted(probe.node.get_node_names())})')
    finally:
        lock.close()
        os.close(secondary)
        os.close(primary)
    for name in sorted(heavy):
        usage = subprocess.run([str(Path(sys.executable).parent / name), '--help'],
                               capture_output=True, text=True, timeout=60)
        assert '--domain-id' in usage.stdout, name

    operations = (REPOSITORY / 'docs' / 'operations.md').read_text()
    security = operations[operations.index('## Security'):]
    assert '--domain-id N' in security and 'every entry point' in security
