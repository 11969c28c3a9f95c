"""Two "hosts" on one machine: two network namespaces joined by a veth pair (needs root).

Each namespace has its loopback up and one end of the link; processes run in one with
``ip netns exec NAME`` (the ``prefix`` of ProcessGroup.start). Names are unique per use,
so parallel runs never meet, and ``delete()`` removes everything (the veth pair goes with
its namespaces, and with them every impairment).

Impairments of a link that stays up (this kernel has no netem qdisc): random loss and a
blackout are nftables rules in each namespace's output hook on its end of the link (one
table per namespace: each drops what leaves it, so each direction has its own rule); a
throttle is a token-bucket (tbf) qdisc on each end. The tests install nothing: ``nft``
comes from Debian's nftables package, which ``.ci/run`` installs where it is missing.
"""

import functools
import itertools
import json
import os
import shutil
import subprocess
import time

OPERATOR_ADDRESS = '10.77.0.1'
ROBOT_ADDRESS = '10.77.0.2'
IMPAIR_TABLE = 'catheter_impair'  # the nftables table of the loss and blackout rules, per namespace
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


NFT_PACKAGE = 'nftables'        # the Debian package of the nft command


@functools.cache
def find_nft():
    """The path of ``nft``, or None (looked up once: every impairment runs it)."""
    return shutil.which('nft') or next((p for p in ('/usr/sbin/nft', '/sbin/nft') if os.access(p, os.X_OK)),
                                       None)


def cannot_impair_links():
    """Why links cannot be impaired here (a reason to skip), or None."""
    return cannot_create_namespaces() or (
        None if find_nft() else f"no 'nft' command (apt-get install {NFT_PACKAGE}; .ci/run installs it)")


def _nft():
    found = find_nft()
    if found is None:
        raise RuntimeError(f"no 'nft' command: apt-get install {NFT_PACKAGE}")
    return found


class TwoHosts:
    """An operator namespace and a robot namespace, linked by veth ``op`` <-> ``robot``."""

    def __init__(self):
        tag = f'{os.getpid()}-{next(_serial)}'
        self.operator, self.robot = f'catheter-op-{tag}', f'catheter-robot-{tag}'
        self.operator_link, self.robot_link = 'veth-op', 'veth-robot'
        self.created = []
        self.loss = (0, 0)  # % dropped (to the robot, to the operator)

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

    # -- impairments of a link that stays up ------------------------------

    def _ends(self):
        """(namespace, its end of the link) for each direction: what leaves that end."""
        return ((self.operator, self.operator_link), (self.robot, self.robot_link))

    def _nft(self, namespace, script):
        result = subprocess.run([*self.prefix(namespace), _nft(), '-f', '-'], input=script,
                                capture_output=True, text=True, timeout=10)
        if result.returncode != 0:
            raise RuntimeError(f'nft in {namespace}: {result.stderr.strip()}\n{script}')

    def _drop(self, namespace, link, rule):
        """Replace this namespace's impairment table: ``rule`` (an nft statement, or None) on
        packets leaving by ``link``. One transaction: the old rule never overlaps the new."""
        script = f'table inet {IMPAIR_TABLE} {{}}\ndelete table inet {IMPAIR_TABLE}\n'
        if rule:
            script += (f'table inet {IMPAIR_TABLE} {{\n  chain output {{\n'
                       f'    type filter hook output priority 0; policy accept;\n'
                       f'    oifname "{link}" {rule}\n  }}\n}}\n')
        self._nft(namespace, script)

    def set_loss(self, percent, to_robot=None):
        """Drop ``percent`` % of the packets at random, each way (``to_robot``: that
        direction's own percentage); 0 removes the loss. Whole percents, 0-100."""
        percents = (percent if to_robot is None else to_robot, percent)
        for (namespace, link), share in zip(self._ends(), percents):
            share = int(share)
            if not 0 <= share <= 100:
                raise ValueError(f'loss {share} % is not in [0, 100]')
            self._drop(namespace, link, f'numgen random mod 100 < {share} counter drop' if share else None)
        self.loss = percents

    def dropped(self):
        """Packets the loss or blackout rules dropped so far, (to the robot, to the operator)."""
        counts = []
        for namespace, _ in self._ends():
            result = subprocess.run([*self.prefix(namespace), _nft(), 'list', 'table', 'inet',
                                     IMPAIR_TABLE], capture_output=True, text=True, timeout=10)
            packets = [int(word) for line in result.stdout.splitlines() if 'counter packets' in line
                       for word in [line.split('counter packets')[1].split()[0]]]
            counts.append(sum(packets))
        return tuple(counts)

    def blackout(self, seconds):
        """Drop every packet both ways for ``seconds`` (the link stays up: no carrier loss,
        unlike ``cut``), then restore the loss set before. Returns (start, end), monotonic s."""
        for namespace, link in self._ends():
            self._drop(namespace, link, 'counter drop')
        start = time.monotonic()
        time.sleep(seconds)
        end = time.monotonic()
        self.set_loss(self.loss[1], to_robot=self.loss[0])
        return start, end

    def throttle(self, rate='128kbit', burst_bytes=2000, latency=0.5):
        """A token bucket on each end: at most ``rate`` (tc units) each way, bursts of
        ``burst_bytes``; a packet waits in the queue up to ``latency`` s, beyond that it is
        dropped (queueing delay, then loss). ``rate=None`` removes it."""
        for namespace, link in self._ends():
            if rate is None:
                subprocess.run([*self.prefix(namespace), 'tc', 'qdisc', 'del', 'dev', link, 'root'],
                               capture_output=True, timeout=10)
                continue
            result = subprocess.run([*self.prefix(namespace), 'tc', 'qdisc', 'replace', 'dev', link, 'root',
                                     'tbf', 'rate', rate, 'burst', str(burst_bytes),
                                     'latency', f'{latency * 1000:g}ms'],
                                    capture_output=True, text=True, timeout=10)
            if result.returncode != 0:
                raise RuntimeError(f'tc tbf on {link} in {namespace}: {result.stderr.strip()}')

    def sent(self):
        """(bytes, packets) each end has put on the link so far (what a rule dropped not
        included), (to the robot, to the operator)."""
        counts = []
        for namespace, link in self._ends():
            result = subprocess.run(['ip', '-n', namespace, '-j', '-s', 'link', 'show', 'dev', link],
                                    capture_output=True, text=True, timeout=10)
            tx = json.loads(result.stdout)[0]['stats64']['tx']
            counts.append((int(tx['bytes']), int(tx['packets'])))
        return tuple(counts)

    def _throttle_stats(self, word):
        counts = []
        for namespace, link in self._ends():
            result = subprocess.run([*self.prefix(namespace), 'tc', '-s', 'qdisc', 'show', 'dev', link],
                                    capture_output=True, text=True, timeout=10)
            words = result.stdout.replace('(', ' ').replace(',', ' ').split()
            counts.append(int(words[words.index(word) + 1]) if 'tbf' in words and word in words else 0)
        return tuple(counts)

    def throttle_drops(self):
        """Packets the throttle dropped so far, (to the robot, to the operator)."""
        return self._throttle_stats('dropped')

    def throttle_sent(self):
        """Bytes the throttle let through so far, (to the robot, to the operator)."""
        return self._throttle_stats('Sent')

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
