"""
Readers of rosbag2 MCAP bags, also of files cut short by a crash, damaged or foreign.

:func:`read_bag` (serialized messages), :func:`decode_messages` (decoded by
``mcap-ros2-support``, no rclpy), :func:`bag_topics` (types, QoS, counts) and
:func:`bag_metadata` scan the files linearly (:mod:`.scan`): a file cut short is read up
to its last complete chunk, a damaged chunk is skipped and reading goes on after it, and
each such event is a note in a :class:`ReadReport` (or, without one, a warning of the
``shaper_ros.recording`` logger) saying where and how many messages were read.  A path
that is not a bag raises :class:`BagNotFoundError`, a file that is not readable MCAP
:class:`BagReadError`.  Messages that do not decode are skipped and counted per topic.
:func:`mcap_is_complete` tells whether a file was finished.
"""

from __future__ import annotations

import os
from pathlib import Path
import stat
from typing import Any, Callable, Iterable, Iterator, Mapping, NamedTuple

from mcap.records import Channel, Message, Metadata, Schema

from .metadata import METADATA_RECORD, parse_serialized_metadata, read_metadata_yaml
from .metadata import SERIALIZED_METADATA
from .report import BagNotFoundError, BagReadError, default_report, ReadReport, short
from .scan import FOOTER_LENGTH, MAGIC, open_regular, scan_file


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


def _inside(root: Path, candidate: Path) -> Path | None:
    """Return ``candidate`` resolved if it is a regular file inside ``root``, else None."""
    try:
        resolved = candidate.resolve()
        return resolved if resolved.is_relative_to(root) and \
            stat.S_ISREG(resolved.stat().st_mode) else None
    except (OSError, RuntimeError, ValueError):    # loops, bad names
        return None


def bag_files(path: str | os.PathLike[str], report: ReadReport | None = None) -> list[Path]:
    """
    List the MCAP files of a bag directory (or return a single ``.mcap`` file).

    Parameters
    ----------
    path : str or Path
        Bag directory or MCAP file.
    report : ReadReport, optional
        Receives notes on files listed but missing or outside the directory, on a
        metadata.yaml that does not parse and on ``.mcap`` files it does not list.

    Returns
    -------
    list of Path
        The regular files inside the directory (symbolic links resolved, none leading
        out of it) that metadata.yaml lists in ``relative_file_paths`` order, each once;
        if it lists none of them, the directory's ``*.mcap`` files sorted by name.

    Raises
    ------
    BagNotFoundError
        If the path does not exist, is neither a file nor a directory, or holds no MCAP
        file.

    """
    report = default_report(report)
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError as err:
        raise BagNotFoundError(path, 'no such file or directory') from err
    except (OSError, RuntimeError, ValueError) as err:
        why = getattr(err, 'strerror', None) or short(err, 100)
        raise BagNotFoundError(path, f'cannot look at it: {why}') from err
    if not stat.S_ISDIR(mode):
        return [path]           # a file; open_regular says what is wrong with it
    root = path.resolve()
    try:
        meta = read_metadata_yaml(path)
    except (OSError, ValueError) as err:
        report.note(f'{short(err, 200)}: ignored, the .mcap files are read')
        meta = None
    listed = (meta or {}).get('relative_file_paths') or []
    if not isinstance(listed, list):
        report.note(f'{path.name}/metadata.yaml: relative_file_paths is not a list: ignored')
        listed = []
    files: list[Path] = []
    for rel in listed:
        if not isinstance(rel, str) or not rel:
            report.note(f'metadata.yaml lists {short(repr(rel), 60)}, not a file name: '
                        'ignored')
            continue
        found = _inside(root, root / rel) or _inside(root, root / Path(rel).name)
        if found is None:
            report.note(f'metadata.yaml lists {short(rel, 80)!r}: no such file inside '
                        f'{path.name}/, ignored')
        elif found not in files:
            files.append(found)
    present, ignored = [], 0
    for candidate in sorted(root.glob('*.mcap')):
        found = _inside(root, candidate)
        if found is None:
            ignored += 1
            report.note(f'{path.name}/{short(candidate.name, 80)}: not a regular file inside '
                        'the bag directory, ignored')
        elif found not in present:
            present.append(found)
    if files:
        for other in present:
            if other not in files:
                report.note(f'{path.name}/{other.name}: not listed in metadata.yaml, '
                            'ignored')
        return files
    if not present:
        raise BagNotFoundError(path, 'no .mcap file in the directory' + (
            f' ({ignored} ignored: not regular files inside it)' if ignored else ''))
    return present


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
        False for a file cut short (a killed recorder) and for anything that is not a
        readable regular file.

    """
    footer = 1 + 8 + FOOTER_LENGTH + len(MAGIC)
    try:
        stream, size = open_regular(Path(mcap_path))
    except BagReadError:
        return False
    with stream:
        if size < len(MAGIC) + footer:
            return False
        stream.seek(size - footer)
        tail = stream.read(footer)
    opening = bytes([0x02]) + FOOTER_LENGTH.to_bytes(8, 'little')
    return tail.startswith(opening) and tail.endswith(MAGIC)


def _scan_bag(path: str | os.PathLike[str], report: ReadReport
              ) -> Iterator[tuple[Path, Schema | None, Channel | None, Message | None]]:
    """
    Yield ``(file, schema, channel, message)`` for every channel and message record.

    A channel record comes with ``message`` None; a message with its channel and that
    channel's schema.  A message whose channel is unknown is skipped and counted.
    """
    for mcap_path in bag_files(path, report):
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in scan_file(mcap_path, report):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                yield mcap_path, schemas.get(record.schema_id), record, None
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    report.skip(f'(channel {record.channel_id})', 'no channel record '
                                '(lost in a damaged chunk, or never written)')
                    continue
                report.counts[channel.topic] = report.counts.get(channel.topic, 0) + 1
                yield mcap_path, schemas.get(channel.schema_id), channel, record


def _iter_bag(path: str | os.PathLike[str], topics: Iterable[str] | None,
              report: ReadReport) -> Iterator[tuple[Path, Schema | None, Channel, Message]]:
    """Yield (file, schema, channel, message) of every readable message."""
    wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
    for mcap_path, schema, channel, message in _scan_bag(path, report):
        if message is not None and (wanted is None or channel.topic in wanted):
            yield mcap_path, schema, channel, message


def read_bag(path: str | os.PathLike[str], topics: Iterable[str] | None = None, *,
             report: ReadReport | None = None) -> Iterator[BagMessage]:
    """
    Yield the serialized messages of a bag, also of one cut short by a crash.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file.
    topics : iterable of str, optional
        Only these topics.
    report : ReadReport, optional
        Receives the notes (where reading stopped, what was skipped) and counts.

    Yields
    ------
    BagMessage
        ``(topic, type_name, cdr_bytes, log_time_ns, publish_time_ns)`` in file order
        (write order for bags from :class:`BagWriter`).

    Raises
    ------
    BagNotFoundError, BagReadError
        See the module.

    """
    report = default_report(report)
    for _, schema, channel, message in _iter_bag(path, topics, report):
        type_name = schema.name if schema is not None else ''
        yield BagMessage(channel.topic, type_name, bytes(message.data), message.log_time,
                         message.publish_time)


def full_type_name(name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/Type`` (other names unchanged)."""
    parts = name.split('/')
    return f'{parts[0]}/msg/{parts[1]}' if len(parts) == 2 else name


def _decoder(factory: Any, channel: Channel, schema: Schema | None
             ) -> tuple[Callable[[bytes], Any] | None, str]:
    """Return a channel's decoder, or None and why there is none."""
    what = ('no schema' if schema is None else
            f'schema {short(schema.name, 60)!r} ({short(schema.encoding, 20) or "no encoding"})')
    try:
        decoder = factory.decoder_for(channel.message_encoding, schema)
    except Exception as err:  # noqa: B902 - mcap_ros2 on a hostile schema text
        return None, f'{what} does not parse ({type(err).__name__}: {short(err, 80)})'
    if decoder is None:
        return None, (f'cannot decode encoding {short(channel.message_encoding, 20)!r} '
                      f'with {what}: ros2msg schemas and cdr messages only')
    return decoder, ''


def decode_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None, *,
                    types: Mapping[str, str] | None = None,
                    report: ReadReport | None = None) -> Iterator[DecodedBagMessage]:
    """
    Yield decoded messages of a bag without rclpy (needs ``mcap-ros2-support``).

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file; a truncated file yields its complete chunks.
    topics : iterable of str, optional
        Only these topics.
    types : mapping of str to str, optional
        Expected type (``pkg/msg/Type``) per topic: messages recorded under another type
        are skipped (and counted) instead of decoded.
    report : ReadReport, optional
        Receives the notes and the messages skipped per topic and why: no ``ros2msg``
        schema or ``cdr`` encoding, a schema that does not parse, bytes that do not
        decode, an unexpected type.

    Yields
    ------
    DecodedBagMessage
        ``(topic, log_time_ns, publish_time_ns, message)``; fields of ``message`` are
        attributes named as in the ``.msg`` (arrays as lists).

    Raises
    ------
    ImportError
        If ``mcap_ros2`` is not installed.
    BagNotFoundError, BagReadError
        See the module.

    """
    try:
        from mcap_ros2.decoder import DecoderFactory
    except ImportError as err:
        raise ImportError('decode_messages needs mcap-ros2-support '
                          '(pip install mcap-ros2-support)') from err
    report = default_report(report)
    expected = {t: full_type_name(n) for t, n in (types or {}).items()}
    current = None
    decoders: dict[int, tuple[Callable[[bytes], Any] | None, str]] = {}
    for mcap_path, schema, channel, message in _iter_bag(path, topics, report):
        if mcap_path != current:    # ids are per file; so is the factory's cache
            current, factory, decoders = mcap_path, DecoderFactory(), {}
        decoder, why = decoders.get(channel.id) or (None, None)
        if why is None:
            want = expected.get(channel.topic)
            got = full_type_name(schema.name) if schema is not None else ''
            if want is not None and got != want:
                decoder, why = None, f'recorded as {short(got, 60) or "no type"}, not {want}'
            else:
                decoder, why = _decoder(factory, channel, schema)
            decoders[channel.id] = decoder, why
        if decoder is None:
            report.skip(channel.topic, why)
            continue
        try:
            value = decoder(message.data)
        except Exception as err:  # noqa: B902 - mcap_ros2 on bytes that do not decode
            report.skip(channel.topic, f'{len(message.data)} bytes do not decode as '
                        f'{short(schema.name, 60)} ({type(err).__name__})')
            continue
        yield DecodedBagMessage(channel.topic, message.log_time, message.publish_time, value)


def bag_topics(path: str | os.PathLike[str], *, report: ReadReport | None = None
               ) -> dict[str, TopicInfo]:
    """
    Count the readable messages per topic by scanning the bag.

    Parameters
    ----------
    path : str or Path
        Bag directory or ``.mcap`` file (truncated or damaged files are fine).
    report : ReadReport, optional
        Receives the notes.

    Returns
    -------
    dict of str to TopicInfo
        ``topic -> (type_name, offered_qos_profiles YAML, message_count)`` for every
        channel, also those without messages.

    """
    report = default_report(report)
    counts: dict[str, int] = {}
    info: dict[str, tuple[str, str]] = {}
    for _, schema, channel, message in _scan_bag(path, report):
        if message is None:
            qos = channel.metadata.get('offered_qos_profiles', '')
            info.setdefault(channel.topic, (schema.name if schema is not None else '',
                                            qos if isinstance(qos, str) else ''))
            counts.setdefault(channel.topic, 0)
        else:
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return {topic: TopicInfo(info[topic][0], info[topic][1], counts.get(topic, 0))
            for topic in info}


def bag_metadata(path: str | os.PathLike[str], *, report: ReadReport | None = None
                 ) -> dict[str, Any] | None:
    """
    Read the rosbag2 bag metadata.

    Parameters
    ----------
    path : str or Path
        Bag directory (its metadata.yaml) or ``.mcap`` file (its ``rosbag2`` metadata
        record, present only if the writer was closed).
    report : ReadReport, optional
        Receives the notes (a metadata.yaml or record that does not parse).

    Returns
    -------
    dict or None
        The ``rosbag2_bagfile_information`` mapping, or None if there is none.

    """
    report = default_report(report)
    path = Path(path)
    if path.is_dir():
        try:
            meta = read_metadata_yaml(path)
        except (OSError, ValueError) as err:
            report.note(f'{short(err, 200)}: ignored')
            meta = None
        if meta is not None:
            return meta
    for mcap_path in bag_files(path, report):
        for record in scan_file(mcap_path, report):
            if isinstance(record, Metadata) and record.name == METADATA_RECORD:
                text = record.metadata.get(SERIALIZED_METADATA, '')
                try:
                    meta = parse_serialized_metadata(text) if text else None
                except ValueError as err:
                    report.note(f'{mcap_path.name}: rosbag2 metadata record: '
                                f'{short(err, 160)}')
                    meta = None
                if meta is not None:
                    return meta
    return None
