"""
The LPs of the designs: the reach LP and the minimax LP.

Both are built from :mod:`~shaper_ros.design.blocks` (plant instances in
scaled modal coordinates, states as variables) over a
:class:`~shaper_ros.design.blocks.Grid`.  An output limit is imposed at
every breakpoint of the grid (the paper's samples) and, through
:meth:`DesignLP.point_rows`, at any further time inside an interval: the
points the continuous-time check adds where it finds a violation
(:mod:`~shaper_ros.design.lazy`), the sub-sample points of
``design.oversample``, or the samples inside an LP interval that spans
several.  Output rows are in units of the limit's bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .blocks import add_block, Block, point_terms, sample_terms
from .grid import Grid
from .lp import INF, LinearProgram, LPBuilder
from .modal import block_model, input_scale
from .spec import DesignSpec, OutputLimit
from .terminal import add_energy_polygon, add_rest_rows, same_rigid


@dataclass(frozen=True)
class LimitRows:
    """
    How one output limit of one block enters the LP.

    Attributes
    ----------
    block : int
        Index into DesignLP.blocks.
    limit : int
        Index into spec.constraints.
    column : int or None
        Column that widens the rows (F of a minimax objective, the
        relaxation's s), None for plain two-sided rows.
    objective : bool
        A minimax objective: ``|L x| / bound <= F``.
    stride : int or None
        Rows at every stride-th breakpoint (and the last) as built; None:
        the LP's ``stride``.

    """

    block: int
    limit: int
    column: int | None = None
    objective: bool = False
    stride: int | None = None


@dataclass(frozen=True, eq=False)
class DesignLP:
    """
    An assembled design LP and how to read its solution.

    Attributes
    ----------
    lp : LinearProgram
    blocks : tuple of Block
    inputs : slice
        Columns of the scaled inputs w (one per grid interval).
    scalar : int
        Column of gamma (reach LP), F (minimax LP) or s (relaxation).
    grid : Grid
    kind : str
        ``reach``, ``minimax`` or ``minimax-relaxed``.
    limits : tuple of LimitRows
        The output limits, per block.
    margin : float
        Limit rows sit this fraction of the bound inside the limits (less
        where a rest state is closer to a limit).
    stride : int
        Limit rows were built at every stride-th breakpoint (and the last).
    input_scale : float
        Force (N) of one unit of w (:func:`~shaper_ros.design.blocks.\
input_scale`; ``input_limit`` unless that is huge).

    """

    lp: LinearProgram
    blocks: tuple[Block, ...]
    inputs: slice
    scalar: int
    grid: Grid
    kind: str
    limits: tuple[LimitRows, ...] = ()
    margin: float = 0.0
    stride: int = 1
    input_scale: float = 1.0

    @property
    def intervals(self) -> int:
        """N (samples of the profile)."""
        return self.grid.intervals

    @property
    def final_time(self) -> float:
        """Return the final time N Ts (s)."""
        return self.grid.final_time

    @property
    def sample_time(self) -> float:
        """Ts (s)."""
        return self.grid.sample_time

    def profile_values(self, x: np.ndarray, factor: float = 1.0
                       ) -> np.ndarray:
        """
        Force per sample (N) of a solution, times ``factor``.

        The inputs are clipped to their bounds first: the solver may
        exceed a bound by its tolerance.
        """
        w = np.clip(x[self.inputs], self.lp.col_lower[self.inputs],
                    self.lp.col_upper[self.inputs])
        return self.grid.expand(w * (self.input_scale * factor))

    def point_rows(self, spec: DesignSpec, which: LimitRows,
                   times: np.ndarray) -> tuple:
        """
        Rows of one output limit at ``times`` (s) inside the intervals.

        Returns
        -------
        tuple
            ``(count, i, j, v, lower, upper)`` with rows numbered from 0,
            for :meth:`LPBuilder.add_rows` or an incremental addition.

        """
        block = self.blocks[which.block]
        limit = spec.constraints[which.limit]
        c = block.model.output_row(limit.row, limit.bound)
        count, i, j, v = point_terms(block, c, self.grid, times, self.inputs)
        return _limit_rows(spec, limit, which, count, i, j, v, self.margin)


def limit_margins(spec: DesignSpec, limit: OutputLimit,
                  margin: float) -> tuple[float, float]:
    """
    Margins of a limit's lower and upper rows (fractions of the bound).

    ``margin``, except where a rest state is closer to the limit: a rest
    state on a limit must stay feasible.
    """
    if not margin:
        return 0.0, 0.0
    rest = [float(limit.row @ spec.move.state(w)) / limit.bound
            for w in ('start', 'end')]
    m_lo = min(margin, 0.5 * min(y - limit.lower / limit.bound
                                 for y in rest))
    m_up = min(margin, 0.5 * min(limit.upper / limit.bound - y
                                 for y in rest))
    return max(m_lo, 0.0), max(m_up, 0.0)


def _limit_rows(spec: DesignSpec, limit: OutputLimit, which: LimitRows,
                count: int, i, j, v, margin: float) -> tuple:
    """Bounds (and the widening column) of output rows ``c . z``."""
    offset = float(limit.row @ spec.move.state('start')) / limit.bound
    m_lo, m_up = limit_margins(spec, limit, margin)
    lo = limit.lower / limit.bound - offset + m_lo
    up = limit.upper / limit.bound - offset - m_up
    if which.column is None:
        return count, i, j, v, np.full(count, lo), np.full(count, up)
    if which.objective:
        lo, up = -offset + margin, -offset - margin
    # two one-sided rows per point: c z - col <= up, c z + col >= lo
    rows = np.arange(count)
    ii = np.concatenate([i, rows, i + count, rows + count])
    jj = np.concatenate([j, np.full(count, which.column), j,
                         np.full(count, which.column)])
    vv = np.concatenate([v, -np.ones(count), v, np.ones(count)])
    lower = np.concatenate([np.full(count, -INF), np.full(count, lo)])
    upper = np.concatenate([np.full(count, up), np.full(count, INF)])
    return 2 * count, ii, jj, vv, lower, upper


def _add_limits(b: LPBuilder, spec: DesignSpec, dlp_blocks, grid: Grid,
                w: slice, which: Sequence[LimitRows], margin: float,
                stride: int = 1) -> None:
    """
    Add the rows of every limit.

    At the breakpoints (every ``stride``-th and the last), the oversample
    points and the samples inside multi-sample intervals.
    """
    extra = _fixed_points(spec, grid)
    for n, lim in enumerate(which):
        block = dlp_blocks[lim.block]
        limit = spec.constraints[lim.limit]
        c = block.model.output_row(limit.row, limit.bound)
        count, i, j, v = sample_terms(block, c, grid, w,
                                      lim.stride or stride)
        name = f'{"objective" if lim.objective else "output"}[{lim.block}:' \
               f'{limit.name}'
        b.add_rows(name + ']', *_limit_rows(spec, limit, lim, count, i, j,
                                            v, margin))
        if extra.size:
            count, i, j, v = point_terms(block, c, grid, extra, w)
            b.add_rows(name + ':sub]', *_limit_rows(spec, limit, lim, count,
                                                    i, j, v, margin))


def _add_points(b: LPBuilder, spec: DesignSpec, dlp_blocks, grid: Grid,
                w: slice, which: Sequence[LimitRows],
                points: Sequence[tuple[int, np.ndarray]],
                margin: float) -> None:
    """
    Add the point groups ``(index into which, times)``, in order.

    They are the LP's last rows, as in a session that added them (an LP
    rebuilt from its points has its rows in the order of the session's,
    so the session's basis carries over).
    """
    for g, (n, times) in enumerate(points):
        lim = which[n]
        block = dlp_blocks[lim.block]
        limit = spec.constraints[lim.limit]
        c = block.model.output_row(limit.row, limit.bound)
        count, i, j, v = point_terms(block, c, grid, times, w)
        b.add_rows(f'points[{g}]', *_limit_rows(spec, limit, lim, count, i,
                                                j, v, margin))


def _fixed_points(spec: DesignSpec, grid: Grid) -> np.ndarray:
    """
    Return the fixed extra points of the limits (s).

    The oversample points and, in the samples convention, the samples
    inside multi-sample intervals.
    """
    m = spec.design.oversample
    ts = grid.sample_time
    fine = np.arange(1, grid.intervals + 1) * ts
    inside = fine[~np.isin(np.arange(1, grid.intervals + 1),
                           np.cumsum(grid.steps))] \
        if spec.design.limits == 'samples' else np.zeros(0)
    sub = (np.arange(grid.intervals)[:, None]
           + np.arange(1, m)[None, :] / m).ravel() * ts if m > 1 \
        else np.zeros(0)
    return np.sort(np.concatenate([inside, sub]))


def _add_rate_rows(b: LPBuilder, spec: DesignSpec, grid: Grid, w: slice,
                   scale: float) -> None:
    """
    Rows of the force rate limit: ``|w_(j+1) - w_j| <= R Ts / scale``.

    Between consecutive force values (on a grouped grid they change at one
    sample boundary) and at both ends, where the force steps from and to
    zero.  A hair inside the limit, so the solver's tolerance stays in it.
    """
    rate = spec.input_rate_limit
    if not rate:
        return
    K = grid.count
    step = rate * grid.sample_time / scale * (1.0 - 1e-7)
    k = np.arange(K)
    # row 0: w_0; row j (1..K-1): w_j - w_(j-1); row K: -w_(K-1)
    i = np.concatenate([k, k + 1])
    j = np.concatenate([w.start + k, w.start + k])
    v = np.concatenate([np.ones(K), -np.ones(K)])
    b.add_rows('rate', K + 1, i, j, v, -step, step)


def reach_lp(spec: DesignSpec, final_time: float, intervals: int,
             sensitivities: Sequence[str] = (), *, grid: Grid | None = None,
             points: Sequence[tuple[int, np.ndarray]] = (),
             margin: float = 0.0) -> DesignLP:
    """
    Build the LP of the time-optimal search: how far can the move go in tf.

    ``max gamma`` subject to the ZOH dynamics of the nominal plant (with
    sensitivity states when given), ``|u| <= u_max``, every output limit at
    every breakpoint (and at ``points``), and the terminal condition ``z_N
    = gamma z_f`` (the sensitivity states end at zero).  ``gamma >= 1``
    means the full move is feasible in ``final_time``; then ``u / gamma``
    is a feasible profile (the rest state holds the limits, and the
    problem is linear).  ``gamma = 0`` is always feasible, so this LP
    never is infeasible unless the start violates a limit.

    Parameters
    ----------
    spec : DesignSpec
        The design spec.
    final_time : float
        tf = N Ts (s).
    intervals : int
        N.
    sensitivities : sequence of str
        Parameters of the robust design (Eq. 15).
    grid : Grid, optional
        The LP's intervals (default: N equal ones over tf).
    points : sequence of (int, ndarray)
        Groups of extra times (s) of the limit ``DesignLP.limits[int]``.
    margin : float
        Limit rows this fraction of the bound inside the limits.

    Returns
    -------
    DesignLP

    """
    grid = grid or Grid.uniform(final_time, intervals)
    model = block_model(spec, None, grid.final_time, sensitivities)
    scale = input_scale(spec, grid.final_time)
    b = LPBuilder()
    w = b.add_columns('u', grid.count, -spec.input_limit / scale,
                      spec.input_limit / scale)
    gamma = b.add_columns('gamma', 1, 0.0, INF, cost=-1.0).start
    _add_rate_rows(b, spec, grid, w, scale)
    block = add_block(b, 'nominal', model, grid, w)
    which = tuple(LimitRows(0, i) for i in range(len(spec.constraints)))
    _add_limits(b, spec, (block,), grid, w, which, margin)
    r = model.r
    end = int(block.node_column(block.nodes.size - 1))
    b.add_rows('terminal', r, np.r_[np.arange(r), np.arange(r)],
               np.r_[end + np.arange(r), np.full(r, gamma)],
               np.r_[np.ones(r), -model.target], 0.0, 0.0)
    _add_points(b, spec, (block,), grid, w, which, points, margin)
    return DesignLP(lp=b.build(), blocks=(block,), inputs=w, scalar=gamma,
                    grid=grid, kind='reach', limits=which, margin=margin,
                    input_scale=scale)


def minimax_lp(spec: DesignSpec, final_time: float, intervals: int,
               samples: Sequence[Mapping[str, float]],
               relax: bool = False, *, grid: Grid | None = None,
               points: Sequence[tuple[int, np.ndarray]] = (),
               margin: float = 0.0, stride: int = 1,
               minimize: str = 'output',
               deferred: Sequence[int] = ()) -> DesignLP:
    """
    Build the minimax LP (Eqs. 28-52) at a fixed final time.

    ``min F`` subject to, for every sampled parameter value: the ZOH
    dynamics of that plant, ``|L_i x| <= F * bound_i`` for the objective
    outputs at every sample (Eq. 29; F is the worst output as a fraction of
    its limit), the hard limits of the other outputs, and the residual-energy
    polygon of every mode at tf (Eqs. 43-47, mass-normalized modes, rigid
    modes with the pseudo-spring kp).  ``|u| <= u_max`` throughout.

    With ``relax`` the LP instead minimizes ``s >= 0``, the relative
    widening of eps and of the hard limits that makes the problem feasible
    (``eps (1 + s)``, ``bound (1 + s)``): an always-feasible LP whose optimum
    ``s > 0`` certifies that the original one is infeasible, and by how
    much.

    Parameters
    ----------
    spec : DesignSpec
        A minimax spec.
    final_time : float
        tf = N Ts (s).
    intervals : int
        N.
    samples : sequence of mapping
        Parameter values of the sampled plants.
    relax : bool
        Build the relaxation instead (see above).
    grid : Grid, optional
        The LP's intervals (default: N equal ones over tf).
    points : sequence of (int, ndarray)
        Groups of extra times (s) of the limit ``DesignLP.limits[int]``.
    margin : float
        Limit rows this fraction of the bound inside the limits.
    stride : int
        Limit rows at every ``stride``-th breakpoint only (the others are
        added where needed, :mod:`~shaper_ros.design.lazy`): F is in every
        objective row, a dense column that slows the solvers.
    minimize : str
        ``output``: as above; ``energy``: F fixed at 1 (the objective
        outputs within their bounds) and ``min E``, the polygons' radius
        ``E eps``; ``scale``: ``min F`` with the radius ``F eps`` too (F
        <= 1 iff tf is feasible for ``design.minimize: time``).  Not with
        ``relax``.
    deferred : sequence of int
        Samples whose output limits have a row at tf only as built (the
        others are added where needed, :mod:`~shaper_ros.design.lazy`).

    With ``design.rigid_body: at_rest`` the rigid-body modes end at the
    target at rest (equality rows, once when every sample shares them)
    instead of in their polygons.

    Returns
    -------
    DesignLP
        ``scalar`` is the column of F (of s with ``relax``, of E with
        ``energy``).

    """
    grid = grid or Grid.uniform(final_time, intervals)
    scale = input_scale(spec, grid.final_time)
    b = LPBuilder()
    w = b.add_columns('u', grid.count, -spec.input_limit / scale,
                      spec.input_limit / scale)
    energy = minimize == 'energy'
    F = b.add_columns('F', 1, float(energy), 1.0 if energy else INF,
                      cost=0.0 if relax or energy else 1.0).start
    slack = b.add_columns('relax', 1, 0.0, INF, cost=1.0).start if relax \
        else None
    E = b.add_columns('E', 1, 0.0, INF, cost=1.0).start if energy else \
        None
    radius = {'energy': E, 'scale': F}.get(minimize, slack)
    _add_rate_rows(b, spec, grid, w, scale)
    blocks = []
    which = []
    for s, values in enumerate(samples):
        model = block_model(spec, values, grid.final_time)
        blocks.append(add_block(b, f'sample{s}', model, grid, w))
        late = grid.count if s in deferred else None
        for i, c in enumerate(spec.constraints):
            which.append(LimitRows(s, i, F, True, late) if c.objective
                         else LimitRows(s, i, slack, stride=late))
    _add_limits(b, spec, blocks, grid, w, which, margin, stride)
    at_rest = spec.design.rigid_body == 'at_rest'
    for s, block in enumerate(blocks):
        add_energy_polygon(b, spec, block, f'sample{s}', radius,
                           relative=minimize == 'output')
        if at_rest and (s == 0 or not same_rigid(blocks[0], block)):
            add_rest_rows(b, block, f'sample{s}')
    _add_points(b, spec, blocks, grid, w, which, points, margin)
    scalar = {'energy': E, 'output': slack}.get(minimize, F)
    return DesignLP(lp=b.build(), blocks=tuple(blocks), inputs=w,
                    scalar=F if scalar is None else scalar, grid=grid,
                    kind='minimax-relaxed' if relax else 'minimax',
                    limits=tuple(which), margin=margin, stride=stride,
                    input_scale=scale)


__all__ = ['DesignLP', 'LimitRows', 'limit_margins', 'reach_lp',
           'minimax_lp']
