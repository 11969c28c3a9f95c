"""Flushing a bag while it is written, and recovering one whose writer died, without a ROS graph."""

import functools
import pickle
import random
import shutil
import signal
import subprocess
import sys
import textwrap
from importlib.metadata import version

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from catheter_bags import bag_record
from catheter_bags.bag_format import (CONTRACT_TYPES, ROSBAGS_VERSION, BagError, BagWriter,
                                      offered_qos, read_messages, typestore)
from catheter_bags.recovery import is_complete, mcap_records, recover, salvage_mcap

MS = 1_000_000
LATCHED = offered_qos(1, 'reliable', 'transient_local')
VOLATILE = offered_qos(1, 'reliable', 'volatile')


@functools.lru_cache(maxsize=None)
def _payload(i):
    # (serialised once: rclpy leaves CDR padding bytes as they were in memory)
    return serialize_message(JointState(name=['rack_1'], position=[float(i)]))


def _small_bag(path, storage='mcap', compress=False, messages=9, flush_every=3):
    """A bag of two topics, flushed after every ``flush_every`` messages (so: several chunks).

    Returns what was written, (topic, log time, payload) in log-time order.
    """
    written = []
    with BagWriter(path, storage, compress) as writer:
        writer.add_topic('joint_states', CONTRACT_TYPES['joint_states'], [LATCHED])
        writer.add_topic('rack_command', CONTRACT_TYPES['rack_command'], [VOLATILE])
        for i in range(messages):
            topic = '/joint_states' if i % 2 == 0 else '/rack_command'
            written.append((topic, (i + 1) * MS, _payload(i)))
            writer.write(*written[-1])
            if i % flush_every == flush_every - 1:
                writer.flush()
    return written


def _read(bag):
    return [(m.topic, m.log_time, m.payload) for m in read_messages(bag)]


def _read_mcap_library(file):
    with open(file, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_summary() is not None, 'no summary: the index was not rebuilt'
        return [(channel.topic, message.log_time, message.data)
                for _, channel, message in reader.iter_messages(log_time_order=True)]


def test_flush_storage_knows_this_rosbags(tmp_path):
    """BagWriter.flush reaches into rosbags' storage writers: this fails loudly when they change."""
    assert version('rosbags') == ROSBAGS_VERSION, (
        f'rosbags {version("rosbags")}: check catheter_bags.bag_format.flush_storage against '
        f'its storage writers, then update ROSBAGS_VERSION')
    import sqlite3
    for storage in ('mcap', 'sqlite3'):
        writer = BagWriter(tmp_path / storage, storage)
        writer.add_topic('joint_states', CONTRACT_TYPES['joint_states'], [LATCHED])
        writer.write('joint_states', MS, _payload(0))
        writer.flush()
        file = next((tmp_path / storage).glob('*.mcap' if storage == 'mcap' else '*.db3'))
        if storage == 'mcap':  # a complete chunk in the file, while the writer is open
            with open(file, 'rb') as stream:
                stream.seek(8)
                opcodes = [opcode for opcode, _ in mcap_records(stream, file.stat().st_size - 8)]
            assert opcodes[:2] == [0x01, 0x06], opcodes  # header, chunk
        else:  # committed: another connection sees the row
            with sqlite3.connect(file) as other:
                assert other.execute('SELECT COUNT(*) FROM messages').fetchone() == (1,)
        writer.close()
        assert _read(tmp_path / storage) == [('/joint_states', MS, _payload(0))]


class _Collected:
    """A writer that keeps what salvage gives it."""

    def __init__(self):
        self.topics = {}
        self.messages = []

    def add_topic(self, topic, msgtype, qos=(), msgdef=None):
        self.topics[topic] = (msgtype, tuple(qos), msgdef)

    def write(self, topic, log_time, payload):
        self.messages.append((topic, log_time, bytes(payload)))


def _chunk_ends(file):
    """(offset where each chunk record ends, its last log time), from the mcap library's index."""
    with open(file, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    return [(c.chunk_start_offset + c.chunk_length, c.message_end_time) for c in chunks]


def _complete_messages(written, chunk_ends, cut):
    """What a file cut after ``cut`` bytes holds in complete chunks."""
    last = max((end_time for end, end_time in chunk_ends if end <= cut), default=-1)
    return [m for m in written if m[1] <= last]


@pytest.mark.slow
@pytest.mark.parametrize('compress', [False, True])
def test_an_mcap_cut_at_every_byte_yields_every_complete_message(tmp_path, compress):
    written = _small_bag(tmp_path / 'whole', compress=compress)
    data = (tmp_path / 'whole' / 'whole.mcap').read_bytes()
    chunk_ends = _chunk_ends(tmp_path / 'whole' / 'whole.mcap')
    assert len(chunk_ends) == 3
    msgdef, _ = typestore().generate_msgdef('sensor_msgs/msg/JointState', ros_version=2)
    topics = {'/joint_states': ('sensor_msgs/msg/JointState', (LATCHED,), msgdef),
              '/rack_command': ('sensor_msgs/msg/JointState', (VOLATILE,), msgdef)}
    cut_file = tmp_path / 'cut.mcap'
    for cut in range(len(data) + 1):  # every torn write a SIGKILL can leave, and more
        cut_file.write_bytes(data[:cut])
        collected = _Collected()
        counts, discarded, skipped = salvage_mcap(cut_file, collected)
        expected = _complete_messages(written, chunk_ends, cut)
        assert collected.messages == expected, f'cut at {cut}'
        assert sum(counts.values()) == len(expected) and skipped == 0, f'cut at {cut}'
        assert collected.topics == (topics if cut >= chunk_ends[0][0] else {}), f'cut at {cut}'
        assert 0 <= discarded <= cut


def test_salvage_never_raises_on_damaged_bytes(tmp_path):
    written = _small_bag(tmp_path / 'whole', messages=12)
    data = (tmp_path / 'whole' / 'whole.mcap').read_bytes()
    rng = random.Random(3)
    damaged_file = tmp_path / 'damaged.mcap'
    for _ in range(400):
        damaged = bytearray(data)
        for _ in range(rng.randint(1, 4)):  # anywhere after the magic
            damaged[rng.randrange(8, len(damaged))] = rng.randrange(256)
        damaged_file.write_bytes(bytes(damaged[:rng.randint(8, len(damaged))]))
        collected = _Collected()
        salvage_mcap(damaged_file, collected)
        assert len(collected.messages) <= len(written)


@pytest.mark.slow
def test_recover_makes_a_complete_bag_of_a_cut_mcap(tmp_path):
    """The whole recovery (new file, metadata.yaml) on a dense sample of cuts: record edges and more."""
    written = _small_bag(tmp_path / 'whole')
    file = tmp_path / 'whole' / 'whole.mcap'
    data = file.read_bytes()
    chunk_ends = _chunk_ends(file)
    with open(file, 'rb') as stream:
        stream.seek(8)
        edges = [stream.tell() for _ in mcap_records(stream, len(data) - 8)]
    rng = random.Random(5)
    cuts = sorted({min(len(data), max(0, edge + d)) for edge in [0, 8, *edges] for d in (-1, 0, 1, 4)}
                  | set(rng.sample(range(len(data)), 40)))
    bag = tmp_path / 'cut'
    for cut in cuts:
        shutil.rmtree(bag, ignore_errors=True)
        bag.mkdir()
        (bag / 'cut.mcap').write_bytes(data[:cut])
        recovery = recover(bag)
        expected = _complete_messages(written, chunk_ends, cut)
        assert (recovery.messages, recovery.complete) == (len(expected), False), f'cut at {cut}'
        assert _read(bag) == expected, f'cut at {cut}'
        assert _read_mcap_library(bag / 'cut.mcap') == expected, f'cut at {cut}'
        assert is_complete(bag) and sorted(p.name for p in bag.iterdir()) == ['cut.mcap', 'metadata.yaml']
    # the whole file: the same topics, types, QoS and hashes as when the bag was closed
    recovered = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    original = yaml.safe_load((tmp_path / 'whole' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert recovered['topics_with_message_count'] == original['topics_with_message_count']
    assert (recovered['version'], recovered['storage_identifier']) == (9, 'mcap')


def test_recovered_bags_read_in_rosbags_anyreader_with_their_definitions(tmp_path):
    written = _small_bag(tmp_path / 'bag')
    (tmp_path / 'bag' / 'metadata.yaml').unlink()  # as a killed recorder leaves it
    recover(tmp_path / 'bag')
    # AnyReader checks each topic's RIHS01 hash against the definition the file carries
    with AnyReader([tmp_path / 'bag']) as reader:
        read = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        assert {c.topic: c.digest for c in reader.connections} == {
            '/joint_states': typestore().hash_rihs01('sensor_msgs/msg/JointState'),
            '/rack_command': typestore().hash_rihs01('sensor_msgs/msg/JointState')}
    assert read == written


# A writer process killed with SIGKILL after `flushed` messages were flushed and
# `pending` more were written: what a recorder leaves.
_KILLED_WRITER = textwrap.dedent('''
    import os, pickle, signal, sys
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from catheter_bags.bag_format import CONTRACT_TYPES, BagWriter, offered_qos
    path, storage, sent = sys.argv[1], sys.argv[2], sys.argv[5]
    flushed, pending = int(sys.argv[3]), int(sys.argv[4])
    writer = BagWriter(path, storage)
    writer.add_topic('joint_states', CONTRACT_TYPES['joint_states'],
                     [offered_qos(1, 'reliable', 'transient_local')])
    payloads = [serialize_message(JointState(name=['rack_1'], position=[float(i)]))
                for i in range(flushed + pending)]
    for i, payload in enumerate(payloads):
        writer.write('joint_states', (i + 1) * 1_000_000, payload)
        if i == flushed - 1:
            writer.flush()
    with open(sent, 'wb') as stream:
        pickle.dump(payloads, stream)
    os.kill(os.getpid(), signal.SIGKILL)
''')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_writer_killed_keeps_what_it_flushed(tmp_path, storage):
    bag = tmp_path / 'killed'
    sent = tmp_path / 'sent.pickle'
    done = subprocess.run([sys.executable, '-c', _KILLED_WRITER, str(bag), storage, '20', '7',
                           str(sent)], timeout=60, capture_output=True, text=True)
    assert done.returncode == -signal.SIGKILL, done.stderr
    assert not (bag / 'metadata.yaml').exists() and not is_complete(bag)
    recovery = recover(bag)
    assert recovery.topics == {'/joint_states': 20} and not recovery.complete
    payloads = pickle.loads(sent.read_bytes())
    assert _read(bag) == [('/joint_states', (i + 1) * MS, payloads[i]) for i in range(20)]
    suffix = 'mcap' if storage == 'mcap' else 'db3'
    assert sorted(f.name for f in bag.iterdir()) == [f'killed.{suffix}', 'metadata.yaml']
    if storage == 'mcap':
        assert len(_read_mcap_library(bag / 'killed.mcap')) == 20


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_complete_bag_is_left_as_it_is(tmp_path, storage, capsys):
    written = _small_bag(tmp_path / 'bag', storage)
    before = {f.name: (f.read_bytes(), f.stat().st_mtime_ns) for f in (tmp_path / 'bag').iterdir()}
    assert bag_record.main(['bag_record', '--recover', str(tmp_path / 'bag')]) == 0
    assert 'is complete (9 messages' in capsys.readouterr().err
    assert {f.name: (f.read_bytes(), f.stat().st_mtime_ns) for f in (tmp_path / 'bag').iterdir()} == before
    assert _read(tmp_path / 'bag') == written


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_bag_that_is_being_written_is_refused(tmp_path, storage):
    writer = BagWriter(tmp_path / 'live', storage)
    writer.add_topic('joint_states', CONTRACT_TYPES['joint_states'], [LATCHED])
    writer.write('joint_states', MS, _payload(0))
    writer.flush()
    with pytest.raises(BagError, match='being written by a live process'):
        recover(tmp_path / 'live')
    assert not (tmp_path / 'live' / '.recovery').exists()
    writer.close()
    assert recover(tmp_path / 'live').complete


def test_a_damaged_chunk_is_left_out_and_the_rest_recovered(tmp_path):
    written = _small_bag(tmp_path / 'bag')
    file = tmp_path / 'bag' / 'bag.mcap'
    with open(file, 'rb') as stream:
        second = make_reader(stream).get_summary().chunk_indexes[1]
    data = bytearray(file.read_bytes())
    # the chunk's uncompressed size field (after its two times): no longer its data's size
    size_field = second.chunk_start_offset + 9 + 16
    data[size_field] ^= 0xFF
    file.write_bytes(bytes(data))
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    recovery = recover(tmp_path / 'bag')
    assert recovery.skipped == 1
    assert _read(tmp_path / 'bag') == written[:3] + written[6:]


def test_what_is_no_bag_is_refused_with_a_reason(tmp_path, capsys):
    with pytest.raises(BagError, match='not a bag folder'):
        recover(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match=r'expected one \.mcap or \.db3 file'):
        recover(tmp_path / 'empty')
    (tmp_path / 'text').mkdir()
    (tmp_path / 'text' / 'text.mcap').write_text('not an mcap file at all')
    with pytest.raises(BagError, match='not an MCAP file'):
        recover(tmp_path / 'text')
    assert sorted(p.name for p in (tmp_path / 'text').iterdir()) == ['text.mcap']
    assert bag_record.main(['bag_record', '--recover', str(tmp_path / 'nothing')]) == 2
    assert "option '--recover'" in capsys.readouterr().err


@pytest.mark.parametrize('period', ['0', '-1', '11', 'often'])
def test_a_bad_flush_period_stops_the_recorder_with_a_line_that_names_it(tmp_path, capsys, period):
    with pytest.raises(SystemExit) as exit_:
        bag_record.main(['bag_record', '-o', str(tmp_path / 'new'), '--flush-period', period])
    assert exit_.value.code == 2
    assert '--flush-period' in capsys.readouterr().err
    assert not (tmp_path / 'new').exists()
