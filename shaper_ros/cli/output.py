"""Shared pieces of the command-line tools: progress, JSON, errors."""

import argparse
import functools
import json
import os
from pathlib import Path
import sys
import tempfile
import time
import traceback
from typing import Any, Callable, Iterable, Sequence, TextIO

from ..design.errors import cut, SpecError
from ..design.plain_data import plain

#: Longest error line (characters) the tools print.
MESSAGE_LIMIT = 300

#: Exit status when interrupted (128 + SIGINT) and on a closed stdout pipe.
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141

#: Set this environment variable to 1 to get tracebacks of unexpected errors.
DEBUG_VARIABLE = 'SHAPER_DEBUG'


__all__ = ['cut', 'dump_json', 'fail', 'guarded', 'number_in',
           'output_directory',
           'Progress', 'run_main', 'table', 'UsageError']


class UsageError(Exception):
    """Bad command-line usage found after argument parsing (exit 2)."""


class Progress:
    """Print progress lines with elapsed time on stderr (stdout stays clean)."""

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        """Print one progress line."""
        if not self.quiet:
            dt = time.perf_counter() - self.t0
            print(f'[{dt:6.1f} s] {message}', file=self.stream, flush=True)


def dump_json(data: Any, stream: TextIO | None = None) -> None:
    """Print ``data`` as one JSON object (NaN and inf become null)."""
    print(json.dumps(plain(data), sort_keys=False), file=stream or sys.stdout,
          flush=True)


def fail(message: str, code: int = 2) -> int:
    """Print one error line on stderr (cut to a readable length); return ``code``."""
    try:
        print(f'error: {cut(str(message), MESSAGE_LIMIT)}', file=sys.stderr,
              flush=True)
    except (OSError, ValueError):  # stderr closed: the exit code still tells
        pass
    return code


def number_in(kind: type, low: float, high: float) -> Callable[[str], Any]:
    """
    Return an argparse ``type`` for a number of ``kind`` in ``low..high``.

    A value outside (or not a number, or NaN) is a usage error (exit 2)
    naming the range.
    """
    def parse(text: str):
        try:
            value = kind(text)
        except (TypeError, ValueError, OverflowError):
            value = None
        if value is None or not low <= value <= high:
            what = 'an integer' if kind is int else 'a number'
            raise argparse.ArgumentTypeError(
                f'expected {what} in {low:g}..{high:g}, got '
                f'{cut(repr(text), 60)}')
        return value
    parse.__name__ = kind.__name__
    return parse


def output_directory(path: str | Path, option: str = '--out',
                     files: Iterable[str] = ()) -> Path:
    """
    Make sure ``path`` is a directory we can write in, before any work.

    Creates it (with its parents) if missing; ``files`` (names inside it)
    must not exist as anything but regular files (not as a directory, and
    not as a symbolic link that would redirect the write).

    Raises
    ------
    UsageError
        One line naming the option, the path and the reason.

    """
    out = Path(path)
    shown = cut(str(path), 120)
    try:
        if out.exists() and not out.is_dir():
            raise UsageError(f'{option}: expected a directory, got {shown!r}'
                             ' (an existing file)')
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except (OSError, ValueError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc)
        raise UsageError(f'{option}: expected a writable directory, got '
                         f'{shown!r} ({cut(reason, 80)})') from None
    for name in files:
        target = out / name
        if target.is_symlink() or (target.exists()
                                   and not target.is_file()):
            raise UsageError(f'{option}: {cut(str(target), 120)!r} exists '
                             'and is not a regular file')
    return out


def guarded(main: Callable[..., int]) -> Callable[..., int]:
    """
    Wrap a tool's ``main(argv=None) -> int`` in :func:`run_main`.

    Use as a decorator on every console script's ``main``.
    """
    @functools.wraps(main)
    def wrapper(argv: Sequence[str] | None = None) -> int:
        return run_main(main, argv)
    return wrapper


def run_main(main: Callable[..., int],
             argv: Sequence[str] | None = None) -> int:
    """
    Run ``main(argv)`` and turn every failure into one line and an exit code.

    Returns
    -------
    int
        ``main``'s own code; 2 for a :class:`SpecError` or
        :class:`UsageError`; 1 for a run-time failure (an OSError, anything
        unexpected: its type and message, no traceback unless the
        environment sets ``SHAPER_DEBUG=1``); 130 on KeyboardInterrupt
        (``interrupted``); 141, quietly, when stdout is a closed pipe.
        argparse's ``SystemExit`` (usage errors: 2) passes through.

    """
    try:
        code = main(argv)
        sys.stdout.flush()
        return code
    except (SpecError, UsageError) as exc:
        return fail(str(exc), 2)
    except KeyboardInterrupt:
        try:
            print('interrupted', file=sys.stderr, flush=True)
        except (OSError, ValueError):
            pass
        return EXIT_INTERRUPTED
    except BrokenPipeError as exc:
        if _stdout_closed():
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        return _unexpected(exc)
    except MemoryError as exc:
        return _unexpected(exc, 'out of memory')
    except RecursionError as exc:
        return _unexpected(exc, 'input nested too deeply')
    except OSError as exc:
        where = f'{exc.filename}: ' if exc.filename else ''
        return _unexpected(exc, f'{where}{exc.strerror or exc}')
    except Exception as exc:  # noqa: B902 - the tool's last line of defence
        return _unexpected(exc, f'{type(exc).__name__}: {exc}')


def _unexpected(exc: BaseException, text: str | None = None) -> int:
    """Report a run-time failure in one line (traceback if debugging)."""
    if os.environ.get(DEBUG_VARIABLE, '') not in ('', '0'):
        traceback.print_exception(exc, file=sys.stderr)
    return fail(text or f'{type(exc).__name__}: {exc}', 1)


def _stdout_closed() -> bool:
    """Whether stdout's reader has gone away (a closed pipe)."""
    try:
        import select
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        events = poller.poll(0)
    except (AttributeError, OSError, ValueError):  # no poll (Windows), no fd
        return True
    return any(e & (select.POLLERR | select.POLLHUP) for _, e in events)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush is quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def table(analysis) -> str:
    """Return the predicted-vs-measured table of an Analysis as text."""
    from ..analysis import SETTLE_BAND
    head = (f"{'#':>2} {'method':<12} {'plant':<10} {'tf (s)':>8} "
            f"{'max out pred':>12} {'delivered':>9} {'measured':>9} "
            f"{'E pred (J)':>11} "
            f"{'E meas (J)':>11} {'settle (s)':>10}")
    lines = [head]

    def num(value, fmt):
        if isinstance(value, (int, float)):
            return format(value, fmt)
        width = int(fmt.split('.')[0])
        return '-'.rjust(width)
    for m in analysis.maneuvers:
        values = ','.join(f'{k}={v:g}' for k, v in m.plant_values.items())
        lines.append(
            f'{m.index:2d} {m.method:<12} {values:<10} '
            f'{num(m.measured["final_time"], "8.4f")} '
            f'{num(m.predicted["max_output"], "12.5f")} '
            f'{num(m.delivered.get("max_output"), "9.5f")} '
            f'{num(m.measured["max_output"], "9.5f")} '
            f'{num(m.predicted["residual_energy"], "11.3e")} '
            f'{num(m.measured["residual_energy"], "11.3e")} '
            f'{num(m.measured["settling_time"], "10.3f")}')
    lines.append(f'settle: time after tf until |output| stays within '
                 f'{SETTLE_BAND:.0%} of its limit; - : not within the record '
                 f'(an undamped residual vibration never settles)')
    return '\n'.join(lines)
