"""
Checkers of spec values: each returns the value validated or raises.

Every checker takes the spec ``key`` the value came from (``plant.masses``,
``constraints[0].limit``) so that a :class:`SpecError` names the key, what
was expected and the value given.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import SpecError


def number(key: str, value: Any, *, minimum: float | None = None,
           positive: bool = False) -> float:
    """
    Return ``value`` as a finite float.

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
    value = float(value)
    if not np.isfinite(value):
        raise SpecError(key, 'a finite number', value)
    if positive and value <= 0:
        raise SpecError(key, 'a positive number', value)
    if minimum is not None and value < minimum:
        raise SpecError(key, f'a number >= {minimum:g}', value)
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


def positive_vector(key: str, values: Any) -> np.ndarray:
    """
    Return a non-empty list of positive numbers as an array.

    Raises
    ------
    SpecError
        If ``values`` is empty, not a sequence, or holds a number <= 0.

    """
    if not isinstance(values, (list, tuple, np.ndarray)) or len(values) == 0:
        raise SpecError(key, 'a non-empty list of positive numbers', values)
    return np.array([number(f'{key}[{i}]', v, positive=True)
                     for i, v in enumerate(values)])


def square(key: str, value: Any, n: int | None = None) -> np.ndarray:
    """
    Return a square matrix of finite numbers (``n`` x ``n`` when given).

    Raises
    ------
    SpecError
        If ``value`` is not such a matrix (a list of rows).

    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(key, 'a square matrix of numbers', value) from None
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.size == 0:
        raise SpecError(key, 'a square matrix (list of rows)', value)
    if n is not None and array.shape[0] != n:
        raise SpecError(key, f'a {n}x{n} matrix (as plant.M)', value)
    if not np.all(np.isfinite(array)):
        raise SpecError(key, 'finite entries', value)
    return array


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
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(key, f'a mass index in 1..{n} or {n} numbers',
                        value) from None
    if array.shape != (n,) or not np.all(np.isfinite(array)) \
            or not np.any(array):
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


__all__ = ['number', 'integer', 'vector', 'positive_vector', 'square',
           'force_vector', 'link_pattern']
