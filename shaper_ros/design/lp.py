"""
Linear programs you can inspect, and their solution by HiGHS.

:class:`LinearProgram` holds ``min c^T z`` subject to ``row_lower <= A z <=
row_upper`` and ``col_lower <= z <= col_upper`` with named blocks of
columns and rows.  :func:`solve_lp` solves it with HiGHS (``highspy``),
checks the primal residuals of the answer, and never reports solver trouble
as infeasibility: a claimed infeasibility is confirmed by a second
algorithm, and an answer that does not satisfy its constraints is retried
and finally reported as ``numerical_error``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
import sys
import threading
import time
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.sparse as sp

INF = np.inf

# Primal residual accepted on an answer, relative to (1 + |bound|).
RESIDUAL_TOL = 1e-6

_banner_lock = threading.Lock()
_banner_done = False
# HiGHS threads: one is faster on these LPs (their parallel parts are
# small, and on a busy 2-core machine a second thread mostly waits); 0
# (HiGHS's choice) once another user of the process started HiGHS's
# scheduler with more.
_threads = [1]


@dataclass(frozen=True, eq=False)
class LinearProgram:
    """
    ``min cost . z`` s.t. row and column bounds.

    Attributes
    ----------
    cost : ndarray, shape (nv,)
    matrix : scipy.sparse.csc_matrix, shape (nr, nv)
    row_lower, row_upper : ndarray, shape (nr,)
    col_lower, col_upper : ndarray, shape (nv,)
    columns : dict of str to slice
        Named blocks of variables (``u``, ``state[0]``, ``gamma`` ...).
    rows : dict of str to slice
        Named blocks of constraints (``dynamics[0]``, ``output[0]`` ...).

    """

    cost: np.ndarray
    matrix: sp.csc_matrix
    row_lower: np.ndarray
    row_upper: np.ndarray
    col_lower: np.ndarray
    col_upper: np.ndarray
    columns: Mapping[str, slice] = field(default_factory=dict)
    rows: Mapping[str, slice] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        """Return (number of rows, number of variables)."""
        return self.matrix.shape

    def summary(self) -> str:
        """One line: sizes and blocks."""
        nr, nv = self.shape
        blocks = ', '.join(f'{k}:{s.stop - s.start}'
                           for k, s in self.columns.items())
        return (f'LP {nr} rows x {nv} columns, {self.matrix.nnz} nonzeros '
                f'({blocks})')

    def to_linprog(self) -> dict[str, Any]:
        """
        Return keyword arguments for ``scipy.optimize.linprog``.

        For an independent solve when inspecting an LP; two-sided rows are
        split into two one-sided ones.
        """
        A = self.matrix.tocsr()
        eq = np.isfinite(self.row_lower) & (self.row_lower == self.row_upper)
        up = ~eq & np.isfinite(self.row_upper)
        lo = ~eq & np.isfinite(self.row_lower)
        A_ub = sp.vstack([A[up], -A[lo]]).tocsr()
        b_ub = np.concatenate([self.row_upper[up], -self.row_lower[lo]])
        bounds = np.column_stack([
            np.where(np.isfinite(self.col_lower), self.col_lower, -INF),
            np.where(np.isfinite(self.col_upper), self.col_upper, INF)])
        return {'c': self.cost, 'A_ub': A_ub, 'b_ub': b_ub, 'A_eq': A[eq],
                'b_eq': self.row_lower[eq], 'bounds': bounds,
                'method': 'highs'}

    def violation(self, z: np.ndarray) -> float:
        """Return the largest bound violation of ``z``, relative to (1 + |bound|)."""
        act = self.matrix @ z
        worst = 0.0
        for value, lower, upper in ((act, self.row_lower, self.row_upper),
                                    (z, self.col_lower, self.col_upper)):
            for bound, over in ((lower, lower - value),
                                (upper, value - upper)):
                fin = np.isfinite(bound)
                if fin.any():
                    rel = over[fin] / (1 + np.abs(bound[fin]))
                    worst = max(worst, float(rel.max()))
        return worst


class LPBuilder:
    """Accumulates columns and sparse rows into a :class:`LinearProgram`."""

    def __init__(self) -> None:
        self._nv = 0
        self._nr = 0
        self._cost: list[np.ndarray] = []
        self._clo: list[np.ndarray] = []
        self._cup: list[np.ndarray] = []
        self._rlo: list[np.ndarray] = []
        self._rup: list[np.ndarray] = []
        self._i: list[np.ndarray] = []
        self._j: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self.columns: dict[str, slice] = {}
        self.rows: dict[str, slice] = {}

    def add_columns(self, name: str, count: int, lower=-INF, upper=INF,
                    cost=0.0) -> slice:
        """Add ``count`` variables; return their slice."""
        block = slice(self._nv, self._nv + count)
        self._nv += count
        self._clo.append(np.broadcast_to(np.asarray(lower, float),
                                         (count,)).copy())
        self._cup.append(np.broadcast_to(np.asarray(upper, float),
                                         (count,)).copy())
        self._cost.append(np.broadcast_to(np.asarray(cost, float),
                                          (count,)).copy())
        self.columns[name] = block
        return block

    def add_rows(self, name: str, count: int, i, j, v, lower, upper
                 ) -> slice:
        """Add ``count`` rows from triplets with row indices 0..count-1."""
        block = slice(self._nr, self._nr + count)
        i = np.asarray(i, dtype=np.int64).ravel()
        self._i.append(i + self._nr)
        self._j.append(np.asarray(j, dtype=np.int64).ravel())
        self._v.append(np.asarray(v, dtype=float).ravel())
        self._rlo.append(np.broadcast_to(np.asarray(lower, float),
                                         (count,)).copy())
        self._rup.append(np.broadcast_to(np.asarray(upper, float),
                                         (count,)).copy())
        self._nr += count
        self.rows[name] = block
        return block

    def build(self) -> LinearProgram:
        """Assemble the LP (duplicate triplets are summed)."""
        i = np.concatenate(self._i) if self._i else np.zeros(0, int)
        j = np.concatenate(self._j) if self._j else np.zeros(0, int)
        v = np.concatenate(self._v) if self._v else np.zeros(0)
        keep = v != 0
        A = sp.csc_matrix((v[keep], (i[keep], j[keep])),
                          shape=(self._nr, self._nv))
        A.sum_duplicates()
        return LinearProgram(
            cost=np.concatenate(self._cost), matrix=A,
            row_lower=np.concatenate(self._rlo) if self._rlo
            else np.zeros(0),
            row_upper=np.concatenate(self._rup) if self._rup
            else np.zeros(0),
            col_lower=np.concatenate(self._clo),
            col_upper=np.concatenate(self._cup),
            columns=dict(self.columns), rows=dict(self.rows))


@dataclass(frozen=True, eq=False)
class LPSolution:
    """
    The outcome of one LP solve.

    Attributes
    ----------
    status : str
        ``optimal``, ``infeasible``, ``unbounded``, ``time_limit`` or
        ``numerical_error``.
    message : str
        What happened, in words (attempts and their outcomes).
    x : ndarray or None
        Primal solution (None unless optimal).
    objective : float
    row_duals : ndarray or None
    iterations : int
        Simplex plus interior-point iterations over all attempts.
    seconds : float
        Wall time over all attempts.
    algorithm : str
        Algorithm of the accepted answer.
    residual : float
        Largest relative primal violation of the accepted answer.
    basis : object or None
        HiGHS basis of a vertex answer, usable as a warm start.

    """

    status: str
    message: str
    x: np.ndarray | None = None
    objective: float = float('nan')
    row_duals: np.ndarray | None = None
    iterations: int = 0
    seconds: float = 0.0
    algorithm: str = ''
    residual: float = float('nan')
    basis: Any = None

    @property
    def ok(self) -> bool:
        """Return True for an optimal, checked answer."""
        return self.status == 'optimal'


@dataclass(frozen=True)
class SolverOptions:
    """
    HiGHS settings for :func:`solve_lp`.

    Attributes
    ----------
    algorithm : str
        ``auto`` (interior point, then dual simplex), ``ipm`` or
        ``simplex`` for cold solves.
    time_limit : float
        Seconds per attempt.
    crossover : bool
        Run crossover after the interior point (gives a vertex and a basis
        for warm starts, costs time).
    warm_options : tuple of (str, object)
        HiGHS options of the warm attempt only (e.g. the primal simplex for
        a warm basis that is primal feasible but not dual feasible: the
        objective changed).
    iteration_limit : int, optional
        Most simplex iterations per attempt (a quick try that gives up).

    """

    algorithm: str = 'auto'
    time_limit: float = 120.0
    crossover: bool = False
    warm_options: tuple = ()
    iteration_limit: int | None = None


def _new_highs():
    """
    Return a silent Highs instance.

    The first instance of a process prints a banner on stdout, which would
    corrupt ``--json`` output, so stdout goes to /dev/null meanwhile.
    """
    import highspy
    global _banner_done
    with _banner_lock:
        if not _banner_done:
            sys.stdout.flush()
            saved = os.dup(1)
            devnull = os.open(os.devnull, os.O_WRONLY)
            try:
                os.dup2(devnull, 1)
                h = highspy.Highs()
            finally:
                os.dup2(saved, 1)
                os.close(saved)
                os.close(devnull)
            _banner_done = True
        else:
            h = highspy.Highs()
    h.setOptionValue('output_flag', False)
    h.setOptionValue('threads', _threads[0])
    return h


def _attempts(options: SolverOptions, warm: bool) -> list[str]:
    # the last resort, the dual simplex without presolve, is slow but has
    # proved infeasibility where the presolved simplex lost its way
    order = {'auto': ['ipm', 'simplex'], 'ipm': ['ipm', 'simplex'],
             'simplex': ['simplex', 'ipm']}[options.algorithm]
    return (['warm'] if warm else []) + order + ['simplex-nopresolve']


def _highs_for(lp: LinearProgram, attempt: str, options: SolverOptions):
    """Return a Highs instance holding ``lp``, set up for one attempt."""
    import highspy
    h = _new_highs()
    h.setOptionValue('time_limit', float(options.time_limit))
    if options.iteration_limit is not None:
        h.setOptionValue('simplex_iteration_limit',
                         int(options.iteration_limit))
    if attempt == 'ipm':
        h.setOptionValue('solver', 'ipm')
        h.setOptionValue('run_crossover',
                         'on' if options.crossover else 'off')
    else:
        h.setOptionValue('solver', 'simplex')
        # devex dual pricing: on the reach LPs of the paper's time-optimal
        # and robust designs, cold, warm from a basis and in the lazy
        # re-solves, 3-13 % less design time than steepest edge (robust N
        # = 500 / 6000 / 20 000: 107 / 253 / 281 -> 104 / 234 / 244 ms), the
        # minimax (interior point first) unchanged; and the smoothing LP's
        # one-pivot dual clean-up does not start steepest-edge weights with
        # a solve per row (24 of its 71 ms at nonrobust N = 2000)
        h.setOptionValue('simplex_dual_edge_weight_strategy', 1)
    if attempt == 'simplex-nopresolve':
        h.setOptionValue('presolve', 'off')
    nr, nv = lp.shape
    A = lp.matrix
    # the overload of arrays: filling a HighsLp's fields converts them
    # element by element (0.6 ms for an LP of 750 rows, this 10 us);
    # integrality 0: every column continuous
    h.passModel(
        nv, nr, A.nnz, int(highspy.MatrixFormat.kColwise),
        int(highspy.ObjSense.kMinimize), 0.0, _f64(lp.cost),
        _f64(lp.col_lower), _f64(lp.col_upper), _f64(lp.row_lower),
        _f64(lp.row_upper), _i32(A.indptr), _i32(A.indices), _f64(A.data),
        np.zeros(nv, np.int32))
    return h


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _i32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int32)


def run_highs(h, lp) -> tuple[str, Any, int]:
    """
    Run a Highs instance holding ``lp`` and read its checked outcome.

    ``lp`` is a LinearProgram or anything with its ``violation(z)``.

    Returns
    -------
    verdict : str
        ``optimal`` (checked residual), ``residual``, ``infeasible``,
        ``time_limit``, ``unbounded`` or the model status text.
    detail : LPSolution fields or the residual, per verdict
    iterations : int

    """
    import highspy
    if h.run() == highspy.HighsStatus.kError and \
            h.getModelStatus() == highspy.HighsModelStatus.kNotset and \
            _threads[0]:
        # the scheduler runs with another thread count already
        _threads[0] = 0
        h.setOptionValue('threads', 0)
        h.run()
    info = h.getInfo()
    iterations = max(0, info.simplex_iteration_count) + max(
        0, info.ipm_iteration_count)
    status = h.getModelStatus()
    MS = highspy.HighsModelStatus
    if status == MS.kOptimal:
        sol = h.getSolution()
        x = np.array(sol.col_value)
        residual = lp.violation(x)
        if residual > RESIDUAL_TOL:
            return 'residual', residual, iterations
        basis = h.getBasis() if h.getBasis().valid else None
        duals = np.array(sol.row_dual) if sol.dual_valid else None
        return 'optimal', {
            'x': x, 'objective': float(info.objective_function_value),
            'row_duals': duals, 'residual': residual,
            'basis': basis}, iterations
    if status == MS.kInfeasible:
        return 'infeasible', None, iterations
    if status == MS.kTimeLimit:
        return 'time_limit', None, iterations
    if status == MS.kUnbounded:
        return 'unbounded', None, iterations
    return h.modelStatusToString(status), None, iterations


def _set_basis(h, basis) -> bool:
    """Set ``basis``; one rejected as given is tried again as alien."""
    import highspy
    if h.setBasis(basis) == highspy.HighsStatus.kOk:
        return True
    if basis.alien:
        return False
    basis.alien = True
    try:
        return h.setBasis(basis) == highspy.HighsStatus.kOk
    finally:
        basis.alien = False


def solve_lp(lp: LinearProgram, options: SolverOptions = SolverOptions(),
             warm_basis: Any = None, confirm: bool = True,
             keep: list | None = None,
             only: str | None = None) -> LPSolution:
    """
    Solve ``lp`` with HiGHS, checking the answer.

    Parameters
    ----------
    lp : LinearProgram
        The problem.
    options : SolverOptions
        Algorithm, time limit, crossover.
    warm_basis : HiGHS basis, optional
        A basis of an LP of the same shape (e.g. the same design at a nearby
        final time): tried first with the dual simplex.
    confirm : bool
        Confirm an infeasibility verdict with a second algorithm.  Callers
        that settle infeasibility themselves (by an always-feasible
        relaxation) pass False and get the first verdict, unconfirmed.
    keep : list, optional
        Receives the Highs instance of an optimal answer (for
        :class:`~shaper_ros.design.session.LPSession`).
    only : str, optional
        Make this one cold attempt (``simplex``, ``ipm``) and no other:
        a quick try whose failure the caller handles (an ``infeasible``
        verdict is then unconfirmed).

    Returns
    -------
    LPSolution
        ``optimal`` answers have residual <= RESIDUAL_TOL.  ``infeasible``
        is returned only when two algorithms agree.

    """
    t0 = time.perf_counter()
    notes: list[str] = []
    iterations = 0
    infeasible_votes = 0
    attempts = [only] if only else _attempts(options,
                                             warm_basis is not None)
    if only:
        confirm = False
    for attempt in attempts:
        h = _highs_for(lp, 'simplex' if attempt == 'warm' else attempt,
                       options)
        if attempt == 'warm':
            for key, value in options.warm_options:
                h.setOptionValue(key, value)
            if not _set_basis(h, warm_basis):
                notes.append('warm basis rejected')
                continue
        verdict, detail, its = run_highs(h, lp)
        iterations += its

        def done(status: str, **fields) -> LPSolution:
            return LPSolution(status=status, message='; '.join(notes),
                              iterations=iterations,
                              seconds=time.perf_counter() - t0,
                              algorithm=attempt, **fields)
        if verdict == 'optimal':
            notes.append(f'{attempt}: optimal')
            if keep is not None:
                keep.append(h)
            return done('optimal', **detail)
        if verdict == 'residual':
            notes.append(f'{attempt}: optimal but residual {detail:.1e}')
        elif verdict == 'infeasible':
            infeasible_votes += 1
            notes.append(f'{attempt}: infeasible')
            # a warm start's verdict is confirmed cold; two cold agree
            if not confirm and attempt != 'warm':
                notes.append('(unconfirmed)')
                return done('infeasible')
            if infeasible_votes >= 2 and attempt != 'warm':
                return done('infeasible')
        elif verdict == 'time_limit':
            notes.append(f'{attempt}: time limit {options.time_limit:g} s')
            if attempt != 'warm':
                return done('time_limit')
        elif verdict == 'unbounded':
            notes.append(f'{attempt}: unbounded')
            return done('unbounded')
        else:
            notes.append(f'{attempt}: {verdict}')
    return LPSolution(status='numerical_error',
                      message='solver trouble: ' + '; '.join(notes),
                      iterations=iterations,
                      seconds=time.perf_counter() - t0)


def stack_solutions(solutions: Sequence[LPSolution]) -> dict[str, float]:
    """Totals of a sequence of solves: count, iterations, seconds."""
    return {'lp_solves': len(solutions),
            'iterations': int(sum(s.iterations for s in solutions)),
            'seconds': float(sum(s.seconds for s in solutions))}
