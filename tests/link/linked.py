"""Two link_nodes for the tests: a throwaway site of certificates, each side's parameters, and
a probe spun in the background (a test waits on one side while the other side's probe answers).

On loopback the two "hosts" are two ROS domains on this machine (DDS stays on each, as between
two hosts); tests/link/test_link_two_hosts.py puts them in two network namespaces instead.
"""

import threading
from pathlib import Path

from catheter_link.certs import make_site

HEARTBEAT_PERIOD = 0.05   # s, link_node's default
COMMAND_TIMEOUT = 0.2     # s, link_node's and kinematics_node's default


def make_test_site(directory, robot_address='127.0.0.1'):
    """A CA and robot, operator, viewer and outsider (same CA, allowed nothing) certificates, and a
    second, foreign site whose operator certificate the robot must refuse."""
    directory = Path(directory)
    site = make_site(directory / 'site', {'robot': [robot_address], 'operator': [], 'viewer': [],
                                          'outsider': []})
    foreign = make_site(directory / 'foreign', {'operator': []})
    return site, foreign


def link_params(role, files, endpoint, **extra):
    """link_node's parameters for ``role`` with the certificate files of one host."""
    return {'role': role, 'endpoint': endpoint, 'tls_ca': str(files.ca),
            'tls_certificate': str(files.certificate), 'tls_key': str(files.key), **extra}


class BackgroundSpin:
    """Spins a probe's executor on a thread until ``stop()``: its services answer, its
    subscriptions collect, while the test waits on another probe."""

    def __init__(self, probe):
        self.probe, self._stop = probe, threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set() and self.probe.context.ok():
            self.probe.executor.spin_once(timeout_sec=0.05)

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5.0)
