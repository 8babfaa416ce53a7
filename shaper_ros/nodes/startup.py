"""
A quiet Ctrl-C while a node program is still importing its modules.

A node program spends its first second importing rclpy, numpy and scipy,
before its ``main`` (:func:`.runtime.spin`) can handle signals; Python's
default SIGINT handler would end it there with a KeyboardInterrupt
traceback.  The package's ``__init__`` calls :func:`quiet_imports`, which,
only in a process whose program is one of the nodes, makes SIGINT (and
SIGTERM) end the process at once with status 0 until :func:`.runtime.spin`
takes over.
Nothing here imports more than the standard library.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

#: Console scripts and modules of the node programs.
NODE_PROGRAMS = frozenset({
    'shaper_node', 'plant_simulator', 'shaper_recorder',
    'shaper_ros.nodes.shaper_node', 'shaper_ros.nodes.plant_simulator',
    'shaper_ros.nodes.recorder'})


def program(argv: list[str] | None = None) -> str:
    """Return the module (``-m``) or script name this process runs."""
    argv = list(getattr(sys, 'orig_argv', sys.argv) if argv is None
                else argv)
    if '-m' in argv[1:]:
        i = argv.index('-m', 1)
        return argv[i + 1] if i + 1 < len(argv) else ''
    for arg in argv[1:]:
        if not arg.startswith('-'):
            return os.path.basename(arg)
    return ''


def _exit_now(signum, frame) -> None:
    os._exit(0)


def quiet_imports() -> bool:
    """In a node program, make SIGINT exit quietly (until spin starts)."""
    if program() not in NODE_PROGRAMS or \
            threading.current_thread() is not threading.main_thread():
        return False
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return False
    signal.signal(signal.SIGINT, _exit_now)
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _exit_now)
    return True


def restore() -> None:
    """Give the signals back to their defaults (spin handles them)."""
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is _exit_now:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if signal.getsignal(signal.SIGTERM) is _exit_now:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
