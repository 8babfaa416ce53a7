"""Shared pieces of the command-line tools."""

import json
import math
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any, TextIO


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
    print(json.dumps(clean_json(data), sort_keys=False), file=stream or sys.stdout,
          flush=True)


def clean_json(value: Any) -> Any:
    """Return ``value`` with NaN/inf as None and numpy scalars as Python."""
    if isinstance(value, dict):
        return {str(k): clean_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean_json(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, 'item') and callable(value.item):
        return clean_json(value.item())
    return value


def fail(message: str, code: int = 2) -> int:
    """Print an error line on stderr and return an exit code."""
    print(f'error: {message}', file=sys.stderr, flush=True)
    return code


def start_node(module: str, log: Path, *ros_args: str) -> subprocess.Popen:
    """
    Start a node (``python -m module --ros-args ...``) as its own process.

    Parameters
    ----------
    module : str
        Module with a ``main``, e.g. ``shaper_ros.nodes.shaper_node``.
    log : Path
        File for the process's stdout and stderr.
    *ros_args : str
        Arguments after ``--ros-args``.

    Returns
    -------
    subprocess.Popen
        With ``log_path`` set.

    """
    args = [sys.executable, '-m', module]
    if ros_args:
        args += ['--ros-args', *ros_args]
    with open(log, 'w') as handle:
        proc = subprocess.Popen(args, stdout=handle, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)
    proc.log_path = Path(log)
    return proc


def stop_process(proc: subprocess.Popen | None, sig: int = signal.SIGINT,
                 timeout: float = 20.0) -> int | None:
    """
    Stop a child process: send ``sig``, kill it after ``timeout``.

    SIGINT lets a node finish cleanly (the recorder finalizes its bag).

    Returns
    -------
    int or None
        Its exit code (None for no process).

    """
    if proc is None:
        return None
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait(timeout=10.0)
