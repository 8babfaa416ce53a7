"""
An LP solved once, then grown by rows and re-solved warm (HiGHS).

The continuous-time limits are imposed lazily: the design solves its LP,
finds where the exact trajectory exceeds a limit between the points the LP
constrains, adds rows there and solves again.  :class:`LPSession` keeps the
HiGHS model that solved the LP so the added rows are solved by a dual
simplex from the last basis instead of from scratch.
"""

from __future__ import annotations

from dataclasses import replace
import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from .lp import LinearProgram, LPSolution, run_highs, solve_lp, SolverOptions

# Above this many rows a warm re-solve of an LP first solved by the
# interior point prices with devex weights too (a simplex instance has them
# already, lp._highs_for): the steepest-edge weights cost a solve per row
# to start (after an interior point solve there are none), 0.11 s of the
# paper's minimax design at N = 6000 (6822 rows); its design 0.66 -> 0.52
# s, at N = 20 000 (15 000 rows) 1.03 -> 0.93 s; at N = 2000 (4600 rows)
# steepest edge is as fast or faster (shaper-bench's minimax, smoothed).
DEVEX_ROWS = 5000


class LPSession:
    """
    One LP solved, then grown by rows and re-solved warm.

    The first :meth:`solve` is :func:`solve_lp` (warm from a basis when
    given); :meth:`add_rows` appends constraints to the HiGHS model that
    solved it, whose basis stays valid (the new rows' slacks are basic), so
    :meth:`resolve` is a dual simplex from there.  A resolve that fails
    falls back to a cold :func:`solve_lp` of the grown LP.

    Parameters
    ----------
    lp : LinearProgram
        The initial LP.
    options : SolverOptions
        As for :func:`solve_lp`.
    confirm : bool
        As for :func:`solve_lp`.

    """

    def __init__(self, lp: LinearProgram, options: SolverOptions,
                 confirm: bool = True) -> None:
        self._base = lp
        self._added: list = []          # (csr rows, lower, upper)
        self._rows = lp.shape[0]
        self._lp: LinearProgram | None = lp
        self.options = options
        self.confirm = confirm
        self._h = None

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the LP with the rows added so far."""
        return self._rows, self._base.shape[1]

    @property
    def lp(self) -> LinearProgram:
        """Return the LP with the rows added so far (assembled now)."""
        if self._lp is None:
            base = self._base
            mats = [base.matrix] + [m for m, _, _ in self._added]
            self._lp = LinearProgram(
                cost=base.cost, matrix=sp.vstack(mats).tocsc(),
                row_lower=np.concatenate([base.row_lower]
                                         + [lo for _, lo, _ in self._added]),
                row_upper=np.concatenate([base.row_upper]
                                         + [up for _, _, up in self._added]),
                col_lower=base.col_lower, col_upper=base.col_upper,
                columns=base.columns,
                rows={**base.rows, 'added': slice(base.shape[0],
                                                  self._rows)})
        return self._lp

    @property
    def added(self) -> list:
        """Return the rows added, per :meth:`add_rows` (csr, lower, upper)."""
        return list(self._added)

    def violation(self, z: np.ndarray) -> float:
        """Largest relative bound violation of ``z`` (base and added rows)."""
        worst = self._base.violation(z)
        for m, lo, up in self._added:
            act = m @ z
            for bound, over in ((lo, lo - act), (up, act - up)):
                fin = np.isfinite(bound)
                if fin.any():
                    worst = max(worst, float((over[fin] / (
                        1 + np.abs(bound[fin]))).max()))
        return worst

    def solve(self, warm_basis: Any = None) -> LPSolution:
        """Solve the current LP from scratch (or from ``warm_basis``)."""
        keep: list = []
        sol = solve_lp(self.lp, self.options, warm_basis=warm_basis,
                       confirm=self.confirm, keep=keep)
        self._h = keep[0] if keep else None
        return sol

    def add_rows(self, lower, upper, i, j, v) -> None:
        """Append rows (``i`` numbered from 0) with bounds to the LP."""
        lower = np.asarray(lower, float)
        upper = np.asarray(upper, float)
        count = lower.size
        new = sp.csr_matrix(
            (np.asarray(v, float), (np.asarray(i, int), np.asarray(j, int))),
            shape=(count, self._base.shape[1]))
        new.sum_duplicates()
        self._added.append((new, lower, upper))
        self._rows += count
        self._lp = None
        if self._h is not None:
            self._h.addRows(count, lower, upper, new.nnz,
                            new.indptr[:-1].astype(np.int32),
                            new.indices.astype(np.int32), new.data)

    def resolve(self) -> LPSolution:
        """Re-solve after :meth:`add_rows`, warm when possible."""
        if self._h is None:
            return self.solve()
        t0 = time.perf_counter()
        self._h.setOptionValue('solver', 'simplex')
        # rows cut the last vertex off: the dual simplex (HiGHS default)
        self._h.setOptionValue('simplex_strategy', 1)
        if self._rows > DEVEX_ROWS:
            self._h.setOptionValue('simplex_dual_edge_weight_strategy', 1)
        verdict, detail, its = run_highs(self._h, self)
        if verdict == 'optimal':
            return LPSolution(status='optimal', message='warm: optimal',
                              iterations=its,
                              seconds=time.perf_counter() - t0,
                              algorithm='warm', **detail)
        sol = self.solve(warm_basis=None)
        return replace(sol, message=f'warm resolve: {verdict}; '
                       + sol.message, iterations=sol.iterations + its,
                       seconds=time.perf_counter() - t0)


def highs_basis(col_status: list, row_status: list) -> Any:
    """
    Return the HiGHS basis of these statuses, built to be a vertex.

    It is passed as one basic variable per row (not alien): HiGHS takes
    it as it is, where it factors an alien basis to check it and again to
    solve (0.55 of 0.8 ms on a 756-row reach LP that needs no pivot).
    One that is not is checked as alien (:func:`~.lp.solve_lp`).
    """
    import highspy
    out = highspy.HighsBasis()
    out.col_status, out.row_status = col_status, row_status
    out.valid = True
    out.alien = False
    return out


def basis_with_rows(basis: Any, at: int, count: int) -> Any:
    """
    Return a HiGHS basis with ``count`` basic rows inserted at row ``at``.

    Rows the old vertex holds strictly (their slacks basic) leave it a
    vertex of the larger LP, so a dual simplex starts there.
    """
    import highspy
    rows = list(basis.row_status)
    return highs_basis(list(basis.col_status), rows[:at] + [
        highspy.HighsBasisStatus.kBasic] * count + rows[at:])


__all__ = ['LPSession', 'highs_basis', 'basis_with_rows']
