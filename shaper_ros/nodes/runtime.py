"""
Running a node as a program (the nodes' ``main``): a clean start and end.

Whatever goes wrong, a node program prints one line on stderr and exits
with a status that says what kind of trouble it was, never a traceback:

- 0: stopped by SIGINT (Ctrl-C) or SIGTERM, at any phase;
- 2: bad usage or spec at start-up: unknown ROS arguments, a params file
  that does not parse, a parameter override of the wrong type or out of
  range, a parameter value the spec's validation refuses;
- 1: a run-time failure (anything unexpected; ``SHAPER_DEBUG=1`` prints the
  traceback too).

Exceptions escaping the node's own threads are printed as one line, too.
"""

from __future__ import annotations

import gc
import os
import re
import signal
import sys
import tempfile
import threading
import traceback
from typing import Callable

import rclpy
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from . import startup
from ..design.errors import cut, SpecError

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2
#: Longest error line (characters).
MESSAGE_LIMIT = 300
#: Set to 1 for tracebacks of unexpected errors.
DEBUG_VARIABLE = 'SHAPER_DEBUG'

#: Errors in a node's parameters or arguments found while it starts.
USAGE_ERRORS = (SpecError, ParameterException, NameValidationException)

# rcl appends source locations to its messages: ", at /path/file.c:123"
_SOURCE = re.compile(r',? at \S+\.(?:c|cpp|h|hpp):\d+')


def debugging() -> bool:
    """Return whether ``SHAPER_DEBUG`` asks for tracebacks."""
    return os.environ.get(DEBUG_VARIABLE, '') not in ('', '0')


def error_line(exc: BaseException) -> str:
    """Return the one-line text of an exception (no rcl source locations)."""
    text, kind = str(exc), type(exc).__name__
    if kind == 'UnknownROSArgsError':
        text = f'unknown ROS arguments {text}'
    elif not isinstance(exc, USAGE_ERRORS) and kind != 'RCLError':
        text = f'{kind}: {text}' if text else kind
    return cut(_SOURCE.sub('', text), MESSAGE_LIMIT)


def report(program: str, exc: BaseException, what: str = 'error') -> None:
    """Print ``program: error: text`` on stderr (and the traceback if asked)."""
    try:
        if debugging():
            traceback.print_exception(exc, file=sys.stderr)
        print(f'{program}: {what}: {error_line(exc)}', file=sys.stderr,
              flush=True)
    except (OSError, ValueError):       # stderr closed: the status tells
        pass


def _thread_hook(program: str) -> Callable:
    def hook(args) -> None:
        if args.exc_type is SystemExit:
            return
        name = args.thread.name if args.thread is not None else 'a thread'
        report(program, args.exc_value, f'error in {name}')
    return hook


def _unraisable(info) -> None:
    if debugging():
        sys.__unraisablehook__(info)


def _quiet_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on (the program is ending)."""
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                signal.signal(sig, signal.SIG_IGN)
            except (OSError, ValueError):
                pass


def _init(args) -> tuple[rclpy.context.Context | None, bool]:
    """
    Initialize rclpy; return (context, whether this is the program's own).

    The default context when it is free (a node program); a fresh one when
    the caller already uses it (``main`` called in a process with rclpy
    initialized): then no signal handlers are installed or changed.
    """
    own = rclpy.utilities.get_default_context().handle is None
    context = None if own else rclpy.Context()
    # rcl logs its own version of an argument error on stderr before it
    # raises; the error line printed for the exception says it all
    with _held_stderr() as held:
        try:
            rclpy.init(args=args, context=context)
        except BaseException:
            held.discard = True
            raise
    return context, own


class _held_stderr:
    """Hold what is written on file descriptor 2; write it out unless told."""

    def __enter__(self):
        self.discard = False
        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            self._file = tempfile.TemporaryFile()
            os.dup2(self._file.fileno(), 2)
        except (OSError, ValueError, AttributeError):
            self._saved = None
        return self

    def __exit__(self, *exc) -> None:
        if self._saved is None:
            return
        os.dup2(self._saved, 2)
        os.close(self._saved)
        with self._file:
            if not self.discard:
                self._file.seek(0)
                data = self._file.read()
                if data:
                    os.write(2, data)


def spin(node_factory: Callable[..., Node], args=None,
         program: str | None = None) -> int:
    """
    Run one node on a single-threaded executor until shutdown.

    One thread serves the node's services and parameters; its streams have
    threads of their own (see :mod:`.rclpy_compat`).  SIGINT and SIGTERM
    end the spin cleanly (rclpy's signal handlers); once the node is being
    destroyed, further signals are ignored, so the cleanup completes.

    Parameters
    ----------
    node_factory : callable
        Returns the node (called after ``rclpy.init``, with ``context=``
        when the node runs on a context of its own).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``--ros-args ...``).
    program : str, optional
        Name in the error lines (default: the factory's name).

    Returns
    -------
    int
        The exit status: 0 stopped, 2 bad usage or spec at start-up, 1 a
        run-time failure.

    """
    program = program or getattr(node_factory, '__name__', 'node')
    if rclpy.utilities.get_default_context().handle is None:
        # this process is the node program: its threads report in one
        # line; objects half-built when a signal came (rclpy's executor
        # then fails in __del__) stay quiet unless debugging
        threading.excepthook = _thread_hook(program)
        sys.unraisablehook = _unraisable
    startup.restore()
    try:
        context, own = _init(args)
    except KeyboardInterrupt:
        return EXIT_OK
    except Exception as exc:  # noqa: B902 - rcl_init parses the arguments
        report(program, exc)
        return EXIT_USAGE
    node, code = None, EXIT_OK
    ctx = context or rclpy.utilities.get_default_context()
    try:
        node = node_factory(**({} if context is None
                               else {'context': context}))
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        # The imports (numpy, scipy, rclpy, ...) leave some 10^5 long-lived
        # objects that every full collection traverses with the GIL held:
        # 15-40 ms pauses that stalled the force stream (measured during
        # parameter sets and redesigns).  Frozen out of the collector; what
        # the node allocates from here on is still collected.
        gc.collect()
        gc.freeze()
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BaseException as exc:  # noqa: B902 - one line, never a traceback
        if not ctx.ok() or isinstance(exc, SystemExit):
            pass                        # a signal shut the context down
        elif node is None and isinstance(exc, USAGE_ERRORS):
            report(program, exc)
            code = EXIT_USAGE
        else:
            report(program, exc, 'error' if node is None else
                   'run-time failure')
            code = EXIT_FAILURE
    finally:
        if own:
            _quiet_signals()
        _cleanup(program, node, context)
        if own:
            _quiet_signals()
    return code


def _cleanup(program: str, node: Node | None, context) -> None:
    """Destroy the node and shut the context down, whatever happens."""
    for step in ((lambda: node.destroy_node()) if node is not None else None,
                 lambda: rclpy.try_shutdown(context=context)):
        if step is None:
            continue
        try:
            step()
        except BaseException as exc:  # noqa: B902 - exiting anyway
            if debugging():
                report(program, exc, 'while shutting down')
