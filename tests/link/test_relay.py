"""catheter_link.relay without ROS, Zenoh or a clock: the envelope, PeerWatch and CommandGate.

Every time is a number the test hands in. Where a property compares sums of times (the heartbeat's
bound), the times are whole ticks of 1/2048 s, so that every sum is exact in floating point and a
bound is checked as written, with no tolerance.
"""

import struct
import subprocess
import sys

import pytest
from hypothesis import given, settings, strategies as st

from catheter_link.relay import CommandGate, PeerWatch, envelope, open_envelope
from catheter_link.session_config import heartbeat_timeout

INT64 = st.integers(-2**63, 2**63 - 1)
UINT64 = st.integers(0, 2**64 - 1)
TICK = 1.0 / 2048   # s: a power of two, so tick counts times it add up exactly

COMMAND_TIMEOUT = 0.2


# --- the envelope -------------------------------------------------------------------------------

@given(INT64, UINT64)
def test_an_envelope_opens_to_its_stamp_and_sequence(stamp_ns, sequence):
    data = envelope(stamp_ns, sequence)
    assert len(data) == 16
    assert open_envelope(data) == (stamp_ns, sequence)
    assert open_envelope(bytearray(data)) == (stamp_ns, sequence)   # what a Zenoh attachment may hand over


def test_an_envelope_takes_a_float_stamp_as_whole_nanoseconds():
    assert open_envelope(envelope(1.9e9, 7.0)) == (1_900_000_000, 7)


@given(st.binary().filter(lambda data: len(data) != 16))
def test_anything_but_sixteen_bytes_is_refused(data):
    with pytest.raises(ValueError, match=rf'^an envelope is 16 bytes, got {len(data)}$'):
        open_envelope(data)


def test_a_missing_attachment_is_refused():
    with pytest.raises(ValueError, match='^an envelope is 16 bytes, got None$'):
        open_envelope(None)


@pytest.mark.parametrize('stamp_ns, sequence', [(2**63, 0), (0, -1), (0, 2**64)])
def test_a_stamp_or_sequence_out_of_range_is_not_packed(stamp_ns, sequence):
    with pytest.raises(struct.error):
        envelope(stamp_ns, sequence)


# --- PeerWatch ----------------------------------------------------------------------------------

@settings(deadline=None)
@given(period_ticks=st.integers(10, 2048).map(lambda n: 2 * n),   # 10 ms to 2 s, its half whole ticks
       first_beat=st.integers(0, 4096),
       beats=st.integers(1, 50),
       check_phase=st.integers(0, 2047))
def test_a_loss_is_seen_within_two_periods_checked_every_half_period(period_ticks, first_beat, beats,
                                                                     check_phase):
    # heartbeats every period until the loss; link_node checks every half period, at any phase
    period, half = period_ticks * TICK, period_ticks // 2
    watch = PeerWatch(heartbeat_timeout(period))
    beat_ticks = [first_beat + k * period_ticks for k in range(beats)]
    check_ticks = range(check_phase % half, beat_ticks[-1] + 3 * period_ticks, half)
    events = sorted([(t, 'beat') for t in beat_ticks] + [(t, 'check') for t in check_ticks])  # a beat first at a tie
    seen = []
    for tick, kind in events:
        if kind == 'beat':
            watch.heard(tick * TICK)
        elif watch.check(tick * TICK):
            seen.append(tick * TICK)
    last_beat = beat_ticks[-1] * TICK
    assert len(seen) == 1, seen                      # no false loss while the beats came, and one loss
    assert 1.5 * period < seen[0] - last_beat <= 2 * period
    assert watch.silence == seen[0] - last_beat
    assert watch.losses == 1 and not watch.alive


def test_a_loss_is_counted_once_and_each_new_loss_again():
    watch = PeerWatch(heartbeat_timeout(0.25))       # 0.375 s
    assert not watch.check(0.0)                      # never heard: nothing to lose
    assert watch.heard(1.0) is True                  # the first heartbeat brings it
    assert watch.heard(1.25) is False
    assert not watch.check(1.625)                    # exactly the timeout: not yet
    assert watch.check(1.75) is True
    assert [watch.check(t) for t in (2.0, 3.0, 9.0)] == [False, False, False]
    assert watch.losses == 1
    assert watch.heard(10.0) is True and watch.alive  # back
    assert watch.check(10.5) is True
    assert watch.losses == 2


def test_the_offset_is_the_last_heartbeats_and_the_silence_the_last_losss():
    watch = PeerWatch(heartbeat_timeout(0.25))
    assert watch.offset is None and watch.silence is None
    watch.heard(1.0, stamp_offset=0.004)
    watch.heard(1.25, stamp_offset=-0.002)           # skew plus delay: negative when our clock is behind
    watch.heard(1.5)                                 # a heartbeat without an offset keeps the last
    assert watch.offset == -0.002
    watch.check(2.0)
    assert watch.silence == 0.5
    watch.heard(3.0)
    watch.check(4.25)
    assert watch.silence == 1.25
    assert watch.last_heard == 3.0


# --- CommandGate --------------------------------------------------------------------------------

def test_the_gate_is_closed_until_the_operator_is_first_heard():
    gate = CommandGate(COMMAND_TIMEOUT)
    assert not gate.is_open
    assert not gate.admit(0.0, 0.0)
    gate.operator_back()
    assert gate.is_open and gate.admit(0.1, 0.0)
    assert gate.counts.while_lost == 1 and gate.counts.relayed == 1


def test_closed_while_lost():
    gate = CommandGate(COMMAND_TIMEOUT)
    gate.operator_back()
    gate.operator_lost(10.0)
    assert not gate.is_open
    assert [gate.admit(t, 0.0) for t in (10.0, 10.5, 60.0)] == [False, False, False]
    assert gate.counts.while_lost == 3


def test_a_short_loss_keeps_the_gate_closed_a_command_timeout_after_it_was_seen():
    # back before a command timeout: kinematics_node may not have timed out yet, so nothing
    # passes until it certainly has (the last command it took came before the loss was seen)
    gate = CommandGate(COMMAND_TIMEOUT)
    gate.operator_back()
    gate.operator_lost(10.0)
    gate.operator_back()
    assert gate.is_open
    assert not gate.admit(10.05, 0.0)
    assert not gate.admit(10.0 + COMMAND_TIMEOUT - 1e-6, 0.0)
    assert gate.admit(10.0 + COMMAND_TIMEOUT, 0.0)
    assert (gate.counts.while_lost, gate.counts.relayed) == (2, 1)


def test_back_after_a_long_loss_the_gate_opens_at_once():
    gate = CommandGate(COMMAND_TIMEOUT)
    gate.operator_back()
    gate.operator_lost(10.0)
    assert not gate.admit(11.0, 0.0)
    gate.operator_back()
    assert gate.admit(11.0, 0.0)


@given(lost=st.integers(0, 10_000), back=st.integers(0, 1_000), command=st.integers(0, 2_000))
def test_no_command_passes_before_the_operator_is_back_and_a_timeout_after_the_loss(lost, back, command):
    gate = CommandGate(COMMAND_TIMEOUT)
    gate.operator_back()
    lost_at, back_at = lost * TICK, (lost + back) * TICK
    now = lost_at + command * TICK
    gate.operator_lost(lost_at)
    if now >= back_at:
        gate.operator_back()
    admitted = gate.admit(now, 0.0)
    assert admitted == (now >= back_at and now >= lost_at + COMMAND_TIMEOUT)


def test_a_command_older_than_the_timeout_is_dropped_and_counted():
    gate = CommandGate(COMMAND_TIMEOUT)
    gate.operator_back()
    assert gate.admit(1.0, COMMAND_TIMEOUT)          # as old as the timeout: kinematics_node takes it too
    assert not gate.admit(1.0, COMMAND_TIMEOUT + 1e-6)
    assert gate.admit(1.0, -0.05)                    # from the future: the clocks' skew, not staleness
    assert gate.counts == type(gate.counts)(relayed=2, stale=1, while_lost=0)


def test_a_command_while_lost_counts_as_while_lost_however_old():
    gate = CommandGate(COMMAND_TIMEOUT)
    gate.operator_back()
    gate.operator_lost(1.0)
    assert not gate.admit(1.1, 5.0)
    assert (gate.counts.while_lost, gate.counts.stale) == (1, 0)


def test_the_link_s_logic_needs_no_rclpy():
    # tests/packaging lists each module's own imports; this checks what they pull in, transitively
    code = ('import sys, catheter_link.relay, catheter_link.session_config, catheter_link.contract, '
            'catheter_link.certs, catheter_common.tls; sys.exit("rclpy" in sys.modules)')
    assert subprocess.run([sys.executable, '-c', code], timeout=60).returncode == 0
