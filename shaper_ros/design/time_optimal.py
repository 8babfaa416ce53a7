"""
The time-optimal and robust designs: the shortest move under the limits.

The paper bisects on tf with a feasibility LP.  Here the LP
:func:`~shaper_ros.design.formulation.reach_lp` returns gamma(tf), how
large a fraction of the move can be made in tf under all limits (and, for
the robust design, with zero terminal sensitivity to the uncertain
parameters); the move is feasible iff gamma >= 1.  The search
(:mod:`~shaper_ros.design.search`) runs on a ladder of resolutions, each
coarse level predicting the root for the next, so the finest level
typically needs two to four solves, warm-started from each other.

The ladder imposes the limits at the samples (the paper's convention).  At
the finest level the sample-only root is found first (reported as
``final_time_samples``); with ``design.limits: continuous`` the search then
goes on from it with the limits held at every time: each trial LP grows by
points where the exact trajectory exceeds a limit between its samples
(:mod:`~shaper_ros.design.lazy`), the points carried from trial to trial.
The sample-only bracket's infeasible end is infeasible under continuous
limits too (they are stricter), so the continuous bracket starts from it;
and a trial feasible under continuous limits is feasible at the samples,
so the finest level stops at its infeasible end (``low_end``) and the
first continuous trial, a tolerance above it, usually closes both
brackets (where it does not, the sample-only one is closed after).

The final bracket ``[tf_lo, tf_hi]`` is certified at the requested N:
gamma(tf_lo) < 1 and gamma(tf_hi) >= 1, with a relative width at most
``design.time_tolerance``.  The reported final time is ``tf_hi = N Ts``.
With ``design.sample_time`` the last search runs over the integer N at
that Ts instead, and the bracket is [N - 1, N] samples.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np

from .budget import check_intervals
from .checks import certify_limits, verify_reach
from .discrete import sensitivity_system
from .force_profile import Profile
from .formulation import DesignLP, reach_lp
from .grid import EXACT_LEVEL, final_steps, Grid
from .lazy import MARGIN, PointSet, seed_points, solve_lazy
from .lp import LPSolution
from .plant import rigid_body_time
from .result import (DesignResult, finish_design, Progress, SearchPoint,
                     smoothing_mode, solve_totals, SolveLog)
from .search import (bracket, integer_bracket, predict_root,
                     resolution_levels, secant_root, TrialPoint)
from .session import basis_with_rows, LPSession
from .smoothing import smooth_reach
from .spec import DesignSpec

# First trial: this multiple of the rigid-body time, where log gamma rises
# with slope 2 in log tf (a rigid body moves as tf^2 under bang-bang).
_FIRST_FACTOR = 1.5
_FIRST_SLOPE = 2.0
# Bracket width of the coarse levels of the ladder (relative).
COARSE_TOLERANCE = 2e-4


class _Reach:
    """gamma(tf) on one grid, warm-starting each solve from the last."""

    def __init__(self, spec: DesignSpec, sensitivities: Sequence[str],
                 log: SolveLog, points: PointSet | None = None,
                 basis=None) -> None:
        self.spec = spec
        self.sensitivities = tuple(sensitivities)
        self.basis = basis
        self.log = log
        self.points = points
        # points put in ``points`` before the first solve (for its note)
        self.seeded = 0
        self.models = [(*spec.plant.state_space(), spec.move.state('start'))]

    def __call__(self, grid: Grid) -> tuple[float, bool, object]:
        t0 = time.perf_counter()
        spec = self.spec
        lazy = self.points is not None
        tf = grid.final_time
        dlp = reach_lp(spec, tf, grid.intervals, self.sensitivities,
                       grid=grid,
                       points=self.points.for_lp(tf) if lazy else (),
                       margin=MARGIN if lazy else 0.0)
        # the dual simplex solves these LPs cold faster than the interior
        # point (and gives the basis the next trial starts from)
        session = LPSession(dlp.lp, spec.design.solver_options(
            crossover=True, prefer='simplex'))
        sol = session.solve(warm_basis=_fitting(self.basis, dlp))
        gamma = float(sol.x[dlp.scalar]) if sol.ok else float('nan')
        note = ''
        seconds, iterations = sol.seconds, sol.iterations
        if lazy and sol.ok:
            out = solve_lazy(spec, dlp, session, self.points, self.models,
                             sol, stop=lambda s: s.x[dlp.scalar] < 1.0)
            sol = out.solution
            gamma = float(sol.x[dlp.scalar]) if sol.ok else float('nan')
            if sol.ok and gamma >= 1.0 and not out.converged:
                sol = LPSolution(
                    status='numerical_error', seconds=out.lp_seconds,
                    message=f'the continuous-time limits still fail by '
                            f'{out.excess:.2e} of a bound after '
                            f'{out.rounds} rounds of added points')
            seeded = f'{self.seeded} seeded, ' if self.seeded else ''
            self.seeded = 0
            note = f' ({seeded}+{out.added} points, {out.rounds} re-solves)'
            seconds += out.lp_seconds
            iterations += out.iterations
        if sol.basis is not None:
            self.basis = (sol.basis, session.shape) if sol.ok else None
        self.log.append((SearchPoint(grid.intervals, tf, gamma,
                                     time.perf_counter() - t0,
                                     sol.algorithm + note),
                         _Totals(sol, seconds, iterations)))
        # the rows the lazy loop added (the smoothing LP takes them over)
        return gamma, sol.ok, (dlp, sol, session.added) if sol.ok else sol


class _Totals:
    """An LP solution's status with the time and iterations of its loop."""

    def __init__(self, sol: LPSolution, seconds: float, iterations: int):
        self.status, self.message = sol.status, sol.message
        self.seconds, self.iterations = seconds, iterations


def _fitting(basis, dlp: DesignLP):
    """Return the basis of ``(basis, shape)`` if it fits the LP, else None."""
    if basis is None or basis[1] != dlp.lp.shape:
        return None
    return basis[0]


def time_optimal_design(spec: DesignSpec, say: Progress) -> DesignResult:
    """
    Design the time-optimal (or, for method ``robust``, robust) profile.

    Parameters
    ----------
    spec : DesignSpec
        A validated spec whose limits at rest and reachability were checked.
    say : callable
        Progress lines.

    Returns
    -------
    DesignResult
        ``optimal`` with the certified bracket, or the failure.

    """
    opts = spec.design
    sens = [u.parameter for u in spec.uncertainty] \
        if opts.method == 'robust' else []
    t_start = time.perf_counter()
    log: SolveLog = []
    ts = opts.sample_time
    if ts:
        # the ladder at free Ts (up to EXACT_LEVEL intervals) predicts the
        # root; then the search over N
        found = _search(spec, sens, EXACT_LEVEL, log, say, ladder_only=True)
        if isinstance(found, DesignResult):
            return _timed(found, t_start)
        found = _search_n(spec, sens, log, found, ts, say)
    else:
        found = _search(spec, sens, opts.intervals, log, say)
    if isinstance(found, DesignResult):
        return _timed(found, t_start)
    return _finish(spec, sens, found, log, t_start, say)


def _search(spec: DesignSpec, sens, intervals: int, log: SolveLog,
            say: Progress, ladder_only: bool = False):
    """
    Run the ladder (samples convention), then the continuous-time search.

    Returns
    -------
    dict
        ``lo``, ``hi`` (TrialPoints of the final grid), ``slope``,
        ``samples`` (the sample-only root's feasible end, s), ``samples_n``,
        ``points``, ``levels``; or a DesignResult on failure.

    """
    opts = spec.design
    continuous = opts.limits == 'continuous'
    steps = final_steps(intervals, continuous)
    guess = rigid_body_time(spec)
    omega = float(spec.plant.modes().frequencies.max())
    top = steps.size
    levels = resolution_levels(top, omega, guess)
    s_pred, slope = math.log(guess * _FIRST_FACTOR), _FIRST_SLOPE
    roots: list[tuple[int, float]] = []
    lo = hi = reach = None
    uniform = steps.size == intervals
    # the continuous-time search's feasible trials are feasible at the
    # samples too: where it follows, the top level needs only its lo
    low_end = continuous and uniform and not ladder_only
    for n in levels:
        say(f'final-time search at N = {n}' + (
            f' (sensitivity to {", ".join(sens)})' if sens else ''))
        reach = _Reach(spec, sens, log)
        # a coarse level only predicts the next one's root, which differs
        # from its own by more than COARSE_TOLERANCE: no need to pin it
        tol = opts.time_tolerance if n == levels[-1] else \
            max(opts.time_tolerance, COARSE_TOLERANCE)
        lo, hi, slope, failure, root = bracket(
            lambda tf: reach(Grid.uniform(tf, n)),
            predict_root(roots, n, s_pred), slope, tol,
            straddle=bool(roots), predict=n != levels[-1],
            low_end=low_end and n == levels[-1])
        if failure is not None:
            return _failed(spec, failure, log, n)
        if lo is None or hi is None:
            return _search_failed(spec, hi, log, n)
        s_pred = secant_root(lo, hi) if root is None else root
        roots.append((n, s_pred))
    found = {'lo': lo, 'hi': hi, 'slope': slope, 'levels': levels,
             'samples': math.exp(hi.s), 'samples_n': top, 'points': None,
             'roots': roots}
    if not continuous or ladder_only:
        return found
    say(f'continuous-time limits at N = {intervals}'
        + (f' ({steps.size} force values)' if steps.size < intervals
           else ''))
    points = PointSet()
    basis = reach.basis
    if uniform and basis is not None:
        # the sample-only answer at the bracket's feasible end (nearly the
        # same final time) shows where the first continuous LP needs points
        dlp_s, sol_s, _ = hi.payload
        count = seed_points(spec, dlp_s, sol_s.x, reach.models, points)
        rows, cols = basis[1]
        # the seeded points' rows come last (formulation._add_points)
        basis = (basis_with_rows(basis[0], rows, count),
                 (rows + count, cols))
    creach = _Reach(spec, sens, log, points, basis=basis)
    creach.seeded = points.count
    tol = opts.time_tolerance

    def gamma(tf: float):
        return creach(Grid(tf / intervals, steps))
    if uniform:
        # the sample-only bracket's infeasible end is infeasible here too:
        # the first trial at the top of the tolerance above it closes the
        # bracket if the continuous limits cost less than the tolerance
        s1 = lo.s + 0.999 * tol
        value, ok, payload = gamma(math.exp(s1))
        if not ok:
            return _failed(spec, payload, log, intervals)
        first = TrialPoint(s1, math.log(max(value, 1e-300)), value, payload)
        if value >= 1.0:
            found.update(hi=first, points=points,
                         levels=levels + [intervals],
                         samples=min(found['samples'], math.exp(s1)))
            return found
        start = s1 + tol / 3
    else:
        start = s_pred
    c_lo, c_hi, slope, failure, _ = bracket(gamma, start, slope, tol,
                                            straddle=not uniform)
    if failure is not None:
        return _failed(spec, failure, log, intervals)
    if c_hi is None or (c_lo is None and not uniform):
        return _search_failed(spec, c_hi, log, intervals)
    if uniform and (c_lo is None or c_lo.s < first.s):
        c_lo = first
    if hi.s - lo.s > tol:
        # the top level stopped at its lo (low_end), and the continuous
        # limits cost more than the tolerance: the sample-only root (for
        # the report) is pinned now
        s_lo, s_hi, _, failure, _ = bracket(
            lambda tf: reach(Grid.uniform(tf, top)), roots[-1][1],
            found['slope'], tol, known=(lo, hi))
        if failure is not None:
            return _failed(spec, failure, log, top)
        if s_hi is not None:
            found['samples'] = math.exp(s_hi.s)
    found.update(lo=c_lo, hi=c_hi, slope=slope, points=points,
                 levels=levels + [intervals])
    return found


def _search_n(spec: DesignSpec, sens, log: SolveLog, found: dict,
              ts: float, say: Progress):
    """
    Search over the integer N at the fixed sample time ``ts``.

    Started from the ladder's sample-only root.  Where N is at most
    EXACT_LEVEL the sample-only N at this Ts is found first (one force
    value per sample, cheap), and reported; with continuous limits the
    search then goes on from it.  Above, the force values are K groups for
    every N tried (K fixed), so the LPs keep their shape and warm-start
    from each other.
    """
    continuous = spec.design.limits == 'continuous'
    n0 = max(10, int(math.ceil(found['samples'] / ts - 1e-9)))
    modes = ['samples'] if not continuous or n0 <= EXACT_LEVEL else []
    modes += ['continuous'] if continuous else []
    out = dict(found)
    for mode in modes:
        say(f'search over N at Ts = {ts:.6g} s ({mode} limits)')
        lazy = mode == 'continuous'
        count = min(n0, EXACT_LEVEL)
        reach = _Reach(spec, sens, log, PointSet() if lazy else None)

        def gamma(n: int, lazy=lazy, count=count, reach=reach):
            # the spec's budget assumed the rigid-body N: check each N tried
            check_intervals(spec, n)
            return reach(Grid(ts, final_steps(n, lazy, count)))
        lo, hi, failure = integer_bracket(gamma, n0, found['slope'])
        if failure is not None:
            return _failed(spec, failure, log, n0)
        if hi is None or lo is None:
            return _search_failed(spec, hi and _point(hi, ts), log, n0)
        out.update(lo=_point(lo, ts), hi=_point(hi, ts),
                   levels=found['levels'] + [hi[0]], points=reach.points)
        if mode == 'samples':
            # the continuous limits are stricter: the search starts here
            out.update(samples=hi[0] * ts, samples_n=hi[0])
            n0 = hi[0]
    return out


def _point(entry, ts: float) -> TrialPoint:
    n, g, payload = entry
    return TrialPoint(math.log(n * ts), math.log(max(g, 1e-300)), g, payload)


def _finish(spec: DesignSpec, sens, found: dict, log: SolveLog,
            t_start: float, say: Progress) -> DesignResult:
    """Verify, certify, post-process and wrap the search's answer."""
    opts = spec.design
    lo, hi = found['lo'], found['hi']
    gamma = hi.gamma
    dlp, sol, added = hi.payload
    tf = dlp.final_time
    raw = Profile(dlp.sample_time, dlp.profile_values(sol.x, 1.0 / gamma))
    final_bracket = (math.exp(lo.s), tf)
    solve_seconds = time.perf_counter() - t_start
    grouped = dlp.grid.count < dlp.intervals
    message = (f'time-optimal tf = {tf:.6g} s in the certified bracket '
               f'[{final_bracket[0]:.7g}, {final_bracket[1]:.7g}] s at N = '
               f'{dlp.intervals}' + (
                   f' with the force held over groups of '
                   f'{int(dlp.grid.steps.min())}-{int(dlp.grid.steps.max())}'
                   f' samples ({dlp.grid.count} values)' if grouped else '')
               + f' ({len(log)} LP solves on levels {found["levels"]})')
    smoothed = None
    if smoothing_mode(spec) == 'tv':
        say(f'final time {tf:.6g} s; least total variation')
        smoothed = smooth_reach(spec, sens, dlp, found['points'], raw,
                                (sol.basis, sol.x, added))
    status = 'optimal'
    if smoothed is not None and smoothed.profile is not None and \
            not opts.smoothing_slack:
        # delivered at tf, verified (and certified) by smooth_reach: it
        # proves the bracket's feasible end, and the LP's profile is not
        # delivered (nor checked)
        sensitivity = smoothed.sensitivity
    else:
        check = verify_reach(spec, raw, sens)
        sensitivity = check.get('sensitivity')
        errors = [check['error']]
        if opts.limits == 'continuous':
            errors.append(certify_limits(spec, raw))
        errors = [e for e in errors if e]
        if errors:
            status = 'numerical_error'
            message = 'the LP answer failed verification: ' + \
                '; '.join(errors)
    say(f'final time {tf:.6g} s; post-processing and evaluation')
    A, B = spec.plant.state_space()
    A, B = sensitivity_system(A, B, [spec.plant.state_space_derivative(p)
                                     for p in sens])
    x0 = np.zeros(A.shape[0])
    x0[:spec.plant.state_dim] = spec.move.state('start')
    extra = {'limits': opts.limits,
             'final_time_samples': found['samples'],
             'final_time_samples_intervals': found['samples_n'],
             'force_values': dlp.grid.count}
    return finish_design(spec, status, message, raw, tf, log, solve_seconds,
                         dlp, models=[(A, B, x0)], bracket=final_bracket,
                         terminal_sensitivity=sensitivity,
                         extra=extra, smoothed=smoothed)


def _timed(result: DesignResult, t_start: float) -> DesignResult:
    from dataclasses import replace
    return replace(result, solve_seconds=time.perf_counter() - t_start)


def _failed(spec: DesignSpec, sol, log: SolveLog, n: int) -> DesignResult:
    """Wrap an LP of the search that did not solve."""
    status = sol.status if sol.status in ('time_limit', 'infeasible') \
        else 'numerical_error'
    if status == 'infeasible':
        # gamma = 0 is always feasible: an infeasible reach LP is trouble
        status = 'numerical_error'
    tf = log[-1][0].final_time if log else float('nan')
    return DesignResult(
        status=status, method=spec.design.method, spec=spec,
        message=f'LP at N = {n}, tf = {tf:.6g} s: {sol.message}',
        search=tuple(p for p, _ in log), **solve_totals(log))


def _search_failed(spec: DesignSpec, hi, log: SolveLog,
                   n: int) -> DesignResult:
    """Wrap a search at level ``n`` that found only one end of a bracket."""
    tried = [p.final_time for p, _ in log if p.intervals == n]
    span = f'[{min(tried):.6g}, {max(tried):.6g}] s' if tried else '[]'
    if hi is None:
        best = max((p.gamma for p, _ in log if p.intervals == n),
                   default=float('nan'))
        message = (f'infeasible: no final time in {span} makes the move '
                   f'under the limits at N = {n} (at most {best:.3g} of the '
                   'move is reachable)')
    else:
        message = (f'infeasible: the move is feasible for every final time '
                   f'tried in {span}; the search could not bracket the '
                   'minimum')
    return DesignResult(status='infeasible', message=message,
                        method=spec.design.method, spec=spec,
                        search=tuple(p for p, _ in log),
                        **solve_totals(log))


__all__ = ['time_optimal_design']
