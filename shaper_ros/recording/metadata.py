"""
The rosbag2 bag metadata (Jazzy, metadata version 9): built, written and read back.

rosbag2 keeps one mapping twice: in ``NAME/metadata.yaml`` under the top-level key
``rosbag2_bagfile_information``, and, once the writer has closed the file, in the MCAP
metadata record ``rosbag2`` under the key ``serialized_metadata``.  Keys come in the order
rosbag2 writes them (rosbags' writer sorts them; both read either).  Version 9 writes the
QoS policies as names and ``offered_qos_profiles`` as a YAML list (see :mod:`.qos`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import stat
from typing import Any, Iterable, Mapping

from mcap.well_known import MessageEncoding
import yaml

ROSBAG2_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
#: Name of the MCAP metadata record and its one key.
METADATA_RECORD = 'rosbag2'
SERIALIZED_METADATA = 'serialized_metadata'
METADATA_YAML = 'metadata.yaml'
_TOP_KEY = 'rosbag2_bagfile_information'
#: Largest metadata.yaml read (bytes); rosbag2's are a few kB per topic.
METADATA_YAML_LIMIT = 16 * 1024 * 1024


@dataclass
class TopicMetadata:
    """
    One recorded topic as the bag metadata lists it.

    Attributes
    ----------
    name : str
        Fully qualified topic name.
    type_name : str
        ``pkg/msg/Type``.
    offered_qos_profiles : list of dict
        Normalized QoS profiles, one per publisher.
    type_hash : str
        RIHS01 type hash.
    message_count : int
        Messages written so far.

    """

    name: str
    type_name: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_hash: str = ''
    message_count: int = 0


def bagfile_information(topics: Iterable[TopicMetadata], file_name: str,
                        first_ns: int | None, last_ns: int | None,
                        custom_data: Mapping[str, str] | None = None,
                        ros_distro: str = ROS_DISTRO) -> dict[str, Any]:
    """
    Build the bag metadata of a one-file MCAP bag in rosbag2's key order.

    Parameters
    ----------
    topics : iterable of TopicMetadata
        The topics, in channel order.
    file_name : str
        Name of the MCAP file inside the bag directory.
    first_ns, last_ns : int or None
        Earliest and latest log time written, ns; None before the first message.
    custom_data : mapping of str to str, optional
        ``custom_data`` (written as null when empty).
    ros_distro : str
        ``ros_distro``.

    Returns
    -------
    dict
        The ``rosbag2_bagfile_information`` mapping.

    """
    topics = list(topics)
    count = sum(t.message_count for t in topics)
    start = first_ns if first_ns is not None else 0
    duration = 0 if first_ns is None or last_ns is None else last_ns - first_ns
    return {
        'version': ROSBAG2_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type_name,
                                'serialization_format': MessageEncoding.CDR,
                                'offered_qos_profiles': [dict(q)
                                                         for q in t.offered_qos_profiles],
                                'type_description_hash': t.type_hash},
             'message_count': t.message_count}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name,
                   'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration},
                   'message_count': count}],
        'custom_data': dict(custom_data or {}) or None,
        'ros_distro': ros_distro,
    }


def serialize_metadata(info: Mapping[str, Any]) -> str:
    """Return the bag metadata as the YAML text of the ``rosbag2`` MCAP record."""
    return yaml.safe_dump(dict(info), default_flow_style=False, sort_keys=False)


def parse_serialized_metadata(text: str) -> dict[str, Any] | None:
    """
    Parse the text of the ``rosbag2`` MCAP record; None if empty or not a mapping.

    Raises
    ------
    ValueError
        If the text is not YAML (or nested too deeply to parse).

    """
    if not text:
        return None
    data = _load_yaml(text, f'{METADATA_RECORD} record')
    if isinstance(data, dict) and isinstance(data.get(_TOP_KEY), dict):
        return data[_TOP_KEY]       # the metadata.yaml form, tolerated
    return data if isinstance(data, dict) else None


def _load_yaml(text: str, what: str) -> Any:
    """yaml.safe_load, every failure a ValueError naming ``what``."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        problem = getattr(err, 'problem', None) or type(err).__name__
        mark = getattr(err, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise ValueError(f'{what}: not valid YAML: {problem}{where}') from err
    except RecursionError as err:
        raise ValueError(f'{what}: nested too deeply to parse') from err


def write_metadata_yaml(directory: Path, info: Mapping[str, Any]) -> None:
    """
    Replace ``directory/metadata.yaml`` atomically with the given bag metadata.

    Parameters
    ----------
    directory : Path
        Bag directory.
    info : mapping
        The ``rosbag2_bagfile_information`` mapping.

    """
    text = yaml.safe_dump({_TOP_KEY: dict(info)}, default_flow_style=False, sort_keys=False)
    tmp = directory / f'.{METADATA_YAML}.tmp'
    try:
        tmp.write_text(text, encoding='utf-8')
        # A reader (or a crash) sees the old file or the new one, never a torn one.
        os.replace(tmp, directory / METADATA_YAML)
    except OSError:
        tmp.unlink(missing_ok=True)     # a full disk: the old file stays
        raise


def read_metadata_yaml(directory: Path) -> dict[str, Any] | None:
    """
    Read ``rosbag2_bagfile_information`` from a directory's metadata.yaml.

    Parameters
    ----------
    directory : Path
        Bag directory.

    Returns
    -------
    dict or None
        The mapping, or None if the directory has no metadata.yaml.

    Raises
    ------
    ValueError
        If the file is not a regular file, is larger than :data:`METADATA_YAML_LIMIT`,
        is not UTF-8 YAML or lacks the ``rosbag2_bagfile_information`` mapping.
    OSError
        If it cannot be read.

    """
    path = directory / METADATA_YAML
    try:
        info = path.stat()
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f'{path}: not a regular file')
    if info.st_size > METADATA_YAML_LIMIT:
        raise ValueError(f'{path}: {info.st_size} bytes, over the limit of '
                         f'{METADATA_YAML_LIMIT} for bag metadata')
    with open(path, 'rb') as stream:
        raw = stream.read(METADATA_YAML_LIMIT + 1)
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ValueError(f'{path}: not UTF-8 text (byte {err.start})') from err
    data = _load_yaml(text, str(path))
    if not isinstance(data, dict) or not isinstance(data.get(_TOP_KEY), dict):
        raise ValueError(f'{path}: no {_TOP_KEY} mapping')
    return data[_TOP_KEY]
