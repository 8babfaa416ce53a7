"""Exact zero-order-hold discretization and sensitivity augmentation."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.linalg


# Discretizations kept (zoh): a design simulates its answer on the same
# plants at the same step after every solve of its lazy loop, to verify
# and certify it and for its figures.
ZOH_KEPT = 32
_ZOH: dict = {}


def keep_last(store: dict, key, make, size: int):
    """
    Return ``store[key]``, made by ``make()`` and kept if it was not there.

    ``store`` keeps the last ``size`` values made (none when size <= 0):
    the caches of the discretizations and of the interval models.
    """
    value = store.get(key)
    if value is None:
        value = make()
        while store and len(store) >= size:
            store.pop(next(iter(store)))
        if size > 0:
            store[key] = value
    return value


def zoh(A: np.ndarray, B: np.ndarray, dt: float
        ) -> tuple[np.ndarray, np.ndarray]:
    """
    Discretize ``xdot = A x + B u`` exactly for an input held over ``dt``.

    The last ``ZOH_KEPT`` results are kept and returned again (read-only)
    for the same ``A``, ``B`` and ``dt``.

    Parameters
    ----------
    A : ndarray, shape (..., r, r)
        System matrix (a stack of them: one per leading index).
    B : ndarray, shape (..., r) or (r, m)
        Input matrix (one column per model when A is a stack).
    dt : float
        Hold interval (s).

    Returns
    -------
    G : ndarray, shape (..., r, r)
        ``expm(A dt)``.
    H : ndarray, same shape as B
        ``int_0^dt expm(A s) ds B``.

    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    key = (A.shape, B.shape, float(dt), A.tobytes(), B.tobytes())
    return keep_last(_ZOH, key, lambda: _zoh(A, B, dt), ZOH_KEPT)


def _zoh(A: np.ndarray, B: np.ndarray, dt: float
         ) -> tuple[np.ndarray, np.ndarray]:
    batch, r = A.shape[:-2], A.shape[-1]
    B2 = B.reshape(batch + (r, -1))
    m = B2.shape[-1]
    block = np.zeros(batch + (r + m, r + m))
    block[..., :r, :r] = A
    block[..., :r, r:] = B2
    E = scipy.linalg.expm(block * dt)
    out = (E[..., :r, :r], E[..., :r, r:].reshape(B.shape))
    for a in out:
        a.flags.writeable = False
    return out


def zoh_fractions(A: np.ndarray, B: np.ndarray, dt: float, substeps: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """
    Propagators from a sample to ``j/substeps`` of the way to the next.

    Returns
    -------
    Phi : ndarray, shape (substeps, r, r)
        ``expm(A j h)`` for j = 1..substeps, h = dt/substeps.
    Gamma : ndarray, shape (substeps, r)
        The matching input columns; ``Phi[-1], Gamma[-1]`` equal ``zoh``.

    """
    G1, H1 = zoh(A, B, dt / substeps)
    r = A.shape[0]
    Phi = np.empty((substeps, r, r))
    Gamma = np.empty((substeps, r))
    Phi[0], Gamma[0] = G1, H1
    for j in range(1, substeps):
        Phi[j] = G1 @ Phi[j - 1]
        Gamma[j] = G1 @ Gamma[j - 1] + H1
    return Phi, Gamma


def zoh_at(A: np.ndarray, B: np.ndarray, taus: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """
    :func:`zoh` for many hold times at once.

    Hold times with ``||[A B; 0 0]|| tau <= 1`` (1-norm) use the Taylor
    series of the exponential to order 24 (truncation below 1e-24 of the
    norm), evaluated for all of them together; longer ones use ``expm``.

    Parameters
    ----------
    A : ndarray, shape (r, r)
        System matrix.
    B : ndarray, shape (r,)
        Input vector.
    taus : ndarray, shape (P,)
        Hold times (s), >= 0.

    Returns
    -------
    Phi : ndarray, shape (P, r, r)
    Gamma : ndarray, shape (P, r)

    """
    taus = np.asarray(taus, float).ravel()
    r = A.shape[0]
    M = np.zeros((r + 1, r + 1))
    M[:r, :r] = A
    M[:r, r] = B
    norm = float(np.abs(M).sum(axis=0).max())
    E = np.empty((taus.size, r + 1, r + 1))
    short = norm * taus <= 1.0
    if short.any():
        order = 24
        powers = np.empty((order + 1, r + 1, r + 1))
        powers[0] = np.eye(r + 1)
        for j in range(1, order + 1):
            powers[j] = powers[j - 1] @ M / j
        t = taus[short]
        coef = t[:, None] ** np.arange(order + 1)[None, :]
        E[short] = np.einsum('pj,jab->pab', coef, powers)
    for i in np.nonzero(~short)[0]:
        E[i] = scipy.linalg.expm(M * taus[i])
    return E[:, :r, :r], E[:, :r, r]


def sensitivity_system(A: np.ndarray, B: np.ndarray,
                       derivatives: Sequence[tuple[np.ndarray, np.ndarray]]
                       ) -> tuple[np.ndarray, np.ndarray]:
    """
    Append sensitivity states to a state space model (Eq. 15).

    For each parameter p_i with ``(dA/dp_i, dB/dp_i)`` the sensitivity
    ``s_i = dx/dp_i`` obeys ``s_i' = dA/dp_i x + A s_i + dB/dp_i u``.

    Parameters
    ----------
    A : ndarray, shape (r, r)
        System matrix at the nominal parameters.
    B : ndarray, shape (r,)
        Input vector.
    derivatives : sequence of (ndarray (r, r), ndarray (r,))
        ``(dA/dp_i, dB/dp_i)`` per parameter.

    Returns
    -------
    A_aug : ndarray, shape (r (1 + p), r (1 + p))
        State order ``[x, s_1, ..., s_p]``.
    B_aug : ndarray, shape (r (1 + p),)

    """
    r = A.shape[0]
    p = len(derivatives)
    A_aug = np.zeros((r * (1 + p), r * (1 + p)))
    B_aug = np.zeros(r * (1 + p))
    A_aug[:r, :r] = A
    B_aug[:r] = B
    for i, (dA, dB) in enumerate(derivatives, start=1):
        rows = slice(i * r, (i + 1) * r)
        A_aug[rows, :r] = dA
        A_aug[rows, rows] = A
        B_aug[rows] = dB
    return A_aug, B_aug


def simulate_samples(G: np.ndarray, H: np.ndarray, u: np.ndarray,
                     x0: np.ndarray) -> np.ndarray:
    """
    States at the samples of a ZOH input.

    The recursion ``x_{k+1} = G x_k + H u_k`` is run in chunks of m
    samples (m about sqrt(N) / 1.4, from ``_CHUNK`` to ``4 _CHUNK``): the
    chunk starts one after the other, the states inside every chunk at once
    (powers of G and the impulse response by doubling, products of at most
    m factors, so about the rounding of the plain recursion; the forced
    part of every chunk in one matrix product).

    Parameters
    ----------
    G : ndarray, shape (..., r, r)
        Discrete transition matrix (a stack of them: one per leading
        index, all driven by the same input).
    H : ndarray, shape (..., r)
        Discrete input vector.
    u : ndarray, shape (N,)
        Input held over each interval.
    x0 : ndarray, shape (..., r)
        Initial state.

    Returns
    -------
    ndarray, shape (..., N + 1, r)
        ``x_0 ... x_N``.

    """
    u = np.asarray(u, float)
    N = u.shape[0]
    batch, r = G.shape[:-2], G.shape[-1]
    X = np.empty(batch + (N + 1, r))
    X[..., 0, :] = x0
    m = int(min(max(0.7 * N ** 0.5, _CHUNK), 4 * _CHUNK))
    if N <= 2 * m:
        drive = u[:, None] * H[..., None, :]
        for k in range(N):
            X[..., k + 1, :] = _times(G, X[..., k, :]) + drive[..., k, :]
        return X
    # powers G^1 .. G^m and impulse responses G^j H, j = 0 .. m-1, by
    # doubling: G^(k+i+1) = G^(i+1) G^k
    P = np.empty(batch + (m, r, r))
    P[..., 0, :, :] = G
    imp = np.empty(batch + (m, r))
    imp[..., 0, :] = H
    k = 1
    while k < m:
        n = min(k, m - k)
        P[..., k:k + n, :, :] = P[..., :n, :, :] @ P[..., k - 1:k, :, :]
        imp[..., k:k + n, :] = _times(P[..., :n, :, :],
                                      imp[..., k - 1:k, :])
        k += n
    chunks = N // m
    U = u[:chunks * m].reshape(chunks, m)
    # forced part inside each chunk: y[c, j] = sum_{i <= j} G^(j-i) H u_i
    lag = np.arange(m)[:, None] - np.arange(m)[None, :]
    toe = imp[..., np.maximum(lag, 0), :]               # (j, i, r)
    toe[..., lag < 0, :] = 0.0
    forced = (U @ np.swapaxes(toe, -3, -2).reshape(batch + (m, m * r))
              ).reshape(batch + (chunks, m, r))
    # every power's rows in one matrix: a chunk's free part in one product
    stacked = P.reshape(batch + (m * r, r))
    start = X[..., 0, :]
    for c in range(chunks):
        X[..., c * m + 1:(c + 1) * m + 1, :] = _times(stacked, start).reshape(
            batch + (m, r)) + forced[..., c, :, :]
        start = X[..., (c + 1) * m, :]
    for k in range(chunks * m, N):
        X[..., k + 1, :] = _times(G, X[..., k, :]) + H * u[k]
    return X


def _times(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Stacked matrix-vector products ``M @ x`` over the leading axes."""
    return (M @ x[..., None])[..., 0]


_CHUNK = 16


class Propagator:
    """
    Exact ZOH steps of one model for arbitrary, mostly short, intervals.

    ``step(dt)`` equals :func:`zoh` (to rounding).  Intervals short enough
    that ``||[A B; 0 0]|| dt <= 0.05`` use a ninth-order Taylor polynomial
    of the matrix exponential, whose truncation error (below 0.05^10/10!,
    3e-20) is under the rounding of the result, for a fraction of the cost
    of a general ``expm``; longer ones fall back to ``expm``.  The simulator
    node steps between force events at kilohertz rates with it.

    Parameters
    ----------
    A : ndarray, shape (r, r)
        System matrix.
    B : ndarray, shape (r,)
        Input vector.

    """

    _ORDER = 9
    _SMALL = 0.05

    def __init__(self, A: np.ndarray, B: np.ndarray) -> None:
        r = A.shape[0]
        self.A = np.array(A, float)
        self.B = np.array(B, float)
        self._M = np.zeros((r + 1, r + 1))
        self._M[:r, :r] = self.A
        self._M[:r, r] = self.B
        self._norm = float(np.abs(self._M).sum(axis=0).max())
        self._r = r
        self._eye = np.eye(r + 1)

    def step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (G, H) for a hold of ``dt`` seconds."""
        if self._norm * dt > self._SMALL:
            return zoh(self.A, self.B, dt)
        X = self._M * dt
        E = self._eye + X / self._ORDER
        for k in range(self._ORDER - 1, 0, -1):
            E = self._eye + (X @ E) / k
        r = self._r
        return E[:r, :r], E[:r, r]


def stamped_response(A: np.ndarray, B: np.ndarray, x0: np.ndarray,
                     t0: int, force_t: np.ndarray, force_v: np.ndarray,
                     t_eval: np.ndarray) -> np.ndarray:
    """
    States under forces held from their time stamps, exactly.

    The force ``force_v[i]`` acts from ``force_t[i]`` until the next stamp
    (a force stream as the simulator applies it, at its send stamps);
    before the first stamp after ``t0``, the last force stamped at or
    before ``t0`` (zero if none).

    Parameters
    ----------
    A : ndarray, shape (r, r)
        System matrix.
    B : ndarray, shape (r,)
        Input vector (per N).
    x0 : ndarray, shape (r,)
        State at ``t0``.
    t0 : int
        Time of ``x0`` (ns).
    force_t : ndarray of int, shape (m,)
        Force stamps (ns), nondecreasing.
    force_v : ndarray, shape (m,)
        Forces (N).
    t_eval : ndarray of int, shape (k,)
        Times of the states wanted (ns), nondecreasing, at or after ``t0``.

    Returns
    -------
    ndarray, shape (k, r)
        The states at ``t_eval``.

    """
    prop = Propagator(A, B)
    force_t = np.asarray(force_t, dtype=np.int64)
    force_v = np.asarray(force_v, dtype=float)
    i = int(np.searchsorted(force_t, t0, side='right'))
    u = float(force_v[i - 1]) if i > 0 else 0.0
    x, t = np.array(x0, float), int(t0)
    out = np.empty((len(t_eval), x.size))
    for j, te in enumerate(np.asarray(t_eval, dtype=np.int64)):
        while i < force_t.size and force_t[i] <= te:
            G, H = prop.step((int(force_t[i]) - t) * 1e-9)
            x = G @ x + H * u
            t, u = int(force_t[i]), float(force_v[i])
            i += 1
        G, H = prop.step((int(te) - t) * 1e-9)
        x = G @ x + H * u
        t = int(te)
        out[j] = x
    return out
