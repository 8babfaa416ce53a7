# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The force stream's schedule and thread (issue 12, item 1), without ROS.

The expected ticks are computed here in exact rational arithmetic
(``fractions.Fraction``): the union of the publish grid ``j P`` and the
boundaries ``k Ts`` up to ``tf = N Ts``.  The thread is checked for what
must hold on any machine however loaded: the values go out in the
profile's order, never before their sample's time, the last one is zero
at or after ``tf``, the completion is reported once, and nothing of an
aborted maneuver follows the abort's zero.  How late the ticks are is
measured by ``shaper-bench-timer`` and ``shaper-bench-delivery``, not here.
"""

from fractions import Fraction
import threading
import time

import pytest

from shaper_ros.nodes.force_stream import (
    clock_offset, DeliveryStats, ForceStream, ManeuverClock)


def exact_ticks(ts: Fraction, n: int, period: Fraction) -> list[Fraction]:
    # a grid point less than P / 4 before a boundary gives way to it
    tf = n * ts
    bounds = {k * ts for k in range(n + 1)}
    grid = {j * period for j in range(int(tf / period) + 1)
            if not any(0 < b - j * period < period / 4 for b in bounds)}
    return sorted(t for t in grid | bounds if t <= tf)


CASES = [
    # (Ts, N, P): P divides Ts, P = Ts, P coarser than Ts, incommensurate
    (Fraction(1, 100), 50, Fraction(1, 500)),
    (Fraction(1, 500), 300, Fraction(1, 500)),
    (Fraction(1, 1000), 120, Fraction(1, 100)),
    (Fraction(5940, 500 * 1000), 500, Fraction(1, 500)),
    (Fraction(3, 700), 77, Fraction(1, 1000)),
]


@pytest.mark.parametrize('ts, n, period', CASES)
def test_ticks_are_the_grid_and_every_boundary(ts, n, period):
    clock = ManeuverClock(float(ts), n, float(period))
    got = clock.ticks()
    want = exact_ticks(ts, n, period)
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g == pytest.approx(float(w), abs=1e-12)
    # each tick sends the sample that starts at or before it
    for g, w in zip(got, want):
        assert clock.index_at(g) == min(int(w / ts), n)


@pytest.mark.parametrize('ts, n', [(Fraction(1, 500), 300),
                                   (Fraction(1, 1000), 2000)])
def test_one_message_per_sample_when_ts_is_the_period(ts, n):
    clock = ManeuverClock(float(ts), n, float(ts))
    assert len(clock.ticks()) == n + 1          # N samples, then zero
    assert [clock.index_at(t) for t in clock.ticks()] == list(range(n + 1))


def test_a_late_tick_sends_the_sample_of_its_time():
    clock = ManeuverClock(0.01, 10, 0.002)
    # woken at 0.0345 s: sample 3, next tick the grid point 0.036
    assert clock.index_at(0.0345) == 3
    assert clock.tick_after(0.0345) == pytest.approx(0.036, abs=1e-12)
    assert clock.tick_after(0.099) == pytest.approx(0.1, abs=1e-12)
    assert clock.tick_after(0.5) == pytest.approx(0.1, abs=1e-12)
    assert clock.index_at(0.5) == 10


class Recorder:
    """Sent forces with their monotonic send times, and completions."""

    def __init__(self) -> None:
        self.sent: list[tuple[float, float]] = []
        self.done: list[int] = []
        self.finished = threading.Event()
        self.errors: list[Exception] = []

    def publish(self, value: float) -> None:
        self.sent.append((time.monotonic(), value))

    def complete(self, tag: int, stats) -> None:
        self.done.append(tag)
        self.stats = stats
        self.finished.set()


@pytest.fixture
def stream():
    rec = Recorder()
    s = ForceStream(250.0, rec.publish, rec.complete, alive=lambda: True,
                    on_error=rec.errors.append)
    s.start()
    yield s, rec
    s.stop()


def test_stream_sends_the_profile_in_order_never_early(stream):
    s, rec = stream
    values = [float(k + 1) for k in range(20)]      # distinct: traceable
    ts = 0.01
    start = s.begin(values, ts, tag=7)
    assert rec.finished.wait(10.0)
    time.sleep(0.02)
    assert rec.done == [7] and not s.running and not rec.errors
    # every tick sent or counted dropped: the 20 boundaries and tf, and
    # the 250 Hz grid points between them
    ticks = len(ManeuverClock(ts, 20, 1 / 250.0).ticks())
    assert rec.stats.ticks + rec.stats.dropped == ticks
    assert 0.0 <= rec.stats.median_ms <= rec.stats.max_ms
    during = [(t, v) for t, v in rec.sent if t >= start]
    first_zero = next(i for i, (_, v) in enumerate(during) if v == 0.0)
    shown = [v for _, v in during[:first_zero]]
    assert shown[0] == values[0]
    # in order (late ticks may skip a sample on a stalled machine)
    assert all(a <= b for a, b in zip(shown, shown[1:]))
    assert set(shown) <= set(values)
    for t, v in during[:first_zero]:
        k = values.index(v)
        assert t - start >= k * ts - 1e-9        # never before its time
    t_zero = during[first_zero][0]
    assert t_zero - start >= len(values) * ts - 1e-9
    # idle again: zeros at the publish rate
    assert all(v == 0.0 for _, v in during[first_zero:])


def test_abort_sends_zero_and_nothing_of_the_maneuver_after(stream):
    s, rec = stream
    start = s.begin([5.0] * 1000, 0.01, tag=1)     # a 10 s maneuver
    time.sleep(0.1)
    age = s.abort()
    t_abort = time.monotonic()
    assert age is not None and 0.05 < age < 5.0
    time.sleep(0.1)
    after = [v for t, v in rec.sent if t >= t_abort]
    assert after and all(v == 0.0 for v in after)
    assert any(v == 5.0 for t, v in rec.sent if start <= t < t_abort)
    assert rec.done == [] and s.abort() is None


def test_rate_change_keeps_the_boundaries(stream):
    s, rec = stream
    values = [1.0, 2.0, 3.0, 4.0]
    start = s.begin(values, 0.05, tag=2)
    s.set_rate(1000.0)
    assert rec.finished.wait(10.0)
    for t, v in rec.sent:
        if t >= start and v:
            assert t - start >= values.index(v) * 0.05 - 1e-9


def test_ticks_between_counts_the_ticks_a_late_wake_skips():
    clock = ManeuverClock(0.01, 10, 0.004)
    # ticks 0 .004 .008 .01 .012 .016 .02 ...: woken at .0165 for .004
    assert clock.ticks_between(0.004, 0.0165) == 4
    assert clock.ticks_between(0.004, 0.0041) == 0
    assert clock.ticks_between(0.0, 1.0) == len(clock.ticks()) - 2


def test_delivery_stats_summarize_the_ticks():
    late = [(0.001 * i, 0.0001) for i in range(98)]
    late += [(0.5, 0.02), (0.6, 0.006)]
    stats = DeliveryStats.of(late, dropped=3)
    assert stats.ticks == 100 and stats.dropped == 3
    assert stats.median_ms == pytest.approx(0.1)
    assert stats.max_ms == pytest.approx(20.0) and stats.worst_at == 0.5
    assert stats.stalls == 2                  # 20 ms and 6 ms, over 5 ms
    assert stats.to_dict()['late_ms_max'] == pytest.approx(20.0)
    assert '20.000 ms (max, due at 0.500 s); 2 over 5 ms, 3 dropped' \
        in str(stats)


def test_failing_ticks_are_reported_once_per_interval():
    from shaper_ros.nodes.periodic import ThrottledReport
    seen = []
    report = ThrottledReport(seen.append, interval=3600.0)
    report(RuntimeError('first'))
    report(RuntimeError('second'))         # within the interval: dropped
    assert [str(e) for e in seen] == ['first']

    def broken(exc):
        raise ValueError('the callback fails')

    ThrottledReport(broken, 0.0)(RuntimeError('x'))     # must not raise
    now = ThrottledReport(seen.append, 0.0)
    now(RuntimeError('a'))
    now(RuntimeError('b'))
    assert [str(e) for e in seen] == ['first', 'a', 'b']


def test_clock_offset_keeps_the_pair_read_together():
    # a clock 100 s ahead of the monotonic one whose first two reads are
    # slow (another thread ran: 5 ms between the monotonic reads, which
    # would put the offset 2.5 ms off): the offset comes from a later,
    # tight pair, within half its width
    calls = []

    def clock():
        calls.append(1)
        if len(calls) <= 2:
            time.sleep(0.005)
        return time.monotonic() + 100.0
    offset = clock_offset(clock)
    assert len(calls) >= 3
    assert offset == pytest.approx(100.0, abs=1e-3)
