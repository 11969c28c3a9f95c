"""rosbag2 bags of the topic contract, written and read with rosbags (no rclpy).

A bag is a rosbag2 directory: ``metadata.yaml`` (format version 9, as Jazzy
writes it) and one MCAP file (the Jazzy default storage) or one sqlite3
database. Payloads are CDR bytes exactly as rclpy serialises them (a raw
subscription's bytes, or ``rclpy.serialization.serialize_message``), so
nothing is converted on the way in or out. Every connection carries its type
name, its message definition in the ``ros2msg`` text format and its RIHS01
type hash, which is what ``ros2 bag info``/``ros2 bag play`` and the mcap
tools read; catheter_msgs' definitions come from the installed ``.msg``
files (the ament index), so a venv and a colcon install both work.

``BagWriter.flush()`` hands everything written so far to the operating
system (it closes the pending MCAP chunk, or commits the sqlite3
transaction), so a writer killed after it leaves those messages on disk;
``catheter_bags.recovery`` rebuilds such a bag's index and metadata.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import importlib
from importlib.metadata import version
from pathlib import Path

import yaml
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# The topics of the contract (names relative to the graph's namespace) and their types.
CONTRACT_TYPES = {
    'tip_velocity': 'geometry_msgs/msg/TwistStamped',
    'bend_velocity': 'catheter_msgs/msg/BendVelocity',
    'rack_command': 'sensor_msgs/msg/JointState',
    'joint_states': 'sensor_msgs/msg/JointState',
    'catheter_state': 'catheter_msgs/msg/CatheterState',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    # sim_node's physics backend (backend: mujoco): the physical catheter and its wall contacts
    'tip_pose': 'geometry_msgs/msg/PoseStamped',
    'backbone': 'nav_msgs/msg/Path',
    'contact_state': 'catheter_msgs/msg/ContactState',
    'contact_markers': 'visualization_msgs/msg/MarkerArray',
}
CLOCK_TOPIC = '/clock'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
INPUT_TOPICS = ('tip_velocity', 'bend_velocity')

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9  # what rosbag2 on Jazzy writes

# rosbag2 writes "infinite" durations of a QoS profile as this pair.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


class BagError(ValueError):
    """A bag that cannot be written or read as asked; the message says why."""


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One message of a bag: its topic, type, log time (ns) and CDR payload."""

    topic: str
    msgtype: str
    log_time: int
    payload: bytes


def message_class(msgtype):
    """The generated Python class of ``pkg/msg/Name``; BagError when it is not installed."""
    package, _, name = msgtype.partition('/msg/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError, ValueError):
        raise BagError(f'message type {msgtype} is not installed') from None


def message_definitions_folder():
    """Folder of catheter_msgs' installed ``.msg`` files, from the ament index."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('catheter_msgs')) / 'msg'


@functools.lru_cache(maxsize=None)
def typestore():
    """The Jazzy type store of rosbags with catheter_msgs registered from its .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(message_definitions_folder().glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'catheter_msgs/msg/{path.stem}'))
    if not types:
        raise BagError(f'no catheter_msgs .msg files in {message_definitions_folder()}')
    store.register(types)
    return store


def offered_qos(depth, reliability, durability):
    """A QoS profile for a bag's metadata, from names (``'reliable'``, ``'transient_local'``, ...).

    Players (``ros2 bag play``, bag_play) publish a topic with the profile
    its publishers offered, so latched state is replayed latched.
    """
    return Qos(history=QosHistory.KEEP_LAST, depth=int(depth),
               reliability=QosReliability[reliability.upper()],
               durability=QosDurability[durability.upper()],
               deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


def absolute_topic(topic):
    """``tip_velocity`` -> ``/tip_velocity``: bags store fully qualified names."""
    return topic if topic.startswith('/') else f'/{topic}'


class BagWriter:
    """Writes one new rosbag2 bag; use as a context manager (closing writes the metadata).

    Parameters
    ----------
    path : str or Path
        The bag directory to create; it must not exist.
    storage : {'mcap', 'sqlite3'}
        Storage plugin (MCAP is the Jazzy default).
    compress : bool
        Compress MCAP chunks with zstd (what rosbag2's ``zstd_fast`` storage
        preset does; readers decompress transparently). MCAP only.
    custom_data : dict of str, optional
        Key/value pairs for the metadata's ``custom_data``.
    """

    def __init__(self, path, storage='mcap', compress=False, custom_data=None):
        if storage not in STORAGES:
            raise BagError(f'storage {storage!r}: expected one of {sorted(STORAGES)}')
        if compress and storage != 'mcap':
            raise BagError(f'chunk compression needs the mcap storage, not {storage}')
        path = Path(path)
        if path.exists():
            raise BagError(f'{path} exists already; a bag is never overwritten')
        self.path = path
        self._store = typestore()
        self._writer = Writer(path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self._connections = {}
        self._writer.open()
        # Held while the bag is written (the kernel drops it with the process, even at
        # SIGKILL): recovery refuses a bag that a live writer still holds.
        self._lock = hold_storage_lock(storage_file(path, storage))
        self.flush()  # the MCAP header on disk, and proof that flush_storage knows this rosbags

    def add_topic(self, topic, msgtype, qos=(), msgdef=None):
        """Register ``topic`` (stored absolute) of type ``msgtype`` (``pkg/msg/Name``).

        ``msgdef``: the type's definition (``ros2msg`` text, dependencies
        included) when it must be the one another bag carried rather than the
        installed one (recovery); its RIHS01 hash is computed from it.
        """
        topic = absolute_topic(topic)
        if topic in self._connections:
            raise BagError(f'topic {topic} added twice')
        if msgdef is not None:
            definition = {'msgdef': msgdef, 'rihs01': definition_hash(msgtype, msgdef)}
        elif msgtype in self._store.fielddefs:
            definition = {'typestore': self._store}
        else:
            raise BagError(f'type {msgtype} of {topic} has no known message definition')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, offered_qos_profiles=list(qos), **definition)

    def write(self, topic, log_time, payload):
        """Append one CDR ``payload`` at ``log_time`` (int ns) to ``topic``."""
        self._writer.write(self._connections[absolute_topic(topic)], int(log_time), bytes(payload))

    def flush(self):
        """Put every message written so far into the file, where a SIGKILL cannot take it.

        This is a write to the operating system, not an fsync: it survives
        the death of this process, not a power cut. Each flush of an MCAP
        ends a chunk (so compressed chunks get smaller and compress worse).
        Cost and overhead: see catheter_bags.bag_record (``--flush-period``).
        """
        flush_storage(self._writer.storage)

    def close(self):
        try:
            self._writer.close()
        finally:
            self._lock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def storage_file(path, storage):
    """The storage file of a bag folder, as rosbags (and rosbag2) name it: after the folder."""
    path = Path(path)
    return path / f'{path.name}.{"mcap" if storage == "mcap" else "db3"}'


def hold_storage_lock(file):
    """An open ``file`` with an exclusive flock on it; BagError when a live writer holds it."""
    stream = open(file, 'rb')
    try:
        fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        stream.close()
        raise BagError(f'{file} is being written by a live process (stop it first: SIGINT '
                       f'closes a bag_record bag)') from None
    return stream


# The rosbags release whose storage writers flush_storage() knows (requirements.txt pins it).
ROSBAGS_VERSION = '0.11.9'


def flush_storage(storage):
    """Write out what a rosbags storage writer holds in memory (rosbags 0.11.9 internals).

    rosbags' Writer has no flush: its MCAP writer keeps the pending chunk
    (up to 1 MiB) in a BytesIO behind a buffered file until close, its
    sqlite3 writer commits only at close. This is the one place that knows
    their private attributes; BagWriter calls it once when it opens, so a
    rosbags that changed them fails at the start of a recording, not in its
    middle, and tests/replay/test_bag_recovery.py fails loudly.
    """
    try:
        if isinstance(storage, McapWriter):
            if storage.chunk.msgs:  # a chunk without messages has no valid time range
                storage.close_chunk()
            storage.bio.flush()
        elif isinstance(storage, Sqlite3Writer):
            storage.conn.commit()
        else:
            raise BagError(f'cannot flush a {type(storage).__name__}')
    except AttributeError as exc:
        raise BagError(f'rosbags {version("rosbags")} changed its storage writers (flush_storage '
                       f'knows {ROSBAGS_VERSION}): {exc}') from None


def definition_hash(msgtype, msgdef):
    """The RIHS01 hash of ``msgtype`` from its ``ros2msg`` definition (as rosbags' AnyReader checks it)."""
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(get_types_from_msg(msgdef, msgtype))
        return store.hash_rihs01(msgtype)
    except Exception as exc:  # rosbags' parser raises its own error types
        raise BagError(f'the definition of {msgtype} does not parse: {exc}') from None


@dataclasses.dataclass(frozen=True)
class TopicInfo:
    msgtype: str
    count: int
    qos: tuple


@dataclasses.dataclass(frozen=True)
class BagInfo:
    """What a bag holds: its time range (ns, first and last log time), topics and custom data."""

    start: int
    end: int
    topics: dict
    custom_data: dict


def bag_info(path):
    """Read a bag's summary; raises BagError for a folder that is no readable bag."""
    with _open_reader(path) as reader:
        topics = {}
        for connection in reader.connections:
            previous = topics.get(connection.topic)
            count = connection.msgcount + (previous.count if previous else 0)
            qos = tuple(getattr(connection.ext, 'offered_qos_profiles', ()) or ())
            topics[connection.topic] = TopicInfo(connection.msgtype, count, qos)
        metadata = yaml.safe_load((Path(path) / 'metadata.yaml').read_text())
        custom_data = dict(metadata['rosbag2_bagfile_information'].get('custom_data') or {})
        if reader.message_count == 0:
            return BagInfo(0, 0, topics, custom_data)
        # rosbags' end_time is one past the last message.
        return BagInfo(reader.start_time, reader.end_time - 1, topics, custom_data)


def read_messages(path, topics=None, start=None, stop=None):
    """The messages of a bag in log-time order (a generator of BagMessage).

    ``topics``: absolute names to keep (None: all); ``start``/``stop``:
    keep log times in ``[start, stop]`` (ns, None: unbounded).
    """
    wanted = None if topics is None else {absolute_topic(t) for t in topics}
    with _open_reader(path) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        messages = reader.messages(connections=connections, start=start,
                                   stop=None if stop is None else stop + 1)
        for connection, log_time, payload in messages:
            yield BagMessage(connection.topic, connection.msgtype, log_time, bytes(payload))


def deserialize(message):
    """Decode a BagMessage's payload with rosbags (independent of rclpy's decoder)."""
    return typestore().deserialize_cdr(message.payload, message.msgtype)


@contextlib.contextmanager
def _open_reader(path):
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise BagError(f'{path} is not a rosbag2 bag (no metadata.yaml)')
    reader = Reader(path)
    try:
        reader.open()
    except Exception as exc:  # rosbags raises its own error types per storage
        raise BagError(f'{path}: cannot read the bag: {exc}') from None
    try:
        yield reader
    finally:
        reader.close()
