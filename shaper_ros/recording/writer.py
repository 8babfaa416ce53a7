"""
The bag writer: rosbag2's MCAP layout, crash-tolerant up to the last chunk.

Layout written (that of rosbag2 Jazzy with its MCAP storage plugin):

- ``NAME/NAME_0.mcap`` with header profile ``ros2``; per type one schema ``pkg/msg/Type``
  (encoding ``ros2msg``, see :mod:`.schema`); per topic one ``cdr`` channel with metadata
  ``offered_qos_profiles`` (a YAML string, see :mod:`.qos`) and ``topic_type_hash``
  (``RIHS01_...``); messages with log time = receive time and publish time = send time (ns);
  at close a metadata record ``rosbag2`` whose key ``serialized_metadata`` holds the bag
  metadata as YAML (see :mod:`.metadata`).
- ``NAME/metadata.yaml``, written at open, rewritten as chunks are flushed and at close.

Crash tolerance: the MCAP writer keeps the open chunk in memory, and a killed process writes
no footer or summary.  :class:`BagWriter` closes a chunk once its first message is older
than ``max_chunk_seconds`` (checked on every write and by :meth:`BagWriter.flush_if_due`,
which a timer may call), so SIGKILL loses at most that window; the readers of
:mod:`.reader` read such a file up to its last complete chunk.  rosbags' writer holds its
chunk (up to 1 MiB) and metadata.yaml until close, which is why this one exists.

Write failures (a full disk, a file size limit): the first one raises
:class:`BagWriteError`; the file is cut back to its last complete chunk at once, nothing
more is written to it, and every later :meth:`BagWriter.write` raises again and is
counted in :attr:`BagWriter.lost_counts`, with the messages of the chunk that failed.
:meth:`BagWriter.close` then ends the file after its last complete chunk (the ``rosbag2``
record, a data end and a footer without summary, if the disk takes them) and raises
:class:`BagWriteError` saying what was kept and what was lost.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
import threading
import time
from typing import Any, Callable, Mapping, Sequence

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer

from .metadata import bagfile_information, METADATA_RECORD, ROS_DISTRO
from .metadata import serialize_metadata, SERIALIZED_METADATA, TopicMetadata
from .metadata import write_metadata_yaml
from .qos import normalize_qos, qos_profile_yaml
from .schema import parse_type_name, ros2msg_schema, type_hash
from .sink import BagWriteError, end_without_summary, FileSink, why as _why
from .. import __version__

_NO_AUTO_CHUNK = 1 << 62          # the mcap Writer never ends a chunk by itself
_RECORD_OVERHEAD = 9 + 22          # opcode + length, then channel/sequence/times
_METADATA_YAML_INTERVAL = 1.0      # s between metadata.yaml rewrites on flushes
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE}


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
    on_error : callable, optional
        Told (one line) when metadata.yaml cannot be rewritten; the MCAP file goes on.
        Default: the ``shaper_ros.recording`` logger.

    Raises
    ------
    FileExistsError
        If ``directory`` exists and is a file, or is a non-empty directory and
        ``overwrite`` is false.
    BagWriteError
        If the directory or its files cannot be created or written.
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
                 clock: Callable[[], float] = time.monotonic,
                 on_error: Callable[[str], None] | None = None) -> None:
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
        try:
            if path.exists() or path.is_symlink():
                if not path.is_dir():
                    raise FileExistsError(f'bag directory {path}: exists and is not a '
                                          'directory')
                if any(path.iterdir()) and not overwrite:
                    raise FileExistsError(f'bag directory {path}: exists and is not empty')
            path.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise
        except OSError as err:
            raise BagWriteError(f'bag directory {path}: cannot create it: {_why(err)}') \
                from err

        self._path = path
        self._name = path.name
        self._mcap_path = path / f'{self._name}_0.mcap'
        self._chunk_size = chunk_size
        self._max_age = None if max_chunk_seconds is None else float(max_chunk_seconds)
        self._fsync = bool(fsync)
        self._ros_distro = str(ros_distro)
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._clock = clock
        self._on_error = on_error or logging.getLogger('shaper_ros.recording').error
        self._lock = threading.Lock()
        self._topics: dict[str, TopicMetadata] = {}
        self._channel_ids: dict[str, int] = {}
        self._first_ns: int | None = None
        self._last_ns: int | None = None
        self._schema_ids: dict[str, int] = {}
        self._chunk_started: float | None = None
        self._chunk_bytes = 0
        self._last_yaml = -float('inf')
        self._closed = False
        self._pending: dict[str, int] = {}     # messages per topic in the open chunk
        self._lost: dict[str, int] = {}
        self._failure: str | None = None
        self._good_offset = 0                  # end of the last complete record on disk
        self._yaml_failed = False

        try:
            self._file = FileSink(self._mcap_path)
        except OSError as err:
            raise BagWriteError(f'bag file {self._mcap_path}: cannot create it: '
                                f'{_why(err)}') from err
        try:
            self._writer = Writer(self._file, chunk_size=_NO_AUTO_CHUNK,
                                  compression=_COMPRESSION[key])
            self._writer.start(profile=Profile.ROS2, library=self.library)
            self._good_offset = self._file.position
            write_metadata_yaml(self._path, self._metadata())
        except OSError as err:
            os.close(self._file.fd)
            raise BagWriteError(f'bag {path}: cannot write it: {_why(err)}') from err
        except BaseException:
            os.close(self._file.fd)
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
            return sum(t.message_count for t in self._topics.values())

    @property
    def topic_counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {n: t.message_count for n, t in self._topics.items()}

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    @property
    def failure(self) -> str | None:
        """Why writing stopped (the first failed write), None while all is well."""
        return self._failure

    @property
    def lost_counts(self) -> dict[str, int]:
        """Messages per topic given to :meth:`write` that are not in the file."""
        with self._lock:
            return dict(self._lost)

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
            existing = self._topics.get(name)
            if existing is not None:
                if existing.type_name != full_type:
                    raise ValueError(f'topic {name!r}: already added with type '
                                     f'{existing.type_name}, not {full_type}')
                return self._channel_ids[name]
            digest = type_hash(full_type)
            schema_id = self._schema_ids.get(full_type)
            if schema_id is None:
                text = ros2msg_schema(full_type)
                schema_id = self._writer.register_schema(
                    name=full_type, encoding=SchemaEncoding.ROS2, data=text.encode('utf-8'))
                self._schema_ids[full_type] = schema_id
            channel_id = self._writer.register_channel(
                topic=name, message_encoding=MessageEncoding.CDR, schema_id=schema_id,
                metadata={'offered_qos_profiles': qos_profile_yaml(qos),
                          'topic_type_hash': digest})
            self._topics[name] = TopicMetadata(name, full_type, qos, digest)
            self._channel_ids[name] = channel_id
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
        BagWriteError
            If this write failed or an earlier one did: the message is counted in
            :attr:`lost_counts`.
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
            entry = self._topics.get(topic)
            if entry is None:
                raise KeyError(f'topic {topic!r} was not added (call add_topic first); '
                               f'known topics: {sorted(self._topics)}')
            if self._failure is not None:
                self._lost[topic] = self._lost.get(topic, 0) + 1
                raise BagWriteError(self._failure)
            self._writer.add_message(channel_id=self._channel_ids[topic], log_time=log_ns,
                                     data=payload, publish_time=pub_ns,
                                     sequence=int(sequence) & 0xFFFFFFFF)
            entry.message_count += 1
            self._pending[topic] = self._pending.get(topic, 0) + 1
            first, last = self._first_ns, self._last_ns
            self._first_ns = log_ns if first is None else min(first, log_ns)
            self._last_ns = log_ns if last is None else max(last, log_ns)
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

        Raises
        ------
        BagWriteError
            If writing the chunk failed (later calls return False).

        """
        with self._lock:
            if self._closed or self._failure is not None or not self._chunk_due():
                return False
            self._end_chunk()
            return True

    def flush(self) -> None:
        """Write out the open chunk (if it has messages); BagWriteError if that fails."""
        with self._lock:
            if not self._closed and self._failure is None:
                self._end_chunk()

    def close(self) -> None:
        """
        Finish the MCAP file (metadata record, summary, footer); rewrite metadata.yaml.

        Raises
        ------
        BagWriteError
            If a write failed, now or before: the file then ends after its last complete
            chunk; the message says how many messages it holds and how many were lost.

        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if self._failure is None:
                    try:
                        self._writer.flush()
                        self._mark_written()
                        self._writer.add_metadata(METADATA_RECORD, {
                            SERIALIZED_METADATA: serialize_metadata(self._metadata())})
                        self._writer.finish()
                        if self._fsync:
                            os.fsync(self._file.fd)
                    except OSError as err:
                        self._fail(err)
                if self._failure is not None:
                    self._end_after_failure()
            finally:
                os.close(self._file.fd)
            self._write_metadata_yaml(force=True)
            if self._failure is not None:
                kept = sum(t.message_count for t in self._topics.values())
                lost = sum(self._lost.values())
                raise BagWriteError(f'{self._failure}; the bag holds {kept} messages, '
                                    f'{lost} were lost {dict(sorted(self._lost.items()))}')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: object, *exc_info: object) -> None:
        try:
            self.close()
        except BagWriteError:
            if exc_type is None:    # never hide the exception that ended the block
                raise

    # -- internals (lock held)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f'bag {self._path}: already closed')

    def _chunk_due(self) -> bool:
        if self._chunk_started is None or self._max_age is None:
            return False
        return self._clock() - self._chunk_started >= self._max_age

    def _end_chunk(self) -> None:
        try:
            self._writer.flush()
            if self._fsync:
                os.fsync(self._file.fd)
        except OSError as err:
            self._fail(err)
            raise BagWriteError(self._failure) from err
        self._mark_written()
        self._write_metadata_yaml()

    def _mark_written(self) -> None:
        """Take the open chunk as on disk: its offset is the last good one."""
        self._good_offset = self._file.position
        self._pending.clear()
        self._chunk_started = None
        self._chunk_bytes = 0

    def _fail(self, err: OSError) -> None:
        """Stop writing: cut the file back to its last complete chunk; count the lost."""
        self._failure = (f'bag {self._mcap_path}: writing failed at byte '
                         f'{self._file.position}: {_why(err)}')
        for topic, count in self._pending.items():
            self._topics[topic].message_count -= count
            self._lost[topic] = self._lost.get(topic, 0) + count
        self._pending.clear()
        try:
            os.ftruncate(self._file.fd, self._good_offset)
        except OSError:
            pass                # a reader stops at the torn chunk all the same

    def _end_after_failure(self) -> None:
        """End the file after its last complete chunk, without a summary (if it fits)."""
        end_without_summary(self._file.fd, self._good_offset, {
            SERIALIZED_METADATA: serialize_metadata(self._metadata())})

    def _metadata(self) -> dict[str, Any]:
        return bagfile_information(self._topics.values(), self._mcap_path.name,
                                   self._first_ns, self._last_ns, self._custom_data,
                                   self._ros_distro)

    def _write_metadata_yaml(self, force: bool = False) -> None:
        now = self._clock()
        if not force and now - self._last_yaml < _METADATA_YAML_INTERVAL:
            return
        self._last_yaml = now
        try:
            write_metadata_yaml(self._path, self._metadata())
        except OSError as err:
            # the MCAP file is the record; metadata.yaml is tried again at the next chunk
            if not self._yaml_failed:
                self._yaml_failed = True
                self._on_error(f'bag {self._path}: metadata.yaml not written: {_why(err)}')
            return
        self._yaml_failed = False
