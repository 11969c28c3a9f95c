"""The link's decisions, without rclpy or Zenoh: heartbeats and which commands pass.

- ``PeerWatch``: the other side's heartbeat; lost after ``timeout`` without one.
- ``CommandGate``: on the robot's side, the commands that may reach its graph:
  none while the operator is lost, none for a command timeout after a loss
  (so kinematics_node has certainly timed out and its re-arm rule applies: the
  operator presses afresh after any loss, however short), and none older than
  the command timeout when it arrives (counted).

Every time is in seconds: ``now`` from the caller's steady clock, stamps
from the sending node's clock (compared with the receiving node's, so the two
hosts' clocks must be synchronised, as the command timeout already assumes).
"""

import dataclasses
import struct

# What travels beside each relayed sample (a Zenoh attachment), and each
# heartbeat: the sender's clock when it sent it, ns, and a sequence number.
_ENVELOPE = struct.Struct('<qQ')


def envelope(stamp_ns, sequence):
    return _ENVELOPE.pack(int(stamp_ns), int(sequence))


def open_envelope(data):
    """(stamp ns, sequence) of an envelope; ValueError for anything else."""
    if data is None or len(data) != _ENVELOPE.size:
        raise ValueError(f'an envelope is {_ENVELOPE.size} bytes, got {None if data is None else len(data)}')
    return _ENVELOPE.unpack(data)


class PeerWatch:
    """Whether the other side is there: alive from a heartbeat until ``timeout`` without one."""

    def __init__(self, timeout):
        self.timeout = timeout
        self.alive = False
        self.last_heard = None   # steady s
        self.losses = 0
        self.offset = None       # s, our clock minus its stamp at arrival: skew plus delay
        self.silence = None      # s without a heartbeat when the last loss was seen

    def heard(self, now, stamp_offset=None):
        """A heartbeat arrived; True if that brings the peer back (or for the first time)."""
        self.last_heard = now
        if stamp_offset is not None:
            self.offset = stamp_offset
        came_back, self.alive = not self.alive, True
        return came_back

    def check(self, now):
        """True once, when the peer has just been lost (no heartbeat within ``timeout``)."""
        if self.alive and now - self.last_heard > self.timeout:
            self.alive = False
            self.silence = now - self.last_heard
            self.losses += 1
            return True
        return False


@dataclasses.dataclass
class CommandCounts:
    relayed: int = 0
    stale: int = 0        # older than the command timeout when they arrived
    while_lost: int = 0   # arrived while the operator was lost or just back


class CommandGate:
    """Which commands from the operator may reach the robot's graph."""

    def __init__(self, command_timeout):
        self.command_timeout = command_timeout
        self.counts = CommandCounts()
        self._open = False
        self._closed_until = -float('inf')

    def operator_lost(self, now):
        self._open = False
        self._closed_until = now + self.command_timeout

    def operator_back(self):
        self._open = True

    @property
    def is_open(self):
        return self._open

    def admit(self, now, age):
        """Whether a command that is ``age`` s old (our clock minus its stamp) passes, counted."""
        if not self._open or now < self._closed_until:
            self.counts.while_lost += 1
            return False
        if age > self.command_timeout:
            self.counts.stale += 1
            return False
        self.counts.relayed += 1
        return True
