"""The console's token is a credential: no parameter, parameter event, log line, diagnostic, bag, file of
the demo's output folder or command line of the demo's processes holds it.

In process: a console given its token by ``token_file`` and one given it by
``--token`` beside a listener of ``/parameter_events`` and ``/rosout`` in
the same context (whose endpoints match at once, so no event is missed).
As processes: ``catheter_demo`` with its console and ``--console-token-file``,
a short session on the kinematic backend, its processes' command lines read
while it runs, then every byte it printed and wrote, and every message of
its bag.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rcl_interfaces.msg import Log, ParameterEvent
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_parameter_events
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from catheter_console.console_node import ConsoleNode, parse_cli
from catheter_harness.waiting import wait_until

pytestmark = pytest.mark.processes

TOKEN = 'token-that-must-stay-secret-7f3a'
DEMO_TIMEOUT = 170.0   # s for the whole demo run (its session: 15 s; a busy 2-core machine starts it slowly)


def _token_file(directory):
    path = Path(directory) / 'console.token'
    path.write_text(TOKEN + '\n')
    path.chmod(0o600)
    return path


def test_the_token_is_in_no_parameter_parameter_event_or_log_line(context, tmp_path):
    listener = rclpy.create_node('token_listener', context=context)
    events, logs = [], []
    listener.create_subscription(ParameterEvent, '/parameter_events', events.append, qos_profile_parameter_events)
    listener.create_subscription(Log, '/rosout', logs.append, 100)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    overrides, token, _ = parse_cli(['catheter_console', '--port', '0', '--token', TOKEN])
    consoles = [ConsoleNode([Parameter('port', value=0), Parameter('token_file', value=str(_token_file(tmp_path)))],
                            context=context),
                ConsoleNode(overrides, token=token, context=context, namespace='second')]
    try:
        assert [c.token for c in consoles] == [TOKEN, TOKEN]   # each has it, from the file or --token
        assert not any(p.name == 'token' for p in overrides)

        def declared(node_name):
            return any(e.node == node_name and any(p.name == 'tls_ca' for p in e.new_parameters) for e in events)

        def heard():
            executor.spin_once(timeout_sec=0.1)
            return (declared('/catheter_console') and declared('/second/catheter_console')
                    and sum('console at' in log.msg for log in logs) == 2)
        wait_until(heard, 20.0, "both consoles' parameter events and URL lines")
        for message in events + logs:
            assert TOKEN.encode() not in serialize_message(message), message
        for console in consoles:
            values = [str(p.value) for p in console.get_parameters_by_prefix('').values()]
            assert not any(TOKEN in value for value in values), values
            assert TOKEN not in console.server.url()
    finally:
        for console in consoles:
            console.destroy_node()
        executor.shutdown()
        listener.destroy_node()


def _command_lines():
    """Every readable process's command line, as bytes."""
    lines = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                lines.append((entry / 'cmdline').read_bytes())
            except OSError:   # ended meanwhile, or not ours to read
                continue
    return lines


def test_the_demo_with_a_token_leaves_no_copy_of_it_anywhere(tmp_path):
    secret = tmp_path / 'secret'
    secret.mkdir(mode=0o700)
    token_file = _token_file(secret)
    output, printed = tmp_path / 'output', tmp_path / 'demo.out'   # the token file is outside the output folder
    demo = Path(sys.executable).parent / 'catheter_demo'
    with open(printed, 'wb') as out:
        process = subprocess.Popen([str(demo), '--scene', 'rings', '--backend', 'kinematic', '--console-port', '0',
                                    '--console-token-file', str(token_file), '--output-dir', str(output),
                                    '--timeout', '15'], stdout=out, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + DEMO_TIMEOUT
    scans_with_the_console = 0
    try:
        while process.poll() is None:
            assert time.monotonic() < deadline, f'the demo did not end within {DEMO_TIMEOUT} s'
            lines = _command_lines()
            assert not any(TOKEN.encode() in line for line in lines)
            scans_with_the_console += any(b'catheter_console' in line and b'--port' in line for line in lines)
            time.sleep(0.5)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)
    text = printed.read_text()
    assert process.returncode in (0, 1), text   # every ring or not: the session ran
    console_line, = [line for line in text.splitlines() if line.startswith('console: ')]
    assert console_line.startswith('console: http://127.0.0.1:') and str(token_file) in console_line, text
    assert scans_with_the_console >= 3, text   # the session's 15 s: about 30 scans

    files = [path for path in output.rglob('*') if path.is_file()]
    assert any(path.suffix == '.mcap' for path in files) and any(path.name == 'catheter_console.log' for path in files)
    for path in [printed, *files]:
        assert TOKEN.encode() not in path.read_bytes(), path
    # the bag's messages as recorded (a compressed chunk would hide them from a grep of the file)
    diagnostics = 0
    with AnyReader([output / 'session_bag']) as reader:
        for connection, _, raw in reader.messages():
            assert TOKEN.encode() not in raw, connection.topic
            diagnostics += connection.topic == '/diagnostics' and b'catheter_console: server' in raw
    assert diagnostics > 0   # the console's own diagnostics were in it
    assert oct(os.stat(token_file).st_mode & 0o777) == '0o600'   # read, never rewritten
