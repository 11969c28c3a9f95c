"""`make demo` (catheter_demo): the whole graph on the simulator (or the driver on the
servo emulator), headless, in bounded time.

Each run must reach every target (on the simulator: the physics backend,
inside the lumen), and leave a readable figure and a bag that an
independent reader (rosbags) opens with the session's messages. The physics run
starts the operator's console too, on a free port (two demo tests at a time
never meet on 8080), and prints its URL; the others leave it out. No run
names a ROS domain: each demo holds the default one or the next free one
(catheter_bringup.graph.hold_graph_domain), so two at a time never meet either.
"""

import subprocess
import sys
from pathlib import Path

import matplotlib.image
import pytest
from rosbags.highlevel import AnyReader

pytestmark = pytest.mark.processes


@pytest.mark.parametrize('scene, hardware', [('cranial_phantom', 'sim'), ('rings', 'sim'),
                                             ('cranial_phantom', 'emulator')])
def test_demo_reaches_every_target_headless(tmp_path, scene, hardware):
    demo = Path(sys.executable).parent / 'catheter_demo'
    console = ['--console-port', '0'] if (scene, hardware) == ('cranial_phantom', 'sim') else ['--no-console']
    result = subprocess.run([str(demo), '--scene', scene, '--hardware', hardware, *console,
                             '--output-dir', str(tmp_path), '--timeout', '120'],
                            capture_output=True, text=True, timeout=170, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert 'every target reached' in result.stdout
    assert ('console: http://127.0.0.1:' in result.stdout) == (console[0] == '--console-port'), result.stdout

    figure = tmp_path / 'session.png'
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert matplotlib.image.imread(figure).shape[0] > 100

    with AnyReader([tmp_path / 'session_bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    topics = ['/bend_velocity', '/rack_command', '/joint_states', '/catheter_state']
    if hardware == 'sim':   # the physics backend, the demo's default
        topics += ['/tip_pose', '/backbone', '/contact_state']
        assert 'wall (N)' in result.stdout          # the summary's largest wall force per target
    for topic in topics:
        assert counts.get(topic, 0) > 100, counts
