"""
The certified bound of a profile's figures on one box of parameter values.

For uncertain parameters p = (p_1 .. p_d) in a box ``B = [m - r, m + r]``
(centre m, half-widths r), :meth:`BoxModel.boxes` bounds from above, for
every p in B, the continuous-time peak ``f(p) = max over [0, tf] |L x(t;
p)|`` of every constrained output (output units) and the residual energy
``E(p)`` at tf about the target (J); :mod:`~shaper_ros.design.range_check`
cuts the range into such boxes.

The expansion
-------------
K and C are affine in p and B does not depend on it, so with ``A_i =
dA/dp_i`` and delta = p - m the state is

    x(t; p) = x0 + sum_i delta_i x1_i + sum_(j<=k) delta_j delta_k x2_jk + R

where x0 is the state at m and the coefficients obey the chain ``x1_i' =
A(m) x1_i + A_i x0``, ``x2_jj' = A(m) x2_jj + A_j x1_j``, ``x2_jk' = A(m)
x2_jk + A_j x1_k + A_k x1_j`` (from rest): one exact ZOH simulation of a
model ``1 + d + d (d + 1) / 2`` times the plant's size gives them all.
The remainder obeys ``R' = A(p) R + sum_i delta_i A_i sum_(j<=k) delta_j
delta_k x2_jk``, ``R(0) = 0``.  In the weighted norm ``||z||_W = ||W
z||`` (W: mass-normalized, stiffness-weighted coordinates of the plant at
m, ``W = diag((K~ + a I)^(1/2) L^T, L^T)``, ``M = L L^T``, ``a = 1/tf^2``)
``||expm(A(p) s)||_W <= exp(mu s)`` with mu the logarithmic norm, the
largest eigenvalue of the symmetric part of ``W A(p) W^-1``; it is convex
in p, so its largest value on B is at a vertex.  Hence for all p in B and
t in [0, tf]

    ||W R(t)|| <= rho = sum_i sum_(j<=k) r_i r_j r_k S_ijk E(mu_B, tf),
    S_ijk = max_t ||W A_i x2_jk(t)||,  E(mu, t) = (exp(mu t) - 1) / mu,

and ``|L R| <= ||L W^-1|| rho``.

The polynomial part
-------------------
``|L (x0 + sum_i delta_i x1_i + sum e_jk x2_jk)|`` is convex in the
lifted variables (delta, e), so over a polytope that holds every (delta,
delta delta^T) of B its largest value is at a vertex.  Per parameter the
pair (delta_i, delta_i^2) lies in the polygon bounded by ``delta_i^2 <=
r_i^2`` and the parabola's tangents at 0, +-r_i/2 and +-r_i (six corners;
for several parameters the tangents at 0 and +-r_i only, four corners),
and a
product ``delta_j delta_k`` in ``[-r_j r_k, r_j r_k]``; the product of these
is the polytope.  So

    f(p) <= max over the vertices of max_t |L (x0 + ... )(t)|
            + ||L W^-1|| rho      for every p in B,

where every ``max_t`` is the rigorous continuous-time bound of
:func:`~shaper_ros.design.continuous.output_bounds` (as is S, row by row
of ``W A_i``).  At tf, ``sqrt(2 E(p)) = ||Omega(p)^(1/2) (x(tf) - x_f)||``
with ``Omega = diag(K(p), M)``: the polynomial ``g = P^T Omega P`` (degree 5
in delta) is maximized exactly for one parameter (roots of its
derivative); for several, each monomial is bounded on its own (``c
delta^alpha <= max(c, 0) r^alpha`` when every exponent is even, ``|c|
r^alpha`` otherwise: exact to first order).  The remainder adds ``max_p
||Omega(p)^(1/2) W^-1|| rho`` (convex in p: at a vertex).  Every term is
computed, none estimated (to floating-point rounding, as in
:mod:`~shaper_ros.design.continuous`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import scipy.linalg

from .continuous import output_bounds_batch
from .discrete import simulate_samples, zoh
from .force_profile import Profile
from .spec import DesignSpec

# Most parameters a box is bounded over (the vertices grow as 2^d, the
# lifted corners faster).
MAX_BOX_PARAMETERS = 3
# (delta, delta^2) corners of the polygon around the parabola, over r: the
# tangents at 0, +-1/2, +-1, and (several parameters) at 0 and +-1 only.
CORNERS = ((-1.0, 1.0), (1.0, 1.0), (-0.75, 0.5), (0.75, 0.5),
           (-0.25, 0.0), (0.25, 0.0))
CORNERS_COARSE = ((-1.0, 1.0), (1.0, 1.0), (-0.5, 0.0), (0.5, 0.0))


def lifted_corners(d: int) -> np.ndarray:
    """
    Return the vertices of the polytope around (delta, delta delta^T) / r.

    Returns
    -------
    ndarray, shape (V, 1 + d + d (d + 1) / 2)
        Coefficients of the blocks (1, delta_i / r_i, delta_j delta_k /
        (r_j r_k) for j <= k in :func:`pairs` order) at every vertex.

    """
    polygon = CORNERS if d == 1 else CORNERS_COARSE
    cross = [q for q in pairs(d) if q[0] != q[1]]
    out = []
    for per in itertools.product(polygon, repeat=d):
        for signs in itertools.product((-1.0, 1.0), repeat=len(cross)):
            sign = dict(zip(cross, signs))
            out.append([1.0] + [c[0] for c in per]
                       + [per[j][1] if j == k else sign[(j, k)]
                          for j, k in pairs(d)])
    return np.array(out)


def pairs(d: int) -> list[tuple[int, int]]:
    """Return the index pairs j <= k of the second-order coefficients."""
    return [(j, k) for j in range(d) for k in range(j, d)]


def blocks(d: int) -> int:
    """Return the copies of the state in the expansion: 1 + d + q."""
    return 1 + d + d * (d + 1) // 2


def log_norm(A: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part: ``||expm(A s)|| <= e^(mu s)``."""
    return float(np.linalg.eigvalsh(0.5 * (A + A.T)).max())


def certain(ob) -> np.ndarray:
    """Largest |y| the output certainly takes: a bound less its error."""
    return np.maximum((ob.upper - 2 * ob.error).max(axis=-2),
                      -(ob.lower + 2 * ob.error).min(axis=-2))


class BoxModel:
    """
    The plant over a box of parameter values, and what every box shares.

    Parameters
    ----------
    spec : DesignSpec
    profile : Profile
    names : sequence of str
        The uncertain parameters (at most ``MAX_BOX_PARAMETERS``).
    base : dict, optional
        Values of the plant's other parameters (default nominal).

    """

    def __init__(self, spec: DesignSpec, profile: Profile, names,
                 base: dict | None = None):
        plant = spec.plant
        self.spec, self.profile = spec, profile
        self.names = tuple(names)
        self.base = dict(base or {})
        d = len(self.names)
        self.rows = np.array([c.row for c in spec.constraints]).reshape(
            -1, plant.state_dim)
        self.bounds = np.array([c.bound for c in spec.constraints])
        self.A1 = np.array([plant.state_space_derivative(n)[0]
                            for n in self.names])
        self.K1 = np.array([plant.parameter(n).stiffness for n in self.names])
        # A and K are affine in the parameters: at p, the values at the
        # reference point plus the derivatives times p - ref
        values = plant.values(self.base)
        self.ref = np.array([values[n] for n in self.names])
        self.A_ref, self.B = plant.state_space(values)
        self.K_ref = plant.matrices(values)[2]
        self.x0 = spec.move.state('start')
        self.xf = spec.move.state('end')
        self.tf = profile.final_time
        self.alpha = 1.0 / self.tf ** 2
        n = plant.n
        self.L = scipy.linalg.cholesky(plant.mass, lower=True)
        self.Linv = scipy.linalg.solve_triangular(self.L, np.eye(n),
                                                  lower=True)
        # W A_i does not depend on the stiffness weight (A_i's top rows 0)
        self.rem_rows = []
        for A1 in self.A1:
            WA1 = np.vstack([np.zeros((n, 2 * n)), self.L.T @ A1[n:]])
            _, sv, vt = np.linalg.svd(WA1)
            keep = sv > 1e-12 * max(sv.max(initial=0.0), 1e-300)
            self.rem_rows.append(sv[keep, None] * vt[keep])
        self.pairs = pairs(d)
        self.corners = lifted_corners(d)
        self._chain_parts(d, plant.state_dim)
        self._monomials(d)

    def _chain_parts(self, d: int, rs: int) -> None:
        """Build the couplings of the expansion's blocks, remainder rows."""
        nb = blocks(d)
        self.coupling = np.zeros((nb * rs, nb * rs))

        def put(i, j, block):
            self.coupling[i * rs:(i + 1) * rs, j * rs:(j + 1) * rs] += block

        for i in range(d):
            put(1 + i, 0, self.A1[i])
        for q, (j, k) in enumerate(self.pairs):
            put(1 + d + q, 1 + k, self.A1[j])
            if j != k:
                put(1 + d + q, 1 + j, self.A1[k])
        # remainder rows: W A_i on every second-order block, in groups
        rows, self.groups = [], []
        for i, rem in enumerate(self.rem_rows):
            for q, (j, k) in enumerate(self.pairs):
                block = np.zeros((rem.shape[0], nb * rs))
                block[:, (1 + d + q) * rs:(2 + d + q) * rs] = rem
                rows.append(block)
                self.groups.append((i, j, k, rem.shape[0]))
        self.rem = np.vstack(rows) if rows else np.zeros((0, nb * rs))

    def _monomials(self, d: int) -> None:
        """Which monomial of the energy polynomial each product feeds."""
        # exponent of every block's monomial
        eye = np.eye(d, dtype=int)
        exps = [np.zeros(d, int)] + list(eye) + [eye[j] + eye[k]
                                                 for j, k in self.pairs]
        nb = len(exps)
        pair = [exps[a] + exps[b] for a in range(nb) for b in range(nb)]
        lifted = [e + eye[i] for i in range(d) for e in pair]
        self.monos = sorted({tuple(e) for e in pair + lifted})
        index = {e: k for k, e in enumerate(self.monos)}
        self.feed0 = np.zeros((nb * nb, len(self.monos)))
        self.feed1 = np.zeros((d * nb * nb, len(self.monos)))
        for row, e in enumerate(pair):
            self.feed0[row, index[tuple(e)]] = 1.0
        for row, e in enumerate(lifted):
            self.feed1[row, index[tuple(e)]] = 1.0
        self.even = np.array([all(k % 2 == 0 for k in e)
                              for e in self.monos])

    def values(self, p) -> dict:
        """Plant parameter values at the point p (shape (d,))."""
        return {**self.base, **dict(zip(self.names, map(float, p)))}

    def at(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Return A and K at points (..., d): (..., r, r), (..., n, n)."""
        delta = np.asarray(points, float) - self.ref
        return (self.A_ref + np.tensordot(delta, self.A1, 1),
                self.K_ref + np.tensordot(delta, self.K1, 1))

    def weight(self, K) -> tuple[np.ndarray, np.ndarray]:
        """W and W^-1 for stiffness matrices K (shape (b, n, n))."""
        Kt = self.Linv @ K @ self.Linv.T
        lam, Q = np.linalg.eigh(0.5 * (Kt + np.swapaxes(Kt, -1, -2)))
        s = np.sqrt(np.maximum(lam, 0.0) + self.alpha)[:, None, :]
        Qt = np.swapaxes(Q, -1, -2)
        S, Sinv = (Q * s) @ Qt, (Q / s) @ Qt
        n = self.L.shape[0]
        W, Winv = np.zeros((K.shape[0], 2 * n, 2 * n)), np.zeros(
            (K.shape[0], 2 * n, 2 * n))
        W[:, :n, :n], W[:, n:, n:] = S @ self.L.T, self.L.T
        Winv[:, :n, :n], Winv[:, n:, n:] = self.Linv.T @ Sinv, self.Linv.T
        return W, Winv

    def found(self, points) -> tuple[np.ndarray, np.ndarray]:
        """
        Peaks certainly taken and the residual energy at points (P, d).

        Returns
        -------
        ndarray, shape (P, p), and ndarray, shape (P,)

        """
        plant, prof = self.spec.plant, self.profile
        points = np.asarray(points, float)
        A, K = self.at(points)
        B = np.broadcast_to(self.B, A.shape[:-1])
        G, H = zoh(A, B, prof.sample_time)
        X = simulate_samples(G, H, prof.values, self.x0)
        n = plant.n
        dq, v = X[:, -1, :n] - self.spec.move.end, X[:, -1, n:]
        energy = 0.5 * (np.einsum('bi,ij,bj->b', v, plant.mass, v)
                        + np.einsum('bi,bij,bj->b', dq, K, dq))
        if not self.rows.size:
            return np.zeros((len(points), 0)), energy
        rows = np.broadcast_to(self.rows, A.shape[:1] + self.rows.shape)
        ob = output_bounds_batch(A, B, rows, X, prof.values,
                                 prof.sample_time, 1e-9 * self.bounds)
        return certain(ob), energy

    def boxes(self, lo, hi, tolerance: float):
        """
        Simulate the centres of boxes [lo, hi] and bound the figures on them.

        Parameters
        ----------
        lo, hi : ndarray, shape (b, d)
            The boxes' corners.
        tolerance : float
            Relative accuracy the peaks are computed to (a share of it).

        Returns
        -------
        upper : ndarray, shape (b, p)
            Bounds of the output peaks on every box.
        energy_upper : ndarray, shape (b,)
            Bound of the residual energy on every box (J).
        found : ndarray, shape (b, p)
            Peaks certainly taken at the centres.
        energy : ndarray, shape (b,)
            Residual energy at the centres (J).

        """
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        rs = self.A_ref.shape[0]
        R = blocks(lo.shape[1]) * rs
        per = self.rem.shape[0] + self.rows.shape[0] * (
            1 + self.corners.shape[0])
        # boxes in groups whose arrays stay small (cache, memory)
        size = max(1, min(int(_GROUP_VALUES // (self.profile.intervals
                                                * max(per, 1))),
                          int(_GROUP_MATRICES // (R * R))))
        parts = [self._boxes(lo[i:i + size], hi[i:i + size], tolerance)
                 for i in range(0, lo.shape[0], size)]
        return tuple(np.concatenate(x) for x in zip(*parts))

    def _boxes(self, lo, hi, tolerance: float):
        """:meth:`boxes` on one group."""
        prof = self.profile
        m, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
        b, d = m.shape
        A, K = self.at(m)
        rs = A.shape[-1]
        nb = blocks(d)
        Ac = np.broadcast_to(self.coupling, (b,) + self.coupling.shape).copy()
        for k in range(nb):
            Ac[:, k * rs:(k + 1) * rs, k * rs:(k + 1) * rs] += A
        Bc = np.zeros((b, nb * rs))
        Bc[:, :rs] = self.B
        z0 = np.concatenate([self.x0, np.zeros((nb - 1) * rs)])
        G, H = zoh(Ac, Bc, prof.sample_time)
        Z = simulate_samples(G, H, prof.values, z0)
        W, Winv = self.weight(K)
        # every vertex of every box: (b, 2^d, d)
        corner = np.array(list(itertools.product((0, 1), repeat=d)))
        vertices = np.where(corner[None] == 1, hi[:, None], lo[:, None])
        Av = self.at(vertices)[0]
        WAW = W[:, None] @ Av @ Winv[:, None]
        mu = np.linalg.eigvalsh(0.5 * (WAW + np.swapaxes(WAW, -1, -2))
                                ).max(axis=(-2, -1))
        # int_0^tf e^(mu s) ds; beyond floating point the bound is inf
        with np.errstate(over='ignore', divide='ignore', invalid='ignore'):
            grow = np.where(mu == 0, self.tf, np.where(
                mu * self.tf > 700, math.inf,
                np.expm1(np.minimum(mu * self.tf, 700)) / mu))
        scale_r = np.concatenate(
            [np.ones((b, 1)), r, np.stack([r[:, j] * r[:, k]
                                           for j, k in self.pairs], 1)], 1)
        coef = self.corners[None] * scale_r[:, None]
        per = 1 + coef.shape[1]
        nrem, p = self.rem.shape[0], self.rows.shape[0]
        base = np.zeros((p, nb * rs))
        base[:, :rs] = self.rows
        lifted = np.einsum('bvk,cj->bcvkj', coef, self.rows).reshape(
            b, p, per - 1, nb * rs)
        rows = np.concatenate([np.broadcast_to(self.rem, (b,) + self.rem.shape),
                               np.concatenate([np.broadcast_to(
                                   base[None, :, None], (b, p, 1, nb * rs)),
                                   lifted], 2).reshape(b, p * per, nb * rs)],
                              1)
        tol = np.full((b, rows.shape[1]), 1e-3)
        if nrem:
            tol[:, :nrem] *= np.maximum(np.abs(Z @ self.rem.T).max(axis=1),
                                        1e-300)
        if p:
            tol[:, nrem:] = 1e-3 * tolerance * np.repeat(
                np.maximum(self.bounds, 1e-300), per)
        ob = output_bounds_batch(Ac, Bc, rows, Z, prof.values,
                                 prof.sample_time, tol)
        peak = ob.peak()
        # sum of r_i r_j r_k S_ijk, S_ijk = max_t ||W A_i x2_jk||
        coeff, at = np.zeros(b), 0
        for i, j, k, size in self.groups:
            coeff += r[:, i] * r[:, j] * r[:, k] * np.sqrt(np.sum(
                peak[:, at:at + size] ** 2, axis=1))
            at += size
        with np.errstate(invalid='ignore'):
            rho = np.where(coeff > 0, coeff * grow, 0.0)
        cert = certain(ob)[:, nrem:].reshape(b, p, per)
        upper = peak[:, nrem:].reshape(b, p, per)[:, :, 1:].max(axis=-1) \
            + np.linalg.norm(self.rows @ Winv, axis=-1) * rho[:, None]
        e_up, energy = self._energy(Z[:, -1], m, r, K, Winv, vertices, rho)
        return upper, e_up, cert[:, :, 0], energy

    def _energy(self, end, m, r, K, Winv, vertices, rho):
        """Bounds of E(tf) on the boxes and its values at the centres (J)."""
        plant = self.spec.plant
        rs = plant.state_dim
        n = plant.n
        b, d = m.shape
        nb = blocks(d)
        dz = end.reshape(b, nb, rs).copy()
        dz[:, 0] -= self.xf
        # Omega(p) = Omega(m) + sum_i delta_i Omega_i, Omega = diag(K, M):
        # the quadratic forms of every pair of blocks at once
        om0 = np.zeros((b, rs, rs))
        om0[:, :n, :n], om0[:, n:, n:] = K, plant.mass
        dzt = np.swapaxes(dz, -1, -2)
        q0 = dz @ om0 @ dzt
        q1 = dz[:, None, :, :n] @ self.K1 @ dzt[:, None, :n]
        g = q0.reshape(b, -1) @ self.feed0 + q1.reshape(b, -1) @ self.feed1
        # monomial 0 is the constant (sorted exponents)
        g0 = g[:, 0]
        if d == 1:
            gmax = _poly_max(g, r[:, 0])
        else:
            size = np.prod(r[:, None, :] ** np.array(self.monos)[None],
                           axis=-1)
            terms = np.where(self.even, np.maximum(g, 0.0), np.abs(g)) * size
            gmax = g0 + terms[:, 1:].sum(axis=1)
        om = om0[:, None].repeat(vertices.shape[1], axis=1)
        om[..., :n, :n] += np.tensordot(vertices - m[:, None], self.K1, 1)
        lam = np.linalg.eigvalsh(np.swapaxes(Winv, -1, -2)[:, None] @ om
                                 @ Winv[:, None]).max(axis=-1)
        omega = np.sqrt(np.maximum(lam, 0.0)).max(axis=1)
        root = np.sqrt(np.maximum(gmax, 0.0)) + omega * rho
        # past floating point (a fuzzed spec) the bound is inf: no warning
        with np.errstate(over='ignore', invalid='ignore'):
            e_up = np.where(root < 1e150, 0.5 * root * root, math.inf)
        return e_up, 0.5 * np.maximum(g0, 0.0)


def _poly_max(coefs: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Largest value on [-r, r] of every quintic ``coefs`` (b, 6), exactly."""
    P = np.polynomial.polynomial
    roots = np.zeros((coefs.shape[0], 4))
    der = coefs[:, 1:] * np.arange(1, 6)
    # the derivatives' roots as numpy finds them (companion eigenvalues),
    # all at once where the degree is 4 (else one by one); every root's
    # real part, clipped: extra candidates cannot overshoot
    full = (der[:, -1] != 0) & np.isfinite(der).all(axis=1)
    if full.any():
        comp = np.zeros((int(full.sum()), 4, 4))
        comp[:, [1, 2, 3], [0, 1, 2]] = 1.0
        comp[:, :, -1] -= der[full, :-1] / der[full, -1:]
        roots[full] = np.sort(np.linalg.eigvals(comp[:, ::-1, ::-1]),
                              axis=1).real
    for i in np.nonzero(~full)[0]:
        found = P.polyroots(der[i]).real
        roots[i] = np.resize(found, 4) if found.size else 0.0
    cand = np.concatenate([-r[:, None], r[:, None], np.clip(
        roots, -r[:, None], r[:, None])], axis=1)
    value = np.zeros_like(cand)
    for c in coefs.T[::-1]:
        value = c[:, None] + value * cand
    return value.max(axis=1)


# Values per array of one group of boxes (outputs times intervals: the
# arrays stay in cache), entries of its chain matrices (the simulation
# holds up to 64 powers of each: 128 MB at most).
_GROUP_VALUES = 32_768
_GROUP_MATRICES = 250_000


__all__ = ['BoxModel', 'MAX_BOX_PARAMETERS', 'CORNERS', 'CORNERS_COARSE',
           'lifted_corners', 'pairs', 'blocks', 'log_norm', 'certain']
