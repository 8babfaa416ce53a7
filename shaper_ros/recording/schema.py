"""
Message definitions for MCAP schemas, found in the installed interface packages.

rosbag2's MCAP storage plugin (``rosbag2_storage_mcap``) stores for each type a
``ros2msg`` schema: the type's ``.msg`` file verbatim, then every dependency once,
depth-first (the dependencies of one file in sorted order), each after a newline, a line
of 80 ``=`` and a line ``MSG: pkg/Type``.  The channel metadata carries
``topic_type_hash``, the RIHS01 hash that rosidl writes into ``share/PKG/msg/Type.json``.

The files are looked up with ament_index_python when ``AMENT_PREFIX_PATH`` is set (a ROS
workspace), else under ``sys.prefix/share`` (the ROS 2 wheels in a virtual environment).
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import json
import os
from pathlib import Path
import re
import sys

PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})

SCHEMA_SEPARATOR = '=' * 80

_NAME = r'[A-Za-z][A-Za-z0-9_]*'
_TYPE_NAME_RE = re.compile(rf'^({_NAME})/(?:(msg)/)?({_NAME})$')
_CONSTANT_RE = re.compile(rf'^{_NAME}\s*=')
_ARRAY_RE = re.compile(r'\[[^\]]*\]$')
_BOUND_RE = re.compile(r'<=\s*\d+$')


class MessageTypeError(LookupError):
    """A message type name is malformed or its interface files are not installed."""


@dataclass(frozen=True)
class MessageType:
    """
    A ROS 2 message type name, split into its parts.

    Attributes
    ----------
    package : str
        Interface package (``sensor_msgs``).
    name : str
        Type name inside the package (``JointState``).

    """

    package: str
    name: str

    @property
    def full(self) -> str:
        """Name with the ``msg`` namespace, ``pkg/msg/Type`` (schema and topic type)."""
        return f'{self.package}/msg/{self.name}'

    @property
    def short(self) -> str:
        """Name without namespace, ``pkg/Type`` (as in ``MSG:`` lines)."""
        return f'{self.package}/{self.name}'


def parse_type_name(type_name: str) -> MessageType:
    """
    Split ``pkg/msg/Type`` or ``pkg/Type`` into package and name.

    Parameters
    ----------
    type_name : str
        Message type, e.g. ``sensor_msgs/msg/JointState``.

    Returns
    -------
    MessageType
        The parsed name.

    Raises
    ------
    MessageTypeError
        If the name does not have the form ``pkg/msg/Type`` or ``pkg/Type``.

    """
    match = _TYPE_NAME_RE.match(str(type_name).strip())
    if match is None:
        raise MessageTypeError(
            f"type {type_name!r}: expected a message type 'pkg/msg/Type' or 'pkg/Type'")
    return MessageType(match.group(1), match.group(3))


def _ament_share_directory(package: str) -> Path | None:
    """Return the package's share directory from the ament index, or None."""
    if not os.environ.get('AMENT_PREFIX_PATH'):
        return None
    try:
        from ament_index_python.packages import get_package_share_directory
        from ament_index_python.packages import PackageNotFoundError
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, OSError, ValueError):
        return None


def share_roots() -> list[Path]:
    """
    List the ``share`` directories searched after the ament index.

    Returns
    -------
    list of Path
        ``sys.prefix/share`` then ``PREFIX/share`` for each ``AMENT_PREFIX_PATH`` entry,
        without duplicates.

    """
    roots = [Path(sys.prefix) / 'share']
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            roots.append(Path(prefix) / 'share')
    unique: list[Path] = []
    for root in roots:
        if root not in unique:
            unique.append(root)
    return unique


def find_interface_file(type_name: str, suffix: str = '.msg') -> Path:
    """
    Locate ``share/PKG/msg/Type<suffix>`` for a message type.

    Parameters
    ----------
    type_name : str
        Message type, ``pkg/msg/Type`` or ``pkg/Type``.
    suffix : str
        File extension: ``.msg``, ``.json`` (type description and hash) or ``.idl``.

    Returns
    -------
    Path
        The file.

    Raises
    ------
    MessageTypeError
        If the name is malformed or no such file exists in any searched directory.

    """
    mtype = parse_type_name(type_name)
    relative = Path('msg') / f'{mtype.name}{suffix}'
    searched: list[Path] = []
    share = _ament_share_directory(mtype.package)
    if share is not None:
        searched.append(share)
    searched.extend(root / mtype.package for root in share_roots())
    for directory in searched:
        candidate = directory / relative
        if candidate.is_file():
            return candidate
    where = ', '.join(str(d / 'msg') for d in searched)
    raise MessageTypeError(f'type {type_name!r}: no {suffix} file found in {where}')


def find_msg_file(type_name: str) -> Path:
    """
    Locate the ``.msg`` file of a message type.

    Parameters
    ----------
    type_name : str
        Message type, ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    Path
        ``share/PKG/msg/Type.msg``.

    Raises
    ------
    MessageTypeError
        If the name is malformed or the file is not installed.

    """
    return find_interface_file(type_name, '.msg')


def field_types(text: str, package: str) -> list[str]:
    """
    List the non-primitive field types of a ``.msg`` text.

    Parameters
    ----------
    text : str
        Contents of a ``.msg`` file.
    package : str
        Package the file belongs to; a bare type ``Type`` means ``package/Type``, except a
        bare ``Header``, which means ``std_msgs/Header``.

    Returns
    -------
    list of str
        Distinct ``pkg/Type`` names, sorted (the order rosbag2 appends them in).

    """
    found: set[str] = set()
    for raw_line in text.splitlines():
        line = raw_line.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            continue
        field_type, rest = parts
        if _CONSTANT_RE.match(rest):
            continue
        base = _BOUND_RE.sub('', _ARRAY_RE.sub('', field_type))
        if base in PRIMITIVE_TYPES:
            continue
        if '/' in base:
            found.add(parse_type_name(base).short)
        elif base == 'Header' and package != 'std_msgs':
            found.add('std_msgs/Header')
        else:
            found.add(f'{package}/{base}')
    return sorted(found)


def _read_text(path: Path) -> str:
    """Read a text file exactly (no newline translation)."""
    return path.read_bytes().decode('utf-8')


@functools.lru_cache(maxsize=None)
def ros2msg_schema(type_name: str) -> str:
    """
    Build the ``ros2msg`` schema text that rosbag2 stores for a message type.

    Parameters
    ----------
    type_name : str
        Message type, ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        The type's ``.msg`` text; then, for each dependency once (depth-first, the
        dependencies of each file in sorted order) a newline, 80 ``=``, a line
        ``MSG: pkg/Type`` and that type's ``.msg`` text.  File texts are copied verbatim.

    Raises
    ------
    MessageTypeError
        If the type or one of its dependencies has no ``.msg`` file.

    """
    root = parse_type_name(type_name)
    seen: set[str] = set()

    def append(mtype: MessageType, depth: int) -> str:
        if depth > 50:
            raise MessageTypeError(
                f'type {type_name!r}: dependency nesting deeper than 50 at {mtype.short}')
        text = _read_text(find_msg_file(mtype.full))
        parts = [text]
        for dep in field_types(text, mtype.package):
            if dep in seen:
                continue
            seen.add(dep)
            try:
                body = append(parse_type_name(dep), depth + 1)
            except MessageTypeError as err:
                raise MessageTypeError(
                    f'type {type_name!r}: dependency {dep!r}: {err}') from err
            parts.append(f'\n{SCHEMA_SEPARATOR}\nMSG: {dep}\n{body}')
        return ''.join(parts)

    return append(root, 0)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """
    Read the RIHS01 type hash of a message type from its ``.json`` type description.

    Parameters
    ----------
    type_name : str
        Message type, ``pkg/msg/Type`` or ``pkg/Type``.

    Returns
    -------
    str
        ``RIHS01_<64 hex digits>``.

    Raises
    ------
    MessageTypeError
        If the ``.json`` file is missing or holds no hash for the type.

    """
    mtype = parse_type_name(type_name)
    path = find_interface_file(type_name, '.json')
    try:
        description = json.loads(_read_text(path))
    except ValueError as err:
        raise MessageTypeError(f'type {type_name!r}: {path} is not valid JSON: {err}') from err
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == mtype.full:
            value = str(entry.get('hash_string', ''))
            if value.startswith('RIHS01_'):
                return value
    raise MessageTypeError(f"type {type_name!r}: no RIHS01 'type_hashes' entry in {path}")
