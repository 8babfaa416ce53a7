"""
De-chattering: the holding input on arcs where an output limit is active.

While an output limit is active the LP input chatters between intervals
(the switch times of the continuous solution fall between samples).  The
paper replaces it on those arcs by the coasting force ``u = k (1 + m1/m2)
delta``.  In general, for an output ``y = L x`` of relative degree ``d``
(``L A^j B = 0`` for ``j < d - 1``), the input that holds ``y`` constant is
``u = -(L A^d x) / (L A^(d-1) B)``; for the two-mass deflection this is the
paper's constant.  Here it is evaluated along the LP trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import scipy.signal

from .discrete import simulate_samples, zoh
from .evaluate import evaluate, Evaluation, profile_states
from .force_profile import Profile
from .spec import DesignSpec


@dataclass(frozen=True)
class CoastArc:
    """
    An arc of intervals on which an output limit is active.

    Attributes
    ----------
    constraint : str
    start, stop : int
        Intervals ``start .. stop-1`` (force samples replaced).
    level : float
        The output value held (output units).
    force : tuple of float
        Holding force on each interval (N).

    """

    constraint: str
    start: int
    stop: int
    level: float
    force: tuple[float, ...]

    @property
    def length(self) -> int:
        """Return the number of intervals."""
        return self.stop - self.start


@dataclass(frozen=True, eq=False)
class Dechattered:
    """
    The post-processed profile and the response before and after.

    Attributes
    ----------
    profile : Profile
        Profile with the holding input on the coast arcs.
    arcs : tuple of CoastArc
    before, after : Evaluation
        Figures of the original and the post-processed profile on the
        plant the arcs were found on.
    message : str
        What was done, or why nothing was.

    """

    profile: Profile
    arcs: tuple[CoastArc, ...]
    before: Evaluation
    after: Evaluation
    message: str


def holding_gain(A: np.ndarray, B: np.ndarray, row: np.ndarray
                 ) -> tuple[np.ndarray | None, int]:
    """
    State feedback that holds ``row . x`` constant.

    Returns
    -------
    gain : ndarray, shape (r,), or None
        ``u = gain . x``; None if the input does not reach the output.
    degree : int
        Relative degree of the output (0 if unreachable).

    """
    r = A.shape[0]
    c = np.asarray(row, float)
    scale = np.abs(c).max()
    for d in range(1, r + 1):
        cb = float(c @ B)
        if abs(cb) > 1e-12 * scale * max(1.0, np.abs(B).max()):
            return -(c @ A) / cb, d
        c = c @ A
        scale = max(np.abs(c).max(), 1e-300)
    return None, 0


def dechatter(spec: DesignSpec, profile: Profile,
              values: Mapping[str, float] | None = None,
              levels: Mapping[str, tuple[float, float]] | None = None,
              models: Sequence[tuple[np.ndarray, np.ndarray,
                                     np.ndarray]] | None = None,
              tolerance: float = 1e-6, reach: float = 1e-3,
              min_length: int = 3) -> Dechattered:
    """
    Replace the input on active-limit arcs by the holding input.

    On each arc the first interval brings the output's rate to zero, the
    following ones apply the holding feedback, and then the least change of
    the arc's forces (minimum norm) restores, at the arc's end, the state
    the LP trajectory has there in every model of ``models``.  The LP's
    forces after the arc therefore meet exactly the state they were
    designed for: the terminal state, the sensitivities (robust) and the
    residual energies at every sample (minimax) are those of the LP answer.

    Parameters
    ----------
    spec : DesignSpec
        The design spec (plant, move, constraints).
    profile : Profile
        The LP's profile.
    values : mapping, optional
        Plant parameters the arcs are sought on (nominal by default; the
        worst-case sample for minimax).
    levels : mapping of str to (lower, upper), optional
        Output levels that count as active (default: each constraint's
        limits; for minimax ``+-F * bound``).
    tolerance : float
        A sample within ``tolerance * bound`` of the extreme output is on
        the arc.
    reach : float
        The extreme counts as reaching a level within ``reach * bound``.
    models : sequence of (A, B, x0), optional
        Continuous models whose state is restored at each arc's end
        (default: the plant at ``values``).  The robust design passes the
        plant with its sensitivity states, the minimax design every sampled
        plant.
    min_length : int
        Shortest arc (intervals) that is replaced.

    Returns
    -------
    Dechattered

    """
    plant = spec.plant
    A, B = plant.state_space(values)
    G, H = zoh(A, B, profile.sample_time)
    x0 = spec.move.state('start')
    X = profile_states(plant, profile, values, x0)
    found = []
    skipped: list[str] = []
    for c in spec.constraints:
        lo, up = (levels or {}).get(c.name, (c.lower, c.upper))
        gain, degree = holding_gain(A, B, c.row)
        if gain is None:
            skipped.append(f'{c.name}: the force does not reach this output')
            continue
        y = X @ c.row
        bound = max(abs(lo), abs(up))
        for level, extreme in ((up, y.max()), (lo, y.min())):
            # the limit is reached if the extreme sample is near it; the
            # arc is where samples sit at that extreme (an LP vertex holds
            # them there to rounding, a scaled answer a little inside)
            if abs(extreme - level) > reach * bound:
                continue
            at = np.abs(y - extreme) <= tolerance * bound
            on = at[:-1] & at[1:]           # interval k has both ends active
            for start, stop in _runs(on):
                if stop - start >= min_length:
                    found.append((int(start), int(stop), c, gain, degree,
                                  float(extreme)))
    found.sort(key=lambda a: a[0])
    ts = profile.sample_time
    models = models or [(A, B, x0)]
    disc = [zoh(Am, Bm, ts) for Am, Bm, _ in models]
    lp_states = [simulate_samples(Gm, Hm, profile.values, xm)
                 for (Gm, Hm), (_, _, xm) in zip(disc, models)]
    u = profile.values.copy()
    arcs: list[CoastArc] = []
    k = 0
    for start, stop, c, gain, degree, level in found:
        if start < k:
            skipped.append(f'{c.name}: arc at interval {start} overlaps '
                           'another')
            continue
        # before the arc the profile is the LP's (earlier arcs end on the
        # LP trajectory), so the arc starts from the LP state
        hold = _hold(G, H, A, c.row, gain, degree, X[start], stop - start,
                     spec.input_limit)
        hold, note = _match_exit(disc, lp_states, start, stop, hold,
                                 spec.input_limit,
                                 (G, H, X[start], c.row,
                                  X[start + 1:stop + 1] @ c.row))
        if note:
            # the LP's forces stay on this arc
            skipped.append(f'{c.name}: arc at {start * ts:.3f} s kept: '
                           f'{note}')
            continue
        u[start:stop] = hold
        k = stop
        arcs.append(CoastArc(c.name, start, stop, level,
                             tuple(map(float, hold))))
    new = Profile(profile.sample_time, u)
    before = evaluate(spec, profile, values)
    after = evaluate(spec, new, values) if arcs else before
    if arcs:
        total = sum(a.length for a in arcs)
        message = (f'{len(arcs)} of {len(found)} active-limit arc(s), '
                   f'{total} intervals, replaced by the holding input')
    elif found:
        message = f'none of {len(found)} active-limit arc(s) replaced'
    else:
        message = 'no active-limit arc of at least ' \
                  f'{min_length} intervals'
    if skipped:
        message += '; ' + '; '.join(skipped)
    return Dechattered(profile=new, arcs=tuple(arcs), before=before,
                       after=after, message=message)


def _hold(G: np.ndarray, H: np.ndarray, A: np.ndarray, row: np.ndarray,
          gain: np.ndarray, degree: int, x: np.ndarray, count: int,
          u_max: float) -> np.ndarray:
    """
    Compute the holding forces on one arc, starting from state ``x``.

    The discrete LP trajectory reaches the arc with the output's rate not
    quite zero (it alternates with the chatter), so holding from there
    would drift: the first interval sets the rate of the output's highest
    free derivative to zero, the others apply ``u = gain . x`` on the
    simulated state.
    """
    rate = row @ np.linalg.matrix_power(A, degree - 1) if degree > 1 \
        else None
    out = np.empty(count)
    for j in range(count):
        if rate is not None and j == 0 and count >= 3:
            out[j] = -(rate @ (G @ x)) / (rate @ H)
        else:
            out[j] = gain @ x
        out[j] = min(max(out[j], -u_max), u_max)
        x = G @ x + H * out[j]
    return out


def _match_exit(disc: Sequence[tuple[np.ndarray, np.ndarray]],
                lp_states: Sequence[np.ndarray], start: int, stop: int,
                hold: np.ndarray, u_max: float, primary: tuple
                ) -> tuple[np.ndarray, str]:
    """
    Add the change to ``hold`` that lands every model on the LP trajectory.

    Among smooth changes ``du`` of the arc's forces (all but the first
    interval; a cosine series with at most a third as many terms as
    intervals, so the chatter cannot come back) that give
    ``x_m(stop) = X_m[stop]`` in every model m, take the one that best
    trades the held output's distance from the LP's at the arc's samples
    against the size of the change.

    Parameters
    ----------
    disc : sequence of (G, H)
        Discrete models.
    lp_states : sequence of ndarray
        The LP trajectory in each model, shape (N + 1, r_m).
    start, stop : int
        The arc's intervals.
    hold : ndarray
        Holding forces on the arc.
    u_max : float
        Force limit.
    primary : tuple
        ``(G, H, x_start, row, y_lp)`` of the plant the arc was found on:
        the held output and its LP values at samples start+1 .. stop.

    Returns
    -------
    forces : ndarray
    note : str
        Empty if the arc can be replaced, else why not.

    """
    count = stop - start
    equations = sum(G.shape[0] for G, _ in disc)
    # the correction spreads over the whole arc after its first interval:
    # squeezed into the arc's end it has to chatter (the LP leaves the arc
    # with the output's rate at its chatter phase)
    free = np.arange(1, count) if count > 1 else np.arange(count)
    blocks, rhs = [], []
    for (G, H), X in zip(disc, lp_states):
        x = X[start].copy()
        for v in hold:
            x = G @ x + H * v
        # column j: effect at the arc end of a unit change on interval j
        cols = np.empty((G.shape[0], count))
        v = H.copy()
        for j in range(count - 1, -1, -1):
            cols[:, j] = v
            v = G @ v
        scale = np.maximum(np.abs(X[stop]), np.abs(cols).max(axis=1))
        scale = np.where(scale > 0, scale, 1.0)
        blocks.append(cols[:, free] / scale[:, None])
        rhs.append((X[stop] - x) / scale)
    m = free.size
    terms = max(1, min(equations + 8, m // 3))
    basis = np.cos(np.pi * np.outer(np.arange(m) + 0.5, np.arange(terms))
                   / m)
    E = np.vstack(blocks) @ basis
    b = np.concatenate(rhs)
    c0, *_ = np.linalg.lstsq(E, b, rcond=1e-12)
    # output deviation on the arc: y = y_hold + T du (impulse responses)
    G, H, x, row, y_lp = primary
    y_hold = np.empty(count)
    h = np.empty(count)
    v = H.copy()
    for k in range(count):
        x = G @ x + H * hold[k]
        y_hold[k] = row @ x
        h[k] = row @ v
        v = G @ v
    # T = (lower-triangular Toeplitz of h on the free intervals) @ basis,
    # as convolutions: O(terms count log count), never a count^2 matrix
    placed = np.zeros((count, basis.shape[1]))
    placed[free] = basis
    T = scipy.signal.fftconvolve(h[:, None], placed, axes=0)[:count]
    _, s, vt = np.linalg.svd(E)
    rank = int(np.sum(s > 1e-12 * s[0])) if s.size else 0
    Z = vt[rank:].T                                  # null space of E
    d = y_lp - y_hold - T @ c0
    # trade the output's distance from the LP's (1e-4 of its level) against
    # the size of the correction (1e-2 of input_limit)
    bound = max(np.abs(y_lp).max(), 1e-300)
    wy, wu = 1.0 / (1e-4 * bound), 1.0 / (1e-2 * u_max)
    A_ls = np.vstack([wy * (T @ Z), wu * (basis @ Z)])
    b_ls = np.concatenate([wy * d, -wu * (basis @ c0)])
    z, *_ = np.linalg.lstsq(A_ls, b_ls, rcond=None)
    coef = c0 + Z @ z
    out = hold.copy()
    out[free] += basis @ coef
    notes = []
    miss = float(np.abs(E @ coef - b).max(initial=0.0))
    if miss > 1e-9:
        notes.append(f'exit state matched to {miss:.1e} only')
    if np.abs(out).max() > u_max:
        notes.append('the correction would exceed input_limit')
    drift = float(np.abs(y_hold + T @ coef - y_lp).max())
    if drift > 1e-3 * bound:
        notes.append(f'the held output would leave the arc by '
                     f'{drift / bound:.1e} of its level')
    return out, '; '.join(notes)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (start, stop) pairs."""
    m = np.concatenate([[False], mask, [False]]).astype(int)
    d = np.diff(m)
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]))


def arcs_summary(arcs: Sequence[CoastArc], sample_time: float) -> list[dict]:
    """Plain-data description of coast arcs (times in s)."""
    return [{'constraint': a.constraint, 'start_time': a.start * sample_time,
             'end_time': a.stop * sample_time, 'level': a.level,
             'mean_force': float(np.mean(a.force))} for a in arcs]
