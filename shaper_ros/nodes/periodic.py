"""Calls at a fixed rate from a thread of their own (the nodes' streams)."""

from __future__ import annotations

import threading
import time
from typing import Callable


class ThrottledReport:
    """
    Report a stream's failing ticks, at most once per ``interval`` seconds.

    A stream thread must go on whatever its error callback does, so a
    callback that raises is ignored, as are the failures in between.
    """

    def __init__(self, on_error: Callable[[Exception], None] | None,
                 interval: float) -> None:
        self._on_error = on_error
        self._interval = interval
        self._last = -float('inf')

    def __call__(self, exc: Exception) -> None:
        """Pass ``exc`` on unless one was passed on within the interval."""
        now = time.monotonic()
        if self._on_error is None or now - self._last < self._interval:
            return
        self._last = now
        try:
            self._on_error(exc)
        except Exception:  # noqa: B902 - reporting must not end a stream
            pass


class PeriodicThread:
    """
    Call a function at a fixed rate from a thread of its own.

    The nodes' streams run here rather than in rclpy timers (see
    :mod:`.rclpy_compat`).  Deadlines are absolute (k / rate from the
    start), so the period does not drift; after a stall the missed ticks
    are dropped, not replayed in a burst.

    Parameters
    ----------
    rate : float
        Calls per second.
    function : callable
        Called with no arguments.
    name : str
        Thread name.
    alive : callable, optional
        Returns whether the node's context is still up (default
        ``rclpy.ok``); a failing tick ends the thread once it is not.
    on_error : callable, optional
        Called with the exception of a failing tick while the context is
        up (at most once per :attr:`ERROR_INTERVAL`); the stream goes on.
        Without it a failing tick is dropped silently: every node passes
        one (a log line).

    """

    #: Seconds between two reports of failing ticks.
    ERROR_INTERVAL = 5.0

    def __init__(self, rate: float, function: Callable[[], None],
                 name: str, alive: Callable[[], bool] | None = None,
                 on_error: Callable[[Exception], None] | None = None
                 ) -> None:
        self._function = function
        if alive is None:
            import rclpy        # here: the module itself is free of ROS
            alive = rclpy.ok
        self._alive = alive
        self._report = ThrottledReport(on_error, self.ERROR_INTERVAL)
        self._period = 1.0 / rate
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name,
                                        daemon=True)

    def start(self) -> None:
        """Start calling."""
        self._thread.start()

    def set_rate(self, rate: float) -> None:
        """Change the rate (takes effect at the next tick)."""
        self._period = 1.0 / rate

    def stop(self) -> None:
        """Stop calling and wait for the thread."""
        self._stop.set()
        if self._thread.is_alive() and \
                self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        next_t = time.monotonic()
        period = self._period
        while not self._stop.is_set():
            if self._period != period:
                period = self._period
                next_t = time.monotonic()
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                if self._stop.wait(delay):
                    break
            elif delay < -period:
                next_t = time.monotonic()
            try:
                self._function()
            except Exception as exc:  # noqa: B902 - a failed tick must not
                # end the stream; rclpy raises once the context shuts down
                if not self._alive():
                    break
                self._report(exc)


def run_at(thread: PeriodicThread | None, rate: float,
           function: Callable[[], None], name: str,
           alive: Callable[[], bool] | None = None,
           on_error: Callable[[Exception], None] | None = None
           ) -> PeriodicThread:
    """Start a :class:`PeriodicThread` at ``rate``, or retune ``thread``."""
    if thread is None:
        thread = PeriodicThread(rate, function, name, alive, on_error)
        thread.start()
    else:
        thread.set_rate(rate)
    return thread
