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


def test_demo_on_a_scene_of_two_accesses_runs_a_session_per_recommended_access(tmp_path):
    """The aneurysm scene with a graft, on the kinematic backend (quick: no physics): the planner's line per
    target, a session from the access it recommends (the aorta, from above) with its own folder, the nodes
    given that session's targets, and the summary over every access with its exit code."""
    demo = Path(sys.executable).parent / 'catheter_demo'
    result = subprocess.run([str(demo), '--scene', 'aaa_fevar', '--backend', 'kinematic', '--no-console',
                             '--output-dir', str(tmp_path), '--timeout', '60'],
                            capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    out = result.stdout
    assert 'left_renal: from above (the aorta access)' in out, out[-3000:] + result.stderr[-3000:]
    assert 'session 1/1: access aorta (from above), targets left_renal, right_renal, superior_mesenteric' in out
    assert 'summary over every access' in out
    assert result.returncode == (0 if 'every target reached that an access reaches' in out else 1), out[-3000:]
    session = tmp_path / 'aorta'
    assert (session / 'session.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert (session / 'session_bag').is_dir()
    parameters = (session / 'logs' / 'task_node.params.yaml').read_text()
    assert 'targets: left_renal,right_renal,superior_mesenteric' in parameters
