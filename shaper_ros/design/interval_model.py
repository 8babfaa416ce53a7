"""
The interval model of the continuous-time bounds, kept per (A, B, C).

:mod:`~shaper_ros.design.continuous` bounds an output ``c x(t)`` on an
interval from the Taylor terms ``cbar Abar^(4 + j)`` of the augmented
matrix ``Abar = [[A, B], [0, 0]]``, balanced by a diagonal similarity, and
from the exact half-step and sub-step maps of the interval's length.
:class:`IntervalModel` holds those, computed once; :func:`interval_model`
keeps the last ``MODELS_KEPT`` of them.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from .discrete import keep_last, zoh, zoh_fractions

# Taylor terms of y'''' about the midpoint before the norm bound of the
# tail.
TERMS = 4
_FACTORIALS = np.array([math.factorial(j) for j in range(TERMS)], float)
# Models of the last (A, B, C) kept (interval_model): a minimax design's
# sampled plants, stacked and one by one, with its nominal plant.
MODELS_KEPT = 16
_MODELS: dict = {}


def interval_model(A: np.ndarray, B: np.ndarray,
                   C: np.ndarray) -> 'IntervalModel':
    """
    Return the :class:`IntervalModel` of (A, B, C), kept for the next call.

    A design bounds the same plant's outputs after every solve of its lazy
    loop, and again for its certificate and figures: the powers, the
    balancing and the step maps (``cache``) are computed once.
    """
    key = (A.shape, C.shape, A.tobytes(), B.tobytes(), C.tobytes())
    # copies: the caller's arrays may change after
    return keep_last(_MODELS, key, lambda: IntervalModel(
        A.copy(), B.copy(), C.copy()), MODELS_KEPT)


class IntervalModel:
    """
    Powers of the augmented matrix and its balancing, computed once.

    A stack of models (``A`` of shape (b, r, r), ``B`` (b, r), ``C`` (b,
    p, r)) gives the same attributes with the leading axis b;
    :meth:`select` returns one of them.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
        """Compute the powers of ``Abar`` and its balancing."""
        batch, r = A.shape[:-2], A.shape[-1]
        self.A, self.B, self.C = A, B, C
        Ab = np.zeros(batch + (r + 1, r + 1))
        Ab[..., :r, :r] = A
        Ab[..., :r, r] = B
        scale = np.array([scipy.linalg.matrix_balance(
            a, permute=False, separate=True)[1][0]
            for a in Ab.reshape(-1, r + 1, r + 1)]).reshape(batch + (r + 1,))
        scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
        self.scale = scale
        norm = np.linalg.norm(Ab / scale[..., :, None] * scale[..., None, :],
                              2, axis=(-2, -1))
        self.norm = float(norm) if not batch else norm
        cb = np.zeros(C.shape[:-1] + (r + 1,))
        cb[..., :r] = C
        # rows cbar Abar^(4 + j), j = 0 .. TERMS (the last for the tail)
        powers = []
        row = cb
        for _ in range(4):
            row = row @ Ab
        for _ in range(TERMS + 1):
            powers.append(row)
            row = row @ Ab
        self.taylor = np.stack(powers[:TERMS], axis=-3)   # (J, p, r+1)
        self.taylor_stack = np.swapaxes(self.taylor.reshape(
            batch + (-1, r + 1)), -1, -2)                 # (r+1, J p)
        self.tail = np.linalg.norm(powers[TERMS] * scale[..., None, :],
                                   axis=-1)
        self.cache: dict = {}

    def select(self, i: int) -> 'IntervalModel':
        """Return model i of a stack."""
        one = object.__new__(IntervalModel)
        for name in ('A', 'B', 'C', 'scale', 'taylor', 'taylor_stack',
                     'tail'):
            setattr(one, name, getattr(self, name)[i])
        one.norm = float(self.norm[i])
        one.cache = {}
        return one

    def half_step(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Return ``zoh(A, B, h / 2)``."""
        key = ('half', h)
        if key not in self.cache:
            self.cache[key] = zoh(self.A, self.B, 0.5 * h)
        return self.cache[key]

    def error_map(self, h: float):
        """
        Return Mt, Mz, tail: the error bound of intervals of h from x, u.

        ``[x, u] @ Mt`` are the Taylor terms of :func:`_error_bound`
        (weighted, times h^4/384), ``[x, u] @ Mz`` the scaled midpoint
        state ``D^-1 z_m`` but its last entry (``u / scale[-1]``);
        ``tail`` is the tail's factor of ``||D^-1 z_m||``.
        """
        key = ('error', h)
        if key not in self.cache:
            G, H = self.half_step(h)
            half = 0.5 * h
            r = G.shape[-1]
            scale = (half ** np.arange(TERMS) / _FACTORIALS).repeat(
                self.C.shape[-2]) * (h ** 4 / 384.0)
            Gt = np.swapaxes(G, -1, -2)
            ts = self.taylor_stack
            M = np.concatenate([Gt @ ts[..., :r, :] * scale,
                                Gt / self.scale[..., None, :r]], axis=-1)
            v = np.concatenate([((H[..., None, :] @ ts[..., :r, :])[..., 0, :]
                                 + ts[..., r, :]) * scale,
                                H / self.scale[..., :r]], axis=-1)
            tail = (half ** TERMS / math.factorial(TERMS)
                    * np.exp(np.minimum(self.norm * half, 700.0))
                    * h ** 4 / 384.0)
            Mv = np.concatenate([M, v[..., None, :]], axis=-2)
            jp = TERMS * self.C.shape[-2]
            self.cache[key] = (np.ascontiguousarray(Mv[..., :jp]),
                               np.ascontiguousarray(Mv[..., jp:]),
                               self.tail * np.asarray(tail)[..., None])
        return self.cache[key]

    def fractions(self, h: float, parts: int):
        """Return the sub-step maps of ``parts`` parts of ``h`` (cached)."""
        key = ('frac', h, parts)
        if key not in self.cache:
            self.cache[key] = zoh_fractions(self.A, self.B, h, parts)
        return self.cache[key]


__all__ = ['TERMS', 'MODELS_KEPT', 'IntervalModel', 'interval_model']
