"""
What a read of a bag found besides its messages, and the errors of reading.

:class:`ReadReport` collects, while :mod:`.reader` reads, the files read (how far, how
many messages, whether to their footer), messages per topic, notes on damage and where
reading stopped, and the messages skipped per topic and why.  :class:`BagReadError` and
:class:`BagNotFoundError` are what a path that is not a readable bag raises.
"""

from __future__ import annotations

from dataclasses import dataclass
import logging
import os
from typing import Any, Callable

#: Distinct notes kept by a :class:`ReadReport`; the rest are counted.
NOTE_LIMIT = 50
_LOG = logging.getLogger('shaper_ros.recording')


class BagReadError(ValueError):
    """
    A bag that cannot be read: not MCAP, not a regular file, not readable.

    Attributes
    ----------
    path : str
        The file or directory.
    reason : str
        What is wrong.
    offset : int or None
        Byte offset where reading stopped, None before the first byte.
    messages : int
        Messages read before.

    """

    def __init__(self, path: str | os.PathLike[str], reason: str,
                 offset: int | None = None, messages: int = 0) -> None:
        self.path, self.reason = str(path), reason
        self.offset, self.messages = offset, messages
        where = '' if offset is None else f' (at byte {offset}, after {messages} messages)'
        super().__init__(f'{path}: {reason}{where}')


class BagNotFoundError(BagReadError):
    """The path names no bag: nothing there, or a directory without an MCAP file."""


def short(text: Any, limit: int = 160) -> str:
    """Return ``text`` as one line of at most ``limit`` characters (for notes)."""
    text = ' '.join(str(text)[:4 * limit].split())
    text = ''.join(c if c.isprintable() else '?' for c in text)
    return text if len(text) <= limit else text[:limit - 3] + '...'


@dataclass
class FileRead:
    """How far one file was read: ``messages``, ``complete`` (footer seen), ``stopped``."""

    path: str
    size: int
    messages: int = 0
    complete: bool = False
    stopped: str | None = None


class ReadReport:
    """
    What a read of a bag found besides its messages.

    Attributes
    ----------
    files : list of FileRead
        One per file read.
    counts : dict of str to int
        Messages read per topic (before any decoding).
    notes : list of str
        What was damaged, skipped or odd, and where reading stopped.
    skipped : dict of (str, str) to int
        Messages skipped per (topic, why); see :meth:`lines`.

    Parameters
    ----------
    echo : callable, optional
        Called with each new note as it comes (e.g. a logger).

    """

    def __init__(self, echo: Callable[[str], None] | None = None) -> None:
        self.files: list[FileRead] = []
        self.counts: dict[str, int] = {}
        self.notes: list[str] = []
        self.skipped: dict[tuple[str, str], int] = {}
        self.more_notes = 0
        self._echo = echo

    @property
    def messages(self) -> int:
        """Messages read, all files."""
        return sum(f.messages for f in self.files)

    @property
    def complete(self) -> bool:
        """Whether every file was read to its footer without a note."""
        return bool(self.files) and all(f.complete and f.stopped is None for f in self.files)

    def note(self, text: str) -> None:
        """Keep a note once; past :data:`NOTE_LIMIT` notes, only count them."""
        text = short(text, 300)
        if text in self.notes:
            return
        if len(self.notes) >= NOTE_LIMIT:
            self.more_notes += 1
            return
        self.notes.append(text)
        if self._echo is not None:
            self._echo(text)

    def skip(self, topic: str, why: str) -> None:
        """Count one message of ``topic`` skipped because of ``why``."""
        key = (topic, short(why, 200))
        if key not in self.skipped and len(self.skipped) >= NOTE_LIMIT:
            self.more_notes += 1
            return
        self.skipped[key] = self.skipped.get(key, 0) + 1

    def lines(self) -> list[str]:
        """Return the notes, then one line per (topic, why) of skipped messages."""
        out = list(self.notes)
        out += [f'topic {short(topic, 80)}: {n} message{"s" if n != 1 else ""} skipped: '
                f'{why}' for (topic, why), n in self.skipped.items()]
        if self.more_notes:
            out.append(f'{self.more_notes} more notes not shown')
        return out

    def to_dict(self) -> dict[str, Any]:
        """Return plain data: files read, messages, whether complete, the notes."""
        return {'messages': self.messages, 'complete': self.complete,
                'files': [vars(f).copy() for f in self.files], 'notes': self.lines()}


def default_report(report: ReadReport | None) -> ReadReport:
    """Return ``report``, or one whose notes go to the ``shaper_ros.recording`` logger."""
    return report if report is not None else ReadReport(echo=_LOG.warning)
