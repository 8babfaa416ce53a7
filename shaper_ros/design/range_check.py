"""
The worst case of a profile over the whole uncertainty range, certified.

For a profile and its uncertain parameters p in the box [low, high] (one
range per parameter), :func:`box_check` bounds from above, over the whole
box (not only at samples), the continuous-time peak ``f(p) = max over [0,
tf] |L x(t; p)|`` of every constrained output (output units) and the
residual energy ``E(p)`` at tf about the target (J), and finds where they
are largest.  :func:`range_check` is the same along one parameter (the
others nominal).  The bound on one box, a second-order expansion in the
parameters with a rigorous remainder bound, is in
:mod:`~shaper_ros.design.range_bound`.

The sweep
---------
The box is cut into equal boxes first (eight intervals for one parameter,
4 x 4 for two, 2 x 2 x 2 for three); the corners of the range and every
box's centre are simulated, and the largest value found there (a value
the output certainly takes: the bound less its interpolation error) is
the worst found.  Every box whose bound exceeds the worst found by more
than ``tolerance`` (relative) is halved across its widest side (relative
to the range; cut at a quarter and a half of it from a face on which the
worst found lies), until none does (certified) or the plant cap was reached
or ``RANGE_SECONDS`` (times 4 per further parameter) passed (``certified`` False; the
bounds are still bounds, looser than asked).  The gap shrinks as r^2 near
an interior worst case and at the faces of the box.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import itertools
import math
import time
from typing import Callable, Sequence, TYPE_CHECKING

import numpy as np

from .continuous import first_split
from .force_profile import Profile
from .range_bound import blocks, BoxModel, MAX_BOX_PARAMETERS
from .spec import DesignSpec, Uncertainty

if TYPE_CHECKING:       # result.py is above this module
    from .result import DesignResult

# Relative gap between the certified bound and the worst found; most plants
# simulated per parameter (times 4 per further parameter); intervals of the
# first sweep per parameter count.
RANGE_TOLERANCE = 1e-3
MAX_PLANTS = 256
FIRST_INTERVALS = {1: 8, 2: 4, 3: 2}
# Most multiply-adds of the sampled simulations (a few seconds; none when
# not even the first sweep fits); seconds (times 4 per further parameter)
# after which no further round of halving starts (each round's bounds are
# complete).
MAX_WORK = 4e9
# Most sub-intervals the continuous-time bounds of one plant may take: a
# plant fast against the profile's steps splits every step (stiff chains
# over long steps: millions of arcs, gigabytes), and the check is skipped.
MAX_ARCS = 200_000
RANGE_SECONDS = 2.0


class RangeTooLarge(ValueError):
    """The range check would take too long for this plant and N."""


class _Bounds:
    """The certified worst of a check's ``upper`` and ``energy_upper``."""

    def bound(self, name: str | None = None) -> float:
        """Certified worst peak of output ``name`` (energy when None)."""
        return float((self.energy_upper if name is None
                      else self.upper[name]).max())


@dataclass(frozen=True, eq=False)
class BoxCheck(_Bounds):
    """
    Worst case of a profile over a box of parameter values.

    Attributes
    ----------
    parameters : tuple of str
        The d parameters.
    lows, highs : ndarray, shape (d,)
        The range.
    points : ndarray, shape (P, d)
        Parameter values simulated.
    peaks : dict of str to ndarray, shape (P,)
        Continuous-time peak of each output found at ``points``.
    energy : ndarray, shape (P,)
        Residual energy at tf found at ``points`` (J).
    box_lows, box_highs : ndarray, shape (I, d)
        The final boxes.
    upper : dict of str to ndarray, shape (I,)
        Certified bound of each output's peak on each box.
    energy_upper : ndarray, shape (I,)
        Certified bound of the residual energy on each box (J).
    certified : bool
        Every bound is within ``tolerance`` of the worst found.
    tolerance : float
        Relative gap asked for.
    seconds : float

    """

    parameters: tuple
    lows: np.ndarray
    highs: np.ndarray
    points: np.ndarray
    peaks: dict
    energy: np.ndarray
    box_lows: np.ndarray
    box_highs: np.ndarray
    upper: dict
    energy_upper: np.ndarray
    certified: bool
    tolerance: float
    seconds: float

    def found(self, name: str | None = None) -> tuple[float, dict]:
        """Return the worst value simulated and where, {name: value}."""
        y = self.energy if name is None else self.peaks[name]
        i = int(np.argmax(y))
        return float(y[i]), dict(zip(self.parameters,
                                     map(float, self.points[i])))


@dataclass(frozen=True, eq=False)
class RangeCheck(_Bounds):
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

    def found(self, name: str | None = None) -> tuple[float, float]:
        """Return the worst value simulated and where (energy if no name)."""
        y = self.energy if name is None else self.peaks[name]
        i = int(np.argmax(y))
        return float(y[i]), float(self.points[i])


def box_check(spec: DesignSpec, profile: Profile,
              uncertainties: Sequence[Uncertainty] | None = None,
              tolerance: float = RANGE_TOLERANCE,
              max_plants: int | None = None,
              base: dict | None = None) -> BoxCheck:
    """
    Bound the worst case of ``profile`` over a box of parameter values.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec (plant, move, constraints).
    profile : Profile
        The profile.
    uncertainties : sequence of Uncertainty, optional
        The parameters and their ranges (default: all of the spec's; at
        most ``MAX_BOX_PARAMETERS``).
    tolerance : float
        Relative gap between the bounds and the worst found to reach.
    max_plants : int, optional
        Most plants simulated (default ``MAX_PLANTS`` times 4^(d - 1);
        fewer where ``MAX_WORK`` multiply-adds do not suffice,
        RangeTooLarge where not even the first sweep fits).
    base : dict, optional
        Values of the other parameters (default nominal).

    Returns
    -------
    BoxCheck

    """
    t0 = time.perf_counter()
    # the same signal on its longest step: fewer intervals, the same bounds
    profile = profile.held()
    uncs = tuple(uncertainties or spec.uncertainty)
    d = len(uncs)
    if d > MAX_BOX_PARAMETERS:
        raise RangeTooLarge(f'{d} uncertain parameters; the range check '
                            f'covers a box of at most {MAX_BOX_PARAMETERS}')
    A, B = spec.plant.state_space()
    arcs = profile.intervals * first_split(A, B, profile.sample_time,
                                           profile.intervals)
    if arcs > MAX_ARCS:
        raise RangeTooLarge(
            f'the plant is fast against the profile steps: {arcs} arcs to '
            f'bound per plant, over {MAX_ARCS}')
    per_plant = 2.0 * arcs * (blocks(d) * spec.plant.state_dim) ** 2
    cap = MAX_PLANTS * 4 ** (d - 1) if max_plants is None else max_plants
    cap = min(cap, int(MAX_WORK // per_plant))
    first = FIRST_INTERVALS[d]
    if cap < first ** d + 2 ** d:
        raise RangeTooLarge(f'about {per_plant:.2g} multiply-adds per '
                            f'plant, over {MAX_WORK:g} for the first sweep')
    model = BoxModel(spec, profile, [u.parameter for u in uncs], base)
    names = [c.name for c in spec.constraints]
    floor = 1e-6 * model.bounds
    move = float(np.abs(spec.move.end - spec.move.start).max())
    e_floor = 1e-12 * max(spec.input_limit * move, 1e-300)
    lows = np.array([u.low for u in uncs])
    highs = np.array([u.high for u in uncs])
    span = highs - lows
    points = list(itertools.product(*zip(lows, highs)))
    f, e = model.found(points)
    peaks, energy = list(f), list(e)
    grid = [np.linspace(lo, hi, first + 1) for lo, hi in zip(lows, highs)]
    todo = [(np.array([g[i] for g, i in zip(grid, idx)]),
             np.array([g[i + 1] for g, i in zip(grid, idx)]))
            for idx in itertools.product(range(first), repeat=d)]
    done = []
    certified = False
    while todo:
        # the boxes of a round at once
        up, e_up, f, e = model.boxes(np.array([a for a, _ in todo]),
                                     np.array([b for _, b in todo]),
                                     tolerance)
        for k, (a, b) in enumerate(todo):
            done.append((a, b, up[k], e_up[k]))
            points.append(0.5 * (a + b))
            peaks.append(f[k])
            energy.append(e[k])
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
        widths = [float(((b - a) / span).max()) for a, b, _, _ in todo]
        if len(points) + 3 * len(todo) > cap or \
                time.perf_counter() - t0 > RANGE_SECONDS * 4 ** (d - 1) or \
                min(widths) < 1e-12:
            break
        done = keep
        # where the largest values were found (each output, the energy)
        at = np.array(points, float).reshape(-1, d)
        where = [at[int(np.argmax([pk[i] for pk in peaks]))]
                 for i in range(len(names))] + [at[int(np.argmax(energy))]]
        todo = [part for a, b, up, e_up in todo for part in _split(
            a, b, span, [where[i] for i in range(len(names))
                         if up[i] > best[i] + tol[i]]
            + ([where[-1]] if e_up > e_best + e_tol else []))]
    return BoxCheck(
        parameters=tuple(u.parameter for u in uncs), lows=lows, highs=highs,
        points=np.array(points, float).reshape(-1, d),
        peaks={name: np.array([f[i] for f in peaks])
               for i, name in enumerate(names)},
        energy=np.array(energy),
        box_lows=np.array([item[0] for item in done]).reshape(-1, d),
        box_highs=np.array([item[1] for item in done]).reshape(-1, d),
        upper={name: np.array([item[2][i] for item in done])
               for i, name in enumerate(names)},
        energy_upper=np.array([item[3] for item in done]),
        certified=certified, tolerance=tolerance,
        seconds=time.perf_counter() - t0)


def _split(a: np.ndarray, b: np.ndarray, span: np.ndarray,
           worst: Sequence[np.ndarray] = ()) -> list:
    """
    Return the parts of the box [a, b] across its widest side.

    The halves; but where one of ``worst`` (points of the largest values
    found, which the box's bounds exceed) lies on the box's face across
    that side, the cuts at a quarter and a half of the width from that
    face: the gap between a bound and the value at a face shrinks as the
    square of the width, and the part at the face is as narrow as two
    rounds of halving make it, in one (the paper's designs: their worst
    case at k1 = 0.7, three rounds of the sweep instead of four).
    """
    i = int(np.argmax((b - a) / span))
    width = b[i] - a[i]
    cuts = [a[i], a[i] + 0.5 * width, b[i]]
    for q in worst:
        if np.all(q >= a) and np.all(q <= b):
            if q[i] == a[i]:
                cuts = [a[i], a[i] + 0.25 * width, a[i] + 0.5 * width, b[i]]
                break
            if q[i] == b[i]:
                cuts = [a[i], b[i] - 0.5 * width, b[i] - 0.25 * width, b[i]]
                break
    parts = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        pa, pb = a.copy(), b.copy()
        pa[i], pb[i] = lo, hi
        parts.append((pa, pb))
    return parts


def range_check(spec: DesignSpec, profile: Profile,
                uncertainty: Uncertainty | None = None,
                tolerance: float = RANGE_TOLERANCE,
                max_plants: int = MAX_PLANTS) -> RangeCheck:
    """
    Bound the worst case of ``profile`` over one parameter's whole range.

    The other parameters at their nominal values; :func:`box_check` with
    one parameter, its intervals and points in ascending order.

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
        Most plants simulated.

    Returns
    -------
    RangeCheck

    """
    unc = uncertainty or spec.uncertainty[0]
    cv = _curve(box_check(spec, profile, [unc], tolerance, max_plants))
    return RangeCheck(
        parameter=unc.parameter, low=unc.low, high=unc.high,
        points=cv['points'], peaks=cv['peaks'],
        energy=cv['residual_energy'], edges=cv['edges'], upper=cv['upper'],
        energy_upper=cv['residual_energy_upper'],
        certified=cv['certified'], tolerance=tolerance,
        seconds=cv['seconds'])


def range_report(spec: DesignSpec, profile: Profile,
                 say: Callable[[str], None] | None = None,
                 tolerance: float = RANGE_TOLERANCE) -> dict:
    """
    Return the worst-case keys of a design report over the whole range.

    The box of every uncertain parameter is covered (:func:`box_check`).
    ``worst_case_output`` is the certified bound of the output worst
    relative to its limit (the objective outputs for minimax; output
    units), ``worst_case_parameter`` where the worst was found ({name:
    value} for every uncertain parameter).

    Returns
    -------
    dict
        ``worst_case_output``, ``worst_case_parameter``,
        ``worst_case_outputs``, ``worst_case_residual_energy`` (J),
        ``worst_case_residual_energy_parameter``,
        ``worst_case_certified``, ``range_points`` and ``range_check``
        (details and the curves for figures).

    """
    say = say or (lambda _msg: None)
    uncs = spec.uncertainty
    say('certifying the worst case over ' + ' x '.join(
        f'{u.parameter} in [{u.low:g}, {u.high:g}]' for u in uncs))
    bc = box_check(spec, profile, uncs, tolerance)
    cons = [c for c in spec.constraints
            if c.objective or spec.design.method != 'minimax']
    outputs = {c.name: bc.bound(c.name) for c in spec.constraints}
    out = {'worst_case_outputs': outputs,
           'worst_case_residual_energy': bc.bound(),
           'worst_case_residual_energy_parameter': bc.found()[1],
           'worst_case_certified': bc.certified,
           'range_points': int(bc.points.shape[0])}
    worst = max(cons, key=lambda c: outputs[c.name] / c.bound, default=None)
    out['worst_case_output'] = outputs[worst.name] if worst else math.nan
    out['worst_case_parameter'] = bc.found(worst.name)[1] if worst else {
        u.parameter: spec.plant.parameter(u.parameter).nominal
        for u in uncs}
    out['range_check'] = {
        'tolerance': tolerance, 'seconds': bc.seconds,
        'parameters': list(bc.parameters) if len(uncs) > 1
        else uncs[0].parameter,
        'found': {c.name: bc.found(c.name)[0] for c in spec.constraints},
        'residual_energy_found': bc.found()[0]}
    if len(uncs) == 1:
        out['range_check']['curves'] = [_curve(bc)]
    else:
        out['range_check']['box'] = _box_data(bc)
    say(f'worst case over the range: {out["range_points"]} plants, '
        + ('certified' if out['worst_case_certified'] else
           'NOT certified within the tolerance (work limit)'))
    return out


def with_range_check(result: 'DesignResult',
                     say: Callable[[str], None] | None = None,
                     tolerance: float | None = None) -> 'DesignResult':
    """
    Return ``result`` with the worst case over the range in its report.

    Only for a designed profile whose spec has an ``uncertainty`` block;
    the keys of :func:`range_report` go to ``extra`` (the JSON report),
    where for minimax they replace the worst case over the samples, kept
    as ``worst_case_output_samples`` and ``worst_case_parameter_samples``.
    A numerical failure of the check leaves the design as it is, with
    ``worst_case_certified`` false and the reason.  ``tolerance`` defaults
    to the spec's ``design.range_tolerance``.
    """
    spec = result.spec
    if not result.ok or not spec.uncertainty:
        return result
    if tolerance is None:
        tolerance = spec.design.range_tolerance
    extra = dict(result.extra)
    if result.worst_case_output is not None:
        extra['worst_case_output_samples'] = result.worst_case_output
        extra['worst_case_parameter_samples'] = result.worst_case_parameter
    try:
        extra.update(range_report(spec, result.profile, say, tolerance))
    except RangeTooLarge as exc:
        extra.update(worst_case_certified=False, range_check={
            'message': f'range check skipped: {exc}'})
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError,
            ZeroDivisionError, ValueError) as exc:
        extra.update(worst_case_certified=False, range_check={
            'message': f'range check failed: {type(exc).__name__}: {exc}'})
    return replace(result, extra=extra)


def _curve(bc: BoxCheck) -> dict:
    """One parameter's figures along its range, ascending."""
    order = np.argsort(bc.points[:, 0], kind='stable')
    boxes = np.argsort(bc.box_lows[:, 0], kind='stable')
    return {'parameter': bc.parameters[0], 'low': float(bc.lows[0]),
            'high': float(bc.highs[0]), 'certified': bc.certified,
            'points': bc.points[order, 0],
            'peaks': {k: v[order] for k, v in bc.peaks.items()},
            'residual_energy': bc.energy[order],
            'edges': np.r_[bc.box_lows[boxes, 0], bc.box_highs[boxes[-1], 0]],
            'upper': {k: v[boxes] for k, v in bc.upper.items()},
            'residual_energy_upper': bc.energy_upper[boxes],
            'seconds': bc.seconds}


def _box_data(bc: BoxCheck) -> dict:
    """Return the figures over a box: points, boxes and their bounds."""
    return {'parameters': list(bc.parameters), 'lows': bc.lows,
            'highs': bc.highs, 'certified': bc.certified,
            'points': bc.points, 'peaks': bc.peaks,
            'residual_energy': bc.energy, 'box_lows': bc.box_lows,
            'box_highs': bc.box_highs, 'upper': bc.upper,
            'residual_energy_upper': bc.energy_upper}


__all__ = ['RANGE_TOLERANCE', 'MAX_PLANTS', 'MAX_WORK', 'BoxCheck',
           'RangeCheck', 'RangeTooLarge', 'box_check', 'range_check',
           'range_report', 'with_range_check']
