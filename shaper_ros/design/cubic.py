"""
The extremes of cubic Hermite interpolants on their intervals, exactly.

A cubic given by its values and slopes at the ends of [0, 1] takes its
largest and smallest values at an end or where its derivative, a
quadratic, vanishes: the ends and the real roots in [0, 1] are the only
candidates (:mod:`~shaper_ros.design.continuous` bounds outputs with
them).
"""

from __future__ import annotations

import numpy as np


def cubic_extrema(y0, y1, g0, g1):
    """
    Return the extremes over s in [0, 1] of a cubic given at its ends.

    Values y0, y1 and slopes g0, g1 (per unit s) at the ends; arrays of one
    shape.

    Returns
    -------
    top, s_top, bottom, s_bottom : ndarray
        Largest and smallest value and where (s in [0, 1]).

    """
    a1 = g0
    a2 = 3.0 * (y1 - y0) - 2.0 * g0 - g1
    a3 = 2.0 * (y0 - y1) + g0 + g1
    # the ends: s = 1 evaluated as the polynomial
    end = y0 + (a1 + (a2 + a3))
    up, down = end > y0, end < y0
    top, s_top = np.where(up, end, y0), up.astype(float)
    bot, s_bot = np.where(down, end, y0), down.astype(float)
    # p'(s) has no root in [0, 1] where its Bernstein coefficients g0,
    # g0 + a2 and g1 share one strict sign (to rounding, as everything
    # here): the ends decide there, the roots are found for the rest
    b1 = a1 + a2
    lo = np.minimum(np.minimum(g0, b1), g1)
    hi = np.maximum(np.maximum(g0, b1), g1)
    idx = np.flatnonzero(~((lo > 0) | (hi < 0)))
    if not idx.size:
        return top, s_top, bot, s_bot
    a1, a2, a3, y0 = (x.ravel()[idx] for x in (a1, a2, a3, y0))
    t, st, b, sb = (x.ravel()[idx] for x in (top, s_top, bot, s_bot))
    # p'(s) = a1 + 2 a2 s + 3 a3 s^2: roots by the stable formula
    qa, qb, qc = 3.0 * a3, 2.0 * a2, a1
    with np.errstate(divide='ignore', invalid='ignore'):
        disc = qb * qb - 4.0 * qa * qc
        root = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (qb + np.where(qb >= 0, root, -root))
        r1 = np.where(qa != 0, q / qa, np.where(qb != 0, -qc / qb, 0.0))
        r2 = np.where(q != 0, qc / q, 0.0)
    real = disc >= 0
    # candidates: the ends and the real roots in [0, 1]; the first largest
    # (smallest) wins, as argmax would pick it
    for r in (r1, r2):
        c = np.where(real, np.fmin(np.fmax(r, 0.0), 1.0), 0.0)
        v = y0 + c * (a1 + c * (a2 + c * a3))
        up, down = v > t, v < b
        t, st = np.where(up, v, t), np.where(up, c, st)
        b, sb = np.where(down, v, b), np.where(down, c, sb)
    for x, part in ((top, t), (s_top, st), (bot, b), (s_bot, sb)):
        x.reshape(-1)[idx] = part
    return top, s_top, bot, s_bot


__all__ = ['cubic_extrema']
