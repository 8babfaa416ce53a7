"""
The minimax design: the least worst-case output over sampled parameters.

The minimax LP (:func:`~shaper_ros.design.formulation.minimax_lp`) keeps
the residual energy of every mode within eps at every sampled parameter
value and minimizes the worst objective output over the samples, at the
spec's fixed final time.  With ``design.limits: continuous`` the outputs
are held at every time on every sampled plant: points are added where the
exact trajectory exceeds the LP's level between samples and the LP solved
again warm (:mod:`~shaper_ros.design.lazy`).

A reported infeasibility is settled by a relaxed LP that is always
feasible and says the smallest eps that would work; the relaxation with
the limits at the points so far is a relaxation of the continuous-time
problem too, so its verdict holds for it.
"""

from __future__ import annotations

import itertools
import time
from typing import Callable, Mapping, Sequence

import numpy as np

from .checks import certify_limits, verify_minimax
from .evaluate import evaluate, Evaluation
from .force_profile import Profile
from .formulation import DesignLP, minimax_lp
from .grid import final_steps, Grid
from .lazy import MARGIN, PointSet, solve_lazy
from .lp import LPSolution, solve_lp
from .result import (DesignResult, finish_design, Progress, SearchPoint,
                     smoothing_mode, solve_totals, SolveLog)
from .session import LPSession
from .smoothing import smooth_minimax
from .spec import DesignSpec


# Objective and hard-limit rows at every STRIDE-th sample at first: F is in
# all of them, a dense column the solvers are slow with; the samples that
# need a row get one (lazy.solve_lazy).
STRIDE = 16
# Up to this many rows the dual simplex solves a minimax LP cold faster
# than the interior point with crossover (paper benchmark, five plants:
# 990 / 1620 rows 21 / 41 ms against 24 / 48 ms; 3170 rows 142 against
# 111 ms), and the re-solves that follow take no longer from its vertex.
SIMPLEX_ROWS = 2000


def parameter_samples(spec: DesignSpec) -> list[dict]:
    """Return the sampled parameter values: the grid of every uncertainty."""
    grids = [u.grid() for u in spec.uncertainty]
    names = [u.parameter for u in spec.uncertainty]
    return [dict(zip(names, map(float, combo)))
            for combo in itertools.product(*grids)]


def inside_samples(spec: DesignSpec,
                   samples: Sequence[Mapping[str, float]]) -> list[int]:
    """
    Return the indices of the grid's samples inside the uncertainty range.

    Those of :func:`parameter_samples` not at a corner of the range.  The
    worst case of a profile over a range is mostly at its ends (the
    paper's minimax designs: the output of k1 = 0.7 on its level, the
    other four samples 3-7 % under it); their output rows start at tf
    only, and the lazy loop adds those a profile needs.
    """
    grid = parameter_samples(spec)
    ends = {u.parameter: (u.low, u.high) for u in spec.uncertainty}
    inside = [v for v in grid
              if any(v[p] not in ends[p] for p in ends)]
    return [i for i, v in enumerate(samples) if v in inside]


def minimax_grid(spec: DesignSpec) -> Grid:
    """Return the minimax design's grid: N samples at tf / N (or at Ts)."""
    opts = spec.design
    N = opts.intervals
    ts = opts.sample_time or float(opts.final_time) / N
    return Grid(ts, final_steps(N, opts.limits == 'continuous'))


def first_algorithm(dlp: DesignLP) -> str:
    """Return the algorithm tried first on a minimax LP cold: by size."""
    return 'simplex' if dlp.lp.shape[0] <= SIMPLEX_ROWS else 'ipm'


def minimax_design(spec: DesignSpec, say: Progress,
                   samples: list[dict] | None = None) -> DesignResult:
    """
    Design the minimax profile: least worst-case output over the samples.

    Parameters
    ----------
    spec : DesignSpec
        A validated minimax spec whose limits at rest and reachability were
        checked.
    say : callable
        Progress lines.
    samples : list of dict, optional
        The sampled parameter values ({name: value}); default the grid of
        every uncertainty (:func:`parameter_samples`).

    Returns
    -------
    DesignResult
        ``optimal``, or ``infeasible`` with the smallest feasible eps, or
        the solver trouble.

    """
    opts = spec.design
    continuous = opts.limits == 'continuous'
    grid = minimax_grid(spec)
    tf = grid.final_time
    N = grid.intervals
    samples = parameter_samples(spec) if samples is None else samples
    t_start = time.perf_counter()
    say(f'building the minimax LP: {len(samples)} sampled plants, '
        f'N = {N}, tf = {tf:.6g} s')
    points = PointSet()
    margin = MARGIN if continuous else 0.0
    dlp = minimax_lp(spec, tf, N, samples, grid=grid, margin=margin,
                     stride=STRIDE, deferred=inside_samples(spec, samples))
    say(f'solving {dlp.lp.summary()}')
    session = LPSession(dlp.lp, opts.solver_options(
        crossover=True, prefer=first_algorithm(dlp)), confirm=False)
    log: SolveLog = []
    sol, note, trouble = solve_minimax_lp(spec, dlp, session, samples,
                                          points, log, say)
    if trouble:
        return _failure(spec, 'numerical_error', trouble, log, t_start, dlp)
    solve_seconds = time.perf_counter() - t_start
    if not sol.ok and sol.status != 'time_limit':
        return _settle(spec, sol, log, t_start, dlp, samples, grid, points,
                       margin, say)
    if not sol.ok:
        return _failure(spec, 'time_limit', f'minimax LP: {sol.message}',
                        log, t_start, dlp)
    F = float(sol.x[dlp.scalar])
    objective = [c for c in spec.constraints if c.objective]
    raw = Profile(grid.sample_time, dlp.profile_values(sol.x))
    levels = {c.name: (-F * c.bound, F * c.bound) for c in objective}
    smoothed = None
    if smoothing_mode(spec) == 'tv':
        say('least total variation at F')
        smoothed = smooth_minimax(spec, dlp, points, samples, F, raw,
                                  (sol.basis, sol.x, session.added))
    error = ''
    if smoothed is not None and smoothed.profile is not None:
        # verified (and certified) at its level by smooth_minimax; the
        # LP's profile is not delivered (nor checked)
        delivered = smoothed.profile
    else:
        delivered = raw
        errors = [verify_minimax(spec, raw, samples, F)]
        if continuous:
            errors.append(certify_limits(spec, raw, samples, levels))
        error = '; '.join(e for e in errors if e)
    evals = tuple(evaluate(spec, delivered, v) for v in samples)

    def worst(e: Evaluation) -> float:
        return max((e.peaks[c.name] / c.bound for c in objective),
                   default=0.0)

    i_worst = int(np.argmax([worst(e) for e in evals]))
    worst_values = samples[i_worst]
    # the peak (output units) of the output worst against its limit: the
    # outputs may be in different units
    worst_output = max(((evals[i_worst].peaks[c.name] / c.bound,
                         evals[i_worst].peaks[c.name]) for c in objective),
                       default=(0.0, float('nan')))[1]
    status = 'numerical_error' if error else 'optimal'
    if error:
        message = 'the LP answer failed verification: ' + error
    elif objective:
        message = (f'minimax F = {F:.6g} of the limit at tf = {tf:.6g} s, '
                   f'worst at {worst_values}{note}')
    else:
        # F is in no row: there is no worst case to report
        message = (f'minimax: no objective output (every limit hard); the '
                   f'limits held and the residual energy within eps on all '
                   f'{len(samples)} sampled plants at tf = {tf:.6g} s{note}')
    say('post-processing and evaluation')
    x0 = spec.move.state('start')
    models = [(*spec.plant.state_space(v), x0) for v in samples]
    return finish_design(spec, status, message, raw, tf, log, solve_seconds,
                         dlp, values=worst_values, levels=levels,
                         models=models, objective=F,
                         worst_case_output=worst_output,
                         worst_case_parameter=worst_values, samples=evals,
                         certify=(samples, levels),
                         extra={'limits': opts.limits,
                                'force_values': grid.count},
                         smoothed=smoothed, figures=(delivered, evals))


def solve_minimax_lp(spec: DesignSpec, dlp: DesignLP, session: LPSession,
                     samples: Sequence[Mapping[str, float]],
                     points: PointSet, log: SolveLog, say: Progress,
                     stop: Callable[[LPSolution], bool] = lambda s: False,
                     warm_basis=None) -> tuple[LPSolution, str, str]:
    """
    Solve a minimax LP with its limits at every sample or every time.

    The rows left out (every STRIDE-th sample only; between the samples)
    are added where the profile exceeds its level on a sampled plant, and
    the LP solved again warm (:func:`~shaper_ros.design.lazy.solve_lazy`).

    Parameters
    ----------
    spec : DesignSpec
        The minimax spec.
    dlp : DesignLP
        The LP ``session`` holds.
    session : LPSession
        Not solved yet.
    samples : sequence of mapping
        The sampled parameter values of ``dlp``'s blocks.
    points : PointSet
        Receives the points added.
    log : SolveLog
        Receives the solves.
    say : callable
        Progress lines.
    stop : callable
        ``stop(solution)`` True ends the loop early.
    warm_basis : optional
        HiGHS basis the first solve starts from.

    Returns
    -------
    solution : LPSolution
        The last solve.
    note : str
        The points added ('' or starting with ``; ``).
    trouble : str
        Why the limits could not be held ('' when they are).

    """
    t0 = time.perf_counter()
    N, tf = dlp.intervals, dlp.final_time
    continuous = spec.design.limits == 'continuous'
    sol = session.solve(warm_basis=warm_basis)
    log.append((SearchPoint(N, tf, float('nan'), time.perf_counter() - t0,
                            sol.algorithm), sol))
    if not sol.ok or stop(sol):
        return sol, '', ''
    x0 = spec.move.state('start')
    models = [(*spec.plant.state_space(v), x0) for v in samples]
    # the rows left out are added where the profile exceeds its level: at
    # the samples (the paper's convention) or between them
    phase = 'continuous' if continuous else 'samples'
    say(f'limits at every {"time" if continuous else "sample"} of every '
        'sampled plant')
    out = solve_lazy(spec, dlp, session, points, models, sol,
                     stop=stop, continuous=continuous)
    log.append((SearchPoint(N, tf, float('nan'), out.lp_seconds,
                            f'warm (+{out.added} {phase} points, '
                            f'{out.rounds} re-solves)'), out.solution))
    sol = out.solution
    if sol.ok and not out.converged and not stop(sol):
        what = 'continuous-time limits' if continuous \
            else 'limits at the samples'
        return sol, '', (f'the {what} still fail by {out.excess:.2e} of a '
                         f'bound after {out.rounds} rounds of added points')
    return sol, f'; {out.added} {phase} points in {out.rounds} re-solves', ''


def _settle(spec, sol, log, t_start, dlp, samples, grid, points, margin,
            say) -> DesignResult:
    """
    Settle a minimax LP reported infeasible with the relaxed LP.

    The smallest widening of eps and the hard limits that admits a
    profile; a positive optimum certifies infeasibility.
    """
    opts = spec.design
    tf, N = grid.final_time, grid.intervals
    say('checking feasibility with the relaxed minimax LP')
    rlp = minimax_lp(spec, tf, N, samples, relax=True, grid=grid,
                     points=points.for_lp(tf), margin=margin)
    rsol = solve_lp(rlp.lp, opts.solver_options())
    log.append((SearchPoint(N, tf, float('nan'), rsol.seconds,
                            rsol.algorithm), rsol))
    widen = float(rsol.x[rlp.scalar]) if rsol.ok else float('nan')
    hard = [c.name for c in spec.constraints if not c.objective]
    if rsol.ok and widen > 1e-6:
        return _failure(
            spec, 'infeasible',
            f'infeasible: no profile of N = {N} intervals over tf = '
            f'{tf:.6g} s keeps the residual energy of every mode within eps '
            f'= {opts.energy_tolerance:g} at all {len(samples)} sampled '
            'parameter values' + (f' while holding {hard}' if hard else '')
            + f'; the smallest feasible eps is about '
            f'{opts.energy_tolerance * (1 + widen):.3g}'
            + (' (with the hard limits widened alike)' if hard else ''),
            log, t_start, dlp)
    if rsol.status == 'infeasible' and opts.rigid_body == 'at_rest':
        # the relaxation widens every limit: only the rest rows are left
        return _failure(
            spec, 'infeasible',
            f'infeasible: no profile of N = {N} intervals over tf = '
            f'{tf:.6g} s ends the rigid body at the target at rest under '
            'the force limits (design.rigid_body: at_rest; a longer '
            'design.final_time, or pseudo_spring)', log, t_start, dlp)
    return _failure(spec, 'numerical_error',
                    f'minimax LP: {sol.message}; relaxed LP: {rsol.message}'
                    + (f' (widening {widen:.2g})' if rsol.ok else ''),
                    log, t_start, dlp)


def _failure(spec, status, message, log, t_start, dlp) -> DesignResult:
    return DesignResult(status=status, message=message, method='minimax',
                        spec=spec, final_time=float('nan'),
                        solve_seconds=time.perf_counter() - t_start,
                        lp_summary=dlp.lp.summary(), **solve_totals(log))


__all__ = ['STRIDE', 'SIMPLEX_ROWS', 'first_algorithm', 'parameter_samples',
           'inside_samples', 'minimax_grid', 'minimax_design',
           'solve_minimax_lp']
