"""
Smoothing: the least total variation of the force at the final time found.

Where a limit is active the LP's answer chatters between samples: the
optimum is degenerate, and a simplex vertex picks one of many profiles.
At the final time the search found, this stage solves one more LP over
the same constraints, the design's rows as designed:

- the force limit (and ``input_rate_limit``), the dynamics, the terminal
  state, for ``robust`` the zero terminal sensitivities (the reach LP with
  gamma fixed at 1);
- for ``minimax`` the worst-case bound F found (held within
  ``F_TOL``, relative) and every sampled plant's residual-energy polygons
  and hard limits;
- the output limits at every point the design imposed them, and, with
  ``design.limits: continuous``, at every time: the same lazy
  continuous-time loop as the design (:mod:`~shaper_ros.design.lazy`).

and minimizes the total variation ``sum |w_(j+1) - w_j|`` of the force
values (split ``w_(j+1) - w_j = p_j - q_j`` with ``p, q >= 0``, cost ``p +
q``).  Above N = 1000 the force is held over groups of samples
(:mod:`~shaper_ros.design.grid`): the variation is then over the group
values, which is the profile's own (it changes only between groups), and
the least among profiles held on those groups.

The LP (:mod:`~shaper_ros.design.tv_lp`) is solved by the primal simplex,
without the bound perturbation, and for the reach LPs without the limit
rows whose slacks are basic in the design's final basis (the lazy loop
adds back those the smoothed profile needs).  It starts from the design's
final vertex, or, for the reach LPs of FIRST_PASS_VALUES force values or
more, from the vertex of a first pass with the force held in levels
(:mod:`~shaper_ros.design.tv_levels`), a few pivots from the least
variation.  On the paper's designs at N = 500 to 20 000 the stage adds 19
to 27 % to the time of the time-optimal and robust designs and 26 to 43 %
to the minimax's (shaper-bench, ``+smooth``, idle); from the design's
vertex it added 34 to 51 % to the former.

The smoothed profile is verified and certified like the LP's
(:func:`~shaper_ros.design.checks.verify_reach`,
:func:`~shaper_ros.design.checks.verify_minimax`,
:func:`~shaper_ros.design.checks.certify_limits`); one that fails, or an
LP that does not solve, leaves the LP's (certified) profile in service
with the reason in the report.  ``design.smoothing_slack`` lets the stage
take tf (1 + slack) (time-optimal, robust) or F (1 + slack) (minimax).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import time
from typing import Mapping, Sequence

import numpy as np

from .checks import certify_limits, verify_minimax, verify_reach
from .force_profile import Profile
from .formulation import DesignLP, reach_lp
from .grid import final_steps, Grid
from .lazy import PointSet, solve_lazy
from .lp import INF, solve_lp
from .session import LPSession
from .spec import DesignSpec
from .tv_levels import levels_lp
from .tv_lp import points_in, smoothing_start, tv_lp, warm_options

# Minimax: F is held at F (1 + F_TOL) (or the slack): the LP's F is a
# vertex the solver reaches to its tolerance.
F_TOL = 1e-6
# The first pass (:func:`_first_pass`) gives up after this many pivots per
# row of the LP: on the paper's reach designs it takes 0.07-0.14 (N = 500
# to 6000); where levels cannot meet the limits it failed after 0.4-1 per
# row, all of it time lost (most such designs chatter about a moving mean
# and are not tried: tv_levels.level_drift).  It is tried from this many
# force values: below, the levels
# of the paper's designs do not meet the limits (N = 100 to 300, the
# transient of the arcs' entries spans several samples), and the pass
# cost 3-5 ms of designs of 70-95 ms; above, it saved 11-14 ms at N = 500
# and 33-59 ms at N = 1000 to 6000 (nonrobust and robust).
FIRST_PASS_PIVOTS = 0.25
FIRST_PASS_VALUES = 400
# A change of the force larger than this fraction of input_limit is a
# switch.
SWITCH_TOL = 1e-6


def total_variation(values: np.ndarray) -> float:
    """Return ``sum |u(k+1) - u(k)|`` over the profile's samples (N)."""
    return float(np.abs(np.diff(np.asarray(values, float))).sum())


def switches(values: np.ndarray, input_limit: float) -> int:
    """Return how many ``|u(k+1) - u(k)|`` exceed SWITCH_TOL input_limit."""
    du = np.abs(np.diff(np.asarray(values, float)))
    return int(np.count_nonzero(du > SWITCH_TOL * input_limit))


@dataclass(frozen=True, eq=False)
class Smoothed:
    """
    The outcome of the smoothing stage.

    Attributes
    ----------
    profile : Profile or None
        The smoothed profile, verified (and certified with continuous
        limits); None when the LP's profile stays in service.
    final_time : float
        Its final time N Ts (s).
    message : str
        What was done, or why the LP's profile stays.
    seconds : float
        Wall time of the stage.
    lp_solves : int
        Solves and warm re-solves.
    level : float or None
        Minimax: the F the smoothed profile holds.
    sensitivity : float or None
        Robust: the smoothed profile's terminal sensitivity, ``max |p
        dx/dp (tf)|`` relative to the move length.

    """

    profile: Profile | None
    final_time: float
    message: str
    seconds: float
    lp_solves: int = 0
    level: float | None = None
    sensitivity: float | None = None


def _solve(spec: DesignSpec, dlp: DesignLP, points: PointSet, built: int,
           models: Sequence, phase: str | None, design=None):
    """
    Solve the smoothing LP; impose the limits lazily in ``phase``.

    The LP starts with the rows :func:`~shaper_ros.design.tv_lp.\
smoothing_start` chooses (of the point groups from ``built`` on, found
    after the LP ``dlp`` was built, those the design's answer holds) from
    ``design``, the design's (basis, x).  Returns (solution x or None, why
    not, solves).
    """
    start = smoothing_start(spec, dlp, points, built, phase, design)
    dlp = start.tv
    session = LPSession(dlp.lp, replace(spec.design.solver_options(
        crossover=True, prefer='simplex'), warm_options=warm_options(dlp)))
    for count, i, j, v, lo, up in start.rows:
        if count:
            session.add_rows(lo, up, i, j, v)
    basis, solves = start.basis, 1
    if dlp.kind == 'reach' and design is not None and basis is not None \
            and dlp.grid.count >= FIRST_PASS_VALUES:
        first, sol = _first_pass(session, dlp, design[1])
        if sol is not None:
            solves += 1
        basis = first or basis
    sol = session.solve(warm_basis=basis)
    if sol.ok and phase is not None:
        out = solve_lazy(spec, dlp, session, start.points, models, sol,
                         continuous=phase == 'continuous')
        solves += out.rounds
        if out.solution.ok and not out.converged:
            return None, (f'the {phase} limits still fail by '
                          f'{out.excess:.2e} of a bound after {out.rounds} '
                          'rounds of added points'), solves
        sol = out.solution
    if not sol.ok:
        return None, f'smoothing LP: {sol.status}: {sol.message}', solves
    return sol.x, '', solves


def _first_pass(session: LPSession, tv: DesignLP, x: np.ndarray):
    """
    Solve the smoothing LP with the force held in levels, cold.

    The levels (:mod:`~shaper_ros.design.tv_levels`) are read off the
    design's answer ``x``; the LP they leave (nonrobust N = 2000: 1126
    rows and 616 columns of 2087 and 3499) is solved by the dual simplex
    after presolve, and its vertex extended to a vertex of the smoothing
    LP, from which the primal simplex proves (or goes on to) the least
    variation.  On the paper's reach designs at N = 500 to 6000 the
    levels' variation is already the least.  Returns (the smoothing LP's
    basis or None, the pass's LPSolution or None: no level to hold).
    """
    lp = session.lp
    levels = levels_lp(lp, tv.inputs, x[tv.inputs])
    if levels is None:
        return None, None
    sol = solve_lp(levels.lp, replace(
        session.options, warm_options=(),
        iteration_limit=int(FIRST_PASS_PIVOTS * lp.shape[0])),
        only='simplex')
    if not sol.ok or sol.basis is None:
        return None, sol
    return levels.basis(sol.basis), sol


def _outcome(spec: DesignSpec, raw: Profile, values, ts: float, why: str,
             errors: Sequence[str], t0: float, solves: int,
             level: float | None = None, note: str = '',
             sensitivity: float | None = None) -> Smoothed:
    """Wrap a smoothing run: delivered if it solved, verified and helps."""
    errors = [e for e in errors if e]
    tv_raw = total_variation(raw.values)
    if values is not None and not why and not errors:
        tv = total_variation(values)
        if tv <= tv_raw * (1 + 1e-9) + 1e-12 * spec.input_limit:
            profile = Profile(ts, values)
            return Smoothed(profile, profile.final_time,
                            f'least total variation {tv:.6g} N (LP '
                            f'{tv_raw:.6g} N){note}',
                            time.perf_counter() - t0, solves, level,
                            sensitivity)
        why = f"the smoothed profile varies more ({tv:.6g} N) than the LP's"
    if errors:
        why = 'the smoothed profile failed verification: ' + '; '.join(
            errors)
    return Smoothed(None, raw.final_time, f'not delivered: {why}; the LP '
                    'profile stays', time.perf_counter() - t0, solves, level)


def smooth_reach(spec: DesignSpec, sens: Sequence[str], dlp: DesignLP,
                 points: PointSet | None, raw: Profile,
                 design=None) -> Smoothed:
    """
    Smooth a time-optimal or robust design at its final time.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    sens : sequence of str
        The robust design's parameters (their terminal sensitivities stay
        zero).
    dlp : DesignLP
        The reach LP of the final time found (feasible with gamma >= 1).
    points : PointSet or None
        The continuous-time points of the search at its last grid (None:
        samples convention).
    raw : Profile
        The LP's profile at that final time.
    design : (basis, x) or (basis, x, rows), optional
        The last basis and solution of that LP (and the rows its session
        added): the smoothing starts there.

    Returns
    -------
    Smoothed

    """
    t0 = time.perf_counter()
    opts = spec.design
    continuous = opts.limits == 'continuous'
    points = PointSet(list(points.groups)) if points is not None \
        else PointSet()
    slack = opts.smoothing_slack
    note = ''
    if slack > 0:
        grouped = dlp.grid.count < dlp.intervals
        if opts.sample_time:
            n = int(math.floor(dlp.intervals * (1 + slack) + 1e-9))
            grid = Grid(dlp.sample_time, final_steps(
                n, continuous, dlp.grid.count if grouped else None))
        else:
            grid = Grid(dlp.final_time * (1 + slack) / dlp.intervals,
                        dlp.grid.steps)
        dlp = reach_lp(spec, grid.final_time, grid.intervals, sens,
                       grid=grid, points=points.for_lp(grid.final_time),
                       margin=dlp.margin)
        note = f' at tf = {grid.final_time:.6g} s (slack {slack:g})'
        design = None
    built = points_in(dlp)
    # gamma >= 1: the least variation has gamma = 1 (w / gamma varies
    # less), and the design's answer is a feasible start
    tv = tv_lp(dlp, {dlp.scalar: (1.0, INF)})
    models = [(*spec.plant.state_space(), spec.move.state('start'))]
    x, why, solves = _solve(spec, tv, points, built, models,
                            'continuous' if continuous else None, design)
    values = None if x is None else tv.profile_values(x, 1.0 / x[tv.scalar])
    errors, check = [], {}
    if values is not None and not why:
        prof = Profile(tv.sample_time, values)
        check = verify_reach(spec, prof, sens)
        errors = [check['error']]
        if continuous:
            errors.append(certify_limits(spec, prof))
    return _outcome(spec, raw, values, tv.sample_time, why, errors, t0,
                    solves, note=note, sensitivity=check.get('sensitivity'))


def smooth_minimax(spec: DesignSpec, dlp: DesignLP, points: PointSet,
                   samples: Sequence[Mapping[str, float]], F: float,
                   raw: Profile, design=None) -> Smoothed:
    """
    Smooth a minimax design: least variation with the worst case held at F.

    Parameters
    ----------
    spec : DesignSpec
        The minimax spec.
    dlp : DesignLP
        The minimax LP as built (its rows at every STRIDE-th sample).
    points : PointSet
        The points the design added (samples or continuous-time).
    samples : sequence of mapping
        The sampled parameter values.
    F : float
        The worst objective output the design found (fraction of its
        limit).
    raw : Profile
        The LP's profile.
    design : (basis, x) or (basis, x, rows), optional
        The design's last basis and solution (and the rows its session
        added): the smoothing starts there.

    Returns
    -------
    Smoothed
        ``level`` is the F held: F (1 + max(F_TOL, smoothing_slack)).

    """
    t0 = time.perf_counter()
    opts = spec.design
    continuous = opts.limits == 'continuous'
    level = F * (1 + max(F_TOL, opts.smoothing_slack))
    points = PointSet(list(points.groups))
    tv = tv_lp(dlp, {dlp.scalar: (0.0, level)})
    x0 = spec.move.state('start')
    models = [(*spec.plant.state_space(v), x0) for v in samples]
    x, why, solves = _solve(spec, tv, points, points_in(dlp), models,
                            'continuous' if continuous else 'samples',
                            design)
    values = None if x is None else tv.profile_values(x)
    errors = []
    if values is not None and not why:
        prof = Profile(tv.sample_time, values)
        levels = {c.name: (-level * c.bound, level * c.bound)
                  for c in spec.constraints if c.objective}
        errors = [verify_minimax(spec, prof, samples, level)]
        if continuous:
            errors.append(certify_limits(spec, prof, samples, levels))
    return _outcome(spec, raw, values, tv.sample_time, why, errors, t0,
                    solves, level, note=f' with F held at {level:.6g}')


__all__ = ['F_TOL', 'SWITCH_TOL', 'Smoothed', 'total_variation', 'switches',
           'smooth_reach', 'smooth_minimax']
