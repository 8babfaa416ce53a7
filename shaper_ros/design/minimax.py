"""
The minimax design: the least worst-case output over sampled parameters.

The minimax LP (:func:`~shaper_ros.design.formulation.minimax_lp`) keeps
the residual energy of every mode within eps at every sampled parameter
value and minimizes the worst objective output over the samples, at the
spec's fixed final time.  A reported infeasibility is settled by a relaxed
LP that is always feasible and says the smallest eps that would work.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from .checks import verify_minimax
from .evaluate import evaluate, Evaluation
from .force_profile import Profile
from .formulation import minimax_lp
from .lp import solve_lp
from .result import (DesignResult, finish_design, Progress, SearchPoint,
                     solve_totals)
from .spec import DesignSpec


def parameter_samples(spec: DesignSpec) -> list[dict]:
    """Return the sampled parameter values: the grid of every uncertainty."""
    grids = [u.grid() for u in spec.uncertainty]
    names = [u.parameter for u in spec.uncertainty]
    return [dict(zip(names, map(float, combo)))
            for combo in itertools.product(*grids)]


def minimax_design(spec: DesignSpec, say: Progress) -> DesignResult:
    """
    Design the minimax profile: least worst-case output over the samples.

    Parameters
    ----------
    spec : DesignSpec
        A validated minimax spec whose limits at rest and reachability were
        checked.
    say : callable
        Progress lines.

    Returns
    -------
    DesignResult
        ``optimal``, or ``infeasible`` with the smallest feasible eps, or
        the solver trouble.

    """
    opts = spec.design
    tf = float(opts.final_time)
    samples = parameter_samples(spec)
    t_start = time.perf_counter()
    say(f'building the minimax LP: {len(samples)} sampled plants, '
        f'N = {opts.intervals}, tf = {tf:.6g} s')
    dlp = minimax_lp(spec, tf, opts.intervals, samples)
    say(f'solving {dlp.lp.summary()}')
    sol = solve_lp(dlp.lp, opts.solver_options(), confirm=False)
    log = [(SearchPoint(opts.intervals, tf, float('nan'),
                        time.perf_counter() - t_start, sol.algorithm), sol)]
    solve_seconds = time.perf_counter() - t_start
    if not sol.ok and sol.status != 'time_limit':
        # Settle infeasibility with an LP that is always feasible: the
        # smallest widening of eps and the hard limits that admits a
        # profile.  A positive optimum certifies infeasibility.
        say('checking feasibility with the relaxed minimax LP')
        rlp = minimax_lp(spec, tf, opts.intervals, samples, relax=True)
        rsol = solve_lp(rlp.lp, opts.solver_options())
        log.append((SearchPoint(opts.intervals, tf, float('nan'),
                                rsol.seconds, rsol.algorithm), rsol))
        solve_seconds = time.perf_counter() - t_start
        widen = float(rsol.x[rlp.scalar]) if rsol.ok else float('nan')
        hard = [c.name for c in spec.constraints if not c.objective]
        if rsol.ok and widen > 1e-6:
            status = 'infeasible'
            message = (f'infeasible: no profile of N = {opts.intervals} '
                       f'intervals over tf = {tf:.6g} s keeps the residual '
                       f'energy of every mode within eps = '
                       f'{opts.energy_tolerance:g} at all {len(samples)} '
                       'sampled parameter values'
                       + (f' while holding {hard}' if hard else '')
                       + f'; the smallest feasible eps is about '
                       f'{opts.energy_tolerance * (1 + widen):.3g}'
                       + (' (with the hard limits widened alike)'
                          if hard else ''))
        else:
            status = 'numerical_error'
            message = (f'minimax LP: {sol.message}; relaxed LP: '
                       f'{rsol.message}' + (f' (widening {widen:.2g})'
                                            if rsol.ok else ''))
        return DesignResult(status=status, message=message, method='minimax',
                            spec=spec, final_time=float('nan'),
                            solve_seconds=solve_seconds,
                            lp_summary=dlp.lp.summary(), **solve_totals(log))
    if not sol.ok:
        return DesignResult(status='time_limit',
                            message=f'minimax LP: {sol.message}',
                            method='minimax', spec=spec,
                            final_time=float('nan'),
                            solve_seconds=solve_seconds,
                            lp_summary=dlp.lp.summary(), **solve_totals(log))
    F = float(sol.x[dlp.scalar])
    raw = Profile(tf / opts.intervals, sol.x[dlp.inputs] * spec.input_limit)
    evals = tuple(evaluate(spec, raw, v) for v in samples)
    objective = [c for c in spec.constraints if c.objective]

    def worst(e: Evaluation) -> float:
        return max((e.peaks[c.name] / c.bound for c in objective),
                   default=0.0)

    i_worst = int(np.argmax([worst(e) for e in evals]))
    worst_values = samples[i_worst]
    worst_output = max((evals[i_worst].peaks[c.name] for c in objective),
                       default=float('nan'))
    error = verify_minimax(spec, raw, samples, F)
    status = 'numerical_error' if error else 'optimal'
    message = (f'minimax F = {F:.6g} of the limit at tf = {tf:.6g} s, worst '
               f'at {worst_values}' if not error else
               'the LP answer failed verification: ' + error)
    levels = {c.name: (-F * c.bound, F * c.bound) for c in objective}
    say('post-processing and evaluation')
    x0 = spec.move.state('start')
    models = [(*spec.plant.state_space(v), x0) for v in samples]
    return finish_design(spec, status, message, raw, tf, log, solve_seconds,
                         dlp, values=worst_values, levels=levels,
                         models=models, objective=F,
                         worst_case_output=worst_output,
                         worst_case_parameter=worst_values, samples=evals)


__all__ = ['parameter_samples', 'minimax_design']
