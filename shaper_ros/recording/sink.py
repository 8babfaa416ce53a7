"""
The MCAP file as the bag writer writes it: unbuffered, its write position known.

:class:`FileSink` is what mcap's Writer is given instead of a buffered file, so that no
write is held back in a buffer (a SIGKILL loses only the open chunk) and so that, after a
failed write (a full disk, a file size limit), the offset of the last complete record is
known and the file can be cut back to it; :func:`end_without_summary` then ends the file
there.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer, Metadata

from .metadata import METADATA_RECORD
from .scan import MAGIC


class BagWriteError(OSError):
    """Writing the bag failed (a full disk, a size limit, a directory that is not usable)."""


def why(err: OSError) -> str:
    """Return an OSError as short text without the file name (the caller names it)."""
    return err.strerror or str(err) or type(err).__name__


class FileSink:
    """
    A file opened for writing, unbuffered, counting the bytes that reached it.

    Parameters
    ----------
    path : Path
        Created or truncated.

    Attributes
    ----------
    fd : int
        The file descriptor (closed by the owner).
    position : int
        Bytes written, also those of a write that failed part way.

    """

    def __init__(self, path: Path) -> None:
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.position = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        """Write all of ``data`` or raise OSError (the position counts what went out)."""
        view = memoryview(data)
        while view:
            count = os.write(self.fd, view)
            self.position += count
            view = view[count:]
        return len(data)

    def tell(self) -> int:
        """Return the write position."""
        return self.position

    def flush(self) -> None:
        """Nothing is buffered."""


def end_without_summary(fd: int, offset: int, metadata: Mapping[str, str]) -> bool:
    """
    Cut a file back to ``offset`` and end it there: rosbag2 record, data end, footer.

    The footer says there is no summary, which MCAP allows; readers then read the data
    section in order.  If the disk does not take the rosbag2 record (its metadata, a kB
    or so), the end is written without it (50 bytes); if not even that fits, the file
    stays cut at ``offset`` (readable to there, like a file of a killed writer).

    Returns
    -------
    bool
        Whether an end was written.

    """
    ends = []
    for with_metadata in (True, False):
        builder = RecordBuilder()
        if with_metadata:
            Metadata(name=METADATA_RECORD, metadata=dict(metadata)).write(builder)
        DataEnd(data_section_crc=0).write(builder)
        Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
        ends.append(builder.end() + MAGIC)
    for tail in ends:
        try:
            os.ftruncate(fd, offset)
            if os.pwrite(fd, tail, offset) == len(tail):
                return True
        except OSError:
            pass
    try:
        os.ftruncate(fd, offset)
    except OSError:
        pass
    return False
