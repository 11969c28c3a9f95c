"""Recovery of a bag whose recorder died: its index and metadata.yaml rebuilt from what is on disk.

bag_record flushes what it recorded to the file every ``--flush-period``
(catheter_bags.bag_format.BagWriter.flush), but the MCAP summary (the
index readers seek with) and ``metadata.yaml`` are written only when the bag
is closed. A recorder killed with SIGKILL, or crashed, leaves an MCAP file
that ends at its last flush, possibly in the middle of a record, and no
metadata; a sqlite3 bag is left with its committed transactions (and a
journal that sqlite rolls back) and no metadata.

``recover(path)`` reads such a storage file record by record up to the last
complete one (a torn tail is never an error), and writes the messages again,
byte for byte with their log times, each topic with its type, the message
definition the file carries and its offered QoS, through BagWriter into a
scratch folder inside the bag; then moves the new file over the old one and
writes ``metadata.yaml`` last (renames: an interrupted recovery can be run
again). The result is what a cleanly closed recording would have been up to
the last flush: version 9 metadata, one MCAP file with its summary (or one
sqlite3 database). A bag that is complete already is left alone.

Imports no rclpy.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import io
import os
import shutil
import sqlite3
import struct
import sys
import zlib
from pathlib import Path

import lz4.frame
import yaml
from rosbags.rosbag2 import ReaderError
from rosbags.rosbag2.metadata import parse_qos

if sys.version_info >= (3, 14):
    from compression import zstd
else:  # what rosbags decompresses with before 3.14
    from backports import zstd

from catheter_bags.bag_format import BagError, BagWriter, bag_info, hold_storage_lock

MCAP_MAGIC = b'\x89MCAP0\r\n'
# MCAP opcodes (https://mcap.dev/spec) of the records recovery reads.
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END, _FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
_RECORD_HEAD = struct.Struct('<BQ')  # opcode, body length (bytes)
_SCRATCH = '.recovery'  # folder inside the bag where the new files are written
# What reading a complete but damaged record raises (a torn tail is no complete record).
_DAMAGED = (ValueError, UnicodeDecodeError, zstd.ZstdError, RuntimeError)

# The records recovery needs, with the fields it uses (MCAP spec names).
_Schema = collections.namedtuple('_Schema', 'id name encoding data')
_Channel = collections.namedtuple('_Channel', 'id schema_id topic metadata')
_Message = collections.namedtuple('_Message', 'channel_id log_time data')


@dataclasses.dataclass(frozen=True)
class Recovery:
    """What ``recover`` did.

    ``complete``: the bag was complete already and nothing was changed.
    ``topics``: absolute name -> messages recovered. ``discarded``: bytes at
    the end of the storage file that held no complete record (a torn write).
    ``skipped``: complete records that did not parse (a damaged file, not a
    torn one), left out.
    """

    path: Path
    storage: str
    complete: bool
    topics: dict
    discarded: int = 0
    skipped: int = 0

    @property
    def messages(self):
        return sum(self.topics.values())

    def summary(self):
        """One line for a person."""
        if self.complete:
            return (f'{self.path} is complete ({self.messages} messages, metadata.yaml and index '
                    f'present): nothing changed')
        counts = ', '.join(f'{topic} {count}' for topic, count in sorted(self.topics.items()))
        line = (f'{self.path} recovered ({self.storage}): {self.messages} messages on '
                f'{len(self.topics)} topic{"" if len(self.topics) == 1 else "s"} '
                f'({counts or "none on disk"})')
        if self.discarded:
            line += f'; the last {self.discarded} bytes held no complete record'
        if self.skipped:
            line += f'; {self.skipped} damaged records left out'
        return line


def is_complete(path):
    """True when ``path`` has its ``metadata.yaml`` and its storage reads with its index."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        return False
    try:
        bag_info(path)
    except BagError:
        return False
    return True


def recover(path):
    """Rebuild the index and ``metadata.yaml`` of the bag folder ``path``; returns a Recovery.

    Raises BagError for a folder that is no bag of one MCAP or sqlite3
    file, a storage file that is not an MCAP file or sqlite3 database at
    all, a bag that a live recorder is writing, or a topic whose type
    cannot be written again.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f'{path} is not a bag folder')
    storage, old_file = _storage_file(path)
    with hold_storage_lock(old_file):  # not under a live recorder, nor another recovery
        if is_complete(path):
            info = bag_info(path)
            return Recovery(path, storage, True, {t: i.count for t, i in info.topics.items()})
        return _rebuild(path, storage, old_file)


def _rebuild(path, storage, old_file):
    scratch = path / _SCRATCH
    shutil.rmtree(scratch, ignore_errors=True)  # left by an interrupted recovery
    # rosbags names the storage file after its folder: the new file gets the old one's name.
    new_bag = scratch / old_file.stem
    new_file = new_bag / old_file.name
    try:
        if storage == 'mcap':
            with BagWriter(new_bag, storage, compress=_mcap_compressed(old_file),
                           custom_data=_custom_data(path)) as writer:
                topics, discarded, skipped = salvage_mcap(old_file, writer)
        else:
            with BagWriter(new_bag, storage, custom_data=_custom_data(path)) as writer:
                topics, discarded, skipped = salvage_sqlite3(old_file, writer)
        for written in (new_file, new_bag / 'metadata.yaml'):
            _fsync(written)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    for journal in (old_file.with_name(old_file.name + suffix) for suffix in ('-journal', '-wal', '-shm')):
        journal.unlink(missing_ok=True)  # the old database's: it must not touch the new one
    os.replace(new_file, old_file)
    os.replace(new_bag / 'metadata.yaml', path / 'metadata.yaml')  # last: it marks the bag complete
    shutil.rmtree(scratch)
    return Recovery(path, storage, False, topics, discarded, skipped)


def _storage_file(path):
    files = [f for f in path.iterdir() if f.is_file() and f.suffix in ('.mcap', '.db3')]
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap or .db3 file, found '
                       f'{sorted(f.name for f in files) or "none"}')
    return ('mcap' if files[0].suffix == '.mcap' else 'sqlite3'), files[0]


def _custom_data(path):
    """The custom data of a metadata.yaml that is there (a bag whose storage broke after close)."""
    try:
        metadata = yaml.safe_load((path / 'metadata.yaml').read_text())
        return dict(metadata['rosbag2_bagfile_information'].get('custom_data') or {})
    except (OSError, yaml.YAMLError, TypeError, KeyError, AttributeError):
        return {}


@functools.lru_cache(maxsize=64)
def _qos(text):
    """Offered QoS profiles from their YAML text in a bag (rosbags' parser: slow, hence cached)."""
    return tuple(parse_qos(text))


def _fsync(file):
    with open(file, 'rb') as stream:
        os.fsync(stream.fileno())


class _Topics:
    """Adds each topic to the writer once, counts its messages."""

    def __init__(self, writer):
        self.writer = writer
        self.counts = {}

    def add(self, topic, msgtype, qos, msgdef):
        if topic not in self.counts:
            self.writer.add_topic(topic, msgtype, qos, msgdef=msgdef)
            self.counts[topic] = 0

    def write(self, topic, log_time, payload):
        self.writer.write(topic, log_time, payload)
        self.counts[topic] += 1


# -- MCAP -----------------------------------------------------------------------

def mcap_records(stream, size):
    """``(opcode, body)`` of each complete record in the next ``size`` bytes of ``stream``.

    Stops before the first record that does not fit (a torn tail), so that
    ``stream.tell()`` is then the end of the last complete record.
    """
    end = stream.tell() + size
    while end - stream.tell() >= _RECORD_HEAD.size:
        start = stream.tell()
        opcode, length = _RECORD_HEAD.unpack(stream.read(_RECORD_HEAD.size))
        if length > end - stream.tell():
            stream.seek(start)
            return
        yield opcode, stream.read(length)


def _data_records(file):
    """``(opcode, body)`` of the records of an MCAP file's data section, chunks opened.

    Yields ``(None, None)`` for a chunk that does not open (a damaged file,
    not a torn one). Returns the offset where the readable data ended (the
    file's size when it reached the summary, which only repeats the data).
    """
    size = file.stat().st_size
    with open(file, 'rb') as stream:
        magic = stream.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC[:len(magic)]:
            raise BagError(f'{file} is not an MCAP file')
        if len(magic) < len(MCAP_MAGIC):
            return 0  # died before its first flush
        for opcode, body in mcap_records(stream, size - stream.tell()):
            if opcode in (_DATA_END, _FOOTER):
                return size
            if opcode != _CHUNK:
                yield opcode, body
                continue
            try:
                inner = list(mcap_records(*_chunk_data(body)))
            except _DAMAGED:
                inner = [(None, None)]
            yield from inner
        return stream.tell()


def salvage_mcap(file, writer):
    """Write every complete message of the MCAP ``file`` to ``writer``, in file order.

    ``writer``: a BagWriter (or anything with its ``add_topic`` and
    ``write``). Returns (messages per topic, bytes discarded at the end,
    damaged records skipped: a channel whose schema was lost skips its
    messages too). Never raises for a torn or damaged file; BagError for a
    file that is no MCAP file, or a type the writer cannot write.
    """
    topics = _Topics(writer)
    schemas, channels = {}, {}
    skipped = 0
    records = _data_records(file)
    while True:
        try:
            opcode, body = next(records)
        except StopIteration as end:
            data_end = end.value
            break
        if opcode not in (_SCHEMA, _CHANNEL, _MESSAGE, None):
            continue  # indexes, metadata, attachments: rebuilt or not part of a rosbag2 bag
        try:
            record = _parse(opcode, body)
        except _DAMAGED:
            record = None
        if isinstance(record, _Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, _Channel):
            if record.id in channels:
                continue
            if record.schema_id not in schemas:  # its type is unknown
                skipped += 1
                continue
            schema = schemas[record.schema_id]
            try:
                msgdef = schema.data.decode() if schema.encoding == 'ros2msg' else None
                qos = _qos(record.metadata.get('offered_qos_profiles', ''))
            except (*_DAMAGED, ReaderError, KeyError, TypeError):
                skipped += 1
                continue
            topics.add(record.topic, schema.name, qos, msgdef)
            channels[record.id] = record.topic
        elif isinstance(record, _Message) and record.channel_id in channels:
            topics.write(channels[record.channel_id], record.log_time, record.data)
        else:
            skipped += 1  # damaged, or a message of a channel that was never declared
    return topics.counts, file.stat().st_size - data_end, skipped


class _Fields:
    """Reads the fields of one record's body in order; ValueError for one past its end."""

    def __init__(self, body):
        self.body = body
        self.at = 0

    def take(self, size):
        if self.at + size > len(self.body):
            raise ValueError('a field runs past the end of its record')
        self.at += size
        return self.body[self.at - size:self.at]

    def uint(self, size):
        return int.from_bytes(self.take(size), 'little')

    def string(self):
        return self.take(self.uint(4)).decode()

    def rest(self):
        return self.take(len(self.body) - self.at)


def _parse(opcode, body):
    """The schema, channel or message in a record's body; None for a damaged chunk."""
    if opcode is None:
        return None
    fields = _Fields(body)
    if opcode == _SCHEMA:
        return _Schema(fields.uint(2), fields.string(), fields.string(), fields.take(fields.uint(4)))
    if opcode == _CHANNEL:
        channel_id, schema_id, topic = fields.uint(2), fields.uint(2), fields.string()
        fields.string()  # message encoding: cdr, as every rosbag2 topic's
        entries = _Fields(fields.take(fields.uint(4)))
        metadata = {}
        while entries.at < len(entries.body):
            key = entries.string()
            metadata[key] = entries.string()
        return _Channel(channel_id, schema_id, topic, metadata)
    channel_id = fields.uint(2)
    fields.take(4)  # sequence
    log_time = fields.uint(8)
    fields.take(8)  # publish time: rosbags and rosbag2 write the log time again
    return _Message(channel_id, log_time, fields.rest())


def _chunk(body):
    """(compression, its records' bytes, their uncompressed size, CRC) of a chunk record."""
    fields = _Fields(body)
    fields.take(16)  # message start and end times
    size, crc, compression = fields.uint(8), fields.uint(4), fields.string()
    return compression, fields.take(fields.uint(8)), size, crc


def _chunk_data(body):
    """``(stream, size)`` of a chunk record's uncompressed records; ValueError when damaged."""
    compression, data, size, crc = _chunk(body)
    if compression == 'zstd':
        data = zstd.decompress(data)
    elif compression == 'lz4':
        data = lz4.frame.decompress(data)
    elif compression:
        raise ValueError(f'unknown chunk compression {compression!r}')
    if len(data) != size:
        raise ValueError('chunk size does not match its header')
    if crc and zlib.crc32(data) != crc:
        raise ValueError('chunk CRC does not match')
    return io.BytesIO(data), len(data)


def _mcap_compressed(file):
    """Whether the first chunk of ``file`` is compressed (the recovered file will be too)."""
    size = file.stat().st_size
    with open(file, 'rb') as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            return False
        for opcode, body in mcap_records(stream, size - stream.tell()):
            if opcode == _CHUNK:
                try:
                    return _chunk(body)[0] != ''
                except _DAMAGED:
                    return False
            if opcode in (_DATA_END, _FOOTER):
                break
    return False


# -- sqlite3 --------------------------------------------------------------------

def salvage_sqlite3(file, writer):
    """Write every committed message of the rosbag2 sqlite3 database ``file`` to ``writer``.

    As salvage_mcap; sqlite3 rolls back the transaction a killed writer
    died in, so nothing is ever discarded or skipped.
    """
    topics = _Topics(writer)
    try:
        # Opened read-write: sqlite rolls back the transaction the recorder died in.
        connection = sqlite3.connect(file)
    except sqlite3.Error as exc:
        raise BagError(f'{file}: cannot open the database: {exc}') from None
    try:
        tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {'topics', 'messages'} <= tables:
            return topics.counts, 0, 0  # died before its schema was committed
        definitions = {}
        if 'message_definitions' in tables:
            definitions = {name: text for name, encoding, text in connection.execute(
                'SELECT topic_type, encoding, encoded_message_definition FROM message_definitions')
                if encoding == 'ros2msg' and text}
        names = {}
        for topic_id, name, msgtype, qos in connection.execute(
                'SELECT id, name, type, offered_qos_profiles FROM topics ORDER BY id'):
            topics.add(name, msgtype, _qos(qos), definitions.get(msgtype))
            names[topic_id] = name
        for topic_id, log_time, payload in connection.execute(
                'SELECT topic_id, timestamp, data FROM messages ORDER BY id'):
            topics.write(names[topic_id], log_time, payload)
    except sqlite3.Error as exc:
        raise BagError(f'{file}: cannot read the database: {exc}') from None
    finally:
        connection.close()
    return topics.counts, 0, 0
