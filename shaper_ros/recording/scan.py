"""
Bounded reading of MCAP files that may be cut short, damaged or hostile.

:func:`scan_file` frames the records itself (opcode, length) and lets mcap's record
classes parse each one from its own bytes, so that every length is checked against the
file before anything is read or allocated.  What it does with what it finds:

- a file cut short (a killed recorder): every complete record before the cut is read, and
  a note says where the file ends and how many messages were read;
- a chunk whose CRC, compression or inner records are damaged, its length intact: the
  chunk is skipped with a note (and the messages its index lists, counted), and reading
  goes on with the next record;
- a record whose length cannot be right (beyond the end of the file, opcode 0): the
  framing is lost.  Reading resumes at the next chunk the file's index lists (a finalized
  file) or stops there, with a note saying where and how many messages were read;
- a file that is not MCAP, not a regular file (a FIFO, a device) or not readable:
  :class:`BagReadError`.

Nothing is larger than :data:`RECORD_LIMIT` in memory: bigger records are stepped over.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import stat
import struct
from typing import Any, Iterator
import zlib

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message
from mcap.records import MessageIndex, Metadata, Schema, Statistics

from .report import BagNotFoundError, BagReadError, FileRead, ReadReport, short

MAGIC = b'\x89MCAP0\r\n'          # opens and closes every MCAP file
FOOTER_LENGTH = 8 + 8 + 4          # summary start, summary offset start, summary CRC
#: Largest record (and decompressed chunk) read into memory, bytes.
RECORD_LIMIT = 256 * 1024 * 1024
#: Unknown records in a row after which a file is taken for something else.
UNKNOWN_LIMIT = 1000
_HEAD = struct.Struct('<BQ')
_PARSE_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError, OverflowError)


class _Damaged(Exception):
    """A record that cannot be parsed (its framing intact)."""


class _Exact(ReadDataStream):
    """A data stream over one record's bytes that raises on a short read."""

    def __init__(self, data: bytes | memoryview) -> None:
        super().__init__(io.BytesIO(data))

    def read(self, length: int) -> bytes:
        data = super().read(length) if length else b''
        if len(data) != length:
            raise EndOfFile()
        return data


def open_regular(path: Path) -> tuple[io.BufferedReader, int]:
    """
    Open a regular file for reading (never blocks on a FIFO); return it and its size.

    Raises
    ------
    BagReadError
        If it cannot be opened or is not a regular file.

    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0))
    except FileNotFoundError as err:
        raise BagNotFoundError(path, 'no such file or directory') from err
    except OSError as err:
        raise BagReadError(path, f'cannot open: {err.strerror or err}') from err
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = ('a FIFO' if stat.S_ISFIFO(info.st_mode) else 'a device'
                    if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode)
                    else 'a directory' if stat.S_ISDIR(info.st_mode) else 'a socket')
            raise BagReadError(path, f'not a regular file ({kind})')
        return os.fdopen(fd, 'rb'), info.st_size
    except BaseException:
        os.close(fd)
        raise


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace('_', ' ')
    except ValueError:
        return f'0x{opcode:02x}'


def _is_opcode(opcode: int) -> bool:
    try:
        Opcode(opcode)
    except ValueError:
        return False
    return True


def _records_in(data: bytes | memoryview) -> Iterator[tuple[int, int, memoryview]]:
    """Yield (opcode, offset, body) of the records packed in ``data``; _Damaged if torn."""
    view = memoryview(data)
    pos = 0
    while pos < len(view):
        if len(view) - pos < _HEAD.size:
            raise _Damaged(f'{len(view) - pos} stray bytes at its end')
        opcode, length = _HEAD.unpack_from(view, pos)
        if length > len(view) - pos - _HEAD.size:
            raise _Damaged(f'a record of {length} bytes overruns it')
        body = view[pos + _HEAD.size:pos + _HEAD.size + length]
        yield opcode, pos, body
        pos += _HEAD.size + length


_READERS = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
            Opcode.METADATA: Metadata.read, Opcode.HEADER: Header.read,
            Opcode.CHUNK: Chunk.read, Opcode.MESSAGE_INDEX: MessageIndex.read,
            Opcode.STATISTICS: Statistics.read, Opcode.CHUNK_INDEX: ChunkIndex.read,
            Opcode.FOOTER: Footer.read, Opcode.DATA_END: DataEnd.read}
_MESSAGE = struct.Struct('<HIQQ')        # channel id, sequence, log time, publish time


def _parse(opcode: int, body: bytes | memoryview) -> Any:
    """Parse one record body with mcap's record classes (None if not needed here)."""
    try:
        if opcode == Opcode.MESSAGE:        # the bulk: unpacked here, not via a stream
            if len(body) < _MESSAGE.size:
                raise _Damaged(f'a message record of {len(body)} bytes')
            channel, sequence, log_time, publish_time = _MESSAGE.unpack_from(body)
            return Message(channel_id=channel, sequence=sequence, log_time=log_time,
                           publish_time=publish_time, data=bytes(body[_MESSAGE.size:]))
        reader = _READERS.get(opcode)
        return None if reader is None else reader(_Exact(body))
    except _PARSE_ERRORS as err:
        raise _Damaged(f'{_opcode_name(opcode)} record does not parse '
                       f'({type(err).__name__})') from err


def _decompress(chunk: Chunk) -> bytes:
    """Return a chunk's records, at most :data:`RECORD_LIMIT` bytes; _Damaged if not."""
    size = chunk.uncompressed_size
    if size > RECORD_LIMIT:
        raise _Damaged(f'claims {size} bytes uncompressed, over the {RECORD_LIMIT} limit')
    try:
        if chunk.compression == '':
            data = chunk.data
        elif chunk.compression == 'zstd':
            import zstandard
            stream = zstandard.ZstdDecompressor().stream_reader(
                io.BytesIO(chunk.data), read_across_frames=True)
            parts, got = [], 0
            try:
                while got <= size:      # never more than it claims, plus one byte
                    part = stream.read(size + 1 - got)
                    if not part:
                        break
                    parts.append(part)
                    got += len(part)
            except zstandard.ZstdError as err:
                raise _Damaged(f'zstd data does not decompress ({short(err, 80)})') from err
            data = b''.join(parts)
        elif chunk.compression == 'lz4':
            import lz4.frame
            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
        else:
            raise _Damaged(f'compression {short(chunk.compression, 40)!r} is not supported')
    except ImportError as err:
        raise _Damaged(f'compression {chunk.compression}: {err.name} is not installed') from err
    except (RuntimeError, ValueError, OSError, MemoryError) as err:   # zstd, lz4 errors
        raise _Damaged(f'{chunk.compression} data does not decompress ({short(err, 80)})') \
            from err
    if len(data) != size:
        raise _Damaged(f'decompresses to {len(data)}{"+" if len(data) > size else ""} bytes, '
                       f'not the {size} it claims')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _Damaged('CRC mismatch')
    return data


def _chunk_shaped(window: bytes, i: int, left: int) -> bool:
    """Whether ``window[i:]`` opens a chunk record (``left`` bytes from i to the end)."""
    if len(window) - i < _HEAD.size + 40:
        return False
    length = _HEAD.unpack_from(window, i)[1]
    if not 40 <= length <= left - _HEAD.size:
        return False
    size, _, name_length = struct.unpack_from('<QII', window, i + _HEAD.size + 16)
    if size > RECORD_LIMIT or name_length > 4:
        return False
    at = i + _HEAD.size + 32
    if window[at:at + name_length] not in (b'', b'zstd', b'lz4') or \
            len(window) < at + name_length + 8:
        return False
    records = struct.unpack_from('<Q', window, at + name_length)[0]
    return length == 40 + name_length + records


class _Summary:
    """Schemas, channels, statistics and chunk offsets from a finalized file's summary."""

    def __init__(self) -> None:
        self.records: list[Schema | Channel] = []
        self.statistics: Statistics | None = None
        self.chunk_starts: list[int] = []
        self.footer = False


def _read_summary(stream: io.BufferedReader, size: int, name: str,
                  report: ReadReport) -> _Summary:
    """Read the footer and the summary section, if the file has them."""
    summary = _Summary()
    footer_at = size - len(MAGIC) - _HEAD.size - FOOTER_LENGTH
    if footer_at < len(MAGIC):
        return summary
    stream.seek(footer_at)
    tail = stream.read(size - footer_at)
    opening = _HEAD.pack(Opcode.FOOTER, FOOTER_LENGTH)
    if not (tail.startswith(opening) and tail.endswith(MAGIC)):
        return summary
    footer = Footer.read(_Exact(tail[_HEAD.size:_HEAD.size + FOOTER_LENGTH]))
    summary.footer = True
    start = footer.summary_start
    if start == 0:
        return summary
    if not len(MAGIC) <= start <= footer_at or footer_at - start > RECORD_LIMIT:
        report.note(f'{name}: footer points at byte {start} for its summary, '
                    'outside the file: summary ignored')
        return summary
    stream.seek(start)
    data = stream.read(footer_at - start)
    if footer.summary_crc and zlib.crc32(tail[:_HEAD.size + 16], zlib.crc32(data)) \
            != footer.summary_crc:
        report.note(f'{name}: summary section damaged (CRC mismatch): summary ignored')
        return summary
    try:
        for opcode, _, body in _records_in(data):
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                summary.records.append(_parse(opcode, body))
            elif opcode == Opcode.STATISTICS:
                summary.statistics = _parse(opcode, body)
            elif opcode == Opcode.CHUNK_INDEX:
                summary.chunk_starts.append(_parse(opcode, body).chunk_start_offset)
    except _Damaged as err:
        report.note(f'{name}: summary section damaged ({err}): summary ignored')
        summary.records, summary.statistics, summary.chunk_starts = [], None, []
    summary.chunk_starts.sort()
    return summary


def scan_file(path: Path, report: ReadReport) -> Iterator[Any]:
    """
    Yield the schema, channel, message and metadata records of one MCAP file.

    A finalized file's summary schemas and channels come first (so messages after a
    damaged first chunk still find their channel), then the data section's records in
    file order.  Damage is handled as the module says, with notes in ``report``.

    Parameters
    ----------
    path : Path
        The file.
    report : ReadReport
        Receives a :class:`FileRead` for the file and the notes.

    Raises
    ------
    BagReadError
        If the file is not a readable regular file or not MCAP.

    """
    stream, size = open_regular(path)
    with stream:
        read = FileRead(str(path), size)
        report.files.append(read)
        yield from _Scanner(stream, size, path, report, read).records()


class _Scanner:
    """The record loop of :func:`scan_file` for one open file."""

    def __init__(self, stream: io.BufferedReader, size: int, path: Path,
                 report: ReadReport, read: FileRead) -> None:
        self.stream, self.size, self.path, self.name = stream, size, path, path.name
        self.report, self.read = report, read
        self.lost_chunk: tuple[int, int] | None = None    # (offset, messages) of a skip

    def stop(self, offset: int, why: str) -> None:
        self.read.stopped = f'byte {offset}: {why}'
        self.report.note(f'{self.name}: reading stopped at byte {offset} after '
                         f'{self.read.messages} messages: {why}')

    def records(self) -> Iterator[Any]:
        magic = self.stream.read(len(MAGIC))
        if magic != MAGIC:
            if len(magic) < len(MAGIC) and MAGIC.startswith(magic):
                self.stop(len(magic), 'the file is empty' if not magic else
                          f'the file ends after {len(magic)} bytes, inside the MCAP magic '
                          '(cut short)')
                return
            raise BagReadError(self.path, f'not an MCAP file (it starts with {magic[:8]!r})',
                               0, 0)
        summary = _read_summary(self.stream, self.size, self.name, self.report)
        yield from summary.records
        self.stream.seek(len(MAGIC))
        yield from self.data_section(summary)
        self.finish_lost_chunk()
        stats = summary.statistics
        if stats is not None and self.read.stopped is None and \
                stats.message_count != self.read.messages:
            self.report.note(f'{self.name}: its statistics list {stats.message_count} '
                             f'messages, {self.read.messages} were read')

    def data_section(self, summary: _Summary) -> Iterator[Any]:
        offset, unknown = len(MAGIC), 0
        while True:
            head = self.stream.read(_HEAD.size)
            if len(head) < _HEAD.size:
                if summary.footer:
                    self.stop(offset, 'the data section ends without a data end record')
                else:
                    self.stop(offset, 'the file ends without a footer (cut short, e.g. a '
                              'killed recorder; everything before is read)' if not head else
                              'the file ends inside a record header (cut short)')
                return
            opcode, length = _HEAD.unpack(head)
            body_at = offset + _HEAD.size
            why = None
            if opcode == 0:
                why = 'a record with opcode 0 (damaged framing)'
            elif length > self.size - body_at:
                why = (f'a {_opcode_name(opcode)} record claims {length} bytes, '
                       f'{self.size - body_at} are left in the file')
                if not summary.footer:
                    why += ' (cut short, e.g. a killed recorder; or damaged)'
            elif unknown >= UNKNOWN_LIMIT:
                why = f'{unknown} unknown records in a row (not a bag?)'
            if why is not None:
                resume = next((s for s in summary.chunk_starts if s > offset), None)
                how = "the next chunk in the file's index"
                if resume is None:
                    resume, how = self.search_chunk(offset), 'the next chunk found'
                if resume is None:
                    self.stop(offset, why)
                    return
                self.report.note(f'{self.name}: at byte {offset} {why}: skipped to byte '
                                 f'{resume}, {how}')
                self.stream.seek(resume)
                offset, unknown = resume, 0
                continue
            offset = body_at + length
            if length > RECORD_LIMIT:
                self.report.note(f'{self.name}: {_opcode_name(opcode)} record at byte '
                                 f'{body_at - _HEAD.size} of {length} bytes: over the '
                                 f'{RECORD_LIMIT} byte limit, skipped')
                self.stream.seek(offset)
                continue
            unknown = 0 if _is_opcode(opcode) else unknown + 1
            if opcode in (Opcode.DATA_END, Opcode.FOOTER):
                self.read.complete = summary.footer
                if not summary.footer:
                    self.report.note(f'{self.name}: the data section is complete, the '
                                     'footer is missing (cut short while closing)')
                return
            if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE,
                              Opcode.METADATA, Opcode.CHUNK, Opcode.MESSAGE_INDEX,
                              Opcode.HEADER):
                self.stream.seek(offset)        # indexes, attachments: not needed
                continue
            body = self.stream.read(length)
            if len(body) < length:
                self.stop(body_at, 'the file shrank while it was read')
                return
            yield from self.record(opcode, body, body_at - _HEAD.size)

    def search_chunk(self, after: int) -> int | None:
        """
        Return the offset of the next chunk record after ``after``, found by its shape.

        A candidate is an opcode byte 0x06 whose record length fits the file and equals
        the sum of its fields (so a random match is about one in 2**64); the chunk's CRC
        is checked when it is read.
        """
        block, pos = 1 << 20, after + 1
        while pos < self.size:
            self.stream.seek(pos)
            window = self.stream.read(block + 64)       # 64: the fields of a candidate
            i = window.find(b'\x06')
            while 0 <= i < block:
                if _chunk_shaped(window, i, self.size - pos - i):
                    return pos + i
                i = window.find(b'\x06', i + 1)
            pos += block
        return None

    def record(self, opcode: int, body: bytes, at: int) -> Iterator[Any]:
        if opcode == Opcode.MESSAGE_INDEX:
            if self.lost_chunk is not None:
                try:
                    index = _parse(opcode, body)
                    self.lost_chunk = (self.lost_chunk[0],
                                       self.lost_chunk[1] + len(index.records))
                except _Damaged:
                    pass
            return
        self.finish_lost_chunk()
        try:
            record = _parse(opcode, body)
            if opcode == Opcode.HEADER:
                if record.profile != 'ros2':
                    self.report.note(f'{self.name}: MCAP profile '
                                     f'{short(record.profile, 40)!r}, not ros2')
                return
            if opcode == Opcode.CHUNK:
                records = [_parse(op, b) for op, _, b in _records_in(_decompress(record))
                           if op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)]
            else:
                records = [record]
        except _Damaged as err:
            if opcode == Opcode.CHUNK:
                self.lost_chunk = (at, 0)
                self.report.note(f'{self.name}: chunk at byte {at} damaged ({err}): skipped')
            else:
                self.report.note(f'{self.name}: record at byte {at} damaged ({err}): skipped')
            return
        for item in records:
            if isinstance(item, Message):
                self.read.messages += 1
            yield item

    def finish_lost_chunk(self) -> None:
        """Note how many messages the skipped chunk held (from its message index)."""
        if self.lost_chunk is not None and self.lost_chunk[1]:
            at, count = self.lost_chunk
            self.report.note(f'{self.name}: the damaged chunk at byte {at} held {count} '
                             'messages (its message index): lost')
        self.lost_chunk = None
