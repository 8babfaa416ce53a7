"""
Rigorous continuous-time bounds of linear outputs under a held input.

On an interval of length h where the input is held at ``u``, the state of
``xdot = A x + B u`` is smooth and so is an output ``y(t) = c x(t)``.  For
each interval, :func:`output_bounds` returns numbers ``upper >= max y`` and
``lower <= min y`` over the whole closed interval, within a requested
tolerance of the true extremes.

Why they are bounds
-------------------
Let ``p`` be the cubic Hermite interpolant of ``y`` on ``[0, h]``: it takes
the exact values and slopes ``y(0), y'(0), y(h), y'(h)`` (``y' = c (A x +
B u)``, from the exact states at the interval's ends).  The classical
remainder (y is C^4 inside an interval, the input being constant) is

    y(t) - p(t) = y''''(xi) t^2 (t - h)^2 / 24,   so
    |y(t) - p(t)| <= M4 h^4 / 384,   M4 = max over [0, h] of |y''''|.

The extremes of the cubic are exact (its derivative is a quadratic: its
roots in [0, h] and the two ends are the only candidates), so ``max p +
M4 h^4/384`` bounds ``max y`` from above whatever ``y`` does between the
points it was evaluated at: no extremum can be missed.

M4 itself is bounded from the state at the interval's midpoint ``m``:
with ``z = [x; u]`` and ``Abar = [[A, B], [0, 0]]``, ``y''''(m + s) = cbar
Abar^4 expm(Abar s) z_m`` for ``|s| <= h/2``, and the Taylor series of the
exponential gives

    |y''''(m + s)| <= sum_{j<J} |cbar Abar^(4+j) z_m| (h/2)^j / j!
                      + ||cbar Abar^(4+J) D|| ||D^-1 z_m|| (h/2)^J / J!
                        e^(||D^-1 Abar D|| h/2)

(the tail of the series bounded term by term with ``||Abar^i|| <=
||Abar||^i`` after a diagonal similarity D that balances Abar, which
changes no value, only how tight the norms are).  Every term is computed,
none estimated.

Where the error bound ``M4 h^4/384`` exceeds the tolerance, the interval is
split into 2^k equal parts (exact sub-interval states from the matrix
exponential) and the bound taken on each: the error falls as h^4.  The
states at the ends come from the exact ZOH recursion in floating point;
its rounding (about 1e-15 of the state per step) is far below the 1e-6
relative tolerance the designs certify to.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools

import numpy as np

from .cubic import cubic_extrema
from .discrete import simulate_samples, zoh
from .interval_model import interval_model, IntervalModel as _Model, TERMS

# Deepest splitting; most parts an interval is split into per level; most
# sub-intervals of the first splitting (of intervals long against the
# dynamics).
_DEPTH = 6
_MAX_SPLIT = 16
_MAX_POINTS = 2_000_000


@dataclass(frozen=True, eq=False)
class OutputBounds:
    """
    Bounds of outputs on every interval of a held-input trajectory.

    Attributes
    ----------
    upper, lower : ndarray, shape (K, p)
        ``upper >= max y``, ``lower <= min y`` over each closed interval.
    at_upper, at_lower : ndarray, shape (K, p)
        Offset (s) from the interval's start where the interpolant peaks:
        where to look for (or constrain) the extreme.
    error : ndarray, shape (K, p)
        Bound of the interpolation error included in upper and lower.

    """

    upper: np.ndarray
    lower: np.ndarray
    at_upper: np.ndarray
    at_lower: np.ndarray
    error: np.ndarray

    def peak(self) -> np.ndarray:
        """Largest |y| bound over all intervals per output, shape (p,)."""
        return np.maximum(self.upper.max(axis=-2), -self.lower.min(axis=-2))


def output_bounds(A: np.ndarray, B: np.ndarray, rows: np.ndarray,
                  X: np.ndarray, u: np.ndarray, lengths,
                  tolerance, above=None, below=None) -> OutputBounds:
    """
    Bound outputs ``rows @ x(t)`` over every interval of a trajectory.

    Parameters
    ----------
    A : ndarray, shape (r, r)
        System matrix.
    B : ndarray, shape (r,)
        Input vector.
    rows : ndarray, shape (p, r)
        Output rows.
    X : ndarray, shape (K + 1, r)
        Exact states at the interval ends.
    u : ndarray, shape (K,)
        Input held on each interval.
    lengths : float or ndarray, shape (K,)
        Interval lengths (s).
    tolerance : float or ndarray, shape (p,)
        Largest acceptable interpolation error per output (output units).
    above, below : ndarray, shape (p,), optional
        Only an upper bound above ``above`` (a lower bound below
        ``below``) is refined to ``tolerance``: a bound on the safe side of
        a level decides already.  Default: the largest (smallest) value
        the output certainly takes, so the bounds of the intervals that
        hold the extremes are tight and the others cheap.

    Returns
    -------
    OutputBounds
        Every bound is a bound; those that needed refining are within
        ``tolerance`` of the true extreme (after at most ``_DEPTH``
        splittings).

    """
    A = np.asarray(A, float)
    B = np.asarray(B, float).ravel()
    C = np.atleast_2d(np.asarray(rows, float))
    X = np.asarray(X, float)
    u = np.asarray(u, float)
    K = u.size
    h = np.broadcast_to(np.asarray(lengths, float), (K,)).copy()
    p = C.shape[0]
    tol = np.broadcast_to(np.asarray(tolerance, float), (p,))
    if above is not None:
        above = np.broadcast_to(np.asarray(above, float), (p,))
        below = np.broadcast_to(np.asarray(below, float), (p,))
    model = interval_model(A, B, C)
    first = _first_split(model.norm, h)
    if (first > 1).any():
        return _split(model, X[:-1], u, h, first.astype(int), tol,
                      above, below, 0)
    return _bounds(model, X[:-1], X[1:], u, h, tol, above, below, 0)


def output_bounds_batch(A: np.ndarray, B: np.ndarray, rows: np.ndarray,
                        X: np.ndarray, u: np.ndarray, lengths,
                        tolerance) -> OutputBounds:
    """
    :func:`output_bounds` of b models driven by one input, at once.

    Parameters
    ----------
    A : ndarray, shape (b, r, r)
        System matrices.
    B : ndarray, shape (b, r)
        Input vectors.
    rows : ndarray, shape (b, p, r)
        Output rows of every model.
    X : ndarray, shape (b, K + 1, r)
        Exact states of every model at the interval ends.
    u : ndarray, shape (K,)
        Input held on each interval.
    lengths : float or ndarray, shape (K,)
        Interval lengths (s).
    tolerance : float or ndarray, shape (b, p)
        Largest acceptable interpolation error per model and output.

    Returns
    -------
    OutputBounds
        Arrays of shape (b, K, p): those of :func:`output_bounds` on every
        model (``above`` and ``below`` by default; the intervals of all
        models are bounded together, those of a model that need refining
        refined on their own).

    """
    A, B, C, X = (np.asarray(a, float) for a in (A, B, rows, X))
    u = np.asarray(u, float)
    h = np.broadcast_to(np.asarray(lengths, float), (u.size,)).copy()
    tol = np.broadcast_to(np.asarray(tolerance, float), C.shape[:-1])
    model = _Model(A, B, C)
    if (_first_split(model.norm.max(initial=0.0), h) > 1).any():
        each = [output_bounds(A[i], B[i], C[i], X[i], u, h, tol[i])
                for i in range(A.shape[0])]
        return OutputBounds(*(np.stack([getattr(ob, name) for ob in each])
                              for name in _FIELDS))
    out, above, below = _level(model, X[:, :-1], X[:, 1:], u, h, None, None)
    # the models with an interval to refine (as _refine decides)
    loose = out.error > tol[:, None, :]
    need = ((out.upper > above[:, None, :]) & loose
            | (out.lower < below[:, None, :]) & loose).any(axis=(1, 2))
    for i in np.flatnonzero(need):
        # refines model i's arrays in place (views of the stacked ones)
        _refine(model.select(i), OutputBounds(
            *(getattr(out, name)[i] for name in _FIELDS)), X[i, :-1], u, h,
            tol[i], above[i], below[i], 0)
    return out


_FIELDS = ('upper', 'lower', 'at_upper', 'at_lower', 'error')


def _first_split(norm: float, h: np.ndarray) -> np.ndarray:
    """Parts each interval is split into first (see :func:`first_split`)."""
    # intervals long against the dynamics are split first, so that the
    # interpolation means something before any pruning
    first = 2.0 ** np.ceil(np.log2(np.maximum(norm * h, 1.0)))
    return np.minimum(first, max(1.0, _MAX_POINTS / max(h.size, 1)))


def first_split(A: np.ndarray, B: np.ndarray, length: float,
                count: int) -> int:
    """
    Return how many parts :func:`output_bounds` splits each interval into.

    Intervals long against the dynamics (``||[A B; 0 0]|| h > 1``, balanced
    norm) are split before any bound is taken, up to ``_MAX_POINTS`` parts
    in all: the work of bounding ``count`` intervals of ``length`` s grows
    with it (stiff plants over long steps).
    """
    model = _Model(np.asarray(A, float), np.asarray(B, float).ravel(),
                   np.zeros((1, np.asarray(A).shape[0])))
    return int(_first_split(model.norm, np.full(count, float(length)))[0])


def _bounds(model: _Model, Xs: np.ndarray, Xe: np.ndarray, u: np.ndarray,
            h: np.ndarray, tol: np.ndarray, above, below,
            depth: int) -> OutputBounds:
    out, above, below = _level(model, Xs, Xe, u, h, above, below)
    return _refine(model, out, Xs, u, h, tol, above, below, depth)


def _level(model: _Model, Xs: np.ndarray, Xe: np.ndarray, u: np.ndarray,
           h: np.ndarray, above, below):
    """
    Bound every interval as it is; the levels to refine at.

    ``Xs``, ``Xe`` of shape (K, r), or (b, K, r) for a stack of models.
    """
    C, A, B = model.C, model.A, model.B
    Ct = np.swapaxes(C, -1, -2)
    y0 = Xs @ Ct
    y1 = Xe @ Ct
    rate = np.swapaxes(C @ A, -1, -2)                 # rows c A
    drive = u[:, None] * (C @ B[..., None])[..., None, :, 0]
    d0 = Xs @ rate + drive
    d1 = Xe @ rate + drive
    hh = h[:, None]
    top, s_top, bot, s_bot = cubic_extrema(y0, y1, d0 * hh, d1 * hh)
    err = _error_bound(model, Xs, u, h)
    if above is None:
        # values the output certainly takes: the interpolant less its error
        above = (top - err).max(axis=-2)
        below = (bot + err).min(axis=-2)
    out = OutputBounds(upper=top + err, lower=bot - err, at_upper=s_top * hh,
                       at_lower=s_bot * hh, error=err)
    return out, above, below


def _refine(model: _Model, out: OutputBounds, Xs: np.ndarray, u: np.ndarray,
            h: np.ndarray, tol: np.ndarray, above: np.ndarray,
            below: np.ndarray, depth: int) -> OutputBounds:
    """Split the intervals whose bounds are too loose where it matters."""
    err = out.error
    loose = err > tol[None, :]
    need = ((out.upper > above[None, :]) & loose
            | (out.lower < below[None, :]) & loose).any(axis=1)
    if depth >= _DEPTH or not need.any():
        return out
    idx = np.nonzero(need)[0]
    ratio = (err[idx] / np.maximum(tol[None, :], 1e-300)).max(axis=1)
    parts = np.clip(2 ** np.ceil(np.log2(ratio ** 0.25 * 1.2)), 2,
                    _MAX_SPLIT).astype(int)
    if parts.sum() > _MAX_POINTS:
        # too many to refine at once (a move of very many periods): refine
        # those furthest past their level; the rest keep valid, looser
        # bounds
        excess = np.maximum(out.upper[idx] - above[None, :],
                            below[None, :] - out.lower[idx]).max(axis=1)
        order = np.argsort(-excess)
        keep = order[np.cumsum(parts[order]) <= _MAX_POINTS]
        idx, parts = idx[keep], parts[keep]
        if not idx.size:
            return out
    child = _split(model, Xs[idx], u[idx], h[idx], parts, tol, above, below,
                   depth + 1)
    for name in _FIELDS:
        getattr(out, name)[idx] = getattr(child, name)
    return out


def _split(model: _Model, Xs: np.ndarray, u: np.ndarray, h: np.ndarray,
           parts: np.ndarray, tol: np.ndarray, above, below,
           depth: int) -> OutputBounds:
    """Bounds of intervals split into ``parts`` equal pieces each."""
    K, p, r = u.size, model.C.shape[0], Xs.shape[1]
    out = OutputBounds(upper=np.empty((K, p)), lower=np.empty((K, p)),
                       at_upper=np.empty((K, p)), at_lower=np.empty((K, p)),
                       error=np.empty((K, p)))
    keys = np.stack([h, parts], axis=1)
    for key in np.unique(keys, axis=0):
        hk, pk = float(key[0]), int(key[1])
        sel = np.nonzero((h == hk) & (parts == pk))[0]
        Phi, Gam = model.fractions(hk, pk)
        # states at the part ends j = 0 .. pk of each selected interval
        sub = np.einsum('jab,kb->kja', Phi, Xs[sel]) \
            + u[sel, None, None] * Gam[None, :, :]
        ends = np.concatenate([Xs[sel, None, :], sub], axis=1)
        child = _bounds(model, ends[:, :-1].reshape(-1, r),
                        ends[:, 1:].reshape(-1, r), np.repeat(u[sel], pk),
                        np.full(sel.size * pk, hk / pk), tol, above, below,
                        depth)
        shape = (sel.size, pk, p)
        offset = (np.arange(pk) * hk / pk)[None, :, None]
        for name, pick in (('upper', np.argmax), ('lower', np.argmin)):
            vals = getattr(child, name).reshape(shape)
            where = getattr(child, 'at_' + name).reshape(shape) + offset
            best = pick(vals, axis=1)[:, None, :]
            getattr(out, name)[sel] = np.take_along_axis(vals, best, 1)[:, 0]
            getattr(out, 'at_' + name)[sel] = np.take_along_axis(
                where, best, 1)[:, 0]
        out.error[sel] = child.error.reshape(shape).max(axis=1)
    return out


@functools.lru_cache(maxsize=64)
def _sums(p: int) -> np.ndarray:
    """Return S (J p, p): ``T @ S`` sums the J Taylor terms per output."""
    return np.tile(np.eye(p), (TERMS, 1))


def _error_bound(model: _Model, Xs: np.ndarray, u: np.ndarray,
                 h: np.ndarray) -> np.ndarray:
    """``M4 h^4 / 384`` per interval and output (see the module text)."""
    p = model.C.shape[-2]
    out = np.empty(Xs.shape[:-1] + (p,))
    for hk in np.unique(h):
        sel = h == hk
        sel = slice(None) if sel.all() else sel
        Mt, Mz, tail = model.error_map(float(hk))
        xu = np.empty(Xs.shape[:-2] + (u[sel].size, Xs.shape[-1] + 1))
        xu[..., :-1] = Xs[..., sel, :]
        xu[..., -1] = u[sel]
        # the weighted Taylor terms, summed per output in a product
        terms = xu @ Mt
        m4 = np.abs(terms, out=terms) @ _sums(p)
        z = xu @ Mz                     # D^-1 z_m but its last entry
        z2 = np.einsum('...i,...i->...', z, z)
        z2 += np.square(xu[..., -1] / model.scale[..., -1:])
        m4 += np.sqrt(z2, out=z2)[..., None] * tail[..., None, :]
        out[..., sel, :] = m4
    return out


def trajectory_bounds(A: np.ndarray, B: np.ndarray, rows: np.ndarray,
                      x0: np.ndarray, u: np.ndarray, sample_time: float,
                      tolerance) -> tuple[OutputBounds, np.ndarray]:
    """
    Simulate a ZOH profile exactly and bound its outputs on every interval.

    Parameters
    ----------
    A, B : ndarray
        Continuous model (physical units).
    rows : ndarray, shape (p, r)
        Output rows.
    x0 : ndarray, shape (r,)
        Initial state.
    u : ndarray, shape (N,)
        Profile values.
    sample_time : float
        Ts (s).
    tolerance : float or ndarray, shape (p,)
        See :func:`output_bounds`.

    Returns
    -------
    bounds : OutputBounds
    states : ndarray, shape (N + 1, r)
        States at the samples.

    """
    G, H = zoh(A, B, sample_time)
    X = simulate_samples(G, H, np.asarray(u, float), np.asarray(x0, float))
    return output_bounds(A, B, rows, X, u, sample_time, tolerance), X


__all__ = ['OutputBounds', 'first_split', 'output_bounds',
           'output_bounds_batch', 'trajectory_bounds']
