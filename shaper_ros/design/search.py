"""
Numerics of the final-time search: trial points, bracket, prediction, levels.

The time-optimal design looks for the smallest final time tf at which the
move can be made.  The caller supplies gamma(tf), how large a fraction of
the move can be made in tf under all limits: tf is feasible iff
gamma >= 1.  ``log gamma`` is smooth in ``s = log tf``, so a safeguarded
secant on s finds the crossing in a few evaluations (:func:`bracket`).

The search runs on a ladder of resolutions N (:func:`resolution_levels`):
each coarse level's root predicts the next one's (:func:`predict_root`),
so the finest, costliest level typically needs two to four evaluations.

Nothing here builds or solves an LP: gamma comes as a callable, everything
else as numbers, so these functions are tested on synthetic gamma.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, NamedTuple, Sequence

# gamma(tf) -> (gamma, ok, payload): ``ok`` False stops the search and
# hands ``payload`` back as the failure.
Gamma = Callable[[float], tuple[float, bool, Any]]

# The ladder: ratio between levels, fewest intervals of the coarsest, and N
# from which the level just below the finest is N/3.
LEVEL_RATIO = 6
MIN_LEVEL = 24
CLOSE_LEVEL = 1000
# Coarsest level: at least this many intervals per radian that the fastest
# mode turns through in the guessed final time (about 9 per period).
INTERVALS_PER_RADIAN = 1.5
# Order p of the convergence tf*(N) = tf* + c N^-p of the discrete optimum,
# measured on the paper's benchmark between N = 250 and 2000, and the
# change of log tf* between levels below which it applies.
CONVERGENCE_ORDER = 1.3
ASYMPTOTIC_CHANGE = 1e-3
# The search gives up this far (in log tf) from its start without a
# crossing of gamma = 1.
GIVE_UP = 12.0
# A coarse level (``predict``) stops at a point this close to the root (in
# log tf, by its g and the slope) and predicts the root by the secant or
# inverse quadratic through the points nearest it: a step this short is
# accurate to about its square (the paper's N = 83 level: its third trial
# 2.1e-3 from the root predicts it to 2e-5, where a fourth trial was
# spent; the next level's root is 9e-5 away).
PREDICT_REACH = 5e-3


@dataclass
class TrialPoint:
    """
    One evaluation of gamma, in logarithms.

    Attributes
    ----------
    s : float
        log tf.
    g : float
        log gamma(tf): >= 0 where tf is feasible.
    gamma : float
        gamma(tf) itself.
    payload : Any
        What the gamma callable returned with it.

    """

    s: float
    g: float
    gamma: float
    payload: Any


class Bracket(NamedTuple):
    """
    The outcome of :func:`bracket`.

    Attributes
    ----------
    lo : TrialPoint or None
        Largest s tried with gamma < 1.
    hi : TrialPoint or None
        Smallest s tried with gamma >= 1.
    slope : float
        Last secant slope d log gamma / d log tf (for the next level).
    failure : Any
        None, or the payload of the evaluation that failed.
    root : float or None
        With ``predict`` and both ends: the estimated root (log tf)
        (:func:`root_estimate`); else None.

    """

    lo: TrialPoint | None
    hi: TrialPoint | None
    slope: float
    failure: Any
    root: float | None = None


def secant_root(lo: TrialPoint, hi: TrialPoint) -> float:
    """
    Return the s where the secant through ``lo`` and ``hi`` crosses g = 0.

    Parameters
    ----------
    lo, hi : TrialPoint
        Two points with different g.

    Returns
    -------
    float
        The estimated log tf of gamma = 1.

    """
    return lo.s - lo.g * (hi.s - lo.s) / (hi.g - lo.g)


def _inverse_quadratic(points: Sequence[TrialPoint]) -> float | None:
    """
    Return the s at g = 0 of the polynomial s(g) through the points.

    Two points: the secant; three: inverse quadratic interpolation.  None
    with fewer points or equal g.
    """
    if len(points) < 2 or len({p.g for p in points}) < len(points):
        return None
    est = 0.0
    for a in points:
        term = a.s
        for b in points:
            if b is not a:
                term *= b.g / (b.g - a.g)
        est += term
    return est


def root_estimate(lo: TrialPoint, hi: TrialPoint,
                  near: Sequence[TrialPoint] = ()) -> float:
    """
    Return the estimated root (log tf) inside the bracket [lo, hi].

    The inverse quadratic through the three points of ``near`` closest to
    the root (by |g|), or the secant through the two closest, where it
    falls inside the bracket; else the secant through the ends.
    """
    close = sorted(near, key=lambda p: abs(p.g))[:3]
    for guess in (_inverse_quadratic(close), _inverse_quadratic(
            close[:2])):
        if guess is not None and lo.s < guess < hi.s:
            return guess
    return secant_root(lo, hi)


def next_trial(lo: TrialPoint | None, hi: TrialPoint | None, slope: float,
               tol: float, stalled: bool,
               near: Sequence[TrialPoint] = ()) -> float:
    """
    Return the next log tf to try.

    With both ends, aim just past the estimated root (by tol/3) on the side
    that lets one more evaluation close the bracket, kept
    ``min(5 % of the width, tol/3)`` inside it; bisect when steps stall
    or g is equal at both ends.  The estimate is the inverse quadratic
    through the three points of ``near`` closest to the root (or the
    secant through the two closest) when it falls inside the bracket, else
    the secant through the ends.  With one end, step along ``slope`` to
    just past the estimated root, by at least tol/2 and at most 1 (a
    factor e in tf).

    Parameters
    ----------
    lo, hi : TrialPoint or None
        The ends found so far (at least one).
    slope : float
        Estimate of d log gamma / d log tf (> 0).
    tol : float
        Width of log tf that closes the bracket.
    stalled : bool
        The last steps did not halve the bracket.
    near : sequence of TrialPoint, optional
        The points tried so far.

    Returns
    -------
    float

    """
    if lo is not None and hi is not None:
        width = hi.s - lo.s
        if stalled or hi.g == lo.g:
            return lo.s + 0.5 * width
        est = root_estimate(lo, hi, near)
        if hi.s - (est - tol / 3) <= tol:
            trial = est - tol / 3
        elif (est + tol / 3) - lo.s <= tol:
            trial = est + tol / 3
        else:
            trial = est
        margin = min(0.05 * width, tol / 3)
        return min(max(trial, lo.s + margin), hi.s - margin)
    if lo is not None:
        est = lo.s - lo.g / slope
        return min(max(est + tol / 3, lo.s + tol / 2), lo.s + 1.0)
    est = hi.s - hi.g / slope
    return max(min(est - tol / 3, hi.s - tol / 2), hi.s - 1.0)


def bracket(gamma: Gamma, s0: float, slope: float, tol: float,
            max_evals: int = 60, straddle: bool = False,
            predict: bool = False, low_end: bool = False,
            known: Sequence[TrialPoint] = ()) -> Bracket:
    """
    Find lo (gamma < 1) and hi (gamma >= 1) with hi.s - lo.s <= tol.

    With ``straddle`` (a good prediction ``s0`` of the root, from coarser
    levels) the first trial is ``s0 + tol/3``, and the second ``s0 -
    tol/3`` unless the first one's g and ``slope`` put the root below it:
    two evaluations close the bracket when the prediction is within tol/3,
    and a prediction further off costs no evaluation on the wrong side.

    Parameters
    ----------
    gamma : callable
        ``gamma(tf) -> (gamma, ok, payload)``.
    s0 : float
        First log tf to try (or the predicted root, with ``straddle``).
    slope : float
        Estimate of d log gamma / d log tf (> 0) for the first step; while
        only one end is known, the later steps follow the secant of the
        last two trials.
    tol : float
        Largest width of the bracket in log tf (relative width in tf).
    max_evals : int, optional
        Most evaluations of ``gamma``.
    straddle : bool, optional
        Start on both sides of ``s0``.
    predict : bool, optional
        Only the root's position is wanted (a coarse level of the ladder):
        stop, with both ends known, at a point whose ``|g| / slope`` is at
        most ``max(tol / 3, PREDICT_REACH)``, however wide the bracket,
        with the estimated root in ``root``.
    low_end : bool, optional
        Only ``lo`` is wanted within ``tol`` of the root (a stricter
        search follows, whose feasible trials are feasible here too):
        stop, with both ends known, where the estimated root (in
        ``root``) is at most ``tol / 2`` above ``lo``.
    known : sequence of TrialPoint, optional
        Points of this gamma evaluated already: with both ends among them
        the search goes on from their bracket (``s0`` unused).

    Returns
    -------
    Bracket
        ``lo`` or ``hi`` is None when gamma did not cross 1 within
        ``max_evals`` evaluations; the width exceeds ``tol`` only when
        ``max_evals`` ran out, with ``predict`` or with ``low_end``.

    """
    lo = max((p for p in known if p.g < 0), key=lambda p: p.s,
             default=None)
    hi = min((p for p in known if p.g >= 0), key=lambda p: p.s,
             default=None)
    tried: list[TrialPoint] = list(known)
    if lo is not None and hi is not None:
        s = next_trial(lo, hi, slope, tol, False, tried)
        straddle = False
    else:
        s = s0 + tol / 3 if straddle else s0
    widths: list[float] = []
    for count in range(max_evals):
        value, ok, payload = gamma(math.exp(s))
        if not ok:
            return Bracket(lo, hi, slope, payload)
        g = math.log(max(value, 1e-300))
        p = TrialPoint(s, g, value, payload)
        if tried and (lo is None or hi is None) and \
                (g >= 0) == (tried[-1].g >= 0) and s != tried[-1].s:
            # one end so far: the secant of the last two trials is the
            # slope to step along (a given slope creeps where log gamma is
            # flatter, overshoots where it is steeper)
            step = (g - tried[-1].g) / (s - tried[-1].s)
            if 0.0 < step < math.inf:
                slope = step
        tried.append(p)
        if g >= 0:
            hi = p if hi is None or s < hi.s else hi
        else:
            lo = p if lo is None or s > lo.s else lo
        if lo is not None and hi is not None:
            width = hi.s - lo.s
            if width <= tol:
                return Bracket(lo, hi, slope, None, root_estimate(
                    lo, hi, tried) if predict else None)
            if hi.g > lo.g:
                slope = (hi.g - lo.g) / width
            widths.append(width)
        stalled = len(widths) >= 3 and widths[-1] > 0.5 * widths[-3]
        if stalled:
            widths.clear()
        if predict and lo is not None and hi is not None and \
                abs(g) <= slope * max(tol / 3, PREDICT_REACH):
            # a point this close to the root pins it for a prediction
            return Bracket(lo, hi, slope, None,
                           root_estimate(lo, hi, tried))
        if low_end and lo is not None and hi is not None:
            est = root_estimate(lo, hi, tried)
            if est <= lo.s + tol / 2:
                return Bracket(lo, hi, slope, None, est)
        if straddle and count == 0 and hi is not None and \
                hi.s - hi.g / slope >= s0 - tol / 3:
            # the slope puts the root inside the straddle: its other side
            s = s0 - tol / 3
            continue
        s = next_trial(lo, hi, slope, tol, stalled, tried)
        if low_end and lo is not None and hi is not None and not stalled:
            # aim just below the root: the trial that ends the search
            width = hi.s - lo.s
            margin = min(0.05 * width, tol / 3)
            s = min(max(root_estimate(lo, hi, tried) - tol / 3,
                        lo.s + margin), hi.s - margin)
        # give up 12 (a factor e^12 in tf) from the start: upward while
        # every trial was infeasible, downward while every one was feasible
        if (hi is None and s > s0 + GIVE_UP) or \
                (lo is None and s < s0 - GIVE_UP):
            break
    return Bracket(lo, hi, slope, None)


def integer_bracket(gamma: Gamma, n0: int, slope: float,
                    max_evals: int = 40, n_max: int = 200000
                    ) -> tuple[tuple | None, tuple | None, Any]:
    """
    Find the smallest integer n with gamma(n) >= 1, given gamma(n0).

    For a fixed sample time the final time is n Ts; feasibility is
    monotone in n (a feasible profile of n samples, preceded by a sample
    at rest, is one of n + 1).  Secant steps on log gamma against log n,
    then bisection, until ``hi = lo + 1``.

    Parameters
    ----------
    gamma : callable
        ``gamma(n) -> (gamma, ok, payload)``.
    n0 : int
        First n to try (>= 1).
    slope : float
        Estimate of d log gamma / d log n (> 0).
    max_evals : int
        Most evaluations.
    n_max : int
        Largest n tried.

    Returns
    -------
    lo, hi : (n, gamma, payload) or None
        Largest infeasible and smallest feasible n found; hi = lo + 1 on
        success.
    failure : Any
        None, or the payload of an evaluation that failed.

    """
    lo = hi = None
    n = max(int(n0), 1)
    widths: list[int] = []
    for _ in range(max_evals):
        value, ok, payload = gamma(n)
        if not ok:
            return lo, hi, payload
        if value >= 1.0:
            hi = (n, value, payload) if hi is None or n < hi[0] else hi
        else:
            lo = (n, value, payload) if lo is None or n > lo[0] else lo
        if lo is not None and hi is not None:
            width = hi[0] - lo[0]
            if width <= 1:
                return lo, hi, None
            widths.append(width)
            gl, gh = math.log(max(lo[1], 1e-300)), math.log(hi[1])
            sl, sh = math.log(lo[0]), math.log(hi[0])
            if gh > gl and not (len(widths) >= 3
                                and widths[-1] > widths[-3] // 2):
                # just above the secant root: one more trial may close it
                m = int(math.ceil(math.exp(sl - gl * (sh - sl) / (gh - gl))
                                  + 1e-9))
            else:
                m = (lo[0] + hi[0]) // 2
            n = min(max(m, lo[0] + 1), hi[0] - 1)
            continue
        point = lo if hi is None else hi
        if (hi is None and point[0] >= n_max) or \
                (lo is None and point[0] <= 1):
            break
        g = math.log(max(point[1], 1e-300))
        m = point[0] * math.exp(min(max(-g / slope, -1.0), 1.0))
        if hi is None:
            n = max(int(math.ceil(m * (1 + 1e-6))), point[0] + 1)
        else:
            n = min(int(math.floor(m * (1 - 1e-6))), point[0] - 1)
        n = min(max(n, 1), n_max)
    return lo, hi, None


def predict_root(roots: Sequence[tuple[int, float]], n: int,
                 fallback: float) -> float:
    """
    Predict log tf* at N = n from the roots of coarser levels.

    The discrete optimum converges like ``tf*(N) = tf* + c N^-p``; with two
    coarser roots that differ by at most ``ASYMPTOTIC_CHANGE`` this
    extrapolates (in log tf) with p = ``CONVERGENCE_ORDER``.  The
    prediction only places the first trials; the bracket is certified by
    the evaluations.

    Parameters
    ----------
    roots : sequence of (int, float)
        (N, log tf*) of the levels done, coarsest first.
    n : int
        N of the next level.
    fallback : float
        Returned when there are no roots yet.

    Returns
    -------
    float
        The extrapolation; the last root when there is only one or the
        last two are not yet in the asymptotic regime.

    """
    if not roots:
        return fallback
    (n1, r1), (n2, r2) = roots[-2] if len(roots) > 1 else roots[-1], \
        roots[-1]
    if n1 == n2 or abs(r1 - r2) > ASYMPTOTIC_CHANGE:
        return r2
    p = CONVERGENCE_ORDER
    c = (r1 - r2) / (n1 ** -p - n2 ** -p)
    return r2 + c * (n ** -p - n2 ** -p)


def resolution_levels(intervals: int, omega: float, guess: float
                      ) -> list[int]:
    """
    Return the resolutions of the search ladder, coarsest first.

    The finest level is ``intervals``.  For ``intervals >= CLOSE_LEVEL``
    the level below it is ``intervals // 3``: its root predicts the finest
    one's within the tolerance, so the costly finest level needs only the
    two evaluations that straddle the prediction.  Below that, each level
    is the next finer one ``// LEVEL_RATIO``.  No level is below the
    floor ``max(MIN_LEVEL, ceil(INTERVALS_PER_RADIAN omega guess))``
    (except ``intervals`` itself).

    Parameters
    ----------
    intervals : int
        N of the design.
    omega : float
        Highest natural frequency of the plant (rad/s).
    guess : float
        Estimate of the final time (s), e.g. the rigid-body time.

    Returns
    -------
    list of int

    """
    floor = max(MIN_LEVEL,
                int(math.ceil(INTERVALS_PER_RADIAN * omega * guess)))
    levels = [intervals]
    if intervals >= CLOSE_LEVEL and intervals // 3 >= floor:
        levels.insert(0, intervals // 3)
    while levels[0] // LEVEL_RATIO >= floor:
        levels.insert(0, levels[0] // LEVEL_RATIO)
    return levels


__all__ = ['Gamma', 'TrialPoint', 'Bracket', 'PREDICT_REACH',
           'secant_root', 'root_estimate', 'next_trial',
           'bracket', 'integer_bracket', 'predict_root', 'resolution_levels',
           'GIVE_UP']
