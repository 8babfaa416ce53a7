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
import scipy.sparse as sp

from .checks import certify_limits, verify_minimax, verify_reach
from .force_profile import Profile
from .formulation import DesignLP, reach_lp
from .grid import final_steps, Grid
from .lazy import PointSet, solve_lazy
from .lp import INF, LinearProgram
from .session import LPSession
from .spec import DesignSpec

# Minimax: F is held at F (1 + F_TOL) (or the slack): the LP's F is a
# vertex the solver reaches to its tolerance.
F_TOL = 1e-6
# Point rows the design's basis does not know start in the smoothing LP
# if its answer is this close to their bounds (units of the bound).
KEEP_TOL = 1e-9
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

    """

    profile: Profile | None
    final_time: float
    message: str
    seconds: float
    lp_solves: int = 0
    level: float | None = None


def _tv_lp(dlp: DesignLP, bounds: Mapping[int, tuple[float, float]]
           ) -> DesignLP:
    """
    Return the design LP with the total-variation objective.

    Columns ``p, q >= 0`` (K - 1 each) and rows ``w_(j+1) - w_j - p_j + q_j
    = 0`` are appended (every earlier column and row keeps its index);
    the columns in ``bounds`` get those bounds, every other cost is zero.
    """
    lp = dlp.lp
    nr, nv = lp.shape
    w0 = dlp.inputs.start
    m = dlp.grid.count - 1
    j = np.arange(m)
    rows = sp.csr_matrix(
        (np.r_[np.ones(m), -np.ones(m), -np.ones(m), np.ones(m)],
         (np.r_[j, j, j, j],
          np.r_[w0 + j + 1, w0 + j, nv + j, nv + m + j])),
        shape=(m, nv + 2 * m))
    matrix = sp.vstack([sp.hstack([lp.matrix, sp.csc_matrix((nr, 2 * m))]),
                        rows]).tocsc()
    col_lower = np.r_[lp.col_lower, np.zeros(2 * m)]
    col_upper = np.r_[lp.col_upper, np.full(2 * m, INF)]
    for col, (lo, up) in bounds.items():
        col_lower[col], col_upper[col] = lo, up
    scale = 1.0 / max(m, 1)     # objective of order one
    new = LinearProgram(
        cost=np.r_[np.zeros(nv), np.full(2 * m, scale)], matrix=matrix,
        row_lower=np.r_[lp.row_lower, np.zeros(m)],
        row_upper=np.r_[lp.row_upper, np.zeros(m)],
        col_lower=col_lower, col_upper=col_upper,
        columns={**lp.columns, 'tv_up': slice(nv, nv + m),
                 'tv_down': slice(nv + m, nv + 2 * m)},
        rows={**lp.rows, 'tv': slice(nr, nr + m)})
    return replace(dlp, lp=new)


def _points_in(dlp: DesignLP) -> int:
    """Return how many point groups the LP was built with."""
    return sum(1 for name in dlp.lp.rows if name.startswith('points['))


def _held(status: list, act: np.ndarray, lo: np.ndarray, up: np.ndarray
          ) -> np.ndarray:
    """
    Rows to keep: nonbasic in the design's basis (active), or with no
    status there (added after its last solve) and within KEEP_TOL of a
    bound at its answer.
    """
    import highspy
    basic = highspy.HighsBasisStatus.kBasic
    known = np.array([t is not None for t in status], bool)
    held = np.array([t is not None and t != basic for t in status], bool)
    near = (act > up - KEEP_TOL) | (act < lo + KEEP_TOL)
    return held | (~known & near)


def _per_point(keep: np.ndarray, count: int) -> np.ndarray:
    """A point is kept if any of its rows (one or two per point) is."""
    return keep.reshape(-1, count).any(axis=0) if count else keep


@dataclass
class _Start:
    """The smoothing LP's rows and start, from the design's answer."""

    tv: DesignLP                # the TV LP, its slack limit rows left out
    rows: list                  # point rows to add: (count, i, j, v, lo, up)
    points: PointSet            # the points of the LP's rows
    basis: object               # HiGHS basis or None


def _start(spec: DesignSpec, tv: DesignLP, points: PointSet, built: int,
           phase: str | None, design) -> _Start:
    """
    Choose the limit rows the smoothing LP starts with, and its basis.

    Where limits are imposed lazily (``phase``), the rows of limits whose
    slacks are basic in the design's final basis are left out (see
    :func:`_held`): in the continuous convention every output and point
    row (the lazy loop checks every time), at samples only the point rows
    (the loop checks the samples without rows).  A smaller basis takes the simplex to the
    least variation in fewer and cheaper iterations; the lazy loop adds
    back any row the smoothed profile needs.  Without a design to start
    from every row stays.
    """
    tf = tv.final_time
    groups = points.groups
    nr_tv, nv_tv = tv.lp.shape
    m = tv.grid.count - 1
    nr, nv = nr_tv - m, nv_tv - 2 * m
    ok = design is not None and design[0] is not None and \
        len(design[0].col_status) == nv
    if not ok or phase is None:
        rows = [tv.point_rows(spec, tv.limits[n], f * tf)
                for n, f in groups[built:]]
        return _Start(tv, rows, PointSet(list(groups)), _warm_basis(
            design, tv, np.ones(nr, bool), sum(r[0] for r in rows)))
    z = np.r_[design[1], np.zeros(2 * m)]
    lp = tv.lp
    act = lp.matrix @ z
    status = list(design[0].row_status)
    keep = np.ones(nr, bool)
    kept = []
    prefixes = ('points[',) if phase == 'samples' else \
        ('points[', 'output[', 'objective[')
    for name, sl in lp.rows.items():
        if sl.stop > nr or not name.startswith(prefixes):
            continue
        held = _held(status[sl], act[sl], lp.row_lower[sl],
                     lp.row_upper[sl])
        if name.startswith('points['):
            n, f = groups[int(name[7:-1])]
            one = _per_point(held, f.size)
            kept.append((n, f[one]))
            held = np.tile(one, held.size // f.size)
        keep[sl] = held
    rows, added = [], []
    offset = nr
    for n, f in groups[built:]:
        count, i, j, v, lo, up = tv.point_rows(spec, tv.limits[n], f * tf)
        mine = status[offset:offset + count]
        mine += [None] * (count - len(mine))
        offset += count
        act = sp.csr_matrix((v, (i, j)), shape=(count, nv_tv)) @ z
        one = _per_point(_held(mine, act, lo, up), f.size)
        held = np.tile(one, count // f.size)
        added += [t for t, k in zip(mine, held) if k]
        sel = held[i]
        index = np.cumsum(held) - 1
        rows.append((int(held.sum()), index[i[sel]], j[sel], v[sel],
                     lo[held], up[held]))
        kept.append((n, f[one]))
    if not keep.all():
        mask = np.r_[keep, np.ones(m, bool)]
        nk = int(keep.sum())
        tv = replace(tv, lp=LinearProgram(
            cost=lp.cost, matrix=lp.matrix.tocsr()[mask].tocsc(),
            row_lower=lp.row_lower[mask], row_upper=lp.row_upper[mask],
            col_lower=lp.col_lower, col_upper=lp.col_upper,
            columns=lp.columns,
            rows={'design': slice(0, nk), 'tv': slice(nk, nk + m)}))
    return _Start(tv, rows, PointSet([g for g in kept if g[1].size]),
                  _warm_basis(design, tv, keep, added))


def _warm_basis(design, dlp: DesignLP, keep: np.ndarray, added):
    """
    Extend the design's final basis to the smoothing LP, or None.

    The design's vertex stays a vertex: of each pair ``p_j, q_j`` the one
    that carries ``w_(j+1) - w_j`` is basic, the new equality rows are
    nonbasic, the rows left out were basic (slack), and the rows of points
    the design's LP did not have are basic (their slacks).  The basis is
    primal feasible (gamma >= 1 and F below its level are allowed), so the
    simplex starts from the LP's answer.

    Parameters
    ----------
    design : (basis, x) or None
        The design's last basis and solution.
    dlp : DesignLP
        The smoothing LP (before the point rows).
    keep : ndarray of bool
        Which of the design LP's rows the smoothing LP holds.
    added : int or list
        The point rows appended after it: their count (all basic), or the
        design's status of each (None: basic).

    """
    if design is None or design[0] is None:
        return None
    import highspy
    basis, x = design
    S = highspy.HighsBasisStatus
    nr_tv, nv_tv = dlp.lp.shape
    m = dlp.grid.count - 1
    nr, nv = keep.size, nv_tv - 2 * m
    cols, rows = list(basis.col_status), list(basis.row_status)
    if isinstance(added, int):
        if len(rows) > nr + added:
            return None
        added = rows[nr:] + [None] * (added - len(rows) + nr)
    if len(cols) != nv or len(rows) < nr:
        return None
    w = x[dlp.inputs]
    up = np.diff(w) >= 0
    new = highspy.HighsBasis()
    new.col_status = cols + [S.kBasic if u else S.kLower for u in up] \
        + [S.kLower if u else S.kBasic for u in up]
    new.row_status = [s for s, k in zip(rows[:nr], keep) if k] \
        + [S.kLower] * m + [S.kBasic if s is None else s for s in added]
    new.valid = True
    return new


def _warm_options(dlp: DesignLP) -> tuple:
    """
    Return the HiGHS options of the first solve, from the design's vertex.

    The primal simplex (the basis is primal feasible, the objective new).
    Measured on the paper's designs at N = 500 and 2000 (shaper-bench):
    Dantzig pricing and no scaling (the LP is scaled already: modal
    coordinates) take the minimax LP in half the time; devex, and no
    scaling with sensitivity states, are the faster on the reach LP.
    """
    if dlp.kind == 'minimax':
        return (('simplex_strategy', 4),
                ('simplex_primal_edge_weight_strategy', 0),
                ('simplex_scale_strategy', 0))
    sensitivities = dlp.blocks[0].model.n_sens > 0
    return (('simplex_strategy', 4),
            ('simplex_primal_edge_weight_strategy', 1)) + (
        (('simplex_scale_strategy', 0),) if sensitivities else ())


def _solve(spec: DesignSpec, dlp: DesignLP, points: PointSet, built: int,
           models: Sequence, phase: str | None, design=None):
    """
    Solve the smoothing LP; impose the limits lazily in ``phase``.

    The point groups from ``built`` on (found after the LP ``dlp`` was
    built) are added first (those near their limits, see :func:`_start`);
    ``design`` is the design's (basis, x) to start from.  Returns
    (solution x or None, why not, solves).
    """
    start = _start(spec, dlp, points, built, phase, design)
    dlp = start.tv
    session = LPSession(dlp.lp, replace(spec.design.solver_options(
        crossover=True, prefer='simplex'), warm_options=_warm_options(dlp)))
    for count, i, j, v, lo, up in start.rows:
        if count:
            session.add_rows(lo, up, i, j, v)
    sol = session.solve(warm_basis=start.basis)
    solves = 1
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


def _outcome(spec: DesignSpec, raw: Profile, values, ts: float, why: str,
             errors: Sequence[str], t0: float, solves: int,
             level: float | None = None, note: str = '') -> Smoothed:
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
                            time.perf_counter() - t0, solves, level)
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
    design : (basis, x), optional
        The last basis and solution of that LP: the smoothing starts there.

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
    built = _points_in(dlp)
    # gamma >= 1: the least variation has gamma = 1 (w / gamma varies
    # less), and the design's answer is a feasible start
    tv = _tv_lp(dlp, {dlp.scalar: (1.0, INF)})
    models = [(*spec.plant.state_space(), spec.move.state('start'))]
    x, why, solves = _solve(spec, tv, points, built, models,
                            'continuous' if continuous else None, design)
    values = None if x is None else tv.profile_values(x, 1.0 / x[tv.scalar])
    errors = []
    if values is not None and not why:
        prof = Profile(tv.sample_time, values)
        errors = [verify_reach(spec, prof, sens)['error']]
        if continuous:
            errors.append(certify_limits(spec, prof))
    return _outcome(spec, raw, values, tv.sample_time, why, errors, t0,
                    solves, note=note)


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
    design : (basis, x), optional
        The design's last basis and solution: the smoothing starts there.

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
    tv = _tv_lp(dlp, {dlp.scalar: (0.0, level)})
    x0 = spec.move.state('start')
    models = [(*spec.plant.state_space(v), x0) for v in samples]
    x, why, solves = _solve(spec, tv, points, _points_in(dlp), models,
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
