"""
The time-optimal and robust designs: the shortest move under the limits.

The paper bisects on tf with a feasibility LP.  Here the LP
:func:`~shaper_ros.design.formulation.reach_lp` returns gamma(tf), how
large a fraction of the move can be made in tf under all limits (and, for
the robust design, with zero terminal sensitivity to the uncertain
parameters); the move is feasible iff gamma >= 1.  The search
(:mod:`~shaper_ros.design.search`) runs on a ladder of resolutions, each
coarse level predicting the root for the next, so the finest level
typically needs two to four solves, warm-started from each other.  The
final bracket ``[tf_lo, tf_hi]`` is certified at the requested N:
gamma(tf_lo) < 1 and gamma(tf_hi) >= 1, with a relative width at most
``design.time_tolerance``.  The reported final time is ``tf_hi = N Ts``.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

import numpy as np

from .checks import verify_reach
from .discrete import sensitivity_system
from .force_profile import Profile
from .formulation import DesignLP, reach_lp
from .lp import LPSolution, solve_lp
from .plant import rigid_body_time
from .result import (DesignResult, finish_design, Progress, SearchPoint,
                     solve_totals, SolveLog)
from .search import (bracket, predict_root, resolution_levels, secant_root,
                     TrialPoint)
from .spec import DesignSpec

# First trial: this multiple of the rigid-body time, where log gamma rises
# with slope 2 in log tf (a rigid body moves as tf^2 under bang-bang).
_FIRST_FACTOR = 1.5
_FIRST_SLOPE = 2.0


class _Reach:
    """gamma(tf) at one resolution, warm-starting each solve from the last."""

    def __init__(self, spec: DesignSpec, intervals: int,
                 sensitivities: Sequence[str], log: SolveLog) -> None:
        self.spec = spec
        self.intervals = intervals
        self.sensitivities = tuple(sensitivities)
        self.basis = None
        self.log = log

    def __call__(self, tf: float
                 ) -> tuple[float, bool, tuple[DesignLP, LPSolution]]:
        t0 = time.perf_counter()
        dlp = reach_lp(self.spec, tf, self.intervals, self.sensitivities)
        # the first solve at a level runs crossover so later ones can be
        # warm-started from its basis
        sol = solve_lp(dlp.lp, self.spec.design.solver_options(crossover=True),
                       warm_basis=self.basis)
        if sol.basis is not None:
            self.basis = sol.basis
        gamma = float(sol.x[dlp.scalar]) if sol.ok else float('nan')
        self.log.append((SearchPoint(self.intervals, tf, gamma,
                                     time.perf_counter() - t0,
                                     sol.algorithm), sol))
        return gamma, sol.ok, (dlp, sol)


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
    robust = opts.method == 'robust'
    sens = [u.parameter for u in spec.uncertainty] if robust else []
    t_start = time.perf_counter()
    guess = rigid_body_time(spec)
    levels = resolution_levels(
        opts.intervals, float(spec.plant.modes().frequencies.max()), guess)
    log: SolveLog = []
    s_pred, slope = math.log(guess * _FIRST_FACTOR), _FIRST_SLOPE
    lo = hi = None
    roots: list[tuple[int, float]] = []
    for n in levels:
        say(f'final-time search at N = {n}' + (
            f' (sensitivity to {", ".join(sens)})' if sens else ''))
        lo, hi, slope, failure = bracket(_Reach(spec, n, sens, log),
                                         predict_root(roots, n, s_pred),
                                         slope, opts.time_tolerance,
                                         straddle=bool(roots))
        if failure is not None:
            return _failed(spec, failure[1], log, t_start, n)
        if lo is None or hi is None:
            return _search_failed(spec, hi, log, t_start, n)
        s_pred = secant_root(lo, hi)
        roots.append((n, s_pred))
    gamma = hi.gamma
    dlp, sol = hi.payload
    tf = math.exp(hi.s)
    w = sol.x[dlp.inputs] / gamma
    raw = Profile(tf / opts.intervals, w * spec.input_limit)
    final_bracket = (math.exp(lo.s), tf)
    solve_seconds = time.perf_counter() - t_start
    message = (f'time-optimal tf = {tf:.6g} s in the certified bracket '
               f'[{final_bracket[0]:.7g}, {final_bracket[1]:.7g}] s at N = '
               f'{opts.intervals} ({len(log)} LP solves on levels '
               f'{levels})')
    check = verify_reach(spec, raw, sens)
    status = 'optimal'
    if check['error']:
        status = 'numerical_error'
        message = 'the LP answer failed verification: ' + check['error']
    say(f'final time {tf:.6g} s; post-processing and evaluation')
    A, B = spec.plant.state_space()
    A, B = sensitivity_system(A, B, [spec.plant.state_space_derivative(p)
                                     for p in sens])
    x0 = np.zeros(A.shape[0])
    x0[:spec.plant.state_dim] = spec.move.state('start')
    return finish_design(spec, status, message, raw, tf, log, solve_seconds,
                         dlp, models=[(A, B, x0)], bracket=final_bracket,
                         terminal_sensitivity=check.get('sensitivity'))


def _failed(spec: DesignSpec, sol: LPSolution, log: SolveLog,
            t_start: float, n: int) -> DesignResult:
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
        search=tuple(p for p, _ in log),
        solve_seconds=time.perf_counter() - t_start, **solve_totals(log))


def _search_failed(spec: DesignSpec, hi: TrialPoint | None, log: SolveLog,
                   t_start: float, n: int) -> DesignResult:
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
                        solve_seconds=time.perf_counter() - t_start,
                        **solve_totals(log))


__all__ = ['time_optimal_design']
