"""
The plant simulator's force input: checked, placed in time, integrated.

:class:`ForceIntegrator` holds the simulated state and applies each force at
its send stamp exactly (matrix exponentials between force changes), within
bounds an attacker cannot stretch:

- a force that is not finite or beyond ``max_force`` is rejected;
- a stamp in the future counts as now; a stamp older than ``horizon`` (the
  command timeout) or than the last reset counts as that oldest time: a
  force never acts further back than that;
- a force stamped before a later force already applied (two publishers,
  out of order) acts only until that later force, by superposition: the
  force change du over [a, b] adds (H(T - a) - H(T - b)) du to the state
  at T, with H the ZOH input response;
- the state is checked after every update: should it ever be non-finite or
  beyond :data:`MAX_STATE`, it is reset to rest and the caller told.

:class:`SequenceGaps` counts lost messages per publisher from the
publication sequence numbers (rclpy's message info has no publisher id).
No ROS import here.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
import math

import numpy as np

#: Largest state magnitude accepted (m, m/s); beyond it: reset.
MAX_STATE = 1e100
#: Force changes remembered for out-of-order stamps.
HISTORY = 4096

#: Outcomes of :meth:`ForceIntegrator.apply`.
APPLIED, CLAMPED, NON_FINITE, TOO_LARGE = ('applied', 'clamped',
                                           'non_finite', 'too_large')


class ForceIntegrator:
    """
    State of a linear plant under a piecewise-constant force.

    Parameters
    ----------
    propagator : shaper_ros.design.discrete.Propagator
        ZOH steps of the plant (``step(dt) -> (G, H)``).
    x0 : ndarray, shape (r,)
        Rest state (start and after a reset).
    t_ns : int
        Time of that state (ns).
    max_force : float
        Largest |force| accepted (N).
    horizon_ns : int
        How far back a force may act (ns).

    Attributes
    ----------
    x : ndarray
        State at :attr:`t`.
    u : float
        Force in effect now (N).
    t : int
        Time of the state (ns).
    applied_stamp : int
        Time the last applied force acts from (ns).
    dropped_at : int or None
        Time of the last :meth:`drop` (ns), until it is undone.
    state_resets : int
        Times the state had to be reset (not finite or out of range).

    """

    def __init__(self, propagator, x0: np.ndarray, t_ns: int,
                 max_force: float, horizon_ns: int) -> None:
        self.propagator = propagator
        self.max_force = float(max_force)
        self.horizon_ns = int(horizon_ns)
        self.state_resets = 0
        self.reset(x0, t_ns)

    def reset(self, x0: np.ndarray, t_ns: int) -> None:
        """Return to ``x0`` at rest, no force, at ``t_ns``."""
        self.x0 = np.array(x0, float)
        self.x = self.x0.copy()
        self.u = 0.0
        self.t = int(t_ns)
        self._stamps = [self.t]
        self._forces = [0.0]
        self.applied_stamp = self.t
        self.dropped_at: int | None = None

    def set_model(self, propagator, x0: np.ndarray, t_ns: int) -> None:
        """Propagate to ``t_ns`` on the old model, then switch to the new."""
        self.propagate(t_ns)
        self.propagator = propagator
        self.x0 = np.array(x0, float)
        # superposition over the old model's past is no longer valid
        self._stamps = [self.t]
        self._forces = [self.u]

    def _step(self, dt_ns: int):
        return self.propagator.step(dt_ns * 1e-9)

    def propagate(self, t_ns: int) -> bool:
        """Advance to ``t_ns`` under the force in effect; False if reset."""
        dt = int(t_ns) - self.t
        if dt <= 0:
            return True
        G, H = self._step(dt)
        self.x = G @ self.x + H * self.u
        self.t = int(t_ns)
        return self._checked()

    def _checked(self) -> bool:
        with np.errstate(all='ignore'):
            bad = not np.all(np.abs(self.x) <= MAX_STATE)   # NaN too
        if bad:
            self.state_resets += 1
            self.reset(self.x0, self.t)
        return not bad

    def check(self, value: float) -> str:
        """Return APPLIED if ``value`` is an acceptable force, else why."""
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return NON_FINITE
        if abs(value) > self.max_force:
            return TOO_LARGE
        return APPLIED

    def apply(self, value: float, stamp_ns: int, now_ns: int
              ) -> tuple[str, bool]:
        """
        Apply a force sent at ``stamp_ns``, received at ``now_ns``.

        Returns
        -------
        outcome : str
            APPLIED, CLAMPED (applied at a bounded time), NON_FINITE or
            TOO_LARGE (rejected: nothing changed).
        ok : bool
            False if the state had to be reset.

        An applied force's time (ns) is left in ``applied_stamp``.

        """
        outcome = self.check(value)
        if outcome != APPLIED:
            return outcome, True
        self._prune(now_ns)
        stamp = min(int(stamp_ns), int(now_ns))
        floor = max(self._stamps[0], int(now_ns) - self.horizon_ns)
        if stamp < floor:
            stamp, outcome = floor, CLAMPED
        self.applied_stamp = stamp
        return outcome, self._change(float(value), stamp)

    def drop(self, t_ns: int) -> bool:
        """Set the force to zero from ``t_ns`` (the command timeout)."""
        self.dropped_at = max(int(t_ns), self._stamps[0])
        return self._change(0.0, self.dropped_at)

    def undo_drop(self) -> bool:
        """
        Take the last :meth:`drop` back: the force before it acts on.

        For a force sent before the drop that arrived after it: its own
        timeout runs from its stamp (superposition, as for a late force).
        False if the state had to be reset.
        """
        stamp, self.dropped_at = self.dropped_at, None
        j = bisect_left(self._stamps, stamp) if stamp is not None else 0
        if not 0 < j < len(self._stamps) or self._stamps[j] != stamp:
            return True                 # pruned, or never made
        du = self._forces[j - 1] - self._forces[j]
        dx = self._step(self.t - stamp)[1] * du
        if j + 1 < len(self._stamps):
            dx = dx - self._step(self.t - self._stamps[j + 1])[1] * du
        else:
            self.u = self._forces[j - 1]
        self.x = self.x + dx
        del self._stamps[j], self._forces[j]
        return self._checked()

    def _change(self, value: float, stamp: int) -> bool:
        if stamp >= self.t and stamp >= self._stamps[-1]:
            ok = self.propagate(stamp)
            self.u = value
            self._stamps.append(stamp)
            self._forces.append(value)
            return ok
        # the state already went past the stamp: by linearity the change
        # du acts from the stamp until the next later force (or now)
        j = bisect_right(self._stamps, stamp)
        du = value - self._forces[j - 1]
        _, h_from = self._step(self.t - stamp)
        dx = h_from * du
        if j < len(self._stamps):       # every stamp is <= self.t
            dx = dx - self._step(self.t - self._stamps[j])[1] * du
        else:
            self.u = value
        self.x = self.x + dx
        self._stamps.insert(j, stamp)
        self._forces.insert(j, value)
        return self._checked()

    def _prune(self, now_ns: int) -> None:
        # keep the change in effect at the horizon and everything after
        k = bisect_right(self._stamps, int(now_ns) - self.horizon_ns) - 1
        k = max(k, len(self._stamps) - HISTORY)
        if k > 0:
            del self._stamps[:k]
            del self._forces[:k]


class SequenceGaps:
    """
    Lost messages of a topic with several publishers, per publisher.

    Each publisher numbers its messages 1, 2, 3 ... and a reliable
    subscription receives them in order, so every publisher is a stream of
    increasing numbers.  rclpy's message info carries the number but not the
    publisher, so each number is given to the stream it continues best (the
    one whose last number is the largest below it); a number no stream can
    continue starts a new one (a new publisher).  With one publisher this is
    exactly "number minus last number minus one".

    Parameters
    ----------
    max_streams : int
        Streams kept (the least recently continued one is forgotten).

    """

    def __init__(self, max_streams: int = 64) -> None:
        self._max = max_streams
        self._last: list[int] = []          # last number of each stream
        self._used: list[int] = []          # when each was last continued
        self._clock = 0

    def add(self, number: int | None) -> int:
        """Record a message's sequence number; return the gap it closes."""
        if number is None:
            return 0
        number = int(number)
        self._clock += 1
        best = None
        for i, last in enumerate(self._last):
            if last < number and (best is None or last > self._last[best]):
                best = i
        if best is None:
            if len(self._last) >= self._max:
                oldest = self._used.index(min(self._used))
                del self._last[oldest], self._used[oldest]
            self._last.append(number)
            self._used.append(self._clock)
            return 0
        gap = number - self._last[best] - 1
        self._last[best] = number
        self._used[best] = self._clock
        return gap

    @property
    def publishers(self) -> int:
        """Return the number of streams seen (publishers, at most)."""
        return len(self._last)


__all__ = ['ForceIntegrator', 'SequenceGaps', 'MAX_STATE', 'HISTORY',
           'APPLIED', 'CLAMPED', 'NON_FINITE', 'TOO_LARGE']
