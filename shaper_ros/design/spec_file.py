"""
Reading spec files: bounded bytes, UTF-8 text, YAML with bounded structure.

A spec file is untrusted input.  :func:`read_spec_file` reads at most
:data:`MAX_FILE_BYTES`, decodes UTF-8 strictly (a BOM is allowed) and
parses YAML with :class:`SpecLoader`, a ``yaml.SafeLoader`` (no Python tags)
after :func:`structure_size` has measured it from the parser's events:
nesting deeper than :data:`MAX_DEPTH` or more than :data:`MAX_NODES`
nodes counted with every alias expanded (the "billion laughs" document) is
refused before any node is built.  Duplicate keys are refused.  Mapping keys must be strings: YAML
1.1 reads ``on``, ``off``, ``yes`` and ``no`` as booleans, so such a key is
refused with a hint to quote it.  Every problem is a :class:`SpecError`
with the key ``file``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from .errors import cut, SpecError
from .validators import safe_stem

#: Largest spec file read (bytes).
MAX_FILE_BYTES = 1024 * 1024
#: Deepest nesting of sequences and mappings.
MAX_DEPTH = 32
#: Most YAML nodes, counted with every alias expanded where it is used.
MAX_NODES = 200_000

_MERGE_TAG = 'tag:yaml.org,2002:merge'
# Python refuses int() of longer digit strings (sys.get_int_max_str_digits)
_MAX_DIGITS = 4000
_BOOL_WORDS = {'on', 'off', 'yes', 'no', 'y', 'n'}


# libyaml's parser where installed: ten times faster than the pure one.
_BASE = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


class SpecLoader(_BASE):
    """A safe loader (no Python tags) refusing duplicate, non-string keys."""

    def construct_mapping(self, node, deep=False):
        """Construct a mapping, refusing duplicate and non-string keys."""
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                _check_key(key, key_node)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f'duplicate key {cut(repr(key), 40)}',
                        key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        """Construct an int, refusing digit strings Python will not read."""
        if len(str(node.value)) > _MAX_DIGITS:
            raise yaml.constructor.ConstructorError(
                None, None, f'an integer of {len(str(node.value)):,} '
                f'characters (at most {_MAX_DIGITS:,})', node.start_mark)
        return super().construct_yaml_int(node)


SpecLoader.add_constructor('tag:yaml.org,2002:int',
                           SpecLoader.construct_yaml_int)


def _check_key(key: Any, node: yaml.Node) -> None:
    if isinstance(key, str):
        return
    text = str(getattr(node, 'value', key))
    hint = ''
    if isinstance(key, bool) and text.lower() in _BOOL_WORDS:
        hint = ' (YAML 1.1 reads it as a boolean: quote it)'
    raise yaml.constructor.ConstructorError(
        None, None, f'a key must be a string, got {cut(repr(key), 40)}'
        f'{hint}', node.start_mark)


def structure_size(text: str) -> tuple[int, int]:
    """
    Depth and node count of YAML text with every alias expanded.

    Read from the parser's events, before any node is composed: an aliased
    node counts once per use, so a document of a few nested aliases that
    would expand to billions of values is measured in microseconds.  Stops
    early past :data:`MAX_DEPTH` or :data:`MAX_NODES`; an alias inside its
    own anchor (a recursive document) counts as larger than the limit.

    Returns
    -------
    depth, nodes : int
        Deepest nesting seen and nodes counted (each capped just past its
        limit).

    Raises
    ------
    yaml.YAMLError
        If the text is not YAML.

    """
    anchors: dict[str, int] = {}
    stack: list[list] = [[0, None]]     # [nodes so far, anchor] per level
    depth = 0
    for event in yaml.parse(text, Loader=_BASE):
        if isinstance(event, yaml.AliasEvent):
            recursive = any(level[1] == event.anchor for level in stack)
            # an undefined alias counts 1: the loader names the error
            size = MAX_NODES + 1 if recursive else anchors.get(event.anchor,
                                                               1)
        elif isinstance(event, yaml.ScalarEvent):
            size = 1
            if event.anchor is not None:
                anchors[event.anchor] = 1
        elif isinstance(event, (yaml.SequenceStartEvent,
                                yaml.MappingStartEvent)):
            stack.append([1, event.anchor])
            depth = max(depth, len(stack) - 1)
            if depth > MAX_DEPTH:
                return depth, stack[0][0]
            continue
        elif isinstance(event, (yaml.SequenceEndEvent,
                                yaml.MappingEndEvent)):
            size, anchor = stack.pop()
            if anchor is not None:
                anchors[anchor] = size
        else:                               # stream and document events
            continue
        stack[-1][0] += size
        if stack[-1][0] > MAX_NODES or size > MAX_NODES:
            return depth, MAX_NODES + 1
    return depth, stack[0][0]


def parse_spec_text(text: str, where: str = '<text>') -> Any:
    """
    Parse spec YAML text with :class:`SpecLoader`.

    Returns
    -------
    Any
        The document (None when empty).

    Raises
    ------
    SpecError
        ``file: expected valid YAML ...`` naming the problem and its line.

    """
    try:
        depth, nodes = structure_size(text)
        if depth > MAX_DEPTH:
            raise SpecError('file', f'YAML nested at most {MAX_DEPTH} '
                            'levels deep', where, detail='deeper')
        if nodes > MAX_NODES:
            raise SpecError('file', f'YAML of at most {MAX_NODES:,} values '
                            'with aliases expanded', where,
                            detail='more: a huge list or alias expansion')
        loader = SpecLoader(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except SpecError:
        raise
    except yaml.YAMLError as exc:
        raise SpecError('file', 'valid YAML', where,
                        detail=_yaml_problem(exc)) from None
    except RecursionError:                  # belt and braces: depth is bound
        raise SpecError('file', f'YAML nested at most {MAX_DEPTH} levels '
                        'deep', where) from None
    except Exception as exc:  # noqa: B902 - PyYAML's constructors raise
        # what they meet: ValueError for 2001-13-45, IndexError for a bare
        # '!!int', TypeError ...: all of them are a malformed file
        raise SpecError('file', 'valid YAML', where,
                        detail=f'{type(exc).__name__}: {exc}') from None


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """Return the problem and its line of a YAML error, in one short line."""
    problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
    mark = getattr(exc, 'problem_mark', None)
    where = f' at line {mark.line + 1}, column {mark.column + 1}' \
        if mark is not None else ''
    return cut(f'{problem}{where}', 160)


def read_spec_file(path: str | Path) -> Any:
    """
    Read and parse a YAML spec file under the bounds of this module.

    Parameters
    ----------
    path : str or Path
        The file (a regular file or a pipe; at most MAX_FILE_BYTES).

    Returns
    -------
    Any
        The parsed document (None for an empty file).

    Raises
    ------
    SpecError
        If the file cannot be read, is too large, is not UTF-8 text or not
        valid YAML within the bounds.

    """
    path = Path(path)
    shown = str(path)
    try:
        with open(path, 'rb') as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise SpecError('file', 'a readable YAML file', shown,
                        detail=exc.strerror or type(exc).__name__) from None
    except ValueError as exc:       # e.g. a NUL byte in the path
        raise SpecError('file', 'a readable YAML file', shown,
                        detail=str(exc)) from None
    if len(raw) > MAX_FILE_BYTES:
        raise SpecError('file', f'a spec file of at most {MAX_FILE_BYTES:,} '
                        'bytes', shown, detail='larger')
    try:
        text = raw.decode('utf-8-sig')
    except UnicodeDecodeError as exc:
        raise SpecError('file', 'UTF-8 text', shown,
                        detail=f'not UTF-8 text at byte {exc.start}') from None
    return parse_spec_text(text, shown)


def load_spec(path: str | Path):
    """
    Read and validate a YAML design spec file into a DesignSpec.

    Read under the bounds of this module; without a ``name`` the spec is
    named after the file (made a safe file stem).

    Raises
    ------
    SpecError
        If the file is unreadable, not UTF-8 YAML within the bounds, or the
        spec is malformed.

    """
    from .spec import spec_from_dict        # spec.py re-exports this
    path = Path(path)
    data = read_spec_file(path)
    data = {} if data is None else data
    if isinstance(data, Mapping) and 'name' not in data:
        data = {**data, 'name': safe_stem(path.stem)}
    return spec_from_dict(data)


__all__ = ['load_spec', 'MAX_DEPTH', 'MAX_FILE_BYTES', 'MAX_NODES', 'SpecLoader',
           'parse_spec_text', 'read_spec_file']
