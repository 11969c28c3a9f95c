"""bag_record and bag_play as processes, against independent readers and writers."""

import time

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import TwistStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosgraph_msgs.msg import Clock

from catheter_bags import bag_play, bag_record
from catheter_bags.bag_format import typestore
from catheter_bags.bag_qos import CLOCK_QOS
from catheter_msgs.msg import BendVelocity, CatheterState

NS = 1_000_000_000
EXIT_TIMEOUT = 30.0  # s for a process to start, do its job and exit on a busy machine
DEEP = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DEEP_LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)


def wait_for_recorder(probe, recorder, topics):
    """Until the recorder says a publisher is matched on each of ``topics``."""
    probe.wait_until(lambda: all(f'{t}: 1 publisher(s) matched' in recorder.output() for t in topics),
                     EXIT_TIMEOUT, f'bag_record to match the publishers of {topics}')


def _in_order_subset(received, sent):
    """True when ``received`` is ``sent`` with some items left out, nothing changed or reordered."""
    remaining = iter(sent)
    return all(item in remaining for item in received)


def _stop(graph, process):
    code = graph.stop(process)
    assert code == 0, graph.report()


def test_recorded_bags_read_back_in_independent_readers(graph, probe, tmp_path):
    bags = {storage: tmp_path / storage for storage in ('mcap', 'sqlite3')}
    recorders = [graph.start('bag_record', args=['-o', str(bag), '-s', storage,
                                                 'tip_velocity', 'catheter_state'])
                 for storage, bag in bags.items()]
    # Deep publisher histories: the test is about what the recorder writes, not
    # about a keep-last-1 sample replaced while a starved recorder had not acked it.
    tip = probe.publisher('tip_velocity', TwistStamped, DEEP)
    state = probe.publisher('catheter_state', CatheterState, DEEP_LATCHED)
    for recorder in recorders:
        wait_for_recorder(probe, recorder, ['/tip_velocity', '/catheter_state'])
    sent_x, sent_modes = [], []
    before = time.time_ns()
    for i in range(20):
        message = TwistStamped()
        message.header.frame_id = 'catheter_tip'
        message.twist.linear.x = 0.001 * i
        tip.publish(message)
        sent_x.append(message.twist.linear.x)
        if i % 4 == 0:
            mode = ['tip', 'bend', 'hold', 'homing', 'tip'][i // 4]
            state.publish(CatheterState(mode=mode, active_limits=[f'rack_{i}.speed']))
            sent_modes.append(mode)
        probe.spin_for(0.02)
    probe.spin_for(0.5)
    after = time.time_ns()
    for recorder in recorders:
        _stop(graph, recorder)

    for storage, bag in bags.items():
        metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert metadata['version'] == 9 and metadata['storage_identifier'] == storage
        topics = {t['topic_metadata']['name']: t['topic_metadata']
                  for t in metadata['topics_with_message_count']}
        assert topics['/catheter_state']['type'] == 'catheter_msgs/msg/CatheterState'
        assert topics['/catheter_state']['type_description_hash'].startswith('RIHS01_')
        assert topics['/catheter_state']['offered_qos_profiles'][0]['durability'] == 'transient_local'

        # rosbags' reader and decoder
        with Reader(bag) as reader:
            store = typestore()
            decoded = {'/tip_velocity': [], '/catheter_state': []}
            log_times = []
            for connection, log_time, payload in reader.messages():
                decoded[connection.topic].append(store.deserialize_cdr(payload, connection.msgtype))
                log_times.append(log_time)
        assert [m.twist.linear.x for m in decoded['/tip_velocity']] == sent_x, storage
        assert [m.header.frame_id for m in decoded['/tip_velocity']] == ['catheter_tip'] * 20
        assert [m.mode for m in decoded['/catheter_state']] == sent_modes, storage
        # log time = receive time on the recorder's clock (system time here)
        assert log_times == sorted(log_times) and before <= log_times[0] and log_times[-1] <= after

    # the mcap library decodes from the schemas in the file alone
    with open(bags['mcap'] / 'mcap.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        by_topic = {'/tip_velocity': [], '/catheter_state': []}
        for schema, channel, _, message in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            by_topic[channel.topic].append(message)
    assert [m.twist.linear.x for m in by_topic['/tip_velocity']] == sent_x
    assert [m.mode for m in by_topic['/catheter_state']] == sent_modes
    assert [list(m.active_limits) for m in by_topic['/catheter_state']] == [
        [f'rack_{i}.speed'] for i in range(0, 20, 4)]


def _independent_bag(path, storage, seconds=0.6, rate_hz=20):
    """A bag as another tool writes it: rosbags' own writer and serialiser, standard layout."""
    store = typestore()
    Twist = store.types['geometry_msgs/msg/TwistStamped']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    Vector3 = store.types['geometry_msgs/msg/Vector3']
    TwistBody = store.types['geometry_msgs/msg/Twist']
    Bend = store.types['catheter_msgs/msg/BendVelocity']
    start = 1_700_000_000 * NS  # wall-clock log times, as `ros2 bag record` writes them
    sent = []
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        tip = writer.add_connection('/tip_velocity', Twist.__msgtype__, typestore=store)
        bend = writer.add_connection('/bend_velocity', Bend.__msgtype__, typestore=store)
        for i in range(int(seconds * rate_hz)):
            t = start + i * NS // rate_hz
            message = Twist(header=Header(stamp=Time(sec=t // NS, nanosec=t % NS), frame_id='catheter_base'),
                            twist=TwistBody(linear=Vector3(x=0.001 * i, y=0.0, z=0.0),
                                            angular=Vector3(x=0.0, y=0.0, z=0.0)))
            writer.write(tip, t, store.serialize_cdr(message, Twist.__msgtype__))
            writer.write(bend, t + 1000, store.serialize_cdr(
                Bend(header=message.header, u_rate=np.array([0.1, 0.0]), v_rate=np.array([0.0, 0.0]),
                     insertion_rate=0.0), Bend.__msgtype__))
            sent.append((t, 0.001 * i))
    return start, sent


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_player_plays_an_independently_written_bag_with_its_timing(graph, probe, tmp_path, storage,
                                                                  record_property):
    start, sent = _independent_bag(tmp_path / 'other', storage)
    tips = probe.collect('tip_velocity', TwistStamped)
    clocks = probe.collect('/clock', Clock, CLOCK_QOS)
    player = graph.start('bag_play', args=[str(tmp_path / 'other'), '--exit-when-done',
                                           '--wait-for', '/tip_velocity=1', '--wait-for', '/clock=1'],
                         expect_exit=True)
    probe.wait_until(lambda: not player.alive(), EXIT_TIMEOUT, 'bag_play to finish')
    assert player.returncode == 0, graph.report()
    probe.spin_for(0.2)
    # tip_velocity is published keep-last-1 (the contract): a subscriber starved
    # on a busy machine may miss a sample that a newer one replaced, never the last.
    received = [(m.header.stamp.sec * NS + m.header.stamp.nanosec, m.twist.linear.x)
                for m in tips.messages]
    assert _in_order_subset(received, sent) and received[-1] == sent[-1]
    assert len(received) >= len(sent) // 2, f'{len(received)} of {len(sent)} samples'
    clock = [m.clock.sec * NS + m.clock.nanosec for m in clocks.messages]
    assert clock == sorted(clock) and clock[0] >= start and clock[-1] == sent[-1][0] + 1000

    # Timing precision, measured (reported, not asserted: the machine is shared):
    # wall arrival of each sample relative to the first, against its bag time.
    arrivals = np.array(tips.arrivals) - tips.arrivals[0]
    expected = (np.array([t for t, _ in received]) - received[0][0]) / NS
    errors_ms = (arrivals - expected) * 1e3
    errors_ms -= np.median(errors_ms)  # the first sample's own lateness is not the player's jitter
    record_property('player_timing_error_ms', f'p5 {np.percentile(errors_ms, 5):.2f} '
                    f'p95 {np.percentile(errors_ms, 95):.2f} max {errors_ms.max():.2f}')
    print(f'player timing error vs recorded offsets ({storage}): 90 % within '
          f'[{np.percentile(errors_ms, 5):.2f}, {np.percentile(errors_ms, 95):.2f}] ms, '
          f'range [{errors_ms.min():.2f}, {errors_ms.max():.2f}] ms')


EXIT_RUNS = 30  # players that publish their bag and exit, one after the other


def test_a_player_that_exits_never_loses_its_last_message_or_clock(graph, probe, tmp_path):
    """The last sample of a reliable writer that exits at once died with it (1 run in 2 of the
    suite lost it, measured); bag_play now waits until its subscribers acknowledged it."""
    start, sent = _independent_bag(tmp_path / 'other', 'mcap', seconds=0.2)
    tips = probe.collect('tip_velocity', TwistStamped)
    clocks = probe.collect('/clock', Clock, CLOCK_QOS)
    lost = []
    for run in range(EXIT_RUNS):
        tips.clear()
        clocks.clear()
        player = graph.start('bag_play', args=[str(tmp_path / 'other'), '--exit-when-done', '--rate', '4',
                                               '--wait-for', '/tip_velocity=1', '--wait-for', '/clock=1'],
                             name=f'bag_play-{run}', expect_exit=True)
        probe.wait_until(lambda: not player.alive(), EXIT_TIMEOUT, f'bag_play run {run} to finish')
        assert player.returncode == 0, graph.report()
        probe.spin_for(0.1)  # anything still in flight arrives now
        last_tip = tips.messages[-1].twist.linear.x if tips.messages else None
        last_clock = (clocks.messages[-1].clock.sec * NS + clocks.messages[-1].clock.nanosec
                      if clocks.messages else None)
        if last_tip != sent[-1][1] or last_clock != sent[-1][0] + 1000:
            lost.append((run, last_tip, last_clock))
    print(f'bag_play exits: last tip_velocity and /clock lost in {len(lost)} of {EXIT_RUNS} runs')
    assert lost == [], f'runs that lost the last message or clock (run, last x, last clock): {lost}'


def test_player_selects_remaps_loops_and_scales_the_rate(graph, probe, tmp_path):
    start, sent = _independent_bag(tmp_path / 'other', 'mcap', seconds=0.3)
    remapped = probe.collect('steer', TwistStamped)
    bends = probe.collect('bend_velocity', BendVelocity)
    clocks = probe.collect('/clock', Clock, CLOCK_QOS)
    graph.start('bag_play', args=[str(tmp_path / 'other'), '--topics', 'tip_velocity',
                                  '--remap', '/tip_velocity:=steer', '--loop', '--rate', '2.0',
                                  '--wait-for', '/steer=1'])

    def looped():
        clock = [m.clock.sec * NS + m.clock.nanosec for m in clocks.messages]
        return any(b < a for a, b in zip(clock, clock[1:]))

    probe.wait_until(looped, EXIT_TIMEOUT, 'the clock to jump back to the start (a loop)')
    probe.spin_for(0.1)
    assert not bends.messages  # not selected
    received = [(m.header.stamp.sec * NS + m.header.stamp.nanosec, m.twist.linear.x)
                for m in remapped.messages]
    last_of_first_loop = received.index(sent[-1])
    assert _in_order_subset(received[:last_of_first_loop + 1], sent)
    assert received[last_of_first_loop + 1:], 'nothing of the second loop'
    assert _in_order_subset(received[last_of_first_loop + 1:], sent)


@pytest.mark.parametrize('main, args, text', [
    (bag_play.main, ['{tmp}/nothing'], "argument 'bag'"),
    (bag_play.main, ['{tmp}/bag', '--topics', '/nope'], "'--topics'"),
    (bag_play.main, ['{tmp}/bag', '--remap', 'steer'], "'--remap'"),
    (bag_play.main, ['{tmp}/bag', '--wait-for', '/nope=1'], "'--wait-for'"),
    (bag_play.main, ['{tmp}/bag', '--rate', '0'], '--rate'),
    (bag_record.main, ['-o', '{tmp}/taken'], "'--output'"),
    (bag_record.main, ['-o', '{tmp}/new', 'cmd_vel'], 'not in the contract'),
    (bag_record.main, ['-o', '{tmp}/new', '-s', 'rosbag1'], '--storage'),
])
def test_bad_options_stop_the_tools_at_once_with_a_line_that_names_them(tmp_path, capsys, ros_domain,
                                                                        main, args, text):
    # In this process (the default rclpy context; the harness's probe has its own).
    (tmp_path / 'taken').mkdir()
    _independent_bag(tmp_path / 'bag', 'mcap', seconds=0.1)
    argv = ['tool', *(a.format(tmp=tmp_path) for a in args)]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    assert code == 2
    assert text in capsys.readouterr().err
    assert not (tmp_path / 'new').exists()
