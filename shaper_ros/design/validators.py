"""
Checkers of spec values: each returns the value validated or raises.

Every checker takes the spec ``key`` the value came from (``plant.masses``,
``constraints[0].limit``) so that a :class:`SpecError` names the key, what
was expected and the value given.
"""

from __future__ import annotations

from collections.abc import Mapping
import re
from typing import Any

import numpy as np

from .budget import MAX_MASSES, MAX_NAME, MAX_NUMBER
from .errors import SpecError

#: Deepest nesting and most values of spec plain data (aliases expanded).
MAX_DEPTH = 32
MAX_VALUES = 200_000

_STEM = re.compile(r'[A-Za-z0-9_][A-Za-z0-9_.-]*')


def number(key: str, value: Any, *, minimum: float | None = None,
           positive: bool = False,
           within: tuple[float, float] | None = None) -> float:
    """
    Return ``value`` as a finite float of magnitude at most MAX_NUMBER.

    Parameters
    ----------
    key : str
        Spec key of the value (for the error).
    value : Any
        An int or float (not a bool).
    minimum : float, optional
        Smallest value allowed.
    positive : bool, optional
        Require ``value > 0``.
    within : (float, float), optional
        Require ``low <= value <= high``.

    Returns
    -------
    float

    Raises
    ------
    SpecError
        If ``value`` is not such a number.

    """
    if isinstance(value, bool) or not isinstance(value, (int, float,
                                                         np.floating,
                                                         np.integer)):
        raise SpecError(key, 'a number', value)
    try:
        value = float(value)
    except OverflowError:           # an int beyond the float range
        raise SpecError(key, 'a finite number', value) from None
    if not np.isfinite(value):
        raise SpecError(key, 'a finite number', value)
    if abs(value) > MAX_NUMBER:
        raise SpecError(key, f'a number of magnitude at most {MAX_NUMBER:g}',
                        value)
    if positive and value <= 0:
        raise SpecError(key, 'a positive number', value)
    if minimum is not None and value < minimum:
        raise SpecError(key, f'a number >= {minimum:g}', value)
    if within is not None and not within[0] <= value <= within[1]:
        raise SpecError(key, f'a number in {within[0]:g}..{within[1]:g}',
                        value)
    return value


def integer(key: str, value: Any, minimum: int,
            maximum: int | None = None) -> int:
    """
    Return ``value`` as an int in ``minimum..maximum``.

    Parameters
    ----------
    key : str
        Spec key of the value (for the error).
    value : Any
        An int (not a bool, not a float).
    minimum : int
        Smallest value allowed.
    maximum : int, optional
        Largest value allowed.

    Returns
    -------
    int

    Raises
    ------
    SpecError
        If ``value`` is not such an integer.

    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise SpecError(key, 'an integer', value)
    if value < minimum or (maximum is not None and value > maximum):
        bound = f'>= {minimum}' if maximum is None \
            else f'in {minimum}..{maximum}'
        raise SpecError(key, f'an integer {bound}', value)
    return int(value)


def vector(key: str, value: Any, n: int) -> np.ndarray:
    """
    Return a list of ``n`` finite numbers as an array.

    Raises
    ------
    SpecError
        If ``value`` is not a list or tuple of ``n`` numbers.

    """
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SpecError(key, f'a list of {n} numbers', value)
    return np.array([number(f'{key}[{i}]', v) for i, v in enumerate(value)])


def positive_vector(key: str, values: Any,
                    maximum: int = MAX_MASSES) -> np.ndarray:
    """
    Return a non-empty list of at most ``maximum`` positive numbers.

    Raises
    ------
    SpecError
        If ``values`` is empty, too long, not a sequence, or holds a number
        <= 0.

    """
    if not isinstance(values, (list, tuple, np.ndarray)) or len(values) == 0:
        raise SpecError(key, 'a non-empty list of positive numbers', values)
    if len(values) > maximum:
        raise SpecError(key, f'at most {maximum} numbers', values,
                        shown=f'{len(values)} of them')
    return np.array([number(f'{key}[{i}]', v, positive=True)
                     for i, v in enumerate(values)])


def square(key: str, value: Any, n: int | None = None,
           maximum: int = MAX_MASSES) -> np.ndarray:
    """
    Return a square matrix of finite numbers (``n`` x ``n`` when given).

    The size is checked (at most ``maximum`` rows) before any array is
    built, and every entry must be a number (not a string or a bool).

    Raises
    ------
    SpecError
        If ``value`` is not such a matrix (a list of rows).

    """
    if isinstance(value, np.ndarray) and value.ndim == 2 \
            and value.shape[0] <= maximum:
        value = value.tolist()
    if isinstance(value, np.ndarray) and value.ndim == 2:
        value = [None] * value.shape[0]     # too many rows: refused below
    if not isinstance(value, (list, tuple)) or not value:
        raise SpecError(key, 'a square matrix (list of rows)', value)
    size = len(value)
    if size > maximum:
        raise SpecError(key, f'a matrix of at most {maximum} rows', value,
                        shown=f'{size} rows')
    if n is not None and size != n:
        raise SpecError(key, f'a {n}x{n} matrix (as plant.M)', value)
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != size:
            raise SpecError(key, f'a square matrix: {size} rows of {size} '
                            'numbers', value, detail=f'row {i + 1} differs')
    return np.array([[number(f'{key}[{i}][{j}]', v)
                      for j, v in enumerate(row)]
                     for i, row in enumerate(value)])


def force_vector(key: str, value: Any, n: int) -> np.ndarray:
    """
    Return the force distribution D of a plant with ``n`` masses.

    Parameters
    ----------
    key : str
        Spec key of the value (for the error).
    value : int or sequence of float
        The 1-based index of the mass the force acts on, or the nonzero
        vector D itself.
    n : int
        Number of masses.

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    SpecError
        If ``value`` is neither.

    """
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        if not 1 <= value <= n:
            raise SpecError(key, f'a mass index in 1..{n}', value)
        return np.eye(n)[int(value) - 1]
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SpecError(key, f'a mass index in 1..{n} or a nonzero vector '
                        f'of {n} numbers', value)
    array = vector(key, value, n)
    if not np.any(array):
        raise SpecError(key, f'a mass index in 1..{n} or a nonzero vector '
                        f'of {n} numbers', value)
    return array


def link_pattern(key: str, between: Any, n: int) -> np.ndarray:
    """
    Return the unit stiffness pattern of a spring or damper.

    Parameters
    ----------
    key : str
        Spec key of the value (for the error).
    between : sequence of int
        The two 1-based mass indices ``[i, j]`` it joins; 0 is ground.
    n : int
        Number of masses.

    Returns
    -------
    ndarray, shape (n, n)
        The symmetric pattern: +1 on the joined masses' diagonal entries,
        -1 between them.

    Raises
    ------
    SpecError
        If ``between`` is not two different valid indices.

    """
    if (not isinstance(between, (list, tuple)) or len(between) != 2
            or any(isinstance(b, bool) or not isinstance(b, (int, np.integer))
                   for b in between)):
        raise SpecError(key, 'two mass indices [i, j] (0 = ground)', between)
    i, j = int(between[0]), int(between[1])
    if not (0 <= i <= n and 0 <= j <= n) or i == j or (i == 0 and j == 0):
        raise SpecError(key, f'two different indices in 0..{n} '
                        '(0 = ground, not both)', between)
    pattern = np.zeros((n, n))
    for a, b in ((i, j), (j, i)):
        if a:
            pattern[a - 1, a - 1] += 1.0
            if b:
                pattern[a - 1, b - 1] -= 1.0
    return pattern


def at_most(key: str, items: Any, maximum: int, what: str) -> None:
    """Refuse a list of more than ``maximum`` items (SpecError)."""
    if len(items) > maximum:
        raise SpecError(key, f'at most {maximum} {what}', items,
                        shown=f'{len(items)} of them')


def label(key: str, value: Any, maximum: int = MAX_NAME) -> str:
    """
    Return a name: a non-empty printable string of at most ``maximum``.

    Raises
    ------
    SpecError
        If ``value`` is not such a string.

    """
    if not isinstance(value, str) or not value:
        raise SpecError(key, 'a non-empty string', value)
    if len(value) > maximum:
        raise SpecError(key, f'a string of at most {maximum} characters',
                        value, shown=f'{len(value)} characters')
    if not value.isprintable():
        raise SpecError(key, 'printable characters (no line breaks or '
                        'control characters)', value)
    return value


def file_stem(key: str, value: Any, maximum: int = MAX_NAME) -> str:
    """
    Return a name that is safe as a file name stem.

    Letters, digits, ``_``, ``-`` and ``.``, starting with a letter, a digit
    or ``_`` (never ``.``: no hidden files, no ``..``), at most
    ``maximum`` characters: no path separators, no NUL.

    Raises
    ------
    SpecError
        If ``value`` is not such a name.

    """
    value = label(key, value, maximum)
    if not _STEM.fullmatch(value):
        raise SpecError(key, 'a file name stem: letters, digits, _ - and ., '
                        'starting with a letter, digit or _', value)
    return value


def safe_stem(text: str, default: str = 'design',
              maximum: int = MAX_NAME) -> str:
    """
    Turn any text (a spec file's own name) into a :func:`file_stem` name.

    Characters outside the allowed ones become ``_``; a leading ``.`` or
    ``-`` is dropped; empty becomes ``default``.
    """
    out = re.sub(r'[^A-Za-z0-9_.-]', '_', text).lstrip('.-')[:maximum]
    return out or default


def plain_tree(key: str, data: Any) -> None:
    """
    Check the shape of spec plain data before it is validated.

    Mapping keys must be strings; nesting at most :data:`MAX_DEPTH`
    levels; at most :data:`MAX_VALUES` values counting shared (aliased)
    containers at every use, which are measured once, so the check is
    fast whatever the expanded size.  A container inside itself is
    refused (too deep).

    Raises
    ------
    SpecError
        Naming the path of the offending key or container.

    """
    known: dict[int, tuple[int, int]] = {}      # id -> (values, height)

    def walk(path: str, top: str, value: Any, depth: int
             ) -> tuple[int, int]:
        # top: the path two levels down, named when nesting is too deep
        if depth > MAX_DEPTH:
            raise SpecError(top or 'spec', f'nesting at most {MAX_DEPTH} '
                            'levels deep',
                            shown='deeper (or a value inside itself)')
        if isinstance(value, np.ndarray):
            return max(int(value.size), 1), value.ndim
        if isinstance(value, Mapping):
            items = iter(value.items())
        elif isinstance(value, (list, tuple, set, frozenset)):
            items = enumerate(value)
        else:
            return 1, 0
        if len(value) > MAX_VALUES:
            raise SpecError(path or 'spec', f'at most {MAX_VALUES:,} values',
                            shown=f'{len(value):,} in one list')
        if id(value) in known:
            size, height = known[id(value)]
            if depth + height > MAX_DEPTH:
                walk(path, top, None, MAX_DEPTH + 1)
            return size, height
        total, height = 1, 0
        for k, v in items:
            if isinstance(value, Mapping):
                if not isinstance(k, str):
                    raise SpecError(path or 'spec', 'string keys', k)
                sub = f'{path}.{k}' if path else k
            else:
                sub = f'{path}[{k}]'
            size, h = walk(sub, sub if depth < 2 else top, v, depth + 1)
            total += size
            height = max(height, h + 1)
            if total > MAX_VALUES:
                raise SpecError(path or 'spec', f'at most {MAX_VALUES:,} '
                                'values', shown='more (with aliases '
                                'expanded)')
        known[id(value)] = (total, height)
        return total, height

    walk(key, key, data, 0)


__all__ = ['number', 'integer', 'vector', 'positive_vector', 'square',
           'force_vector', 'link_pattern', 'at_most', 'label', 'file_stem',
           'safe_stem', 'plain_tree', 'MAX_DEPTH', 'MAX_VALUES']
