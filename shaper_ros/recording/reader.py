"""
Readers of rosbag2 MCAP bags that also read files cut short by a crash.

:func:`read_bag` (serialized messages), :func:`decode_messages` (decoded by
``mcap-ros2-support``, no rclpy), :func:`bag_topics` (types, QoS, counts) and
:func:`bag_metadata` scan the file linearly with mcap's :class:`~mcap.stream_reader.StreamReader`
and stop cleanly at a truncated or damaged tail, after the last complete chunk; mcap's
seeking reader and rosbags need the footer.  :func:`mcap_is_complete` tells whether a file
was finished.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import struct
from typing import Any, Callable, Iterable, Iterator, NamedTuple

from mcap.exceptions import InvalidMagic, McapError, UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .metadata import METADATA_RECORD, parse_serialized_metadata, read_metadata_yaml
from .metadata import SERIALIZED_METADATA

_MAGIC = b'\x89MCAP0\r\n'          # opens and closes every MCAP file
_FOOTER_LENGTH = 8 + 8 + 4         # summary start, summary offset start, summary CRC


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
    meta = read_metadata_yaml(path)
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


def _damage_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean the bytes are cut short or damaged (a torn write)."""
    # CRC failures are ValueErrors; lz4 raises RuntimeError on a torn frame.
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

    mcap's stream reader opens the chunks, each as a whole, after checking its CRC, so a
    chunk cut short or damaged yields nothing and ends the iteration without an error; so
    does a file without a header.  Records of the summary section (repeated schemas and
    channels, indexes, statistics) are yielded too.  A file that is not MCAP raises
    ``InvalidMagic`` (a ``McapError``), one with a compression mcap cannot decompress here
    ``UnsupportedCompressionError``.
    """
    damaged = _damage_errors()
    with open(mcap_path, 'rb') as stream:
        if len(stream.read(len(_MAGIC))) < len(_MAGIC):
            return
        stream.seek(0)
        records = StreamReader(stream, validate_crcs=True).records
        started = False
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except UnsupportedCompressionError:
                raise
            except InvalidMagic:
                if not started:
                    raise
                return          # a torn closing magic
            except damaged:
                return
            started = True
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
    footer = 1 + 8 + _FOOTER_LENGTH + len(_MAGIC)
    if path.stat().st_size < len(_MAGIC) + footer:
        return False
    with open(path, 'rb') as stream:
        stream.seek(-footer, io.SEEK_END)
        tail = stream.read(footer)
    opening = bytes([Opcode.FOOTER]) + struct.pack('<Q', _FOOTER_LENGTH)
    return tail.startswith(opening) and tail.endswith(_MAGIC)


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
        meta = read_metadata_yaml(path)
        if meta is not None:
            return meta
        files = bag_files(path)
    else:
        files = [path]
    for mcap_path in files:
        for record in _mcap_records(mcap_path):
            if isinstance(record, Metadata) and record.name == METADATA_RECORD:
                text = record.metadata.get(SERIALIZED_METADATA, '')
                if text:
                    return parse_serialized_metadata(text)
    return None
