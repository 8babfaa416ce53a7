"""
Child processes: nodes and tools started by the demo, benchmarks and tests.

And what ``/proc`` tells of a process: its resident memory, its children.

No rclpy here: a child inherits this process's environment, hence its
``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE``.
"""

from __future__ import annotations

import os
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
from typing import Sequence


def private_domain() -> str:
    """
    Keep this process and its children on loopback, on a domain of their own.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and, unless the caller
    chose one, a random ``ROS_DOMAIN_ID`` in 120..230 (away from the
    default 0), before rclpy reads them.  Returns the domain id.
    """
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return os.environ.setdefault('ROS_DOMAIN_ID',
                                 str(random.randint(120, 230)))


def start_module(module: str, args: Sequence[str], log: Path,
                 capture_stdout: bool = False) -> subprocess.Popen:
    """
    Start ``python -m module args...`` as its own process.

    Parameters
    ----------
    module : str
        Module with a ``main``, e.g. ``shaper_ros.nodes.shaper_node``.
    args : sequence of str
        Its arguments.
    log : Path
        File for the process's stderr, and its stdout unless captured.
    capture_stdout : bool
        Give the process's stdout to the caller as a text pipe
        (``proc.stdout``).

    Returns
    -------
    subprocess.Popen
        With ``log_path`` set.

    """
    with open(log, 'w') as handle:
        proc = subprocess.Popen(
            [sys.executable, '-m', module, *args],
            stdout=subprocess.PIPE if capture_stdout else handle,
            stderr=handle if capture_stdout else subprocess.STDOUT,
            stdin=subprocess.DEVNULL, text=capture_stdout)
    proc.log_path = Path(log)
    return proc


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
    return start_module(module, ['--ros-args', *ros_args] if ros_args
                        else [], log)


def stop_process(proc: subprocess.Popen | None, sig: int = signal.SIGINT,
                 timeout: float = 20.0, grace: float = 0.0) -> int | None:
    """
    Stop a child process: send ``sig``, kill it after ``timeout``.

    SIGINT lets a node finish cleanly (the recorder finalizes its bag).

    Parameters
    ----------
    proc : subprocess.Popen or None
        The process (None: nothing to stop).
    sig : int
        The signal.
    timeout : float
        Seconds to wait after the signal before SIGKILL.
    grace : float
        Seconds to wait for the process to exit by itself before the
        signal.

    Returns
    -------
    int or None
        Its exit code (None for no process).

    """
    if proc is None:
        return None
    if grace > 0:
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            pass
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait(timeout=10.0)


def rss_mb(pid: int | None) -> float | None:
    """Return a process's resident set size (MB, 10^6 B), None if gone."""
    if pid is None:
        return None
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return None
    match = re.search(r'^VmRSS:\s+(\d+)\s+kB', text, re.M)
    return int(match.group(1)) * 1024 / 1e6 if match else None


def child_pids(pid: int) -> list[int]:
    """Return the live children of ``pid``."""
    out = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f'/proc/{entry}/stat').read_text() \
                .rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != 'Z':
            out.append(int(entry))
    return out
