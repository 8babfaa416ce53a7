"""
rosbag2-compatible MCAP bags: a crash-tolerant writer and tolerant readers.

Layout written (that of rosbag2 Jazzy, metadata version 9, ``rosbag2_storage_mcap``):

- ``NAME/NAME_0.mcap`` with header profile ``ros2``; per type one schema ``pkg/msg/Type``
  (encoding ``ros2msg``, see :mod:`.schema`); per topic one ``cdr`` channel with metadata
  ``offered_qos_profiles`` (a YAML string) and ``topic_type_hash`` (``RIHS01_...``); messages
  with log time = receive time and publish time = send time (ns); at close a metadata record
  ``rosbag2`` whose key ``serialized_metadata`` holds the bag metadata as YAML.
- ``NAME/metadata.yaml`` with top-level key ``rosbag2_bagfile_information``; version 9
  writes QoS policies as names (``reliable``, ``transient_local``...) and
  ``offered_qos_profiles`` as a YAML list.

Crash tolerance: the MCAP writer keeps the open chunk in memory, and a killed process writes
no footer or summary.  :class:`BagWriter` closes a chunk once its first message is older
than ``max_chunk_seconds`` (checked on every write and by :meth:`BagWriter.flush_if_due`,
which a timer may call), so SIGKILL loses at most that window.  ``metadata.yaml`` is
written at open and rewritten as chunks are flushed and at close.  The readers here
(:func:`read_bag`, :func:`decode_messages`, :func:`bag_topics`) scan the file linearly and
stop cleanly at a truncated tail; mcap's seeking reader and rosbags need the footer.

Decoding (:func:`decode_messages`) needs ``mcap-ros2-support`` (``mcap_ros2``); nothing here
imports rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import io
import os
from pathlib import Path
import struct
import threading
import time
from typing import Any, Callable, Iterable, Iterator, Mapping, NamedTuple, Sequence

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer
import yaml

from .schema import parse_type_name, ros2msg_schema, type_hash
from .. import __version__

ROSBAG2_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
PROFILE = 'ros2'

#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
#: Key order of one rosbag2 QoS profile.
QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
_DURATION_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')

# Policy names by rmw enum value; versions <= 8 of the metadata store the integers.
_POLICY_NAMES = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 2: 'manual_by_node',
                   3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'},
}
_QOS_DEFAULTS: dict[str, Any] = {
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'liveliness': 'system_default', 'avoid_ros_namespace_conventions': False,
}

_NO_AUTO_CHUNK = 1 << 62          # the mcap Writer never ends a chunk by itself
_RECORD_OVERHEAD = 9 + 22          # opcode + length, then channel/sequence/times
_METADATA_YAML_INTERVAL = 1.0      # s between metadata.yaml rewrites on flushes
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}
_NS = 1_000_000_000


# --------------------------------------------------------------------------- QoS


def _policy(key: str, value: Any) -> str:
    """Return the rosbag2 name of a QoS policy value given as name, enum or int."""
    names = _POLICY_NAMES[key]
    if isinstance(value, bool):
        raise ValueError(f'QoS {key}: expected a policy name or int, got {value!r}')
    if isinstance(value, int):
        if int(value) not in names:
            raise ValueError(f'QoS {key}: unknown value {int(value)}; expected one of '
                             f'{sorted(names)}')
        return names[int(value)]
    if isinstance(value, str):
        text = value.strip().lower()
        if text in names.values():
            return text
        raise ValueError(f'QoS {key}: unknown policy {value!r}; expected one of '
                         f'{sorted(set(names.values()))}')
    name = getattr(value, 'name', None)
    if isinstance(name, str):
        return _policy(key, name)
    raise ValueError(f'QoS {key}: expected a policy name or int, got {value!r}')


def _duration(key: str, value: Any) -> dict[str, int]:
    """Return ``{'sec', 'nsec'}`` from a mapping, nanoseconds, ``'infinite'`` or None."""
    if value is None:
        return {'sec': 0, 'nsec': 0}
    if isinstance(value, str) and value.strip().lower() == 'infinite':
        return dict(INFINITE_DURATION)
    if isinstance(value, Mapping):
        extra = set(value) - {'sec', 'nsec'}
        if extra:
            raise ValueError(f'QoS {key}: unexpected keys {sorted(extra)} (want sec, nsec)')
        sec, nsec = value.get('sec', 0), value.get('nsec', 0)
    elif isinstance(value, int) and not isinstance(value, bool):
        sec, nsec = divmod(int(value), _NS)
    elif hasattr(value, 'nanoseconds'):
        sec, nsec = divmod(int(value.nanoseconds), _NS)
    else:
        raise ValueError(f'QoS {key}: expected {{sec, nsec}}, nanoseconds or None, '
                         f'got {value!r}')
    if (not isinstance(sec, int) or not isinstance(nsec, int) or isinstance(sec, bool)
            or sec < 0 or not 0 <= nsec < _NS):
        raise ValueError(f'QoS {key}: need integers sec >= 0 and 0 <= nsec < 1e9, '
                         f'got {value!r}')
    return {'sec': int(sec), 'nsec': int(nsec)}


def normalize_qos(profile: Mapping[str, Any]) -> dict[str, Any]:
    """
    Complete and check one QoS profile given as a plain mapping.

    Parameters
    ----------
    profile : mapping
        Any of the keys of :data:`QOS_KEYS`.  Policies may be rosbag2 names
        (``'transient_local'``), rmw integers (metadata version <= 8) or enums; durations
        ``{'sec', 'nsec'}``, integer nanoseconds, ``'infinite'`` or None (0, unspecified).
        Missing keys default to keep_last 10, reliable, volatile, zero durations,
        system_default liveliness.

    Returns
    -------
    dict
        All keys of :data:`QOS_KEYS` in rosbag2's order and representation.

    Raises
    ------
    ValueError
        On an unknown key or value.

    """
    if not isinstance(profile, Mapping):
        raise ValueError(f'QoS profile: expected a mapping, got {type(profile).__name__}')
    unknown = set(profile) - set(QOS_KEYS)
    if unknown:
        raise ValueError(f'QoS profile: unknown keys {sorted(unknown)}; allowed {QOS_KEYS}')
    out: dict[str, Any] = {}
    for key in QOS_KEYS:
        value = profile.get(key, _QOS_DEFAULTS.get(key))
        if key in _POLICY_NAMES:
            out[key] = _policy(key, value)
        elif key in _DURATION_KEYS:
            out[key] = _duration(key, value)
        elif key == 'depth':
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'QoS depth: expected an integer >= 0, got {value!r}')
            out[key] = int(value)
        else:
            if not isinstance(value, bool):
                raise ValueError(f'QoS {key}: expected true or false, got {value!r}')
            out[key] = value
    return out


def qos_profile_yaml(qos_dict_list: Iterable[Mapping[str, Any]]) -> str:
    """
    Serialize QoS profiles as rosbag2 writes ``offered_qos_profiles`` in MCAP channels.

    Parameters
    ----------
    qos_dict_list : iterable of mapping
        One profile per publisher (see :func:`normalize_qos`).

    Returns
    -------
    str
        Block-style YAML list, no trailing newline (like yaml-cpp's ``YAML::Dump``);
        ``'[]'`` for no profiles.

    """
    profiles = [normalize_qos(p) for p in qos_dict_list]
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False).rstrip('\n')


def qos_from_yaml(text: str | None) -> list[dict[str, Any]]:
    """
    Parse an ``offered_qos_profiles`` value back into plain dicts (for replay).

    Parameters
    ----------
    text : str or None
        The YAML string of a channel's metadata, or of metadata versions 4-8.  An empty
        string or None gives an empty list.

    Returns
    -------
    list of dict
        Normalized profiles (see :func:`normalize_qos`); integer policies become names.

    Raises
    ------
    ValueError
        If the text is not a YAML list of QoS mappings.

    """
    if text is None or not str(text).strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'offered_qos_profiles: not valid YAML: {err}') from err
    return qos_from_list(data)


def qos_from_list(data: Any) -> list[dict[str, Any]]:
    """
    Normalize an already parsed list of QoS mappings (metadata.yaml, version 9).

    Parameters
    ----------
    data : list of mapping or None
        Parsed ``offered_qos_profiles``.

    Returns
    -------
    list of dict
        Normalized profiles.

    Raises
    ------
    ValueError
        If ``data`` is not a list of mappings or a profile is invalid.

    """
    if data is None:
        return []
    if isinstance(data, str):
        return qos_from_yaml(data)
    if not isinstance(data, list):
        raise ValueError(f'offered_qos_profiles: expected a list, got {type(data).__name__}')
    return [normalize_qos(p) for p in data]


def qos_to_dict(profile: Any) -> dict[str, Any]:
    """
    Convert an rclpy ``QoSProfile`` to the plain dict used here.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile
        Any object with rclpy's QoS attributes (enums with ``name``, durations with
        ``nanoseconds``); rclpy itself is not imported.

    Returns
    -------
    dict
        Normalized profile; ``rclpy.duration.Infinite`` becomes
        ``{sec: 9223372036, nsec: 854775807}``.

    """
    return normalize_qos({key: getattr(profile, key) for key in QOS_KEYS})


def dict_to_qos(profile: Mapping[str, Any], default_depth: int = 10) -> Any:
    """
    Build an rclpy ``QoSProfile`` from a QoS dict (imports rclpy).

    Parameters
    ----------
    profile : mapping
        QoS dict (see :func:`normalize_qos`).
    default_depth : int
        Depth used when the recorded history is unknown or the depth is 0 (graph queries
        report offered profiles that way; rosbag2 then uses keep_last 10).

    Returns
    -------
    rclpy.qos.QoSProfile
        The profile.

    """
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    qos = normalize_qos(profile)
    history, depth = qos['history'], qos['depth']
    if history in ('unknown', 'system_default'):
        history = 'keep_last'
    if history == 'keep_last' and depth == 0:
        depth = default_depth

    def enum(kind: Any, name: str) -> Any:
        if name == 'unknown':
            return kind.SYSTEM_DEFAULT
        return getattr(kind, name.upper(), kind.SYSTEM_DEFAULT)

    def duration(value: Mapping[str, int]) -> Any:
        return Duration(nanoseconds=value['sec'] * _NS + value['nsec'])

    return QoSProfile(
        history=enum(HistoryPolicy, history), depth=depth,
        reliability=enum(ReliabilityPolicy, qos['reliability']),
        durability=enum(DurabilityPolicy, qos['durability']),
        deadline=duration(qos['deadline']), lifespan=duration(qos['lifespan']),
        liveliness=enum(LivelinessPolicy, qos['liveliness']),
        liveliness_lease_duration=duration(qos['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=qos['avoid_ros_namespace_conventions'])


# ------------------------------------------------------------------------ writing


@dataclass
class _Topic:
    """Bookkeeping of one recorded topic."""

    name: str
    type_name: str
    channel_id: int
    qos: list[dict[str, Any]]
    type_hash: str
    message_count: int = 0


@dataclass
class _Stats:
    """Message count and time range of the bag."""

    message_count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    topics: dict[str, _Topic] = field(default_factory=dict)

    @property
    def start_ns(self) -> int:
        return self.first_ns if self.first_ns is not None else 0

    @property
    def duration_ns(self) -> int:
        if self.first_ns is None or self.last_ns is None:
            return 0
        return self.last_ns - self.first_ns


def _nonnegative_ns(name: str, value: Any) -> int:
    """Check a timestamp in integer nanoseconds."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f'{name}: expected integer nanoseconds >= 0, got {value!r}')
    return int(value)


class BagWriter:
    """
    Write a rosbag2 (Jazzy) MCAP bag directory, losing at most the last chunk on SIGKILL.

    Parameters
    ----------
    directory : str or Path
        Bag directory ``NAME`` to create; the file is ``NAME/NAME_0.mcap``.
    chunk_size : int
        End a chunk once its uncompressed message records reach this many bytes.
    compression : str
        Chunk compression: ``'zstd'``, ``'lz4'`` or ``'none'``.
    max_chunk_seconds : float or None
        End (write out) a chunk once its first message is this old (monotonic clock),
        checked on :meth:`write` and :meth:`flush_if_due`; 0 writes every message out at
        once, None only ends chunks by size and at close.
    fsync : bool
        Also ``os.fsync`` the file after each chunk (survives power loss, not only a killed
        process; costs a disk flush per chunk).
    ros_distro : str
        ``ros_distro`` recorded in the metadata.
    custom_data : mapping of str to str, optional
        ``custom_data`` recorded in the metadata.
    overwrite : bool
        Allow an existing non-empty directory (its bag files are replaced).
    clock : callable
        Monotonic clock in seconds for chunk ages (injectable for tests).

    Raises
    ------
    FileExistsError
        If ``directory`` exists and is a file, or is a non-empty directory and
        ``overwrite`` is false.
    ValueError
        On a bad option value.

    Notes
    -----
    All methods are thread-safe (one lock): a subscription callback may :meth:`write` while
    a timer in another thread calls :meth:`flush_if_due`.

    """

    def __init__(self, directory: str | os.PathLike[str], *, chunk_size: int = 1024 * 1024,
                 compression: str = 'zstd', max_chunk_seconds: float | None = 1.0,
                 fsync: bool = False, ros_distro: str = ROS_DISTRO,
                 custom_data: Mapping[str, str] | None = None, overwrite: bool = False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        path = Path(directory)
        if not path.name or path.name in ('.', '..'):
            path = path.absolute()
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise ValueError(f'chunk_size: expected a positive integer, got {chunk_size!r}')
        key = (compression or 'none').lower() if isinstance(compression, str) else compression
        if key not in _COMPRESSION:
            raise ValueError(f'compression: expected one of zstd, lz4, none; '
                             f'got {compression!r}')
        if max_chunk_seconds is not None and not max_chunk_seconds >= 0:
            raise ValueError(f'max_chunk_seconds: expected >= 0 or None, '
                             f'got {max_chunk_seconds!r}')
        if path.exists():
            if not path.is_dir():
                raise FileExistsError(f'bag directory {path}: exists and is not a directory')
            if any(path.iterdir()) and not overwrite:
                raise FileExistsError(f'bag directory {path}: exists and is not empty '
                                      '(pass overwrite=True to replace the bag)')
        path.mkdir(parents=True, exist_ok=True)

        self._path = path
        self._name = path.name
        self._mcap_path = path / f'{self._name}_0.mcap'
        self._chunk_size = chunk_size
        self._max_age = None if max_chunk_seconds is None else float(max_chunk_seconds)
        self._fsync = bool(fsync)
        self._ros_distro = str(ros_distro)
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._clock = clock
        self._lock = threading.Lock()
        self._stats = _Stats()
        self._schema_ids: dict[str, int] = {}
        self._chunk_started: float | None = None
        self._chunk_bytes = 0
        self._last_yaml = -float('inf')
        self._closed = False

        self._file = open(self._mcap_path, 'wb')
        try:
            self._writer = Writer(self._file, chunk_size=_NO_AUTO_CHUNK,
                                  compression=_COMPRESSION[key])
            self._writer.start(profile=PROFILE, library=self.library)
            self._file.flush()
            self._write_metadata_yaml(force=True)
        except BaseException:
            self._file.close()
            raise

    # -- properties

    @property
    def library(self) -> str:
        """MCAP header library text."""
        return f'shaper_ros {__version__} ({LIBRARY_IDENTIFIER})'

    @property
    def path(self) -> Path:
        """Bag directory."""
        return self._path

    @property
    def mcap_path(self) -> Path:
        """Path of the MCAP file, ``NAME/NAME_0.mcap``."""
        return self._mcap_path

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        with self._lock:
            return self._stats.message_count

    @property
    def topic_counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {n: t.message_count for n, t in self._stats.topics.items()}

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    # -- topics and messages

    def add_topic(self, name: str, type_name: str,
                  qos_profiles: Sequence[Mapping[str, Any]] | None = None) -> int:
        """
        Register a topic: its schema (once per type) and a ``cdr`` channel.

        Parameters
        ----------
        name : str
            Fully qualified topic name (``/shaper/force``).
        type_name : str
            Message type, ``pkg/msg/Type`` (``pkg/Type`` is accepted).
        qos_profiles : sequence of mapping, optional
            Offered QoS profiles, one per publisher (see :func:`normalize_qos`,
            :func:`qos_to_dict`); default one reliable, volatile, keep_last 10 profile.

        Returns
        -------
        int
            MCAP channel id.  Adding the same topic again with the same type returns the
            existing id.

        Raises
        ------
        ValueError
            On a bad topic name, a topic already added with another type, or bad QoS.
        MessageTypeError
            If the type's ``.msg`` or ``.json`` files are not installed.
        RuntimeError
            If the bag is closed.

        """
        if not isinstance(name, str) or not name.startswith('/') or len(name) < 2:
            raise ValueError(f"topic {name!r}: expected a fully qualified name like '/a/b'")
        full_type = parse_type_name(type_name).full
        given = [{}] if qos_profiles is None else qos_profiles
        qos = [normalize_qos(p) for p in given]
        with self._lock:
            self._check_open()
            existing = self._stats.topics.get(name)
            if existing is not None:
                if existing.type_name != full_type:
                    raise ValueError(f'topic {name!r}: already added with type '
                                     f'{existing.type_name}, not {full_type}')
                return existing.channel_id
            digest = type_hash(full_type)
            schema_id = self._schema_ids.get(full_type)
            if schema_id is None:
                text = ros2msg_schema(full_type)
                schema_id = self._writer.register_schema(
                    name=full_type, encoding=SCHEMA_ENCODING, data=text.encode('utf-8'))
                self._schema_ids[full_type] = schema_id
            channel_id = self._writer.register_channel(
                topic=name, message_encoding=MESSAGE_ENCODING, schema_id=schema_id,
                metadata={'offered_qos_profiles': qos_profile_yaml(qos),
                          'topic_type_hash': digest})
            self._stats.topics[name] = _Topic(name, full_type, channel_id, qos, digest)
            self._write_metadata_yaml(force=True)
            return channel_id

    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """
        Append one serialized message.

        Parameters
        ----------
        topic : str
            A topic registered with :meth:`add_topic`.
        data : bytes-like
            CDR bytes including the 4-byte encapsulation header (what rclpy raw
            subscriptions and ``rclpy.serialization.serialize_message`` give).
        log_time_ns : int
            Receive time, ns since the epoch.
        publish_time_ns : int, optional
            Send time, ns; defaults to ``log_time_ns``.
        sequence : int
            Publisher sequence number, 0 if unknown.

        Raises
        ------
        KeyError
            If the topic was not added.
        ValueError
            On data shorter than the CDR header or bad timestamps.
        RuntimeError
            If the bag is closed.

        """
        payload = bytes(data)
        if len(payload) < 4:
            raise ValueError(f'topic {topic!r}: {len(payload)} bytes of data; CDR data starts '
                             'with a 4-byte encapsulation header')
        log_ns = _nonnegative_ns('log_time_ns', log_time_ns)
        pub_ns = log_ns if publish_time_ns is None else _nonnegative_ns(
            'publish_time_ns', publish_time_ns)
        with self._lock:
            self._check_open()
            entry = self._stats.topics.get(topic)
            if entry is None:
                raise KeyError(f'topic {topic!r} was not added (call add_topic first); '
                               f'known topics: {sorted(self._stats.topics)}')
            self._writer.add_message(channel_id=entry.channel_id, log_time=log_ns,
                                     data=payload, publish_time=pub_ns,
                                     sequence=int(sequence) & 0xFFFFFFFF)
            entry.message_count += 1
            stats = self._stats
            stats.message_count += 1
            stats.first_ns = log_ns if stats.first_ns is None else min(stats.first_ns, log_ns)
            stats.last_ns = log_ns if stats.last_ns is None else max(stats.last_ns, log_ns)
            if self._chunk_started is None:
                self._chunk_started = self._clock()
            self._chunk_bytes += _RECORD_OVERHEAD + len(payload)
            if self._chunk_bytes >= self._chunk_size or self._chunk_due():
                self._end_chunk()

    def flush_if_due(self) -> bool:
        """
        End the open chunk if it is older than ``max_chunk_seconds``.

        Returns
        -------
        bool
            Whether a chunk was written out.

        """
        with self._lock:
            if self._closed or not self._chunk_due():
                return False
            self._end_chunk()
            return True

    def flush(self) -> None:
        """Write out the open chunk (if it has messages) and flush the file."""
        with self._lock:
            if not self._closed:
                self._end_chunk()

    def close(self) -> None:
        """Finish the MCAP file (metadata record, summary, footer); rewrite metadata.yaml."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.flush()
                self._writer.add_metadata(
                    'rosbag2', {'serialized_metadata': self._serialized_metadata()})
                self._writer.finish()
                self._file.flush()
                if self._fsync:
                    os.fsync(self._file.fileno())
            finally:
                self._file.close()
            self._write_metadata_yaml(force=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- internals (lock held)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f'bag {self._path}: already closed')

    def _chunk_due(self) -> bool:
        if self._chunk_started is None or self._max_age is None:
            return False
        return self._clock() - self._chunk_started >= self._max_age

    def _end_chunk(self) -> None:
        self._writer.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        self._chunk_started = None
        self._chunk_bytes = 0
        self._write_metadata_yaml()

    def _metadata(self) -> dict[str, Any]:
        """Bag metadata in rosbag2's key order (``BagMetadata`` encode, version 9)."""
        stats = self._stats
        file_name = self._mcap_path.name
        return {
            'version': ROSBAG2_VERSION,
            'storage_identifier': STORAGE_IDENTIFIER,
            'duration': {'nanoseconds': stats.duration_ns},
            'starting_time': {'nanoseconds_since_epoch': stats.start_ns},
            'message_count': stats.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type_name,
                                    'serialization_format': MESSAGE_ENCODING,
                                    'offered_qos_profiles': [dict(q) for q in t.qos],
                                    'type_description_hash': t.type_hash},
                 'message_count': t.message_count}
                for t in stats.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [file_name],
            'files': [{'path': file_name,
                       'starting_time': {'nanoseconds_since_epoch': stats.start_ns},
                       'duration': {'nanoseconds': stats.duration_ns},
                       'message_count': stats.message_count}],
            'custom_data': dict(self._custom_data) or None,
            'ros_distro': self._ros_distro,
        }

    def _serialized_metadata(self) -> str:
        return yaml.safe_dump(self._metadata(), default_flow_style=False, sort_keys=False)

    def _write_metadata_yaml(self, force: bool = False) -> None:
        now = self._clock()
        if not force and now - self._last_yaml < _METADATA_YAML_INTERVAL:
            return
        self._last_yaml = now
        text = yaml.safe_dump({'rosbag2_bagfile_information': self._metadata()},
                              default_flow_style=False, sort_keys=False)
        target = self._path / 'metadata.yaml'
        tmp = self._path / '.metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        os.replace(tmp, target)


# ------------------------------------------------------------------------ reading


class BagMessage(NamedTuple):
    """One serialized message read back."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class DecodedBagMessage(NamedTuple):
    """One message decoded by ``mcap_ros2`` (attribute access like the ROS message)."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


class TopicInfo(NamedTuple):
    """Type, offered QoS (YAML string) and message count of one topic."""

    type_name: str
    offered_qos_profiles: str
    message_count: int


def _metadata_yaml(directory: Path) -> dict[str, Any] | None:
    """Return ``rosbag2_bagfile_information`` of a directory's metadata.yaml, or None."""
    path = directory / 'metadata.yaml'
    if not path.is_file():
        return None
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: not valid YAML: {err}') from err
    if not isinstance(data, dict) or not isinstance(
            data.get('rosbag2_bagfile_information'), dict):
        raise ValueError(f'{path}: no rosbag2_bagfile_information mapping')
    return data['rosbag2_bagfile_information']


def bag_files(path: str | os.PathLike[str]) -> list[Path]:
    """
    List the MCAP files of a bag directory (or return a single ``.mcap`` file).

    Parameters
    ----------
    path : str or Path
        Bag directory or MCAP file.

    Returns
    -------
    list of Path
        Files in ``relative_file_paths`` order when metadata.yaml lists them, else the
        directory's ``*.mcap`` files sorted by name.

    Raises
    ------
    FileNotFoundError
        If the path does not exist or holds no MCAP file.

    """
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f'bag {path}: no such file or directory')
    files: list[Path] = []
    meta = _metadata_yaml(path)
    for rel in (meta or {}).get('relative_file_paths') or []:
        for candidate in (path / rel, path / Path(rel).name, path.parent / rel):
            if candidate.is_file():
                files.append(candidate)
                break
    if not files:
        files = sorted(path.glob('*.mcap'))
    if not files:
        raise FileNotFoundError(f'bag {path}: no .mcap file in the directory')
    return files


def _chunk_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean a chunk's bytes are damaged (a torn write)."""
    errors: list[type[BaseException]] = [McapError, struct.error, ValueError, RuntimeError]
    try:
        import zstandard
        errors.append(zstandard.ZstdError)
    except ImportError:
        pass
    return tuple(errors)


def _mcap_records(mcap_path: Path) -> Iterator[Any]:
    """
    Yield the records of an MCAP file in file order, stopping at a truncated tail.

    Chunks are opened; records in the summary section (repeated schemas and channels,
    indexes, statistics) are yielded too.  A file cut short, also one without a header,
    ends the iteration without an error; a file that is not MCAP raises ``McapError``.
    """
    damaged = _chunk_errors()
    with open(mcap_path, 'rb') as stream:
        if len(stream.read(8)) < 8:
            return
        stream.seek(0)
        reader = StreamReader(stream, emit_chunks=True)
        records = reader.records
        while True:
            try:
                record = next(records)
            except (StopIteration, EndOfFile, struct.error):
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except damaged:
                    return
                yield from inner
            else:
                yield record


def mcap_is_complete(mcap_path: str | os.PathLike[str]) -> bool:
    """
    Tell whether an MCAP file ends with a footer and the closing magic.

    Parameters
    ----------
    mcap_path : str or Path
        The file.

    Returns
    -------
    bool
        False for a file cut short (a killed recorder).

    """
    path = Path(mcap_path)
    size = path.stat().st_size
    footer = 1 + 8 + 20 + 8
    if size < 8 + footer:
        return False
    with open(path, 'rb') as stream:
        stream.seek(-footer, io.SEEK_END)
        tail = stream.read(footer)
    return tail[:9] == b'\x02' + struct.pack('<Q', 20) and tail[-8:] == b'\x89MCAP0\r\n'


def _scan_bag(path: str | os.PathLike[str]
              ) -> Iterator[tuple[Path, Schema | None, Channel | None, Message | None]]:
    """
    Yield ``(file, schema, channel, message)`` for every channel and message record.

    A channel record comes with ``message`` None; a message with its channel (None if
    its channel record has not come yet) and that channel's schema.
    """
    for mcap_path in bag_files(path):
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in _mcap_records(mcap_path):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                yield mcap_path, schemas.get(record.schema_id), record, None
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                schema = None if channel is None else schemas.get(channel.schema_id)
                yield mcap_path, schema, channel, record


def _iter_bag(path: str | os.PathLike[str], topics: Iterable[str] | None
              ) -> Iterator[tuple[Path, Schema | None, Channel, Message]]:
    """Yield (file, schema, channel, message) of every readable message."""
    wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
    for mcap_path, schema, channel, message in _scan_bag(path):
        if message is None:
            continue
        if channel is None:
            raise McapError(f'{mcap_path}: message on channel {message.channel_id} '
                            'before its channel record')
        if wanted is None or channel.topic in wanted:
            yield mcap_path, schema, channel, message


def read_bag(path: str | os.PathLike[str], topics: Iterable[str] | None = None
             ) -> Iterator[BagMessage]:
    """
    Yield the serialized messages of a bag, also of one cut short by a crash.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics.

    Yields
    ------
    BagMessage
        ``(topic, type_name, cdr_bytes, log_time_ns, publish_time_ns)`` in file order
        (write order for bags from :class:`BagWriter`).

    """
    for _, schema, channel, message in _iter_bag(path, topics):
        type_name = schema.name if schema is not None else ''
        yield BagMessage(channel.topic, type_name, bytes(message.data), message.log_time,
                         message.publish_time)


def decode_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None
                    ) -> Iterator[DecodedBagMessage]:
    """
    Yield decoded messages of a bag without rclpy (needs ``mcap-ros2-support``).

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file; a truncated file yields its complete chunks.
    topics : iterable of str, optional
        Only these topics.

    Yields
    ------
    DecodedBagMessage
        ``(topic, log_time_ns, publish_time_ns, message)``; fields of ``message`` are
        attributes named as in the ``.msg`` (arrays as lists).

    Raises
    ------
    ImportError
        If ``mcap_ros2`` is not installed.
    ValueError
        If a channel is not ``cdr`` with a ``ros2msg`` schema.

    """
    try:
        from mcap_ros2.decoder import DecoderFactory
    except ImportError as err:
        raise ImportError('decode_messages needs mcap-ros2-support '
                          '(pip install mcap-ros2-support)') from err
    current = None
    decoders: dict[int, Callable[[bytes], Any]] = {}
    for mcap_path, schema, channel, message in _iter_bag(path, topics):
        if mcap_path != current:    # ids are per file; so is the factory's cache
            current, factory, decoders = mcap_path, DecoderFactory(), {}
        decoder = decoders.get(channel.id)
        if decoder is None:
            decoder = factory.decoder_for(channel.message_encoding, schema)
            if decoder is None:
                raise ValueError(
                    f'topic {channel.topic!r}: cannot decode encoding '
                    f'{channel.message_encoding!r} with schema '
                    f'{None if schema is None else (schema.name, schema.encoding)}')
            decoders[channel.id] = decoder
        yield DecodedBagMessage(channel.topic, message.log_time, message.publish_time,
                                decoder(message.data))


def bag_topics(path: str | os.PathLike[str]) -> dict[str, TopicInfo]:
    """
    Count the readable messages per topic by scanning the bag.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file (truncated files are fine).

    Returns
    -------
    dict of str to TopicInfo
        ``topic -> (type_name, offered_qos_profiles YAML, message_count)`` for every
        channel, also those without messages.

    """
    counts: dict[str, int] = {}
    info: dict[str, tuple[str, str]] = {}
    for _, schema, channel, message in _scan_bag(path):
        if channel is None:
            continue
        if message is None:
            info.setdefault(channel.topic, (
                schema.name if schema is not None else '',
                channel.metadata.get('offered_qos_profiles', '')))
            counts.setdefault(channel.topic, 0)
        else:
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return {topic: TopicInfo(info[topic][0], info[topic][1], counts.get(topic, 0))
            for topic in info}


def bag_metadata(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """
    Read the rosbag2 bag metadata.

    Parameters
    ----------
    path : str or Path
        Bag directory (its metadata.yaml) or ``.mcap`` file (its ``rosbag2`` metadata
        record, present only if the writer was closed).

    Returns
    -------
    dict or None
        The ``rosbag2_bagfile_information`` mapping, or None if there is none.

    """
    path = Path(path)
    if path.is_dir():
        meta = _metadata_yaml(path)
        if meta is not None:
            return meta
        files = bag_files(path)
    else:
        files = [path]
    for mcap_path in files:
        for record in _mcap_records(mcap_path):
            if isinstance(record, Metadata) and record.name == 'rosbag2':
                text = record.metadata.get('serialized_metadata', '')
                if text:
                    data = yaml.safe_load(text)
                    return data if isinstance(data, dict) else None
    return None
