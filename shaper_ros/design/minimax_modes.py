"""
The three modes of the minimax design (``design.minimize``), and dispatch.

Three figures describe a minimax design: the final time tf, the worst
objective output F over the sampled plants (a fraction of its bound) and
the residual-energy tolerance eps.  Each mode gives two and finds the
third:

- ``output`` (the paper's): tf and eps given, the least F
  (:func:`~shaper_ros.design.minimax.minimax_design`);
- ``energy``: tf and the bounds given (F <= 1), the least eps: the
  minimax LP with F fixed at 1 and the polygons' radius ``E eps`` a
  variable (``minimax_lp(minimize='energy')``);
- ``time``: the bounds and eps given, the least tf.  At a trial tf the LP
  ``minimax_lp(minimize='scale')`` scales the objective bounds and eps
  together by F: tf is feasible iff F <= 1, so gamma = 1 / F feeds the
  final-time search of the time-optimal design
  (:mod:`~shaper_ros.design.search`: a ladder of resolutions, then a
  certified bracket on tf at N, or on the integer N at
  ``design.sample_time``).  With continuous limits every trial holds them
  at every time (points added lazily, carried from trial to trial).

The found figure is then the given one of an ``output`` design (eps just
above the least, or the tf found), which verifies, smooths and certifies
the profile like any minimax design; its F is at most 1.
"""

from __future__ import annotations

from dataclasses import replace
import math
import time
from typing import Mapping, Sequence

from .budget import check_intervals
from .formulation import minimax_lp
from .grid import final_steps, Grid
from .lazy import MARGIN, PointSet
from .minimax import (first_algorithm, inside_samples, minimax_design,
                      minimax_grid, parameter_samples, solve_minimax_lp,
                      STRIDE)
from .plant import rigid_body_time
from .result import (DesignResult, Progress, SearchPoint, solve_totals,
                     SolveLog)
from .search import (bracket, integer_bracket, predict_root,
                     resolution_levels, secant_root, TrialPoint)
from .session import LPSession
from .spec import DesignSpec
from .time_optimal import COARSE_TOLERANCE

# The eps of the energy mode's design: this much (relative) above the
# least found, so the output design at it has F <= 1 with room for the
# solver's tolerances; and the least eps reported at most this small
# against the given one (which scales the LP's rows).
EPS_SLACK = 1e-5
EPS_FLOOR = 1e-6
# F of the delivered design may exceed 1 by the solvers' tolerance.
F_TOL = 1e-6
# First trial of the time search without design.final_time: this multiple
# of the rigid-body time; d log gamma / d log tf there (outputs fall like
# tf^-2 on a slower move).
FIRST_FACTOR = 1.5
FIRST_SLOPE = 2.0
# gamma of a trial whose LP is infeasible (a hard limit or the rest rows):
# below 1, finite, so the search steps on.
INFEASIBLE_GAMMA = 1e-3


def design_minimax(spec: DesignSpec, say: Progress,
                   samples: Sequence[Mapping[str, float]] | None = None
                   ) -> DesignResult:
    """
    Design a minimax profile in the mode ``design.minimize`` asks for.

    Parameters
    ----------
    spec : DesignSpec
        A validated minimax spec whose limits at rest and reachability
        were checked.
    say : callable
        Progress lines.
    samples : sequence of mapping, optional
        The sampled parameter values; default the grid of every
        uncertainty.

    Returns
    -------
    DesignResult
        Its report (``extra``) holds ``minimize``, ``rigid_body`` and
        ``energy_tolerance`` (given or found); ``final_time`` and
        ``worst_case_output`` are the design's.

    """
    opts = spec.design
    t_start = time.perf_counter()
    if opts.minimize == 'time':
        result = shortest_time(spec, say, samples)
    else:
        trouble = _too_short(spec, opts.final_time)
        if trouble:
            result = DesignResult(status='infeasible', message=trouble,
                                  method='minimax', spec=spec)
        elif opts.minimize == 'energy':
            result = least_energy(spec, say, samples)
        else:
            result = minimax_design(spec, say, samples)
    design = result.spec.design
    extra = dict(result.extra, minimize=opts.minimize,
                 rigid_body=opts.rigid_body,
                 energy_tolerance=design.energy_tolerance
                 if result.ok or opts.minimize != 'energy' else float('nan'))
    return replace(result, extra=extra,
                   solve_seconds=time.perf_counter() - t_start)


def _too_short(spec: DesignSpec, tf: float) -> str:
    """Why tf cannot end the rigid body at rest ('' if it may)."""
    if spec.design.rigid_body != 'at_rest':
        return ''
    rigid = rigid_body_time(spec)
    if tf >= rigid * (1 - 1e-9) or not spec.plant.modes().rigid.any():
        return ''
    return (f'infeasible: tf = {tf:.6g} s is shorter than the rigid-body '
            f'time {rigid:.6g} s (bang-bang at input_limit): no profile '
            'ends the rigid body at rest at the target '
            '(design.rigid_body: at_rest)')


def _with(spec: DesignSpec, **design) -> DesignSpec:
    """Return the spec with design options replaced (the figure found)."""
    return replace(spec, design=replace(spec.design, **design))


def _joined(result: DesignResult, log: SolveLog, prefix: str,
            **fields) -> DesignResult:
    """Return the output design's result with the search's solves."""
    totals = solve_totals(log)
    return replace(
        result, message=prefix + result.message,
        search=tuple(p for p, _ in log) + result.search,
        lp_seconds=result.lp_seconds + totals['lp_seconds'],
        lp_solves=result.lp_solves + totals['lp_solves'],
        iterations=result.iterations + totals['iterations'], **fields)


def _checked(result: DesignResult) -> DesignResult:
    """Refuse an output design whose F exceeds the bounds (F > 1)."""
    if result.ok and result.objective is not None and \
            result.objective > 1 + F_TOL:
        return replace(result, status='numerical_error', profile=None,
                       message=f'the design at the found figure has F = '
                               f'{result.objective:.8g} > 1: '
                               + result.message)
    return result


def least_energy(spec: DesignSpec, say: Progress,
                 samples: Sequence[Mapping[str, float]] | None = None
                 ) -> DesignResult:
    """
    Design with the least eps at the given tf, the outputs within bounds.

    Parameters
    ----------
    spec : DesignSpec
        A minimax spec with ``minimize: energy`` (its energy_tolerance
        only scales the LP's rows).
    say : callable
        Progress lines.
    samples : sequence of mapping, optional
        The sampled parameter values (default: the uncertainty's grid).

    Returns
    -------
    DesignResult
        Its spec holds the eps found (``energy_tolerance``).

    """
    opts = spec.design
    grid = minimax_grid(spec)
    samples = parameter_samples(spec) if samples is None else samples
    say(f'least eps: {len(samples)} sampled plants, N = {grid.intervals}, '
        f'tf = {grid.final_time:.6g} s')
    margin = MARGIN if opts.limits == 'continuous' else 0.0
    dlp = minimax_lp(spec, grid.final_time, grid.intervals, samples,
                     grid=grid, margin=margin, stride=STRIDE,
                     minimize='energy',
                     deferred=inside_samples(spec, samples))
    session = LPSession(dlp.lp, opts.solver_options(
        crossover=True, prefer=first_algorithm(dlp)))
    log: SolveLog = []
    sol, note, trouble = solve_minimax_lp(spec, dlp, session, samples,
                                          PointSet(), log, say)
    if trouble or not sol.ok:
        status = 'numerical_error' if trouble or \
            sol.status not in ('infeasible', 'time_limit') else sol.status
        why = trouble or (
            f'no profile of N = {grid.intervals} intervals over tf = '
            f'{grid.final_time:.6g} s keeps the objective outputs within '
            f'their bounds on all {len(samples)} sampled plants, whatever '
            'eps' if sol.status == 'infeasible' else
            f'least-eps LP: {sol.message}')
        return DesignResult(status=status, method='minimax', spec=spec,
                            message=('infeasible: ' if status == 'infeasible'
                                     else '') + why,
                            lp_summary=dlp.lp.summary(), **solve_totals(log))
    least = max(float(sol.x[dlp.scalar]), EPS_FLOOR) * opts.energy_tolerance
    eps = least * (1 + EPS_SLACK)
    say(f'least eps {least:.6g}; the design at eps = {eps:.6g}')
    result = minimax_design(_with(spec, energy_tolerance=eps), say, samples)
    return _checked(_joined(
        result, log, f'least eps = {least:.6g} sqrt(J) at tf = '
        f'{grid.final_time:.6g} s{note}, designed at {eps:.6g}; '))


class _Scale:
    """gamma(tf) = 1 / F of the scaled minimax LP on a grid."""

    def __init__(self, spec: DesignSpec, samples, log: SolveLog,
                 say: Progress, points: PointSet | None) -> None:
        self.spec, self.samples, self.log = spec, samples, log
        self.say, self.points = say, points
        self.basis = None

    def __call__(self, grid: Grid) -> tuple[float, bool, object]:
        spec = self.spec
        lazy = self.points is not None
        tf = grid.final_time
        continuous = lazy and spec.design.limits == 'continuous'
        dlp = minimax_lp(spec, tf, grid.intervals, self.samples, grid=grid,
                         points=self.points.for_lp(tf) if lazy else (),
                         margin=MARGIN if continuous else 0.0,
                         stride=STRIDE if lazy else 1, minimize='scale',
                         deferred=inside_samples(spec, self.samples)
                         if lazy else ())
        session = LPSession(dlp.lp, spec.design.solver_options(
            crossover=True, prefer='simplex'))
        # warm from the last trial when the rows are the same (another tf)
        warm = self.basis[0] if self.basis is not None and \
            self.basis[1] == dlp.lp.shape else None
        if lazy:
            sol, _, trouble = solve_minimax_lp(
                spec, dlp, session, self.samples, self.points, self.log,
                lambda _m: None, stop=lambda s: s.x[dlp.scalar] > 1.0,
                warm_basis=warm)
        else:
            sol, trouble = session.solve(warm_basis=warm), ''
            self.log.append((SearchPoint(grid.intervals, tf, float('nan'),
                                         sol.seconds, sol.algorithm), sol))
        if trouble:
            return 0.0, False, _trouble(sol, trouble)
        if sol.status == 'infeasible':
            return INFEASIBLE_GAMMA, True, None
        if not sol.ok:
            return 0.0, False, sol
        self.basis = (sol.basis, session.shape) if sol.basis is not None \
            else None
        F = float(sol.x[dlp.scalar])
        return 1.0 / max(F, 1e-300), True, (dlp, F)


def _trouble(sol, message: str):
    return replace(sol, status='numerical_error', message=message)


def shortest_time(spec: DesignSpec, say: Progress,
                  samples: Sequence[Mapping[str, float]] | None = None
                  ) -> DesignResult:
    """
    Design with the least tf: the objective bounds and eps held.

    Parameters
    ----------
    spec : DesignSpec
        A minimax spec with ``minimize: time``.
    say : callable
        Progress lines.
    samples : sequence of mapping, optional
        The sampled parameter values (default: the uncertainty's grid).

    Returns
    -------
    DesignResult
        ``bracket`` is the certified final-time bracket (in tf at N, or
        [N - 1, N] Ts at ``design.sample_time``); its spec holds the tf
        found (``final_time``).

    """
    opts = spec.design
    samples = parameter_samples(spec) if samples is None else samples
    continuous = opts.limits == 'continuous'
    log: SolveLog = []
    guess = opts.final_time or FIRST_FACTOR * rigid_body_time(spec)
    omega = float(spec.plant.modes().frequencies.max())
    ts = opts.sample_time
    top = opts.intervals
    levels = resolution_levels(top, omega, guess)
    # the coarse levels (samples convention, every row) predict the root
    levels = levels[:-1] if ts is None else [n for n in levels if n < top]
    s_pred, slope = math.log(guess), FIRST_SLOPE
    roots: list[tuple[int, float]] = []
    for n in levels:
        say(f'shortest minimax time at N = {n}')
        scale = _Scale(spec, samples, log, say, None)
        lo, hi, slope, failure, root = bracket(
            lambda tf: scale(Grid.uniform(tf, n)),
            predict_root(roots, n, s_pred), slope,
            max(opts.time_tolerance, COARSE_TOLERANCE),
            straddle=bool(roots), predict=True)
        if failure is not None or lo is None or hi is None:
            break
        s_pred = secant_root(lo, hi) if root is None else root
        roots.append((n, s_pred))
    scale = _Scale(spec, samples, log, say, PointSet())
    if ts:
        say(f'shortest minimax time over N at Ts = {ts:.6g} s')

        def gamma_n(n: int):
            check_intervals(spec, n)
            return scale(Grid(ts, final_steps(n, continuous)))
        n0 = max(10, int(math.ceil(math.exp(
            predict_root(roots, top, s_pred)) / ts - 1e-9)))
        lo_n, hi_n, failure = integer_bracket(gamma_n, n0, slope)
        lo, hi = (None if e is None else
                  TrialPoint(math.log(e[0] * ts), math.log(max(e[1], 1e-300)),
                             e[1], e[2]) for e in (lo_n, hi_n))
    else:
        say(f'shortest minimax time at N = {top}')
        steps = final_steps(top, continuous)
        lo, hi, slope, failure, _ = bracket(
            lambda tf: scale(Grid(tf / top, steps)),
            predict_root(roots, top, s_pred), slope, opts.time_tolerance,
            straddle=bool(roots))
    if failure is not None:
        status = failure.status if failure.status == 'time_limit' \
            else 'numerical_error'
        return DesignResult(status=status, method='minimax', spec=spec,
                            message=f'shortest minimax time: '
                                    f'{failure.message}',
                            search=tuple(p for p, _ in log),
                            **solve_totals(log))
    if lo is None or hi is None:
        return _unbracketed(spec, hi, log)
    tf = math.exp(hi.s)
    n = int(round(tf / ts)) if ts else top
    tf = n * ts if ts else tf
    found = _with(spec, final_time=tf, intervals=n)
    say(f'shortest tf {tf:.6g} s; the design at it')
    result = minimax_design(found, say, samples)
    tf_lo = math.exp(lo.s)
    return _checked(_joined(
        result, log, f'shortest tf = {tf:.7g} s in the certified bracket '
        f'[{tf_lo:.7g}, {tf:.7g}] s ({len(log)} LP solves of the search); ',
        bracket=(tf_lo, tf)))


def _unbracketed(spec: DesignSpec, hi, log: SolveLog) -> DesignResult:
    """Wrap a time search that found no feasible tf, or no infeasible one."""
    tried = [p.final_time for p, _ in log]
    span = f'[{min(tried):.6g}, {max(tried):.6g}] s' if tried else '[]'
    if hi is None:
        message = (f'infeasible: no final time in {span} keeps the '
                   "objective outputs within their bounds and every mode's "
                   'residual energy within eps on every sampled plant')
    else:
        message = (f'infeasible: every final time tried in {span} is '
                   'feasible; the search could not bracket the minimum')
    return DesignResult(status='infeasible', message=message,
                        method='minimax', spec=spec,
                        search=tuple(p for p, _ in log), **solve_totals(log))


__all__ = ['design_minimax', 'least_energy', 'shortest_time']
