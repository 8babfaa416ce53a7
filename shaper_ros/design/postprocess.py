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

from .discrete import simulate_samples, zoh
from .evaluate import evaluate, Evaluation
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
              tolerance: float = 1e-6, reach: float = 1e-3,
              min_length: int = 3) -> Dechattered:
    """
    Replace the input on active-limit arcs by the holding input.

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
    X = simulate_samples(G, H, profile.values, x0)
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
    u = profile.values.copy()
    arcs: list[CoastArc] = []
    x = x0.copy()
    k = 0
    for start, stop, c, gain, degree, level in found:
        if start < k:
            skipped.append(f'{c.name}: arc at interval {start} overlaps '
                           'another')
            continue
        for j in range(k, start):
            x = G @ x + H * u[j]
        hold = _hold(G, H, A, c.row, gain, degree, x, X[stop],
                     stop - start, spec.input_limit)
        u[start:stop] = hold
        for j in range(start, stop):
            x = G @ x + H * u[j]
        k = stop
        arcs.append(CoastArc(c.name, start, stop, level,
                             tuple(map(float, hold))))
    new = Profile(profile.sample_time, u)
    before = evaluate(spec, profile, values)
    after = evaluate(spec, new, values) if arcs else before
    if arcs:
        total = sum(a.length for a in arcs)
        message = (f'{len(arcs)} coast arc(s), {total} intervals replaced by '
                   'the holding input')
    else:
        message = 'no active-limit arc of at least ' \
                  f'{min_length} intervals'
    if skipped:
        message += '; ' + '; '.join(skipped)
    return Dechattered(profile=new, arcs=tuple(arcs), before=before,
                       after=after, message=message)


def _hold(G: np.ndarray, H: np.ndarray, A: np.ndarray, row: np.ndarray,
          gain: np.ndarray, degree: int, x: np.ndarray, x_exit: np.ndarray,
          count: int, u_max: float) -> np.ndarray:
    """
    Compute the forces on one arc, starting from state ``x``.

    The discrete LP trajectory reaches the arc with the output's derivatives
    not quite zero (they alternate with the chatter), so holding from there
    would drift.  The first interval sets the output's highest free
    derivative to zero, the inner ones apply the holding feedback
    ``u = gain . x`` on the simulated state, and the last one restores the
    derivative the LP trajectory has at the arc's end, so the LP's forces
    after the arc meet the state they were designed for.
    """
    rate = row @ np.linalg.matrix_power(A, degree - 1) if degree > 1 \
        else None
    out = np.empty(count)
    for j in range(count):
        if rate is not None and count >= 3 and j in (0, count - 1):
            want = 0.0 if j == 0 else float(rate @ x_exit)
            out[j] = (want - rate @ (G @ x)) / (rate @ H)
        else:
            out[j] = gain @ x
        out[j] = min(max(out[j], -u_max), u_max)
        x = G @ x + H * out[j]
    return out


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
