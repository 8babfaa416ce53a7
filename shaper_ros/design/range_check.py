"""
The worst case of a profile over the whole uncertainty range, certified.

For a profile and an uncertain parameter p in [low, high],
:func:`range_check` bounds from above, over the whole range (not only at
samples), the continuous-time peak ``f(p) = max over [0, tf] |L x(t; p)|``
of every constrained output (output units) and the residual energy
``E(p)`` at tf about the target (J), and finds where they are largest.

The bound on an interval
------------------------
The range is cut into intervals I = [m - r, m + r].  K and C are affine in
p and B does not depend on it, so with A1 = dA/dp and delta = p - m the
state is ``x(t; p) = x0 + delta x1 + delta^2 x2 + R`` where ``x0`` is the
state at m and ``x_k = (1/k!) d^k x / dp^k`` at m obey the chain ``x_k' =
A(m) x_k + A1 x_(k-1)`` (from rest): one exact ZOH simulation of a model
three times the size gives all three.  The remainder obeys ``R' = A(p) R +
delta^3 A1 x2``, ``R(0) = 0``.  In the weighted norm ``||z||_W = ||W z||``
(W: mass-normalized, stiffness-weighted coordinates of the plant at m,
``W = diag((K~ + a I)^(1/2) L^T, L^T)``, ``M = L L^T``, ``a = 1/tf^2``)
``||expm(A(p) s)||_W <= exp(mu s)`` with ``mu`` the logarithmic norm,
the largest eigenvalue of the symmetric part of ``W A(p) W^-1``; it is
convex in p, so its largest value on I is at an end.  Hence for all p in I
and t in [0, tf]

    ||W R(t)|| <= rho = r^3 S E(mu_I, tf),   S = max_t ||W A1 x2(t)||,
    E(mu, t) = (exp(mu t) - 1) / mu,

and ``|L R| <= ||L W^-1|| rho``.  The polynomial part is exact in the
pair (delta, delta^2), which lies in the polygon bounded by ``delta^2 <=
r^2`` and the tangents of the parabola at 0, +-r/2 and +-r; ``|L (x0 +
delta x1 + eps x2)|`` is convex in (delta, eps), so its largest value is
at one of the polygon's six corners.  So

    f(p) <= max over the corners of max_t |L (x0 + d x1 + e x2)(t)|
            + ||L W^-1|| rho      for every p in I,

where every ``max_t`` is the rigorous continuous-time bound of
:func:`~shaper_ros.design.continuous.output_bounds` (as is S, row by row
of ``W A1``).  At tf, ``sqrt(2 E(p)) = ||Omega(p)^(1/2) (x(tf) - x_f)||``
with ``Omega = diag(K(p), M)``: the polynomial ``(P^T Omega P)(delta)``
of degree 5 is maximized exactly (roots of its derivative) and the
remainder adds ``max_p ||Omega(p)^(1/2) W^-1|| rho`` (again convex in p).
Every term is computed, none estimated (to floating-point rounding, as in
:mod:`~shaper_ros.design.continuous`).

The sweep
---------
Eight equal intervals first; the ends of the range and every interval's
centre are simulated, and the largest value found there (a value the
output certainly takes: the bound less its interpolation error) is the
worst found.  Every interval whose bound exceeds the worst found by more
than ``tolerance`` (relative) is halved, until none does (certified) or
``MAX_PLANTS`` plants were simulated or ``RANGE_SECONDS`` passed
(``certified`` False; the bounds are still bounds, looser than asked).
The gap shrinks as r^2 near an interior worst case and at the ends.

Several uncertain parameters are swept one at a time, the others at their
nominal values (the box itself is not covered).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import time
from typing import Callable, TYPE_CHECKING

import numpy as np
import scipy.linalg

from .continuous import output_bounds
from .discrete import simulate_samples, zoh
from .force_profile import Profile
from .spec import DesignSpec, Uncertainty

if TYPE_CHECKING:       # result.py is above this module
    from .result import DesignResult

# Relative gap between the certified bound and the worst found; most plants
# simulated per parameter; intervals of the first sweep.
RANGE_TOLERANCE = 1e-3
MAX_PLANTS = 256
FIRST_INTERVALS = 8
# Most multiply-adds of one parameter's sampled simulations (a few seconds;
# none when not even the first sweep fits); seconds after which no further
# round of halving starts (each round's bounds are complete).
MAX_WORK = 4e9
RANGE_SECONDS = 2.0
# (delta, delta^2) corners of the polygon around the parabola, over r.
_CORNERS = ((-1.0, 1.0), (1.0, 1.0), (-0.75, 0.5), (0.75, 0.5),
            (-0.25, 0.0), (0.25, 0.0))


class RangeTooLarge(ValueError):
    """The range check would take too long for this plant and N."""


@dataclass(frozen=True, eq=False)
class RangeCheck:
    """
    Worst case of a profile over one parameter's range.

    Attributes
    ----------
    parameter : str
    low, high : float
        The range.
    points : ndarray, shape (P,)
        Parameter values simulated, ascending.
    peaks : dict of str to ndarray, shape (P,)
        Continuous-time peak of each output found at ``points``.
    energy : ndarray, shape (P,)
        Residual energy at tf found at ``points`` (J).
    edges : ndarray, shape (I + 1,)
        The final intervals.
    upper : dict of str to ndarray, shape (I,)
        Certified bound of each output's peak on each interval.
    energy_upper : ndarray, shape (I,)
        Certified bound of the residual energy on each interval (J).
    certified : bool
        Every bound is within ``tolerance`` of the worst found.
    tolerance : float
        Relative gap asked for.
    seconds : float

    """

    parameter: str
    low: float
    high: float
    points: np.ndarray
    peaks: dict
    energy: np.ndarray
    edges: np.ndarray
    upper: dict
    energy_upper: np.ndarray
    certified: bool
    tolerance: float
    seconds: float

    def bound(self, name: str | None = None) -> float:
        """Certified worst peak of output ``name`` (energy when None)."""
        return float((self.energy_upper if name is None
                      else self.upper[name]).max())

    def found(self, name: str | None = None) -> tuple[float, float]:
        """Return the worst value simulated and where (energy if no name)."""
        y = self.energy if name is None else self.peaks[name]
        i = int(np.argmax(y))
        return float(y[i]), float(self.points[i])


class _Model:
    """The plant along one parameter, and what every interval shares."""

    def __init__(self, spec: DesignSpec, profile: Profile, name: str):
        plant = spec.plant
        self.spec, self.profile, self.name = spec, profile, name
        self.rows = np.array([c.row for c in spec.constraints]).reshape(
            -1, plant.state_dim)
        self.bounds = np.array([c.bound for c in spec.constraints])
        self.A1, _ = plant.state_space_derivative(name)
        self.K1 = plant.parameter(name).stiffness
        self.x0 = spec.move.state('start')
        self.xf = spec.move.state('end')
        self.tf = profile.final_time
        self.alpha = 1.0 / self.tf ** 2
        n = plant.n
        self.L = scipy.linalg.cholesky(plant.mass, lower=True)
        self.Linv = scipy.linalg.solve_triangular(self.L, np.eye(n),
                                                  lower=True)
        # W A1 does not depend on the stiffness weight (A1's top rows are 0)
        WA1 = np.vstack([np.zeros((n, 2 * n)),
                         self.L.T @ self.A1[n:]])
        _, sv, vt = np.linalg.svd(WA1)
        keep = sv > 1e-12 * max(sv.max(initial=0.0), 1e-300)
        self.rem_rows = sv[keep, None] * vt[keep]

    def values(self, p: float) -> dict:
        return {self.name: float(p)}

    def weight(self, p: float) -> tuple[np.ndarray, np.ndarray]:
        """W and W^-1 at parameter value p."""
        _, _, K = self.spec.plant.matrices(self.values(p))
        Kt = self.Linv @ K @ self.Linv.T
        lam, Q = np.linalg.eigh(0.5 * (Kt + Kt.T))
        s = np.sqrt(np.maximum(lam, 0.0) + self.alpha)
        S, Sinv = (Q * s) @ Q.T, (Q / s) @ Q.T
        W = scipy.linalg.block_diag(S @ self.L.T, self.L.T)
        Winv = scipy.linalg.block_diag(self.Linv.T @ Sinv, self.Linv.T)
        return W, Winv

    def found(self, p: float) -> tuple[np.ndarray, float]:
        """Peaks certainly taken and the residual energy at p."""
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
        return _certain(ob), energy

    def interval(self, a: float, b: float, tolerance: float):
        """
        Simulate the centre of [a, b] and bound the figures on it.

        Returns
        -------
        upper : ndarray, shape (p,)
            Bounds of the output peaks on [a, b].
        energy_upper : float
            Bound of the residual energy on [a, b] (J).
        found : ndarray, shape (p,)
            Peaks certainly taken at the centre.
        energy : float
            Residual energy at the centre (J).

        """
        plant, prof = self.spec.plant, self.profile
        m, r = 0.5 * (a + b), 0.5 * (b - a)
        A, B = plant.state_space(self.values(m))
        rs = A.shape[0]
        Ac = np.zeros((3 * rs, 3 * rs))
        for k in range(3):
            Ac[k * rs:(k + 1) * rs, k * rs:(k + 1) * rs] = A
            if k:
                Ac[k * rs:(k + 1) * rs, (k - 1) * rs:k * rs] = self.A1
        Bc = np.concatenate([B, np.zeros(2 * rs)])
        z0 = np.concatenate([self.x0, np.zeros(2 * rs)])
        G, H = zoh(Ac, Bc, prof.sample_time)
        Z = simulate_samples(G, H, prof.values, z0)
        W, Winv = self.weight(m)
        mu = max(_log_norm(W @ plant.state_space(self.values(q))[0] @ Winv)
                 for q in (a, b))
        # int_0^tf e^(mu s) ds; beyond floating point the bound is inf
        grow = self.tf if mu == 0 else math.inf if mu * self.tf > 700 \
            else math.expm1(mu * self.tf) / mu
        zero = np.zeros_like(self.rem_rows)
        rows = [np.hstack([zero, zero, self.rem_rows])]
        for c in self.rows:
            rows.append(np.hstack([c, 0 * c, 0 * c])[None])
            rows.append(np.array([np.hstack([c, d * r * c, e * r * r * c])
                                  for d, e in _CORNERS]))
        rows = np.vstack(rows)
        scale = np.maximum(np.abs(Z @ rows.T).max(axis=0), 1e-300)
        tol = np.full(rows.shape[0], 1e-3)
        nrem = self.rem_rows.shape[0]
        per = 1 + len(_CORNERS)
        if self.rows.size:
            tol[nrem:] = 1e-3 * tolerance * np.repeat(
                np.maximum(self.bounds, 1e-300), per)
        tol[:nrem] *= scale[:nrem]
        ob = output_bounds(Ac, Bc, rows, Z, prof.values, prof.sample_time,
                           tol)
        peak = ob.peak()
        S = float(np.sqrt(np.sum(peak[:nrem] ** 2)))
        rho = r ** 3 * S * grow if S > 0 else 0.0
        p = self.rows.shape[0]
        upper, found = np.empty(p), np.empty(p)
        cert = _certain(ob)
        for i, c in enumerate(self.rows):
            j = nrem + i * per
            found[i] = cert[j]
            upper[i] = peak[j + 1:j + per].max() + np.linalg.norm(
                c @ Winv) * rho
        # residual energy at tf
        end = Z[-1]
        dz = [end[:rs] - self.xf, end[rs:2 * rs], end[2 * rs:]]
        om0 = scipy.linalg.block_diag(plant.matrices(self.values(m))[2],
                                      plant.mass)
        om1 = scipy.linalg.block_diag(self.K1, 0 * plant.mass)
        g = np.zeros(6)
        for i in range(3):
            for j in range(3):
                g[i + j] += dz[i] @ om0 @ dz[j]
                g[i + j + 1] += dz[i] @ om1 @ dz[j]
        poly = np.polynomial.Polynomial(g)
        # every root's real part, clipped: extra candidates cannot overshoot
        cand = np.r_[-r, r, np.clip(poly.deriv().roots().real, -r, r)]
        gmax = float(poly(cand).max())
        omega = max(math.sqrt(max(float(np.linalg.eigvalsh(
            Winv.T @ (om0 + d * om1) @ Winv).max()), 0.0)) for d in (-r, r))
        e_up = 0.5 * (math.sqrt(max(gmax, 0.0)) + omega * rho) ** 2
        energy = 0.5 * max(float(g[0]), 0.0)
        return upper, e_up, found, energy


def _log_norm(A: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part: ``||expm(A s)|| <= e^(mu s)``."""
    return float(np.linalg.eigvalsh(0.5 * (A + A.T)).max())


def _certain(ob) -> np.ndarray:
    """Largest |y| the output certainly takes: a bound less its error."""
    return np.maximum((ob.upper - 2 * ob.error).max(axis=0),
                      -(ob.lower + 2 * ob.error).min(axis=0))


def range_check(spec: DesignSpec, profile: Profile,
                uncertainty: Uncertainty | None = None,
                tolerance: float = RANGE_TOLERANCE,
                max_plants: int = MAX_PLANTS) -> RangeCheck:
    """
    Bound the worst case of ``profile`` over one parameter's whole range.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec (plant, move, constraints).
    profile : Profile
        The profile.
    uncertainty : Uncertainty, optional
        The parameter and range (default: the spec's first).
    tolerance : float
        Relative gap between the bounds and the worst found to reach.
    max_plants : int
        Most plants simulated (work limit; fewer where ``MAX_WORK``
        multiply-adds do not suffice, RangeTooLarge where not even the
        first sweep fits).

    Returns
    -------
    RangeCheck

    """
    t0 = time.perf_counter()
    unc = uncertainty or spec.uncertainty[0]
    per_plant = 2.0 * profile.intervals * (3 * spec.plant.state_dim) ** 2
    max_plants = min(max_plants, int(MAX_WORK // per_plant))
    if max_plants < FIRST_INTERVALS + 2:
        raise RangeTooLarge(f'about {per_plant:.2g} multiply-adds per '
                            f'plant, over {MAX_WORK:g} for the first sweep')
    model = _Model(spec, profile, unc.parameter)
    names = [c.name for c in spec.constraints]
    floor = 1e-6 * model.bounds
    move = float(np.abs(spec.move.end - spec.move.start).max())
    e_floor = 1e-12 * max(spec.input_limit * move, 1e-300)
    points, peaks, energy = [], [], []
    for p in (unc.low, unc.high):
        f, e = model.found(p)
        points.append(p)
        peaks.append(f)
        energy.append(e)
    edges = np.linspace(unc.low, unc.high, FIRST_INTERVALS + 1)
    todo = list(zip(edges[:-1], edges[1:]))
    done = []
    certified = False
    while todo:
        for a, b in todo:
            up, e_up, f, e = model.interval(a, b, tolerance)
            done.append((a, b, up, e_up))
            points.append(0.5 * (a + b))
            peaks.append(f)
            energy.append(e)
        best = np.max(peaks, axis=0) if names else np.zeros(0)
        e_best = max(energy)
        tol = tolerance * np.maximum(best, floor)
        e_tol = tolerance * max(e_best, e_floor)
        keep, todo = [], []
        for item in done:
            a, b, up, e_up = item
            if np.all(up <= best + tol) and e_up <= e_best + e_tol:
                keep.append(item)
            else:
                todo.append(item)
        if not todo:
            certified = True
            done = keep
            break
        if len(points) + 2 * len(todo) > max_plants or \
                time.perf_counter() - t0 > RANGE_SECONDS or \
                (todo[0][1] - todo[0][0]) < 1e-12 * (unc.high - unc.low):
            break
        done = keep
        todo = [half for a, b, _, _ in todo
                for half in ((a, 0.5 * (a + b)), (0.5 * (a + b), b))]
    done.sort(key=lambda item: item[0])
    order = np.argsort(points, kind='stable')
    P = np.array(peaks).reshape(len(points), -1)[order]
    return RangeCheck(
        parameter=unc.parameter, low=unc.low, high=unc.high,
        points=np.array(points)[order],
        peaks={name: P[:, i] for i, name in enumerate(names)},
        energy=np.array(energy)[order],
        edges=np.array([d[0] for d in done] + [done[-1][1]]),
        upper={name: np.array([d[2][i] for d in done])
               for i, name in enumerate(names)},
        energy_upper=np.array([d[3] for d in done]),
        certified=certified, tolerance=tolerance,
        seconds=time.perf_counter() - t0)


def range_report(spec: DesignSpec, profile: Profile,
                 say: Callable[[str], None] | None = None,
                 tolerance: float = RANGE_TOLERANCE) -> dict:
    """
    Return the worst-case keys of a design report over the whole range.

    Every uncertain parameter is swept over its range (the others at their
    nominal values).  ``worst_case_output`` is the certified bound of the
    output worst relative to its limit (the objective outputs for minimax;
    output units), ``worst_case_parameter`` where the worst was found.

    Returns
    -------
    dict
        ``worst_case_output``, ``worst_case_parameter``,
        ``worst_case_outputs``, ``worst_case_residual_energy`` (J),
        ``worst_case_certified``, ``range_points`` and ``range_check``
        (details and the curves for figures).

    """
    say = say or (lambda _msg: None)
    checks: list[RangeCheck] = []
    for unc in spec.uncertainty:
        say(f'certifying the worst case over {unc.parameter} in '
            f'[{unc.low:g}, {unc.high:g}]')
        checks.append(range_check(spec, profile, unc, tolerance))
    nominal = {u.parameter: spec.plant.parameter(u.parameter).nominal
               for u in spec.uncertainty}
    cons = [c for c in spec.constraints
            if c.objective or spec.design.method != 'minimax']
    outputs, where = {}, {}
    for c in spec.constraints:
        best = max(checks, key=lambda rc: rc.bound(c.name))
        outputs[c.name] = best.bound(c.name)
        where[c.name] = {**nominal,
                         best.parameter: best.found(c.name)[1]}
    e_check = max(checks, key=lambda rc: rc.bound())
    out = {'worst_case_outputs': outputs,
           'worst_case_residual_energy': e_check.bound(),
           'worst_case_residual_energy_parameter': {
               **nominal, e_check.parameter: e_check.found()[1]},
           'worst_case_certified': all(rc.certified for rc in checks),
           'range_points': int(sum(rc.points.size for rc in checks))}
    worst = max(cons, key=lambda c: outputs[c.name] / c.bound, default=None)
    out['worst_case_output'] = outputs[worst.name] if worst else math.nan
    out['worst_case_parameter'] = where[worst.name] if worst else nominal
    out['range_check'] = {
        'tolerance': tolerance,
        'seconds': float(sum(rc.seconds for rc in checks)),
        'parameters': 'each over its range, the others nominal'
        if len(checks) > 1 else checks[0].parameter,
        'found': {c.name: max(rc.found(c.name)[0] for rc in checks)
                  for c in spec.constraints},
        'residual_energy_found': max(rc.found()[0] for rc in checks),
        'curves': [_curve(rc) for rc in checks]}
    say(f'worst case over the range: {out["range_points"]} plants, '
        + ('certified' if out['worst_case_certified'] else
           'NOT certified within the tolerance (work limit)'))
    return out


def with_range_check(result: 'DesignResult',
                     say: Callable[[str], None] | None = None
                     ) -> 'DesignResult':
    """
    Return ``result`` with the worst case over the range in its report.

    Only for a designed profile whose spec has an ``uncertainty`` block;
    the keys of :func:`range_report` go to ``extra`` (the JSON report),
    where for minimax they replace the worst case over the samples, kept
    as ``worst_case_output_samples`` and ``worst_case_parameter_samples``.
    A numerical failure of the check leaves the design as it is, with
    ``worst_case_certified`` false and the reason.
    """
    spec = result.spec
    if not result.ok or not spec.uncertainty:
        return result
    extra = dict(result.extra)
    if result.worst_case_output is not None:
        extra['worst_case_output_samples'] = result.worst_case_output
        extra['worst_case_parameter_samples'] = result.worst_case_parameter
    try:
        extra.update(range_report(spec, result.profile, say))
    except RangeTooLarge as exc:
        extra.update(worst_case_certified=False, range_check={
            'message': f'range check skipped: {exc}'})
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError,
            ZeroDivisionError, ValueError) as exc:
        extra.update(worst_case_certified=False, range_check={
            'message': f'range check failed: {type(exc).__name__}: {exc}'})
    return replace(result, extra=extra)


def _curve(rc: RangeCheck) -> dict:
    return {'parameter': rc.parameter, 'low': rc.low, 'high': rc.high,
            'certified': rc.certified, 'points': rc.points,
            'peaks': rc.peaks, 'residual_energy': rc.energy,
            'edges': rc.edges, 'upper': rc.upper,
            'residual_energy_upper': rc.energy_upper}


__all__ = ['RANGE_TOLERANCE', 'MAX_PLANTS', 'MAX_WORK', 'RangeCheck',
           'RangeTooLarge', 'range_check', 'range_report', 'with_range_check']
