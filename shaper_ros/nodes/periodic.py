"""Calls at a fixed rate from a thread of their own (the nodes' streams)."""

from __future__ import annotations

import threading
import time
from typing import Callable

import rclpy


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

    """

    def __init__(self, rate: float, function: Callable[[], None],
                 name: str) -> None:
        self._function = function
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
            except Exception:  # noqa: B902 - a failed tick must not end
                # the stream; rclpy raises once the context shuts down
                if not rclpy.ok():
                    break


def run_at(thread: PeriodicThread | None, rate: float,
           function: Callable[[], None], name: str) -> PeriodicThread:
    """Start a :class:`PeriodicThread` at ``rate``, or retune ``thread``."""
    if thread is None:
        thread = PeriodicThread(rate, function, name)
        thread.start()
    else:
        thread.set_rate(rate)
    return thread
