"""Two "hosts" on one machine: two network namespaces joined by a veth pair (needs root).

Each namespace has its loopback up and one end of the link; processes run in one with
``ip netns exec NAME`` (the ``prefix`` of ProcessGroup.start). Names are unique per use,
so parallel runs never meet, and ``delete()`` removes everything (the veth pair goes with
its namespaces).
"""

import itertools
import os
import shutil
import subprocess

OPERATOR_ADDRESS = '10.77.0.1'
ROBOT_ADDRESS = '10.77.0.2'
_serial = itertools.count()


def cannot_create_namespaces():
    """Why namespaces cannot be made here (a reason to skip), or None."""
    if os.geteuid() != 0:
        return 'network namespaces need root (CI runs as root)'
    if shutil.which('ip') is None:
        return "no 'ip' command (apt-get install iproute2)"
    return None


def _ip(*args):
    result = subprocess.run(['ip', *args], capture_output=True, text=True, timeout=10)
    if result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")


class TwoHosts:
    """An operator namespace and a robot namespace, linked by veth ``op`` <-> ``robot``."""

    def __init__(self):
        tag = f'{os.getpid()}-{next(_serial)}'
        self.operator, self.robot = f'catheter-op-{tag}', f'catheter-robot-{tag}'
        self.operator_link, self.robot_link = 'veth-op', 'veth-robot'
        self.created = []

    def create(self):
        try:
            for name in (self.operator, self.robot):
                _ip('netns', 'add', name)
                self.created.append(name)
                _ip('-n', name, 'link', 'set', 'lo', 'up')
            # made inside the namespaces at once: no name of ours ever appears on the host
            _ip('link', 'add', self.operator_link, 'netns', self.operator, 'type', 'veth',
                'peer', 'name', self.robot_link, 'netns', self.robot)
            for name, link, address in ((self.operator, self.operator_link, OPERATOR_ADDRESS),
                                        (self.robot, self.robot_link, ROBOT_ADDRESS)):
                _ip('-n', name, 'addr', 'add', f'{address}/24', 'dev', link)
                _ip('-n', name, 'link', 'set', link, 'up')
                # multicast discovery (SUBNET) needs a route: the link is this host's only one
                _ip('-n', name, 'route', 'add', '224.0.0.0/4', 'dev', link)
        except BaseException:
            self.delete()
            raise
        return self

    @staticmethod
    def prefix(namespace):
        return ['ip', 'netns', 'exec', namespace]

    def cut(self):
        """Unplug the cable: the operator's end goes down (and the robot's loses its carrier)."""
        _ip('-n', self.operator, 'link', 'set', self.operator_link, 'down')

    def restore(self):
        _ip('-n', self.operator, 'link', 'set', self.operator_link, 'up')

    def delete(self):
        for name in reversed(self.created):
            subprocess.run(['ip', 'netns', 'delete', name], capture_output=True, timeout=10)
        self.created.clear()


def dds_environment(peer_address):
    """Discovery limited to the link: multicast on its subnet (each namespace has no other
    link) and the named peer by unicast, over UDP only.

    Fast DDS's shared-memory transport would cross namespaces (one /dev/shm), and a cut
    link would then not cut anything; UDPv4 only makes the link the only way.
    """
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_STATIC_PEERS': peer_address,
            'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
