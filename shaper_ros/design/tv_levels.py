"""
The smoothing LP's first pass: the force held in levels.

Where a limit is active the design's answer chatters, and the smoothing
LP's primal simplex, started at the design's vertex, takes about one pivot
per chattering force value to reach the least total variation.  That
least variation has few levels: on the paper's designs 13 jumps at N =
500 and 2000, every chattering arc one level.  So the smoothing first
solves the LP with the force held in levels (:func:`held_differences`
reads them off the design's answer): :func:`levels_lp` merges the force
columns of each level into one and drops the rows and columns of the
differences held at zero (nonrobust N = 2000: 1126 rows and 616 columns of
2087 and 3499), HiGHS solves that cold, and :meth:`LevelsLP.basis`
extends its final basis to a vertex of the smoothing LP (the same
profile, feasible there), where the full LP's primal simplex starts: it
proves the least variation (or goes on to it) in 50 to 100 pivots.  Where
the design's chattering arcs average to a moving mean rather than a level
(:func:`level_drift`: the least variation ramps there, and levels cannot
meet the limits), the pass is not tried.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .lp import LinearProgram
from .session import highs_basis

# This many equal force values in a row of the design's answer make a run
# (a bang arc); values this close (units of the scaled force, one at the
# input limit) are equal.
RUN = 4
SAME_TOL = 1e-9
# The pass is tried where the design's chattering arcs average to levels:
# the moving mean of WINDOW values over every stretch between runs (of at
# least 2 WINDOW values, its ends left out) varies by at most LEVEL_DRIFT
# of the largest force.  Measured on the paper's designs (drift at most
# 0.002, the pass optimal), the chain (0.10-0.12: the least
# variation ramps on its arcs, the pass fails) and 12 random chains of 2
# to 4 masses (the pass optimal up to 0.045, failing from 0.034, where it
# cost up to 15 ms; with this check the pass costs them 1.2 % in all).
WINDOW = 8
LEVEL_DRIFT = 0.03


def _runs(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (equal neighbours (K - 1,), in a run of RUN or more (K,))."""
    same = np.abs(np.diff(w)) <= SAME_TOL
    first = np.r_[0, np.flatnonzero(~same) + 1]
    length = np.diff(np.r_[first, w.size])
    return same, np.repeat(length >= RUN, length)


def held_differences(w: np.ndarray) -> np.ndarray:
    """
    Return which differences ``w_(j+1) - w_j`` the first pass holds at 0.

    The design's answer ``w`` (K values) is cut into pieces: its runs of
    RUN or more equal values (the bang arcs) and the stretches between
    them (the arcs where it chatters, and the switches).  Inside a piece of
    three or more values every difference but the first and the last is
    held, so the piece is one value whose end values are free: a run may
    end a sample earlier or later, a chattering arc becomes a level.

    Returns
    -------
    ndarray of bool, shape (K - 1,)

    """
    w = np.asarray(w, float)
    k = w.size
    if k < 3:
        return np.zeros(max(k - 1, 0), bool)
    same, in_run = _runs(w)
    # a piece starts where a long run starts, or where a run ends
    new = np.r_[True, (in_run[1:] != in_run[:-1])
                | (in_run[1:] & ~same)]
    piece = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], k] - 1
    j = np.arange(k - 1)
    return (piece[j] == piece[j + 1]) & (j >= starts[piece[j]] + 1) \
        & (j + 1 <= ends[piece[j]] - 1)


def level_drift(w: np.ndarray) -> float:
    """
    Return how far the design's chattering arcs are from levels.

    The largest range of the moving mean of WINDOW values over a stretch
    between runs of RUN equal values (stretches of 2 WINDOW values or
    more, WINDOW / 2 left out at each end), over the largest ``|w|``; 0
    where there is none.
    """
    w = np.asarray(w, float)
    if w.size < 2 * WINDOW:
        return 0.0
    _, in_run = _runs(w)
    edges = np.flatnonzero(np.diff(np.r_[True, in_run, True].astype(int)))
    drift = 0.0
    # the stretches: [edges[2i], edges[2i + 1]) are the values off runs
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < 2 * WINDOW:
            continue
        mean = np.convolve(w[a:b], np.full(WINDOW, 1.0 / WINDOW), 'valid')
        inner = mean[WINDOW // 2:mean.size - WINDOW // 2]
        if inner.size:
            drift = max(drift, float(inner.max() - inner.min()))
    return drift / max(float(np.abs(w).max()), 1e-300)


@dataclass(frozen=True, eq=False)
class LevelsLP:
    """
    The smoothing LP with the force held in levels, and how to map back.

    Attributes
    ----------
    lp : LinearProgram
        The levels' columns first (one per level, in time order), then
        the smoothing LP's other columns but the held ``p_j, q_j``; the
        smoothing LP's rows but the held ``tv`` rows.
    level : ndarray of int, shape (K,)
        The level of every force value.
    columns : ndarray of int
        The smoothing LP's columns after the levels, in order.
    rows : ndarray of int
        The smoothing LP's rows kept, in order.
    held : ndarray of int
        The held differences j (their ``p_j, q_j`` and ``tv`` row gone).
    inputs : slice
        The smoothing LP's force columns.
    tv_rows : slice
        The smoothing LP's ``tv`` rows.
    shape : tuple of int
        The smoothing LP's (rows, columns).

    """

    lp: LinearProgram
    level: np.ndarray
    columns: np.ndarray
    rows: np.ndarray
    held: np.ndarray
    inputs: slice
    tv_rows: slice
    shape: tuple

    def basis(self, merged):
        """
        Return the smoothing LP's basis of this LP's vertex ``merged``.

        Every force value of a level takes its status; the held ``p_j,
        q_j`` are at 0 (nonbasic); a held ``tv`` row is nonbasic where its
        level is basic (the level's values are basic in its stead) and
        basic (its slack, at 0) where the level is at a bound.  The same
        profile, a vertex of the smoothing LP.
        """
        import highspy
        S = highspy.HighsBasisStatus
        nr, nv = self.shape
        cs, rs = list(merged.col_status), list(merged.row_status)
        count = int(self.level[-1]) + 1
        col = [S.kLower] * nv
        for c, status in zip(self.columns.tolist(), cs[count:]):
            col[c] = status
        levels = cs[:count]
        col[self.inputs] = [levels[i] for i in self.level.tolist()]
        row = [S.kBasic] * nr
        for r, status in zip(self.rows.tolist(), rs):
            row[r] = status
        start = self.tv_rows.start
        for j in self.held.tolist():
            row[start + j] = S.kLower if levels[self.level[j]] == S.kBasic \
                else S.kBasic
        return highs_basis(col, row)


def levels_lp(lp: LinearProgram, inputs: slice,
              w: np.ndarray) -> LevelsLP | None:
    """
    Return the smoothing LP ``lp`` with the force held in levels, or None.

    The levels are those :func:`held_differences` finds in the design's
    force values ``w`` (columns ``inputs``; ``lp`` has the blocks
    ``tv_up``, ``tv_down`` and the rows ``tv``).  None where it holds no
    difference, or where the design's chattering arcs do not average to
    levels (:func:`level_drift` above LEVEL_DRIFT).
    """
    held = held_differences(w)
    if not held.any() or level_drift(w) > LEVEL_DRIFT:
        return None
    nr, nv = lp.shape
    k = inputs.stop - inputs.start
    level = np.r_[0, np.cumsum(~held)]
    count = int(level[-1]) + 1
    firsts = np.r_[0, np.flatnonzero(~held) + 1]
    gone = np.zeros(nv, bool)
    gone[inputs] = True
    for name in ('tv_up', 'tv_down'):
        gone[np.arange(lp.columns[name].start,
                       lp.columns[name].stop)[held]] = True
    columns = np.flatnonzero(~gone)
    tv_rows = lp.rows['tv']
    keep = np.ones(nr, bool)
    keep[np.arange(tv_rows.start, tv_rows.stop)[held]] = False
    rows = np.flatnonzero(keep)
    A = lp.matrix.tocsc()
    member = sp.csc_matrix((np.ones(k), (np.arange(k), level)),
                           shape=(k, count))
    matrix = sp.hstack([A[:, inputs] @ member, A[:, columns]]).tocsr()[
        rows].tocsc()
    lo, up, cost = (lp.col_lower[inputs], lp.col_upper[inputs],
                    lp.cost[inputs])
    merged = LinearProgram(
        cost=np.r_[np.add.reduceat(cost, firsts), lp.cost[columns]],
        matrix=matrix,
        row_lower=lp.row_lower[rows], row_upper=lp.row_upper[rows],
        col_lower=np.r_[np.maximum.reduceat(lo, firsts),
                        lp.col_lower[columns]],
        col_upper=np.r_[np.minimum.reduceat(up, firsts),
                        lp.col_upper[columns]])
    return LevelsLP(lp=merged, level=level, columns=columns, rows=rows,
                    held=np.flatnonzero(held), inputs=inputs,
                    tv_rows=tv_rows, shape=(nr, nv))


__all__ = ['LEVEL_DRIFT', 'LevelsLP', 'RUN', 'SAME_TOL', 'WINDOW',
           'held_differences', 'level_drift', 'levels_lp']
