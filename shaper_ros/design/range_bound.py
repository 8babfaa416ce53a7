"""
The certified bound of a profile's figures on one box of parameter values.

For uncertain parameters p = (p_1 .. p_d) in a box ``B = [m - r, m + r]``
(centre m, half-widths r), :meth:`BoxModel.box` bounds from above, for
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

from .continuous import output_bounds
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
    return np.maximum((ob.upper - 2 * ob.error).max(axis=0),
                      -(ob.lower + 2 * ob.error).min(axis=0))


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
        self.A1 = [plant.state_space_derivative(n)[0] for n in self.names]
        self.K1 = [plant.parameter(n).stiffness for n in self.names]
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
        # exponent of every block's monomial
        eye = np.eye(d, dtype=int)
        self.exps = [np.zeros(d, int)] + list(eye) + [eye[j] + eye[k]
                                                      for j, k in self.pairs]

    def values(self, p) -> dict:
        """Plant parameter values at the point p (shape (d,))."""
        return {**self.base, **dict(zip(self.names, map(float, p)))}

    def weight(self, p) -> tuple[np.ndarray, np.ndarray]:
        """W and W^-1 at the point p."""
        _, _, K = self.spec.plant.matrices(self.values(p))
        Kt = self.Linv @ K @ self.Linv.T
        lam, Q = np.linalg.eigh(0.5 * (Kt + Kt.T))
        s = np.sqrt(np.maximum(lam, 0.0) + self.alpha)
        S, Sinv = (Q * s) @ Q.T, (Q / s) @ Q.T
        n = self.L.shape[0]
        W, Winv = np.zeros((2 * n, 2 * n)), np.zeros((2 * n, 2 * n))
        W[:n, :n], W[n:, n:] = S @ self.L.T, self.L.T
        Winv[:n, :n], Winv[n:, n:] = self.Linv.T @ Sinv, self.Linv.T
        return W, Winv

    def found(self, p) -> tuple[np.ndarray, float]:
        """Peaks certainly taken and the residual energy at the point p."""
        plant, prof = self.spec.plant, self.profile
        A, B = plant.state_space(self.values(p))
        G, H = zoh(A, B, prof.sample_time)
        X = simulate_samples(G, H, prof.values, self.x0)
        energy = float(plant.energy(X[-1], self.spec.move.end,
                                    self.values(p)))
        if not self.rows.size:
            return np.zeros(0), energy
        ob = output_bounds(A, B, self.rows, X, prof.values,
                           prof.sample_time, 1e-9 * self.bounds)
        return certain(ob), energy

    def _chain(self, m):
        """Return A at m and the expansion model (Ac, Bc) of its blocks."""
        d = len(self.names)
        A, B = self.spec.plant.state_space(self.values(m))
        rs = A.shape[0]
        nb = blocks(d)
        Ac = np.zeros((nb * rs, nb * rs))

        def put(i, j, block):
            Ac[i * rs:(i + 1) * rs, j * rs:(j + 1) * rs] += block

        for b in range(nb):
            put(b, b, A)
        for i in range(d):
            put(1 + i, 0, self.A1[i])
        for q, (j, k) in enumerate(self.pairs):
            put(1 + d + q, 1 + k, self.A1[j])
            if j != k:
                put(1 + d + q, 1 + j, self.A1[k])
        Bc = np.concatenate([B, np.zeros((nb - 1) * rs)])
        return A, Ac, Bc

    def box(self, lo, hi, tolerance: float):
        """
        Simulate the centre of the box [lo, hi] and bound the figures on it.

        Parameters
        ----------
        lo, hi : ndarray, shape (d,)
            The box's corners.
        tolerance : float
            Relative accuracy the peaks are computed to (a share of it).

        Returns
        -------
        upper : ndarray, shape (p,)
            Bounds of the output peaks on the box.
        energy_upper : float
            Bound of the residual energy on the box (J).
        found : ndarray, shape (p,)
            Peaks certainly taken at the centre.
        energy : float
            Residual energy at the centre (J).

        """
        plant, prof = self.spec.plant, self.profile
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        m, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
        d = m.size
        A, Ac, Bc = self._chain(m)
        rs = A.shape[0]
        nb = blocks(d)
        z0 = np.concatenate([self.x0, np.zeros((nb - 1) * rs)])
        G, H = zoh(Ac, Bc, prof.sample_time)
        Z = simulate_samples(G, H, prof.values, z0)
        W, Winv = self.weight(m)
        vertices = list(itertools.product(*zip(lo, hi)))
        mu = max(log_norm(W @ plant.state_space(self.values(q))[0] @ Winv)
                 for q in vertices)
        # int_0^tf e^(mu s) ds; beyond floating point the bound is inf
        grow = self.tf if mu == 0 else math.inf if mu * self.tf > 700 \
            else math.expm1(mu * self.tf) / mu
        # remainder rows: W A_i on every second-order block
        rows, sizes, weights = [], [], []
        for i, rem in enumerate(self.rem_rows):
            for q, (j, k) in enumerate(self.pairs):
                block = np.zeros((rem.shape[0], nb * rs))
                block[:, (1 + d + q) * rs:(2 + d + q) * rs] = rem
                rows.append(block)
                sizes.append(rem.shape[0])
                weights.append(r[i] * r[j] * r[k])
        nrem = sum(sizes)
        scale_r = np.concatenate([[1.0], r, [r[j] * r[k]
                                             for j, k in self.pairs]])
        coef = self.corners * scale_r
        per = 1 + coef.shape[0]
        for c in self.rows:
            rows.append(np.concatenate([c, np.zeros((nb - 1) * rs)])[None])
            rows.append(np.kron(coef, c[None]))
        rows = np.vstack(rows)
        scale = np.maximum(np.abs(Z @ rows.T).max(axis=0), 1e-300)
        tol = np.full(rows.shape[0], 1e-3)
        if self.rows.size:
            tol[nrem:] = 1e-3 * tolerance * np.repeat(
                np.maximum(self.bounds, 1e-300), per)
        tol[:nrem] *= scale[:nrem]
        ob = output_bounds(Ac, Bc, rows, Z, prof.values, prof.sample_time,
                           tol)
        peak = ob.peak()
        # sum of r_i r_j r_k S_ijk, S_ijk = max_t ||W A_i x2_jk||
        coeff, at = 0.0, 0
        for size, w in zip(sizes, weights):
            coeff += w * float(np.sqrt(np.sum(peak[at:at + size] ** 2)))
            at += size
        rho = coeff * grow if coeff > 0 else 0.0
        p = self.rows.shape[0]
        upper, found = np.empty(p), np.empty(p)
        cert = certain(ob)
        for i, c in enumerate(self.rows):
            j = nrem + i * per
            found[i] = cert[j]
            upper[i] = peak[j + 1:j + per].max() + np.linalg.norm(
                c @ Winv) * rho
        e_up, energy = self._energy(Z[-1], m, r, Winv, vertices, rho)
        return upper, e_up, found, energy

    def _energy(self, end, m, r, Winv, vertices, rho):
        """Bound of E(tf) on the box and its value at the centre (J)."""
        plant = self.spec.plant
        rs = plant.state_dim
        n = plant.n
        d = m.size
        nb = blocks(d)
        dz = end.reshape(nb, rs).copy()
        dz[0] -= self.xf
        # Omega(p) = Omega(m) + sum_i delta_i Omega_i, Omega = diag(K, M):
        # the quadratic forms of every pair of blocks at once
        K = plant.matrices(self.values(m))[2]
        om0 = np.zeros((rs, rs))
        om0[:n, :n], om0[n:, n:] = K, plant.mass
        q0 = dz @ om0 @ dz.T
        q1 = [dz[:, :n] @ K1 @ dz[:, :n].T for K1 in self.K1]
        g: dict[tuple, float] = {}
        for a in range(nb):
            for b in range(nb):
                e = self.exps[a] + self.exps[b]
                g[tuple(e)] = g.get(tuple(e), 0.0) + q0[a, b]
                for i in range(d):
                    e[i] += 1
                    g[tuple(e)] = g.get(tuple(e), 0.0) + q1[i][a, b]
                    e[i] -= 1
        g0 = g.pop(tuple(np.zeros(d, int)), 0.0)
        if d == 1:
            coefs = np.zeros(6)
            coefs[0] = g0
            for (k,), v in g.items():
                coefs[k] += v
            P = np.polynomial.polynomial
            # every root's real part, clipped: extra candidates cannot
            # overshoot
            cand = np.r_[-r[0], r[0], np.clip(
                P.polyroots(P.polyder(coefs)).real, -r[0], r[0])]
            gmax = float(P.polyval(cand, coefs).max())
        else:
            gmax = g0
            for e, v in g.items():
                size = float(np.prod(r ** np.array(e)))
                gmax += (max(v, 0.0) if all(k % 2 == 0 for k in e)
                         else abs(v)) * size
        omega = 0.0
        for q in vertices:
            om = om0.copy()
            for di, K1 in zip(np.asarray(q) - m, self.K1):
                om[:n, :n] += di * K1
            omega = max(omega, math.sqrt(max(float(np.linalg.eigvalsh(
                Winv.T @ om @ Winv).max()), 0.0)))
        root = math.sqrt(max(float(gmax), 0.0)) + omega * rho
        # past floating point (a fuzzed spec) the bound is inf: no warning
        e_up = 0.5 * root * root if root < 1e150 else math.inf
        return e_up, 0.5 * max(float(g0), 0.0)


__all__ = ['BoxModel', 'MAX_BOX_PARAMETERS', 'CORNERS', 'CORNERS_COARSE',
           'lifted_corners', 'pairs', 'blocks', 'log_norm', 'certain']
