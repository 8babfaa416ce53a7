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
        The value that was given (shown cut to 120 characters, or as the
        text ``shown`` when that is given).

    """

    def __init__(self, key: str, expected: str, got: Any = None,
                 *, detail: str | None = None,
                 shown: str | None = None) -> None:
        self.key = key
        self.expected = expected
        self.got = got
        text = f'{cut(key, 80)}: expected {cut(expected, 200)}, got ' \
            f'{_show(got) if shown is None else cut(shown, 120)}'
        if detail:
            text += f' ({cut(detail, 200)})'
        super().__init__(text)


def cut(text: str, limit: int = 120) -> str:
    """
    Make ``text`` one printable line of at most ``limit`` characters.

    Line breaks and tabs become spaces, other control characters are
    escaped (a hostile key cannot move the terminal's cursor), and a long
    text ends in ``...``.
    """
    text = str(text)
    if len(text) > 4 * limit:  # never escape megabytes to keep a few
        text = text[:4 * limit]
        longer = True
    else:
        longer = False
    shown = ''.join(
        ' ' if ch in '\n\r\t' else
        ch if ch.isprintable() else ascii(ch)[1:-1] for ch in text)
    if longer or len(shown) > limit:
        return shown[:max(limit - 3, 0)] + '...'
    return shown


def _show(value: Any) -> str:
    """Render a given value compactly for an error message."""
    try:
        import numpy as np
        if isinstance(value, np.ndarray):
            value = value.ravel()[:13].tolist() if value.size > 13 \
                else value.tolist()
    except ImportError:  # pragma: no cover - numpy is a hard dependency
        pass
    return cut(_bounded_repr(value), 120)


def _bounded_repr(value: Any, depth: int = 0) -> str:
    """repr() that stops early on huge or deeply nested containers."""
    if depth > 3:
        return '...'
    if isinstance(value, (list, tuple)):
        inner = ', '.join(_bounded_repr(v, depth + 1) for v in value[:12])
        more = ', ...' if len(value) > 12 else ''
        return f'[{inner}{more}]' if isinstance(value, list) \
            else f'({inner}{more})'
    if isinstance(value, dict):
        items = list(value.items())[:12]
        inner = ', '.join(f'{_bounded_repr(k, depth + 1)}: '
                          f'{_bounded_repr(v, depth + 1)}' for k, v in items)
        more = ', ...' if len(value) > 12 else ''
        return '{' + inner + more + '}'
    if isinstance(value, (str, bytes)) and len(value) > 200:
        return repr(value[:200]) + '...'
    if isinstance(value, int) and not isinstance(value, bool) \
            and value.bit_length() > 400:
        return f'<an integer of {value.bit_length()} bits>'
    return repr(value)
