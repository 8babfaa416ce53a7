"""
Adaptive minimax samples: the worst over the whole range, not the samples.

A minimax design holds its figures at the sampled parameter values only;
between them a plant may fare worse (issue 10: a three-mass chain over k2
in [1, 5] with its two end samples).  With ``uncertainty.adaptive: true``
(the default) :func:`minimax_over_range` designs at the first samples,
certifies the worst case of the result over the whole range
(:func:`~shaper_ros.design.range_check.with_range_check`), adds the
parameter values where the range's worst output and residual energy were
found to the samples, and designs again, until for both figures the
certified bound over the range is within ``design.range_tolerance``
(relative) of the worst over the samples: then the design's worst over
its samples is its worst over the range, to that tolerance.

The loop needs only "design with these samples" and "the range worst of
that result": any minimax mode (``design.minimize``) that reports its
sampled plants (``DesignResult.samples``) works with it.  It stops after
``MAX_ROUNDS`` designs or when ``ADAPTIVE_SECONDS`` have passed (no new
round starts), when the worst already lies at a sample (the range check's
own gap), or when a design fails (more samples can make an LP
infeasible: that answer is returned, it is the truth about the range);
the report then says the worst is NOT within the tolerance.

The first samples: one parameter, its grid (``uncertainty.samples``);
several, each one's grid with the others nominal and the corners of the
box (not the full grid; points of the box are added where needed).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import itertools
import math
import time
from typing import Callable

import numpy as np

from .minimax import minimax_design, parameter_samples
from .range_check import with_range_check
from .result import DesignResult, Progress
from .spec import DesignSpec, OutputLimit

# Most designs of one adaptive minimax; seconds after which no new round
# starts; the range check's own tolerance as a share of range_tolerance
# (the rest is the room between the sampled worst and the range's).
MAX_ROUNDS = 12
ADAPTIVE_SECONDS = 600.0
CHECK_SHARE = 0.5
# Figures this small (of the limit; sqrt J per unit of u_max * move) agree.
FLOOR = 1e-6
# Most points added per round and per figure, and their least distance
# (relative to each parameter's range).
MAX_ADDED = 6
SEPARATION = 0.05
# design.minimize time and energy hold the objective outputs as hard limits
# on every plant of the range (with design.limits: continuous; the samples
# convention holds them at the samples only); the sampled worst reaches the
# limit and the
# range's worst is certified only to range_tolerance above it, so these
# modes hold the objective outputs at (1 - range_tolerance) of their limits
# (the price: about range_tolerance in tf or eps) and the certified worst
# over the range must then be within its limit (to LIMIT_TOL) or the
# answer is not optimal.
HARD_MODES = ('time', 'energy')
LIMIT_TOL = 1e-6


@dataclass(frozen=True)
class Worst:
    """
    One figure's worst over the samples and over the range.

    Attributes
    ----------
    figure : str
        ``output`` (the worst objective output over its limit) or
        ``sqrt_residual_energy`` (sqrt J).
    sampled : float
        The worst over the sampled plants.
    bound : float
        The certified bound over the whole range.
    point : dict
        Where the range's worst was found, {name: value}.
    floor : float
        Below this the two agree whatever their ratio.

    """

    figure: str
    sampled: float
    bound: float
    point: dict
    floor: float

    def agrees(self, tolerance: float) -> bool:
        """Whether the bound is within ``tolerance`` of the sampled worst."""
        return self.bound <= max(self.sampled, self.floor) * (1 + tolerance)


def range_worsts(result: DesignResult) -> list[Worst]:
    """
    Return the sampled and the range's worst of a range-checked design.

    Parameters
    ----------
    result : DesignResult
        A design with its sampled plants (``samples``) and the keys of
        :func:`~shaper_ros.design.range_check.range_report` in ``extra``.

    Returns
    -------
    list of Worst
        The objective outputs (relative to their limits) and the square
        root of the residual energy; empty without a range check.

    """
    spec, rep = result.spec, result.extra
    if 'worst_case_outputs' not in rep or not result.samples:
        return []
    out = []
    objective = [c for c in spec.constraints if c.objective]
    if objective:
        bounds = rep['worst_case_outputs']
        sampled = max(e.peaks[c.name] / c.bound for e in result.samples
                      for c in objective)
        bound = max(bounds[c.name] / c.bound for c in objective)
        out.append(Worst('output', sampled, bound,
                         dict(rep['worst_case_parameter']), FLOOR))
    move = float(abs(spec.move.end - spec.move.start).max())
    sampled = math.sqrt(max(max(e.residual_energy for e in result.samples),
                            0.0))
    out.append(Worst('sqrt_residual_energy', sampled,
                     math.sqrt(max(rep['worst_case_residual_energy'], 0.0)),
                     dict(rep['worst_case_residual_energy_parameter']),
                     FLOOR * math.sqrt(spec.input_limit * max(move, 1e-300))))
    return out


def candidates(result: DesignResult, worst: Worst, tolerance: float,
               most: int = MAX_ADDED) -> list[dict]:
    """
    Return where a figure exceeds its sampled worst: the points to add.

    The plants the range check simulated where the figure exceeds the
    sampled worst by more than ``tolerance``, the worst first, each at
    least ``SEPARATION`` of the range (in every parameter's own scale)
    from the ones before (several local worsts at once: fewer rounds);
    the range's worst point first in any case.
    """
    spec = result.spec
    rc = result.extra.get('range_check', {})
    uncs = spec.uncertainty
    names = [u.parameter for u in uncs]
    if 'box' in rc:
        data = rc['box']
        pts = np.asarray(data['points'], float).reshape(-1, len(names))
    elif rc.get('curves'):
        data = rc['curves'][0]
        pts = np.asarray(data['points'], float).reshape(-1, 1)
    else:
        return [worst.point]
    if worst.figure == 'output':
        y = np.max([np.asarray(data['peaks'][c.name], float) / c.bound
                    for c in spec.constraints if c.objective], axis=0)
    else:
        y = np.sqrt(np.maximum(np.asarray(data['residual_energy'],
                                          float), 0.0))
    level = max(worst.sampled, worst.floor) * (1 + tolerance)
    if len(names) == 1:
        found = local_worsts(pts[:, 0], y, level)[:most - 1]
        return [worst.point] + [{names[0]: float(x)} for x in found]
    span = np.array([u.high - u.low for u in uncs])
    chosen = [np.array([worst.point[n] for n in names])]
    for i in np.argsort(-y, kind='stable'):
        if y[i] <= level or len(chosen) >= most:
            break
        if all(np.max(np.abs(pts[i] - c) / span) >= SEPARATION
               for c in chosen):
            chosen.append(pts[i])
    return [dict(zip(names, map(float, c))) for c in chosen]


def local_worsts(x: np.ndarray, y: np.ndarray, level: float) -> list:
    """
    Local maxima of y(x) above ``level``, the largest first.

    Each at the vertex of the parabola through it and its neighbours
    (clipped to them): nearer the true maximum than the point simulated.
    """
    order = np.argsort(x, kind='stable')
    x, y = x[order], y[order]
    out = []
    for i in range(x.size):
        if y[i] <= level or (i and y[i - 1] > y[i]) or \
                (i + 1 < x.size and y[i + 1] > y[i]):
            continue
        at = x[i]
        if 0 < i < x.size - 1:
            a, b, c = x[i - 1:i + 2]
            fa, fb, fc = y[i - 1:i + 2]
            den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
            if den != 0:
                at = b - 0.5 * ((b - a) ** 2 * (fb - fc)
                                - (b - c) ** 2 * (fb - fa)) / den
                at = min(max(at, a), c)
        out.append((y[i], at))
    return [at for _, at in sorted(out, key=lambda t: -t[0])]


def first_samples(spec: DesignSpec) -> list[dict]:
    """
    Return the adaptive minimax's first samples.

    One parameter: its grid.  Several: each one's grid with the others
    at their nominal values, and the corners of the box.
    """
    uncs = spec.uncertainty
    if len(uncs) == 1:
        return parameter_samples(spec)
    nominal = {u.parameter: spec.plant.parameter(u.parameter).nominal
               for u in uncs}
    out = []
    for u in uncs:
        out += [{**nominal, u.parameter: float(v)} for v in u.grid()]
    out += [dict(zip(nominal, map(float, corner))) for corner in
            itertools.product(*[(u.low, u.high) for u in uncs])]
    return _unique(spec, out)


def _known(spec: DesignSpec, point: dict, samples: list[dict]) -> bool:
    """Whether ``point`` is (to 1e-9 of each range) among ``samples``."""
    return any(all(abs(point[u.parameter] - s[u.parameter])
                   <= 1e-9 * (u.high - u.low) for u in spec.uncertainty)
               for s in samples)


def _unique(spec: DesignSpec, points: list[dict]) -> list[dict]:
    out: list[dict] = []
    for p in points:
        if not _known(spec, p, out):
            out.append(p)
    return out


def minimax_over_range(spec: DesignSpec, say: Progress,
                       design: Callable[[DesignSpec, list[dict]],
                                        DesignResult] | None = None
                       ) -> DesignResult:
    """
    Design a minimax profile and certify its worst over the range.

    Parameters
    ----------
    spec : DesignSpec
        A validated minimax spec whose limits at rest and reachability were
        checked.
    say : callable
        Progress lines.
    design : callable, optional
        ``design(spec, samples)``: the minimax design (any
        ``design.minimize`` mode) of ``spec`` at these sampled parameter
        values ({name: value} each); default
        :func:`~shaper_ros.design.minimax.minimax_design`.

    Returns
    -------
    DesignResult
        With ``uncertainty.adaptive`` the adaptive design (see the module
        docstring), else the design at the fixed samples; range-checked,
        ``samples_used`` and ``adaptive`` in its report.

    """
    if design is None:
        def design(s, samples):
            return minimax_design(s, say, samples=samples)
    tol = spec.design.range_tolerance
    if not all(u.adaptive for u in spec.uncertainty):
        samples = parameter_samples(spec)
        result = with_range_check(design(spec, samples), say)
        return _annotate(result, samples, {'enabled': False})
    if spec.design.minimize in HARD_MODES and \
            spec.design.limits == 'continuous':
        say(f'objective outputs held at (1 - {tol:g}) of their limits, '
            'so that every plant of the range keeps them')
        held = _held_below(spec, 1.0 - tol)
        result = _loop(held, say, lambda s: design(held, s), tol)
        result = replace(result, spec=spec, message=result.message + (
            f'; the objective outputs held at {1 - tol:g} of their limits '
            '(F is of that level), so that the whole range keeps them'))
        return _within_limits(result, spec)
    return _loop(spec, say, lambda s: design(spec, s), tol)


def _held_below(spec: DesignSpec, factor: float) -> DesignSpec:
    """Return the spec with its objective outputs' limits times factor."""
    def held(c: OutputLimit) -> OutputLimit:
        return replace(c, lower=c.lower * factor, upper=c.upper * factor) \
            if c.objective else c
    return replace(spec, constraints=tuple(held(c)
                                           for c in spec.constraints))


def _within_limits(result: DesignResult, spec: DesignSpec) -> DesignResult:
    """Refuse a hard-mode answer whose range worst exceeds a limit."""
    bounds = result.extra.get('worst_case_outputs') or {}
    over = {c.name: bounds[c.name] for c in spec.constraints
            if c.objective and c.name in bounds
            and bounds[c.name] > c.bound * (1 + LIMIT_TOL)}
    if not result.ok or not over:
        return result
    worst = ', '.join(f'{name} {value:.8g} > {c.bound:.8g}'
                      for c in spec.constraints for name, value in
                      over.items() if c.name == name)
    return replace(result, status='numerical_error', profile=None,
                   message='the certified worst over the range exceeds a '
                           f'limit ({worst}): ' + result.message)


def _loop(spec: DesignSpec, say: Progress,
          design: Callable[[list[dict]], DesignResult],
          tol: float) -> DesignResult:
    """Run the adaptive rounds (see the module docstring)."""
    t0 = time.perf_counter()
    samples = first_samples(spec)
    history: list[dict] = []
    for k in range(1, MAX_ROUNDS + 1):
        say(f'adaptive minimax, round {k}: {len(samples)} samples')
        result = with_range_check(design(list(samples)), say,
                                  tolerance=CHECK_SHARE * tol)
        if not result.ok:
            reason = (f'the design at {len(samples)} samples (round {k}) '
                      f'did not succeed: {result.status}')
            break
        worsts = range_worsts(result)
        certified = bool(result.extra.get('worst_case_certified'))
        history.append({'round': k, 'samples': len(samples),
                        **{f'sampled_{w.figure}': w.sampled
                           for w in worsts},
                        **{f'range_{w.figure}': w.bound for w in worsts},
                        'certified': certified})
        off = [w for w in worsts if not w.agrees(tol)]
        if not worsts:
            reason = ('the range check failed: '
                      + str(result.extra.get('range_check', {}).get(
                          'message', '')))
            break
        if not off:
            return _annotate(result, samples, {
                'enabled': True, 'converged': True, 'rounds': k,
                'tolerance': tol, 'history': history,
                'message': f'the worst over the range is within {tol:g} of '
                           f'the worst over the {len(samples)} samples '
                           f'(round {k})'})
        # the bounds are bounds even where the check was not certified
        new = _unique(spec, [p for w in off
                             for p in candidates(result, w, tol)
                             if not _known(spec, p, samples)])
        if not new:
            reason = ('the worst over the range lies at a sample already '
                      "(the gap is the range check's own"
                      + ('' if certified else ', stopped by its work limit')
                      + ')')
            break
        if k == MAX_ROUNDS:
            reason = f'{MAX_ROUNDS} rounds (the cap)'
            break
        if time.perf_counter() - t0 > ADAPTIVE_SECONDS:
            reason = f'{ADAPTIVE_SECONDS:g} s (the cap)'
            break
        history[-1]['added'] = new
        samples = samples + new
    return _annotate(result, samples, {
        'enabled': True, 'converged': False, 'rounds': k, 'tolerance': tol,
        'history': history,
        'message': f'the worst over the range is NOT within {tol:g} of the '
                   f'worst over the samples: stopped after {reason}'})


def _annotate(result: DesignResult, samples: list[dict],
              adaptive: dict) -> DesignResult:
    """Put the samples and the adaptive loop's account in the report."""
    extra = {**result.extra, 'samples_used': [dict(s) for s in samples],
             'adaptive': adaptive}
    message = result.message
    if adaptive.get('enabled') and (result.ok or adaptive['rounds'] > 1):
        # a first design that failed says why itself
        message += f'; adaptive samples: {adaptive["message"]}'
    return replace(result, extra=extra, message=message)


__all__ = ['MAX_ROUNDS', 'ADAPTIVE_SECONDS', 'CHECK_SHARE', 'Worst',
           'range_worsts', 'candidates', 'local_worsts', 'first_samples',
           'minimax_over_range']
