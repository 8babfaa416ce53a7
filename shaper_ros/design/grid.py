"""
The time grid of a design: Ts, and how many samples each force value holds.

The delivered profile has N samples of Ts; the LP has one force value per
interval of a :class:`Grid`, which holds it for ``steps`` samples (1 on a
uniform grid).  :func:`final_steps` chooses the grid of a design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# Largest N solved on its uniform grid with continuous limits; above it
# the force is held over groups of q or q + 1 samples (at most this many
# groups), the LP stays this small and the steps stay Ts.
EXACT_LEVEL = 1000


def final_steps(intervals: int, continuous: bool,
                count: int | None = None) -> np.ndarray:
    """
    Return the samples per LP interval of the final grid of N samples.

    N ones up to EXACT_LEVEL (or in the samples convention, whose paper
    definition needs every sample); above it K = ceil(N / q) groups of
    q = ceil(N / EXACT_LEVEL) or one less samples.  With ``count`` K is
    that many groups instead (the search over N at a fixed Ts keeps K, so
    its LPs keep their shape and warm-start from each other).
    """
    if not continuous or intervals <= EXACT_LEVEL:
        return np.ones(intervals, dtype=int)
    if count is None:
        q = -(-intervals // EXACT_LEVEL)
        count = -(-intervals // q)
    count = min(count, intervals)
    small, big = divmod(intervals, count)
    return np.r_[np.full(count - big, small),
                 np.full(big, small + 1)].astype(int)


@dataclass(frozen=True, eq=False)
class Grid:
    """
    The LP's intervals: each holds one input over ``steps`` samples Ts.

    Attributes
    ----------
    sample_time : float
        Ts (s) of the delivered profile.
    steps : ndarray of int, shape (K,)
        Samples per LP interval (all 1 on a uniform grid).

    """

    sample_time: float
    steps: np.ndarray

    @classmethod
    def uniform(cls, final_time: float, intervals: int) -> 'Grid':
        """Return N equal intervals over ``final_time``."""
        return cls(final_time / intervals, np.ones(intervals, dtype=int))

    @property
    def count(self) -> int:
        """K, the number of LP intervals (inputs)."""
        return int(self.steps.size)

    @property
    def intervals(self) -> int:
        """N, the number of samples of the profile."""
        return int(self.steps.sum())

    @property
    def final_time(self) -> float:
        """N Ts (s)."""
        return self.intervals * self.sample_time

    @property
    def breakpoints(self) -> np.ndarray:
        """Return the times (s) of the K + 1 interval ends."""
        return np.concatenate([[0], np.cumsum(self.steps)]) \
            * self.sample_time

    def locate(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return (interval, offset in s) of times in [0, tf].

        A time on a breakpoint belongs to the interval it ends (offset =
        the interval's length), except t = 0.
        """
        edges = self.breakpoints
        t = np.clip(np.asarray(times, float), 0.0, edges[-1])
        k = np.clip(np.searchsorted(edges, t, side='left') - 1, 0,
                    self.count - 1)
        return k, t - edges[k]

    def expand(self, values: np.ndarray) -> np.ndarray:
        """One value per sample from one per LP interval, shape (N,)."""
        return np.repeat(np.asarray(values, float), self.steps)


__all__ = ['EXACT_LEVEL', 'final_steps', 'Grid']
