"""
Continuous-time limits imposed lazily on a design LP.

The LP constrains each output at the samples (and at the points added so
far).  After a solve, the LP's own profile is simulated exactly on every
model the LP holds (the nominal plant; every sampled plant for minimax)
and bounded on every interval of the LP (a group of samples above N =
1000, where the force is held over groups) by
:func:`~shaper_ros.design.continuous.output_bounds`; wherever an output
exceeds its level between the points the LP sees, a point is added where
the excess peaks in that interval, and the LP is solved again warm
(:class:`~shaper_ros.design.session.LPSession`, dual simplex from the last
basis).  The loop ends when no output exceeds its level by
more than ``ADD_TOL`` of the limit's bound anywhere in [0, tf].

In the continuous convention the LP's limit rows sit ``MARGIN`` of the
bound inside the limits, so the solver's own tolerances and ``ADD_TOL``
(most of the margin: a round of re-solving that would only move the
output from 0.8 to 0.2 of the margin inside the limit buys nothing) land
inside the limit: a profile accepted here holds the limits exactly up to
rounding.

The points are kept as fractions of tf (:class:`PointSet`) and carried to
the next trial final time and the next resolution: where the limits were
binding at one tf they bind at the next, and the next LP starts with them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .continuous import output_bounds
from .discrete import simulate_samples, zoh
from .formulation import DesignLP, limit_margins, LimitRows
from .lp import LPSolution
from .session import LPSession
from .spec import DesignSpec

# Limit rows sit this far inside the limits (fraction of the bound) in the
# continuous convention; points are added where an output exceeds the
# LP's level by more than ADD_TOL of the bound; the interpolation error of
# the bounds is kept below BOUND_TOL of it.
MARGIN = 1e-6
ADD_TOL = 8e-7
BOUND_TOL = 1e-8
# In the samples convention, sample rows are added where a sample exceeds
# its level by this much.
SAMPLE_TOL = 1e-8
# An excess the LP's own tolerance leaves at its rows (fraction of the
# bound) still counts as held.
STUCK_TOL = 2e-6
# Most re-solves of one LP, and most points added per limit and round.
MAX_ROUNDS = 40
MAX_NEW = 4000
# Seeding: in a run of intervals with a point (at most RUN_STEP apart: a
# chattering arc has one every other interval), those less than RUN_ENDS
# intervals from its first or its last get two more, at a quarter and
# three quarters of them.
RUN_ENDS = 4
RUN_STEP = 2


@dataclass
class PointSet:
    """
    Points inside the intervals where limits are imposed, in groups.

    Attributes
    ----------
    groups : list of (int, ndarray)
        ``(index into DesignLP.limits, fractions of tf)`` in the order
        their rows were added (an LP rebuilt from them has its rows in the
        same order, so a basis carries over).

    """

    groups: list = field(default_factory=list)

    def for_lp(self, final_time: float) -> list[tuple[int, np.ndarray]]:
        """Return the groups as times (s) at ``final_time``."""
        return [(i, f * final_time) for i, f in self.groups]

    @property
    def count(self) -> int:
        """Return the number of points."""
        return int(sum(f.size for _, f in self.groups))

    def add(self, index: int, fractions: np.ndarray) -> np.ndarray:
        """
        Append a group of points of limit ``index``; return the new ones.

        Fractions within 1e-12 of a point of the same limit are dropped:
        their rows are in the LP already.
        """
        f = np.asarray(fractions, float)
        old = [g for i, g in self.groups if i == index]
        if old:
            known = np.sort(np.concatenate(old))
            pos = np.clip(np.searchsorted(known, f), 1, known.size - 1) \
                if known.size > 1 else np.zeros(f.size, int)
            near = np.minimum(np.abs(known[pos] - f),
                              np.abs(known[pos - 1] - f) if known.size > 1
                              else np.inf)
            f = f[near > 1e-12]
        if f.size:
            self.groups.append((int(index), f))
        return f


@dataclass(frozen=True)
class LazyOutcome:
    """
    The result of :func:`solve_lazy`.

    Attributes
    ----------
    solution : LPSolution
        The last solve.
    rounds : int
        Solves after the first.
    added : int
        Points added.
    excess : float
        Largest excess over the LP's levels in the last check, relative to
        the bound (<= ADD_TOL when the loop converged); NaN if unchecked.
    converged : bool
        The last solution holds its levels in continuous time.
    lp_seconds : float
        Time in HiGHS over the re-solves (not the first solve).
    iterations : int
        Iterations of the re-solves.

    """

    solution: LPSolution
    rounds: int
    added: int
    excess: float
    converged: bool
    lp_seconds: float
    iterations: int


def level_of(spec: DesignSpec, dlp: DesignLP, x: np.ndarray,
             which: LimitRows) -> tuple[float, float]:
    """Levels (output units) a limit's rows hold at solution ``x``."""
    c = spec.constraints[which.limit]
    if which.objective:
        level = (float(x[which.column]) - dlp.margin) * c.bound
        return -level, level
    m_lo, m_up = limit_margins(spec, c, dlp.margin)
    widen = float(x[which.column]) if which.column is not None else 0.0
    return (c.lower + (m_lo - widen) * c.bound,
            c.upper - (m_up - widen) * c.bound)


def check(spec: DesignSpec, dlp: DesignLP, x: np.ndarray,
          models: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
          continuous: bool = True
          ) -> tuple[list[tuple[int, np.ndarray]], float]:
    """
    Find where the LP's profile exceeds its levels between its rows.

    All models are simulated and bounded together, as one block-diagonal
    model driven by the one input (a minimax design's sampled plants in
    one pass).

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    dlp : DesignLP
        The LP solved.
    x : ndarray
        An LP solution.
    models : sequence of (A, B, x0)
        Physical model of each block (as ``DesignLP.blocks``).
    continuous : bool
        Check every time (else only the breakpoints without rows).

    Returns
    -------
    new : list of (int, ndarray)
        ``(index into dlp.limits, times in s)`` of the points to add.
    excess : float
        Largest excess over a level, relative to the bound.

    """
    if not dlp.limits:
        # no output limits (only the force's): nothing to hold between
        # the samples
        return [], -np.inf
    u = dlp.profile_values(x)
    ts = dlp.sample_time
    K = dlp.grid.count
    A, B, x0, offsets = _stacked(models)
    G, H = zoh(A, B, ts)
    X = simulate_samples(G, H, u, x0)
    limits = [spec.constraints[w.limit] for w in dlp.limits]
    rows = np.zeros((len(limits), A.shape[0]))
    for n, (w, c) in enumerate(zip(dlp.limits, limits)):
        r = c.row.size
        rows[n, offsets[w.block]:offsets[w.block] + r] = c.row
    bounds = np.array([c.bound for c in limits])
    levels = np.array([level_of(spec, dlp, x, w) for w in dlp.limits])
    if continuous:
        # the force is held on the LP's intervals: bound those (a group of
        # samples each above EXACT_LEVEL), the same signal with fewer
        # intervals; bounds on the safe side of a level need no refining
        edges = np.r_[0, np.cumsum(dlp.grid.steps)]
        ob = output_bounds(A, B, rows, X[edges], u[edges[:-1]],
                           dlp.grid.steps * ts, BOUND_TOL * bounds,
                           above=levels[:, 1] + ADD_TOL * bounds,
                           below=levels[:, 0] - ADD_TOL * bounds)
        upper, lower = ob.upper, ob.lower
        at_up = edges[:-1] * ts + ob.at_upper.T
        at_lo = edges[:-1] * ts + ob.at_lower.T
        tol = ADD_TOL
    else:
        # the breakpoints without a row (uniform grid: the samples)
        k = np.arange(1, K + 1)[:, None]
        strides = np.array([w.stride or dlp.stride for w in dlp.limits])
        free = (k % strides[None, :] != 0) & (k < K)
        Y = X[np.cumsum(dlp.grid.steps)] @ rows.T
        upper = np.where(free, Y, -np.inf)
        lower = np.where(free, Y, np.inf)
        at_up = at_lo = np.broadcast_to(dlp.grid.breakpoints[1:],
                                        (len(limits), K))
        tol = SAMPLE_TOL
    over_up = (upper - levels[None, :, 1]) / bounds[None, :]
    over_lo = (levels[None, :, 0] - lower) / bounds[None, :]
    worst = float(max(over_up.max(), over_lo.max()))
    new = []
    for n in range(len(limits)):
        times = []
        for over, at in ((over_up[:, n], at_up[n]), (over_lo[:, n], at_lo[n])):
            bad = np.nonzero(over > tol)[0]
            if bad.size > MAX_NEW:
                bad = bad[np.argsort(over[bad])[-MAX_NEW:]]
            times.append(at[bad])
        t = np.unique(np.concatenate(times))
        if t.size:
            new.append((n, t))
    return new, worst


def _stacked(models):
    """One block-diagonal model of several: A, B, x0 and block offsets."""
    if len(models) == 1:
        A, B, x0 = models[0]
        return A, B, x0, [0]
    sizes = [A.shape[0] for A, _, _ in models]
    offsets = np.r_[0, np.cumsum(sizes)[:-1]]
    r = int(sum(sizes))
    A = np.zeros((r, r))
    for (Ai, _, _), o, s in zip(models, offsets, sizes):
        A[o:o + s, o:o + s] = Ai
    B = np.concatenate([Bi for _, Bi, _ in models])
    x0 = np.concatenate([xi for _, _, xi in models])
    return A, B, x0, list(offsets)


def solve_lazy(spec: DesignSpec, dlp: DesignLP, session: LPSession,
               points: PointSet,
               models: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
               first: LPSolution,
               stop: Callable[[LPSolution], bool] = lambda sol: False,
               continuous: bool = True) -> LazyOutcome:
    """
    Add points where the profile exceeds its levels until it holds them.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    dlp : DesignLP
        The LP ``session`` was started with (its grid and columns).
    session : LPSession
        Holds the solved LP; rows are added to it.
    points : PointSet
        Receives the added points (fractions of tf).
    models : sequence of (A, B, x0)
        Physical model of each block.
    first : LPSolution
        The solve of the LP as built.
    stop : callable
        ``stop(solution)`` True ends the loop early (e.g. gamma < 1: the
        points so far already prove the final time infeasible).
    continuous : bool
        Hold the levels at every time (else at every sample: rows are
        added at the samples the LP was built without).

    Returns
    -------
    LazyOutcome

    """
    sol = first
    tf = dlp.final_time
    rounds = added = 0
    seconds, iterations = 0.0, 0
    excess = float('nan')
    while sol.ok and not stop(sol):
        new, excess = check(spec, dlp, sol.x, models, continuous)
        if not new:
            return LazyOutcome(sol, rounds, added, excess, True, seconds,
                               iterations)
        if rounds >= MAX_ROUNDS:
            break
        grown = 0
        for n, times in new:
            fresh = points.add(n, times / tf) * tf
            if not fresh.size:
                continue
            count, i, j, v, lo, up = dlp.point_rows(spec, dlp.limits[n],
                                                    fresh)
            session.add_rows(lo, up, i, j, v)
            grown += fresh.size
        if not grown:
            # only points the LP has already: its own tolerance, not a
            # missing constraint
            return LazyOutcome(sol, rounds, added, excess,
                               excess <= STUCK_TOL, seconds, iterations)
        added += grown
        sol = session.resolve()
        rounds += 1
        seconds += sol.seconds
        iterations += sol.iterations
    return LazyOutcome(sol, rounds, added, excess, False, seconds,
                       iterations)


def seed_points(spec: DesignSpec, dlp: DesignLP, x: np.ndarray,
                models: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
                points: PointSet) -> int:
    """
    Add to ``points`` where solution ``x`` of ``dlp`` exceeds its levels.

    The points a lazy loop would add first, taken from a solution of a
    nearby LP (the sample-only answer at nearly the same final time): the
    next LP starts with them.  At the ends of an arc where the answer
    exceeds its levels the continuous-time answer peaks elsewhere in an
    interval than this one: the intervals at a run's ends get a point at a
    quarter and three quarters of them too (:func:`_run_ends`).  Returns
    how many were added.
    """
    new, _ = check(spec, dlp, x, models)
    edges = dlp.grid.breakpoints
    return sum(points.add(n, _run_ends(times, edges) / dlp.final_time).size
               for n, times in new)


def _run_ends(times: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """
    Return ``times`` with the points the intervals at their runs' ends add.

    The paper's designs at N = 500 (the seeded rows 148 -> 164 nonrobust,
    86 -> 106 robust) need one re-solve instead of two; on a dozen random
    chains as many or fewer (2032 -> 1977 ms in all).
    """
    k = np.clip(np.searchsorted(edges, times, side='right') - 1, 0,
                edges.size - 2)
    ks = np.unique(k)
    if not ks.size:
        return times
    start = np.r_[True, np.diff(ks) > RUN_STEP]
    run = np.cumsum(start) - 1
    first = ks[start][run]
    last = ks[np.r_[start[1:], True]][run]
    end = ks[(ks - first < RUN_ENDS) | (last - ks < RUN_ENDS)]
    lo, width = edges[end], edges[end + 1] - edges[end]
    return np.unique(np.concatenate([times, lo + 0.25 * width,
                                     lo + 0.75 * width]))


__all__ = ['MARGIN', 'ADD_TOL', 'BOUND_TOL', 'PointSet', 'LazyOutcome',
           'level_of', 'check', 'solve_lazy', 'seed_points']
