"""Shared pieces of the command-line tools."""

import json
import sys
import time
from typing import Any, TextIO

from ..design.plain_data import plain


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
    """Print an error line on stderr and return an exit code."""
    print(f'error: {message}', file=sys.stderr, flush=True)
    return code
