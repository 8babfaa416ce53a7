"""
The smoothing LP: the design's LP with the total variation as objective.

:func:`tv_lp` appends the columns ``p, q >= 0`` and rows ``w_(j+1) - w_j
- p_j + q_j = 0`` to a design LP (cost ``sum p + q``);
:func:`smoothing_start` chooses the limit rows it starts with and extends
the design's final basis to it; :func:`warm_options` are the HiGHS
options of its first solve.  :mod:`~shaper_ros.design.smoothing` solves
it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np
import scipy.sparse as sp

from .formulation import DesignLP
from .lazy import PointSet
from .lp import INF, LinearProgram
from .session import highs_basis
from .spec import DesignSpec

# Point rows the design's basis does not know start in the smoothing LP
# if its answer is this close to their bounds (units of the bound).
KEEP_TOL = 1e-9


def tv_lp(dlp: DesignLP,
          bounds: Mapping[int, tuple[float, float]]) -> DesignLP:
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


def points_in(dlp: DesignLP) -> int:
    """Return how many point groups the LP was built with."""
    return sum(1 for name in dlp.lp.rows if name.startswith('points['))


def held_rows(status: list, act: np.ndarray, lo: np.ndarray,
              up: np.ndarray) -> np.ndarray:
    """
    Return which rows the smoothing LP starts with.

    A row is held if it is nonbasic in the design's basis (active there),
    or if it has no status there (``None``: added after its last solve)
    and its activity ``act`` at the design's answer is within KEEP_TOL of
    a bound (or beyond it).
    """
    import highspy
    basic = highspy.HighsBasisStatus.kBasic
    known = np.array([t is not None for t in status], bool)
    held = np.array([t is not None and t != basic for t in status], bool)
    near = (act > up - KEEP_TOL) | (act < lo + KEEP_TOL)
    return held | (~known & near)


def _per_point(keep: np.ndarray, count: int) -> np.ndarray:
    """Return the points kept: those with any row (one or two) kept."""
    return keep.reshape(-1, count).any(axis=0) if count else keep


@dataclass(frozen=True, eq=False)
class Start:
    """
    The smoothing LP's rows and start, from the design's answer.

    Attributes
    ----------
    tv : DesignLP
        The total-variation LP, the limit rows left out removed.
    rows : list of tuple
        Point rows to add to it, ``(count, i, j, v, lower, upper)``.
    points : PointSet
        The points whose rows the LP holds (for the lazy loop).
    basis : HighsBasis or None
        The design's basis extended to the LP with those rows.

    """

    tv: DesignLP
    rows: list
    points: PointSet
    basis: object


def smoothing_start(spec: DesignSpec, tv: DesignLP, points: PointSet,
                    built: int, phase: str | None, design) -> Start:
    """
    Choose the limit rows the smoothing LP starts with, and its basis.

    With continuous-time limits (imposed lazily, ``phase`` continuous) the
    reach LP's output and point rows whose slacks are basic in the
    design's final basis are left out (see :func:`held_rows`): the lazy
    loop checks every time and adds back any the smoothed profile needs.
    The smaller basis takes the simplex to the least variation in fewer
    and cheaper iterations (the paper's time-optimal design at N = 6000:
    2085 rows instead of 4063, the solve 0.064 s instead of 0.075 s; at
    N = 20 000 the stage 0.09 s instead of 0.20 s).  Without a design to
    start from, with limits at the samples, and in the minimax LP (whose
    rows left out cost more iterations than they save on the paper's
    minimax design) every row stays.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    tv : DesignLP
        The total-variation LP (:func:`tv_lp`), built with the first
        ``built`` point groups of ``points``.
    points : PointSet
        The design's points.
    built : int
        Point groups in ``tv`` as built.
    phase : str or None
        How the limits are imposed lazily: ``continuous``, ``samples`` or
        None (not at all).
    design : (basis, x) or (basis, x, rows) or None
        The design's final basis and solution, and the rows its session
        added (:attr:`~shaper_ros.design.session.LPSession.added`).

    Returns
    -------
    Start

    """
    groups = points.groups
    nr_tv, nv_tv = tv.lp.shape
    m = tv.grid.count - 1
    nr, nv = nr_tv - m, nv_tv - 2 * m
    # the statuses as lists once (each read of a HighsBasis field converts
    # the whole vector)
    statuses = None if design is None or design[0] is None else \
        (list(design[0].col_status), list(design[0].row_status))
    ok = statuses is not None and len(statuses[0]) == nv and \
        len(statuses[1]) >= nr
    later = _later_rows(spec, tv, groups[built:], design)
    if not ok or phase != 'continuous' or tv.kind != 'reach':
        rows = later
        return Start(tv, rows, PointSet(list(groups)), _warm_basis(
            design, tv, np.ones(nr, bool), sum(r[0] for r in rows),
            statuses))
    z = np.r_[design[1], np.zeros(2 * m)]
    lp = tv.lp
    act = lp.matrix @ z
    status = statuses[1]
    keep = np.ones(nr, bool)
    kept = []
    for name, sl in lp.rows.items():
        if sl.stop > nr or not name.startswith(('points[', 'output[')):
            continue
        held = held_rows(status[sl], act[sl], lp.row_lower[sl],
                         lp.row_upper[sl])
        if name.startswith('points['):
            n, f = groups[int(name[7:-1])]
            one = _per_point(held, f.size)
            kept.append((n, f[one]))
            held = np.tile(one, held.size // f.size)
        keep[sl] = held
    rows, added = [], []
    offset = nr
    for (n, f), (count, i, j, v, lo, up) in zip(groups[built:], later):
        mine = status[offset:offset + count]
        mine += [None] * (count - len(mine))
        offset += count
        act = sp.csr_matrix((v, (i, j)), shape=(count, nv_tv)) @ z
        one = _per_point(held_rows(mine, act, lo, up), f.size)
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
    return Start(tv, rows, PointSet([g for g in kept if g[1].size]),
                 _warm_basis(design, tv, keep, added, statuses))


def _later_rows(spec: DesignSpec, tv: DesignLP, groups, design) -> list:
    """
    Rows ``(count, i, j, v, lower, upper)`` of the point groups ``groups``.

    The design's session added the first of them (``design[2]``, one
    ``(csr, lower, upper)`` per group, in order): those are taken over,
    the others built.
    """
    known = design[2] if design is not None and len(design) > 2 else ()
    tf = tv.final_time
    rows = []
    for k, (n, f) in enumerate(groups):
        per = 1 if tv.limits[n].column is None else 2
        if k < len(known) and known[k][0].shape[0] == per * f.size:
            m, lo, up = known[k]
            c = m.tocoo()
            rows.append((m.shape[0], c.row, c.col, c.data, lo, up))
        else:
            rows.append(tv.point_rows(spec, tv.limits[n], f * tf))
    return rows


def _warm_basis(design, dlp: DesignLP, keep: np.ndarray, added, statuses):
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
    design : (basis, x[, rows]) or None
        The design's last basis and solution.
    dlp : DesignLP
        The smoothing LP (before the point rows).
    keep : ndarray of bool
        Which of the design LP's rows the smoothing LP holds.
    added : int or list
        The point rows appended after it: their count (all basic), or the
        design's status of each (None: basic).
    statuses : (list, list) or None
        The design basis's column and row statuses, read already (None
        without a design basis).

    """
    if design is None or design[0] is None:
        return None
    import highspy
    x = design[1]
    S = highspy.HighsBasisStatus
    nr_tv, nv_tv = dlp.lp.shape
    m = dlp.grid.count - 1
    nr, nv = keep.size, nv_tv - 2 * m
    cols, rows = statuses
    if isinstance(added, int):
        if len(rows) > nr + added:
            return None
        added = rows[nr:] + [None] * (added - len(rows) + nr)
    if len(cols) != nv or len(rows) < nr:
        return None
    w = x[dlp.inputs]
    up = np.diff(w) >= 0
    return highs_basis(
        cols + [S.kBasic if u else S.kLower for u in up]
        + [S.kLower if u else S.kBasic for u in up],
        [s for s, k in zip(rows[:nr], keep) if k] + [S.kLower] * m
        + [S.kBasic if s is None else s for s in added])


def warm_options(dlp: DesignLP) -> tuple:
    """
    Return the HiGHS options of the first solve, from the design's vertex.

    The primal simplex (the basis is primal feasible, the objective new),
    without its bound perturbation: from the design's vertex the perturbed
    bounds left the minimax LP at N = 2000 primal infeasible after its
    primal phase (548 bounds shifted, then a dual clean-up of 542 of its
    1747 iterations); unperturbed it takes 412.  Measured on the smoothing
    LPs of the paper's designs at N = 500, 2000 and 6000 (continuous
    limits, as shaper-bench runs them): the minimax LP in 0.013 / 0.058 /
    0.056 s instead of 0.033 / 0.51 / 0.48 s (Dantzig pricing, HiGHS's
    scaling), the reach LPs in 0.013 to 0.076 s instead of 0.019 to 0.10 s
    (devex pricing, no scaling: the LP is scaled already, modal
    coordinates).  The dual clean-up after the primal phase prices with
    devex like every simplex of a new HiGHS instance (:mod:`.lp`).
    """
    if dlp.kind == 'minimax':
        return (('simplex_strategy', 4),
                ('primal_simplex_bound_perturbation_multiplier', 0.0),
                ('simplex_primal_edge_weight_strategy', 0))
    return (('simplex_strategy', 4),
            ('primal_simplex_bound_perturbation_multiplier', 0.0),
            ('simplex_primal_edge_weight_strategy', 1),
            ('simplex_scale_strategy', 0))


__all__ = ['KEEP_TOL', 'Start', 'held_rows', 'points_in', 'smoothing_start',
           'tv_lp', 'warm_options']
