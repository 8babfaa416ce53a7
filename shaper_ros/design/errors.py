"""Error types of the design module."""

from __future__ import annotations

from typing import Any


class SpecError(ValueError):
    """
    A design specification is malformed.

    The message names the offending key, what was expected and what came,
    e.g. ``plant.masses: expected a list of positive numbers, got [1, -1]``.

    Attributes
    ----------
    key : str
        Dotted path of the offending key (``constraints[0].limit``).
    expected : str
        What the key should hold.
    got : Any
        The value that was given.

    """

    def __init__(self, key: str, expected: str, got: Any = None,
                 *, detail: str | None = None) -> None:
        self.key = key
        self.expected = expected
        self.got = got
        text = f'{key}: expected {expected}, got {_show(got)}'
        if detail:
            text += f' ({detail})'
        super().__init__(text)


def _show(value: Any) -> str:
    """Render a given value compactly for an error message."""
    try:
        import numpy as np
        if isinstance(value, np.ndarray):
            value = value.tolist()
    except ImportError:  # pragma: no cover - numpy is a hard dependency
        pass
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + '...'
