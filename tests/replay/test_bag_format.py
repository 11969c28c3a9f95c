"""The bag format helpers and the playback schedule, without a ROS graph."""

import json

import pytest
from geometry_msgs.msg import TwistStamped
from hypothesis import given, settings, strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from catheter_msgs.msg import BendVelocity, CatheterState, SegmentState
from catheter_bags.bag_format import (CONTRACT_TYPES, BagError, BagWriter, bag_info,
                                      deserialize, message_definitions_folder, offered_qos,
                                      read_messages, typestore)
from catheter_bags.playback import Playback

MS = 1_000_000


def test_catheter_msgs_definitions_hash_as_rosidl_generated_them():
    # The RIHS01 hash in a bag is computed from the .msg text we register; it
    # must be the one rosidl generated for the installed package.
    for path in sorted(message_definitions_folder().glob('*.msg')):
        name = f'catheter_msgs/msg/{path.stem}'
        generated = json.loads(path.with_suffix('.json').read_text())['type_hashes']
        expected = next(h['hash_string'] for h in generated if h['type_name'] == name)
        assert typestore().hash_rihs01(name) == expected


def _state(mode):
    state = CatheterState(mode=mode, active_limits=['segment_1.bend_angle'])
    state.commanded = [SegmentState(bend_angle=0.1, u=0.1, length=0.07)]
    state.header.stamp.sec = 3
    return state


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_written_payloads_read_back_unchanged(tmp_path, storage):
    messages = [('tip_velocity', TwistStamped()), ('joint_states', JointState(name=['rack_1'],
                                                                               position=[0.001])),
                ('catheter_state', _state('tip')), ('bend_velocity', BendVelocity(u_rate=[0.1, 0.2]))]
    # (serialised once: CDR padding bytes are not guaranteed to be the same twice)
    payloads = [serialize_message(m) for _, m in messages]
    with BagWriter(tmp_path / 'bag', storage, custom_data={'why': 'test'}) as writer:
        for topic, _ in messages:
            writer.add_topic(topic, CONTRACT_TYPES[topic], [offered_qos(1, 'reliable', 'volatile')])
        for i, ((topic, _), payload) in enumerate(zip(messages, payloads)):
            writer.write(topic, 1000 + i, payload)
    info = bag_info(tmp_path / 'bag')
    assert (info.start, info.end) == (1000, 1003)
    assert info.custom_data == {'why': 'test'}
    assert {t: i.msgtype for t, i in info.topics.items()} == {
        f'/{topic}': CONTRACT_TYPES[topic] for topic, _ in messages}
    read = list(read_messages(tmp_path / 'bag'))
    assert [m.payload for m in read] == payloads
    assert deserialize(read[2]).active_limits == ['segment_1.bend_angle']
    assert [m.topic for m in read_messages(tmp_path / 'bag', topics=['joint_states'])] == ['/joint_states']


def test_compressed_mcap_reads_in_the_mcap_library(tmp_path):
    with BagWriter(tmp_path / 'bag', compress=True) as writer:
        writer.add_topic('catheter_state', CONTRACT_TYPES['catheter_state'])
        writer.write('catheter_state', 5, serialize_message(_state('bend')))
    with open(tmp_path / 'bag' / 'bag.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        ((schema, channel, _, decoded),) = list(reader.iter_decoded_messages())
    assert (schema.encoding, channel.message_encoding) == ('ros2msg', 'cdr')
    assert decoded.mode == 'bend' and decoded.commanded[0].u == 0.1


def test_writer_refuses_what_it_cannot_write(tmp_path):
    (tmp_path / 'exists').mkdir()
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path / 'exists')
    with pytest.raises(BagError, match="storage 'rosbag1'"):
        BagWriter(tmp_path / 'a', storage='rosbag1')
    with pytest.raises(BagError, match='needs the mcap storage'):
        BagWriter(tmp_path / 'b', storage='sqlite3', compress=True)
    with BagWriter(tmp_path / 'c') as writer, pytest.raises(BagError, match='no known message'):
        writer.add_topic('x', 'nobody_msgs/msg/Nothing')
    with pytest.raises(BagError, match='no metadata.yaml'):
        bag_info(tmp_path)


# -- the playback schedule ------------------------------------------------------

class _Message:
    def __init__(self, log_time):
        self.log_time = log_time


def _play(times, start, end, step, rate, calls):
    """Run a Playback over ``times`` with advance() at wall times ``calls``; returns releases."""
    playback = Playback(lambda: [_Message(t) for t in sorted(times)], start, end, step, rate)
    releases = []
    for wall in calls:
        messages, clock = playback.advance(wall)
        releases.append(([m.log_time for m in messages], clock))
    return playback, releases


@settings(max_examples=60, deadline=None)
@given(times=st.lists(st.integers(0, 500 * MS), max_size=30),
       rate=st.sampled_from([0.5, 1.0, 2.0]),
       jitter=st.lists(st.floats(-0.004, 0.004), min_size=1, max_size=5))
def test_every_message_is_released_once_in_order_before_the_clock_passes_it(times, rate, jitter):
    start, end, step = 0, 500 * MS, 10 * MS
    period = step / 1e9 / rate
    calls = [1.0 + k * period + jitter[k % len(jitter)] * period * 10 for k in range(200)]
    calls = [max(1.0, c) for c in calls]
    calls[0] = 1.0
    calls.sort()
    calls.append(calls[-1] + 10.0)  # certainly past the end
    playback, releases = _play(times, start, end, step, rate, calls)
    released = [t for batch, _ in releases for t in batch]
    assert released == sorted(times)
    assert releases[0] == ([], start)  # the clock reads the start before anything arrives
    clock = start
    for batch, new_clock in releases[1:]:
        after = clock if new_clock is None else new_clock
        assert after >= clock                                     # the clock only moves forward
        assert after in (start, end) or after % step == 0         # on the step grid
        assert all(t <= after for t in batch)                     # before the clock passes them
        assert all(t > clock or t == start for t in batch)        # and not before they are due
        clock = after
    assert clock == end and playback.done


def test_steps_follow_the_wall_clock_even_when_a_call_is_late():
    step = 10 * MS
    # calls at 0, 10, 20 ms (rate 1), then one 20 ms late: the steps it missed are skipped.
    _, releases = _play([], 2_000_500_000, 2_100_000_000, step, 1.0, [5.0, 5.0095, 5.0205, 5.051])
    assert [clock for _, clock in releases] == [2_000_500_000, 2_010_000_000, 2_020_000_000,
                                                2_050_000_000]


def test_rate_scales_bag_time_and_the_clock_runs_past_the_last_message():
    _, releases = _play([0], 0, 100 * MS, 10 * MS, 2.0, [0.0, 0.025, 0.05, 0.06])
    assert [clock for _, clock in releases] == [0, 50 * MS, 100 * MS, None]


def test_loop_starts_over_with_the_clock_back_at_start():
    playback = Playback(lambda: [_Message(0), _Message(15 * MS)], 0, 20 * MS, 10 * MS, loop=True)
    clocks = [playback.advance(w)[1] for w in (0.0, 0.01, 0.02, 0.021, 0.031)]
    assert clocks == [0, 10 * MS, 20 * MS, 0, 10 * MS]
    assert playback.loops == 1 and not playback.done


def test_playback_refuses_nonsense():
    with pytest.raises(ValueError, match='step'):
        Playback(list, 0, 1, 0)
    with pytest.raises(ValueError, match='rate'):
        Playback(list, 0, 1, 1, rate=0.0)
    with pytest.raises(ValueError, match='before start'):
        Playback(list, 5, 1, 1)
