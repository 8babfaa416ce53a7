"""
The paper's method, for comparison: condensed LPs and bisection on tf.

Section 3 of the paper writes the terminal state (Eq. 9) and every sampled
output (Eq. 12) as dense rows of impulse responses ``L G^(k-i) H`` over the
inputs alone, solves a feasibility LP at a given tf and bisects on tf.  This
module implements that as faithfully as the project's own designs are
implemented, on the same HiGHS, so ``shaper-bench`` can time both in one
process.  It is not used by the designs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time
from typing import Mapping, Sequence

import numpy as np

from ..design.discrete import sensitivity_system, zoh
from ..design.lp import INF, LPBuilder, solve_lp, SolverOptions
from ..design.plant import rigid_body_time
from ..design.spec import DesignSpec


@dataclass(frozen=True)
class BaselineResult:
    """
    Outcome of a baseline design.

    Attributes
    ----------
    status : str
        ``optimal`` or the failing LP's status.
    final_time : float
        Smallest feasible tf found (s), N Ts.
    bracket : tuple of float
        Last [infeasible, feasible] final times.
    objective : float
        Minimax: F (fraction of the limit); NaN otherwise.
    seconds : float
        Wall time.
    lp_solves : int
    u : ndarray or None
        The profile (N), at ``final_time``.

    """

    status: str
    final_time: float
    bracket: tuple[float, float]
    objective: float
    seconds: float
    lp_solves: int
    u: np.ndarray | None


def impulse_rows(G: np.ndarray, H: np.ndarray, N: int) -> np.ndarray:
    """
    Return the impulse responses ``G^j H`` for j = 0..N-1.

    Parameters
    ----------
    G : ndarray, shape (r, r)
        Discrete transition matrix.
    H : ndarray, shape (r,)
        Discrete input vector.
    N : int
        Number of intervals.

    Returns
    -------
    ndarray, shape (N, r)

    """
    out = np.empty((N, G.shape[0]))
    v = H.copy()
    for j in range(N):
        out[j] = v
        v = G @ v
    return out


def _toeplitz_rows(h: np.ndarray) -> np.ndarray:
    """Lower-triangular Toeplitz matrix ``T[k, i] = h[k - i]`` (Eq. 12)."""
    N = h.size
    idx = np.arange(N)[:, None] - np.arange(N)[None, :]
    return np.where(idx >= 0, h[np.clip(idx, 0, None)], 0.0)


def _terminal_rows(imp: np.ndarray, target: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 9 reduced to full row rank (sensitivity rows can be dependent)."""
    A = imp[::-1].T                      # (r, N): G^(N-1-i) H
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    keep = s > 1e-10 * s[0]
    return U[:, keep].T @ A, U[:, keep].T @ target


def feasibility_lp(spec: DesignSpec, final_time: float, intervals: int,
                   sensitivities: Sequence[str] = ()):
    """
    Build the paper's feasibility LP (Eqs. 9, 12, 13) at one tf.

    Parameters
    ----------
    spec : DesignSpec
        The design spec.
    final_time : float
        tf = N Ts (s).
    intervals : int
        N.
    sensitivities : sequence of str
        Parameters whose sensitivity states must end at zero.

    Returns
    -------
    LinearProgram

    """
    plant = spec.plant
    A, B = plant.state_space()
    derivs = [plant.state_space_derivative(p) for p in sensitivities]
    A, B = sensitivity_system(A, B, derivs)
    G, H = zoh(A, B * spec.input_limit, final_time / intervals)
    imp = impulse_rows(G, H, intervals)
    r = plant.state_dim
    x0 = spec.move.state('start')
    target = np.zeros(A.shape[0])
    target[:r] = spec.move.state('end') - x0
    b = LPBuilder()
    u = b.add_columns('u', intervals, -1.0, 1.0)
    T, rhs = _terminal_rows(imp, target)
    rows, cols = np.nonzero(np.ones_like(T, dtype=bool))
    b.add_rows('terminal', T.shape[0], rows, u.start + cols, T.ravel(), rhs,
               rhs)
    for c in spec.constraints:
        row = np.zeros(A.shape[0])
        row[:r] = c.row
        M = _toeplitz_rows(imp @ row)
        rr, cc = np.nonzero(M)
        off = float(c.row @ x0)
        b.add_rows(f'output[{c.name}]', intervals, rr, u.start + cc, M[rr, cc],
                   c.lower - off, c.upper - off)
    return b.build()


def time_optimal(spec: DesignSpec, sensitivities: Sequence[str] = (),
                 tolerance: float | None = None,
                 options: SolverOptions = SolverOptions(algorithm='simplex')
                 ) -> BaselineResult:
    """
    Bisect on tf with the feasibility LP, as in the paper.

    Parameters
    ----------
    spec : DesignSpec
        The design spec (its ``intervals`` and ``time_tolerance`` are used).
    sensitivities : sequence of str
        Robust design: parameters whose sensitivities end at zero.
    tolerance : float, optional
        Relative width at which bisection stops (default: the spec's).
    options : SolverOptions
        HiGHS settings for every feasibility LP.

    Returns
    -------
    BaselineResult

    """
    N = spec.design.intervals
    tol = spec.design.time_tolerance if tolerance is None else tolerance
    t0 = time.perf_counter()
    solves = 0

    def feasible(tf: float):
        nonlocal solves
        solves += 1
        sol = solve_lp(feasibility_lp(spec, tf, N, sensitivities), options)
        if sol.status not in ('optimal', 'infeasible'):
            raise RuntimeError(sol.message)
        return sol.ok, sol

    lo = rigid_body_time(spec)
    hi = 2.0 * lo
    best = None
    try:
        ok, sol = feasible(lo)
        if ok:
            return BaselineResult('optimal', lo, (lo, lo), math.nan,
                                  time.perf_counter() - t0, solves,
                                  sol.x * spec.input_limit)
        while True:
            ok, sol = feasible(hi)
            if ok:
                best = sol
                break
            lo, hi = hi, 2.0 * hi
        while hi - lo > tol * hi:
            mid = 0.5 * (lo + hi)
            ok, sol = feasible(mid)
            if ok:
                hi, best = mid, sol
            else:
                lo = mid
    except RuntimeError as exc:
        return BaselineResult(f'numerical_error: {exc}', math.nan, (lo, hi),
                              math.nan, time.perf_counter() - t0, solves,
                              None)
    return BaselineResult('optimal', hi, (lo, hi), math.nan,
                          time.perf_counter() - t0, solves,
                          best.x * spec.input_limit)


def minimax(spec: DesignSpec, samples: Sequence[Mapping[str, float]],
            options: SolverOptions = SolverOptions()) -> BaselineResult:
    """
    Solve the minimax LP (Eqs. 28-52) in the condensed form.

    Parameters
    ----------
    spec : DesignSpec
        A minimax spec (final time, eps, kp).
    samples : sequence of mapping
        Sampled parameter values.
    options : SolverOptions
        HiGHS settings.

    Returns
    -------
    BaselineResult

    """
    t0 = time.perf_counter()
    opts = spec.design
    N = opts.intervals
    tf = float(opts.final_time)
    plant = spec.plant
    r = plant.state_dim
    n = plant.n
    x0 = spec.move.state('start')
    b = LPBuilder()
    u = b.add_columns('u', N, -1.0, 1.0)
    F = b.add_columns('F', 1, 0.0, INF, cost=1.0).start
    phi = (2 * np.arange(opts.polygon_sides) + 1) * np.pi / \
        opts.polygon_sides
    for s, values in enumerate(samples):
        A, B = plant.state_space(values)
        G, H = zoh(A, B * spec.input_limit, tf / N)
        imp = impulse_rows(G, H, N)
        for c in spec.constraints:
            M = _toeplitz_rows(imp @ c.row)
            rr, cc = np.nonzero(M)
            off = float(c.row @ x0)
            for sign, lo, up in ((-1.0, -INF, -off), (1.0, -off, INF)):
                b.add_rows(f'objective[{s}:{c.name}]', N,
                           np.r_[rr, np.arange(N)],
                           np.r_[u.start + cc, np.full(N, F)],
                           np.r_[M[rr, cc], np.full(N, sign * c.bound)],
                           lo, up)
        # residual energy polygon of each mode (Eqs. 43-51)
        modes = plant.modes(values)
        Vinv = modes.shapes.T @ plant.mass
        final = imp[::-1].T                # x_N - x_0 = final @ u
        target = spec.move.end - spec.move.start
        for i in range(n):
            omega = math.sqrt(opts.pseudo_spring) if modes.rigid[i] \
                else modes.frequencies[i]
            pos = Vinv[i] @ final[:n]       # eta_i(tf) per input
            vel = Vinv[i] @ final[n:r]
            eta_f = Vinv[i] @ target
            for ph in phi:
                row = (math.cos(ph) * vel + math.sin(ph) * omega * pos) \
                    / math.sqrt(2)
                rhs = opts.energy_tolerance * math.cos(
                    math.pi / opts.polygon_sides) + math.sin(ph) * omega * \
                    eta_f / math.sqrt(2)
                b.add_rows(f'energy[{s}:{i}]', 1, np.zeros(N, int),
                           u.start + np.arange(N), row, -INF, rhs)
    sol = solve_lp(b.build(), options)
    seconds = time.perf_counter() - t0
    if not sol.ok:
        return BaselineResult(sol.status, math.nan, (tf, tf), math.nan,
                              seconds, 1, None)
    return BaselineResult('optimal', tf, (tf, tf), float(sol.x[F]), seconds,
                          1, sol.x[u] * spec.input_limit)
