"""
The shaper's force stream: the profile delivered on its own clock.

A maneuver's ticks are the union of the publish grid ``j P`` and the
profile's sample boundaries ``k Ts`` (both from the maneuver's start, up
to ``tf``), so every force change is sent at the boundary where the
profile changes, never up to a period late; when ``P`` divides ``Ts`` the
two coincide (with ``Ts = P``: one message per sample).  Deadlines are
absolute (monotonic clock, from the start), so nothing drifts; a tick
that wakes late sends the force of the time it woke at and the ticks it
missed are dropped, not replayed.  Idle, the stream sends zero at the
publish rate.  A maneuver starts :data:`START_LEAD` after ``~/start`` is
taken, and its first force goes out from the stream thread at that
deadline like every switch after it: sent at once from the service call,
it waited for the executor to finish the call (the GIL) and came about
0.6 ms late relative to all the others, which shortened the profile's
first step (measured: +0.5 % peak).

:class:`ManeuverClock` is the pure schedule (tested on its own);
:class:`ForceStream` is the thread.  No ROS import here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
import sys
import threading
import time
from typing import Callable, Sequence

from .periodic import ThrottledReport   # free of ROS, as is this module

#: Ticks closer than this fraction of min(P, Ts) are one tick (rounding).
MERGE = 1e-6
#: A grid tick closer than this fraction of P before a boundary is skipped.
NEAR = 0.25
#: Seconds from ``begin`` to the maneuver's first tick.
START_LEAD = 0.003
#: A tick later than this (s) counts as a stall.
STALL = 0.005
#: The process's GIL switch interval while a stream runs (s).
SWITCH_INTERVAL = 2e-4


#: Longest gap (s) between the two monotonic reads around a clock read of
#: :func:`clock_offset`.
OFFSET_READ = 2e-4


def clock_offset(now: Callable[[], float], tries: int = 5) -> float:
    """
    Return the clock ``now()`` (s) less the monotonic clock, read together.

    ``now`` is read between two monotonic reads, again where another
    thread ran in between (the reads more than OFFSET_READ apart), and the
    tightest pair is kept.  The shaper stamps a maneuver's start (a
    monotonic deadline) on its node clock with it, read before the stream
    thread wakes: read after the stream had sent the first force, under
    load, the stamp came 1.4 ms late, after that force.
    """
    best = None
    for _ in range(max(1, tries)):
        before = time.monotonic()
        value = now()
        after = time.monotonic()
        if best is None or after - before < best[0]:
            best = (after - before, value - 0.5 * (before + after))
        if after - before <= OFFSET_READ:
            break
    return best[1]


@dataclass(frozen=True)
class ManeuverClock:
    """
    The ticks of one maneuver, relative to its start.

    Parameters
    ----------
    sample_time : float
        The profile's step Ts (s).
    intervals : int
        Its number of steps N (the force is zero from N Ts on).
    period : float
        The publish period P (s).

    """

    sample_time: float
    intervals: int
    period: float

    @property
    def final_time(self) -> float:
        """Return N Ts (s)."""
        return self.intervals * self.sample_time

    @property
    def _eps(self) -> float:
        return MERGE * min(self.sample_time, self.period)

    def index_at(self, tau: float) -> int:
        """
        Return the sample in effect at ``tau`` s after the start.

        A time within rounding of a boundary counts as the boundary, so a
        tick placed on ``k Ts`` sends sample ``k``.  ``N`` means the
        profile is over (force zero).
        """
        k = math.floor((tau + self._eps) / self.sample_time)
        return min(max(k, 0), self.intervals)

    def tick_after(self, tau: float) -> float:
        """
        Return the first tick later than ``tau`` (s from the start).

        The next grid point or the next boundary, whichever comes first
        (one tick when they coincide within rounding, and a grid point
        less than ``NEAR P`` before a boundary gives way to it); never past
        ``tf``, which is the last tick (the force goes to zero there).
        """
        eps = self._eps
        grid = (math.floor((tau + eps) / self.period) + 1) * self.period
        boundary = (math.floor((tau + eps) / self.sample_time) + 1) \
            * self.sample_time
        if boundary - NEAR * self.period < grid < boundary - eps:
            # a grid tick just before a boundary would only repeat the
            # force a moment before it changes: the boundary takes its place
            grid = boundary
        return min(grid, boundary, self.final_time)

    def ticks_between(self, a: float, b: float) -> int:
        """Return the number of ticks strictly between ``a`` and ``b``."""
        count, tau = 0, self.tick_after(a)
        while tau < b - self._eps and tau < self.final_time:
            count += 1
            tau = self.tick_after(tau)
        return count

    def ticks(self) -> list[float]:
        """Return every tick of the maneuver, from 0 to ``tf``."""
        out, tau = [0.0], 0.0
        while tau < self.final_time - self._eps:
            tau = self.tick_after(tau)
            out.append(tau)
        return out


@dataclass(frozen=True)
class DeliveryStats:
    """
    How late a maneuver's ticks were sent (from the stream's own clock).

    Attributes
    ----------
    ticks : int
        Ticks sent (the last one, at ``tf``, included).
    dropped : int
        Ticks skipped because the thread woke after the next one.
    median_ms, p99_ms, max_ms : float
        Wake-up lateness after the deadline (ms), before the publish call.
    worst_at : float
        When the latest tick was due (s from the start).
    stalls : int
        Ticks sent more than :data:`STALL` late.

    """

    ticks: int
    dropped: int
    median_ms: float
    p99_ms: float
    max_ms: float
    worst_at: float = 0.0
    stalls: int = 0

    @classmethod
    def of(cls, late: Sequence[tuple[float, float]],
           dropped: int) -> 'DeliveryStats':
        """Summarize (due time, lateness) pairs (s)."""
        v = sorted(x for _, x in late) or [0.0]
        worst = max(late, key=lambda p: p[1], default=(0.0, 0.0))

        def pick(q: float) -> float:
            return 1e3 * v[min(len(v) - 1, int(q * (len(v) - 1) + 0.5))]
        return cls(len(late), dropped, pick(0.5), pick(0.99), 1e3 * v[-1],
                   worst[0], sum(1 for x in v if x > STALL))

    def __str__(self) -> str:
        """Return the figures as one log line."""
        return (f'{self.ticks} ticks, sent {self.median_ms:.3f} ms after '
                f'their deadline (median), {self.p99_ms:.3f} ms (p99), '
                f'{self.max_ms:.3f} ms (max, due at {self.worst_at:.3f} s); '
                f'{self.stalls} over {STALL * 1e3:g} ms, {self.dropped} '
                'dropped')

    def to_dict(self) -> dict:
        """Return plain data (for the ``complete`` event)."""
        return {'ticks': self.ticks, 'dropped': self.dropped,
                'late_ms_median': round(self.median_ms, 4),
                'late_ms_p99': round(self.p99_ms, 4),
                'late_ms_max': round(self.max_ms, 4),
                'worst_at_s': round(self.worst_at, 6),
                'stalls': self.stalls}


@dataclass
class _Maneuver:
    clock: ManeuverClock
    values: tuple[float, ...]
    start: float                # monotonic s
    tag: int
    next_tick: float = 0.0      # s from the start
    late: list = field(default_factory=list)
    dropped: int = 0


class ForceStream:
    """
    Send the force at the profile's boundaries and the publish grid.

    Parameters
    ----------
    rate : float
        Publish rate (Hz).
    publish : callable
        ``publish(force)``; called from the stream thread (and from
        :meth:`abort`), under the stream's lock, so that no force of an
        aborted maneuver can follow the zero of the abort.
    on_complete : callable
        ``on_complete(tag, stats)`` (a :class:`DeliveryStats`) when a
        maneuver's last tick (``tf``, force zero) has been sent; called
        outside the lock.
    alive : callable
        Whether the node's context is up; a failing publish ends the
        thread once it is not.
    on_error : callable
        Called with the exception of a failing tick while the context is up
        (at most once per :attr:`ERROR_INTERVAL` s); the stream goes on.
    priority : int
        0: the normal scheduler; 1 to 99: try ``SCHED_FIFO`` at that
        priority for the stream thread (Linux, needs CAP_SYS_NICE or an
        rtprio limit); the outcome is in :attr:`priority_note`.
    name : str
        Thread name.

    """

    #: Seconds between two reports of failing ticks.
    ERROR_INTERVAL = 5.0

    def __init__(self, rate: float, publish: Callable[[float], None],
                 on_complete: Callable[[int, DeliveryStats], None],
                 alive: Callable[[], bool],
                 on_error: Callable[[Exception], None],
                 priority: int = 0, name: str = 'force') -> None:
        self._period = 1.0 / rate
        self._publish = publish
        self._on_complete = on_complete
        self._alive = alive
        self._priority = int(priority)
        self.priority_note = ''
        self._report = ThrottledReport(on_error, self.ERROR_INTERVAL)
        self._cv = threading.Condition()
        self._m: _Maneuver | None = None
        self._changed = False
        self._stopped = False
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name,
                                        daemon=True)

    # -- control (any thread) --------------------------------------------
    def start(self) -> None:
        """Start the thread (waits until it runs, priority applied)."""
        # A woken stream thread waits for the GIL until the thread holding
        # it blocks or the switch interval (5 ms by default) forces a
        # handover: ticks came up to 5 ms late while the executor ran
        # Python.  0.2 ms bounds that wait at a small cost elsewhere.
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
        self._thread.start()
        self._ready.wait(5.0)

    def stop(self) -> None:
        """End the thread and wait for it."""
        with self._cv:
            self._stopped = True
            self._cv.notify_all()
        if self._thread.is_alive() and \
                self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def set_rate(self, rate: float) -> None:
        """Change the publish rate (the running maneuver's ticks too)."""
        with self._cv:
            self._period = 1.0 / rate
            if self._m is not None:
                m = self._m
                m.clock = ManeuverClock(m.clock.sample_time,
                                        m.clock.intervals, self._period)
                m.next_tick = m.clock.tick_after(
                    time.monotonic() - m.start)
            self._wake()

    def begin(self, values: Sequence[float], sample_time: float,
              tag: int, lead: float = START_LEAD) -> float:
        """
        Start a maneuver ``lead`` s from now; return its start (monotonic s).

        The stream thread sends the first force at that deadline.
        """
        with self._cv:
            start = time.monotonic() + lead
            self._m = _Maneuver(ManeuverClock(sample_time, len(values),
                                              self._period),
                                tuple(float(v) for v in values), start, tag)
            self._wake()
            return start

    def abort(self) -> float | None:
        """End the maneuver now (force zero, sent); return its age (s)."""
        with self._cv:
            m, self._m = self._m, None
            self._publish(0.0)
            self._wake()
            return None if m is None else time.monotonic() - m.start

    @property
    def running(self) -> bool:
        """Return whether a maneuver is being sent."""
        with self._cv:
            return self._m is not None

    def _wake(self) -> None:
        self._changed = True
        self._cv.notify_all()

    # -- the thread -------------------------------------------------------
    def _run(self) -> None:
        self._apply_priority()
        self._ready.set()
        idle_next = time.monotonic()
        while True:
            done = None
            with self._cv:
                if self._stopped:
                    return
                m = self._m
                deadline = idle_next if m is None else m.start + m.next_tick
                delay = deadline - time.monotonic()
                if delay > 0:
                    self._changed = False
                    self._cv.wait(delay)
                    if self._changed or time.monotonic() < deadline:
                        continue        # re-plan: begin, abort, rate
                now = time.monotonic()
                if m is None:
                    value = 0.0
                    idle_next = deadline + self._period
                    if idle_next <= now:          # a stall: drop, go on
                        idle_next = now + self._period
                else:
                    tau = max(m.next_tick, now - m.start)
                    m.late.append((deadline - m.start, now - deadline))
                    k = m.clock.index_at(tau)
                    value = m.values[k] if k < len(m.values) else 0.0
                    if k >= len(m.values):
                        # summarized after the zero is sent (sorting the
                        # lateness of 6000 ticks takes a millisecond)
                        self._m, done = None, m
                        idle_next = now + self._period
                    else:
                        m.dropped += m.clock.ticks_between(
                            deadline - m.start, tau)
                        m.next_tick = m.clock.tick_after(tau)
                if not self._send(value):
                    return
            if done is not None:
                try:
                    self._on_complete(done.tag, DeliveryStats.of(
                        done.late, done.dropped))
                except Exception as exc:  # noqa: B902 - reported, goes on
                    self._report(exc)

    def _send(self, value: float) -> bool:
        try:
            self._publish(value)
        except Exception as exc:  # noqa: B902 - a failed tick must not end
            # the stream; rclpy raises once the context shuts down
            if not self._alive():
                return False
            self._report(exc)
        return True

    @staticmethod
    def _call(function: Callable, *args) -> None:
        try:
            function(*args)
        except Exception:  # noqa: B902 - a callback must not end the stream
            pass

    def _apply_priority(self) -> None:
        if self._priority <= 0:
            return
        try:
            # pid 0: the calling thread only (Linux)
            os.sched_setscheduler(0, os.SCHED_FIFO,
                                  os.sched_param(self._priority))
            self.priority_note = f'SCHED_FIFO priority {self._priority}'
        except (AttributeError, OSError) as exc:
            self.priority_note = (f'SCHED_FIFO priority {self._priority} '
                                  f'refused ({exc}); normal scheduling')
