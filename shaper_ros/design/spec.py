"""
Design specifications: YAML or plain data validated into frozen dataclasses.

A spec (see the README's "Design spec reference") has the sections
``plant``, ``move``, ``input_limit``, ``constraints``, ``design``,
``uncertainty`` and optionally ``name`` and ``evaluation``.  Every check
raises :class:`SpecError` naming the key, the expectation and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import budget
from .errors import SpecError
from .options import (check_minimize, design_options, DesignOptions,
                      LIMITS, METHODS, SOLVERS)
from .plain_data import plain
from .plant import Plant
from .spec_file import load_spec  # re-exported; it calls spec_from_dict
from .validators import (at_most, file_stem, integer, label, number,
                         plain_tree, vector)


_TOP_KEYS = {'name', 'plant', 'move', 'input_limit', 'input_rate_limit',
             'constraints', 'design', 'uncertainty', 'evaluation'}
_CHAIN_KEYS = {'masses', 'springs', 'dampers', 'force_on'}
_MATRIX_KEYS = {'M', 'K', 'C', 'D'}


@dataclass(frozen=True, eq=False)
class OutputLimit:
    """
    A limit ``lower <= row . x <= upper`` on a linear output of the state.

    Attributes
    ----------
    name : str
        Label used in reports (``deflection``).
    row : ndarray, shape (2n,)
        Output row L over the state [positions, velocities].
    lower, upper : float
        Limits in output units (m or m/s).
    objective : bool
        For minimax: minimize the worst-case of this output.

    """

    name: str
    row: np.ndarray
    lower: float
    upper: float
    objective: bool = True

    @property
    def bound(self) -> float:
        """Largest magnitude allowed, max(|lower|, |upper|)."""
        return max(abs(self.lower), abs(self.upper))


@dataclass(frozen=True, eq=False)
class Move:
    """
    A rest-to-rest move of all masses.

    Attributes
    ----------
    start, end : ndarray, shape (n,)
        Rest positions before and after (m).

    """

    start: np.ndarray
    end: np.ndarray

    def state(self, which: str) -> np.ndarray:
        """Full state [positions, zero velocities] of ``start`` or ``end``."""
        q = self.start if which == 'start' else self.end
        return np.concatenate([q, np.zeros_like(q)])


@dataclass(frozen=True)
class Uncertainty:
    """
    An uncertain parameter and its sampled range.

    Attributes
    ----------
    parameter : str
        Plant parameter name (``k1``).
    low, high : float
        Range of the parameter value (its own units).
    samples : int
        Number of evenly spaced samples used by the minimax design (with
        ``adaptive``, the first ones).
    adaptive : bool
        Minimax: add samples where the range's worst lies and solve again
        (:mod:`~shaper_ros.design.adaptive`); False: the fixed samples
        (the paper's).  The same in every block of a spec.

    """

    parameter: str
    low: float
    high: float
    samples: int = 5
    adaptive: bool = True

    def grid(self, count: int | None = None) -> np.ndarray:
        """Evenly spaced values over [low, high]."""
        return np.linspace(self.low, self.high, count or self.samples)


@dataclass(frozen=True, eq=False)
class DesignSpec:
    """
    A validated design specification.

    Attributes
    ----------
    plant : Plant
    move : Move
    input_limit : float
        Force limit u_max (N): |u| <= u_max.
    constraints : tuple of OutputLimit
    design : DesignOptions
    uncertainty : tuple of Uncertainty
    name : str
    sweep_points : int
        Points of the parameter sweeps in evaluation and reports.
    source : dict
        The normalized plain-data form (round-trips through spec_from_dict).
    input_rate_limit : float or None
        Force rate limit (N/s): ``|u(k+1) - u(k)| / Ts <= input_rate_limit``
        between the samples and at both ends of the profile (the force is
        zero before and after it); None: unlimited.

    """

    plant: Plant
    move: Move
    input_limit: float
    constraints: tuple[OutputLimit, ...]
    design: DesignOptions
    uncertainty: tuple[Uncertainty, ...] = ()
    name: str = 'design'
    sweep_points: int = 61
    source: dict = field(default_factory=dict)
    input_rate_limit: float | None = None

    def with_design(self, **changes: Any) -> 'DesignSpec':
        """Return a copy with some design options changed (re-validated)."""
        data = dict(self.source)
        design = dict(data.get('design', {}))
        # N and Ts are alternatives: setting one drops the other
        for key, other in (('intervals', 'sample_time'),
                           ('sample_time', 'intervals')):
            if changes.get(key) is not None:
                design.pop(other, None)
        data['design'] = {**design, **changes}
        return spec_from_dict(data)

    def to_dict(self) -> dict:
        """Return the normalized plain-data form of the spec."""
        return plain(self.source)


def spec_from_dict(data: Mapping[str, Any]) -> DesignSpec:
    """Validate plain data (as parsed from YAML) into a DesignSpec."""
    if not isinstance(data, Mapping):
        raise SpecError('spec', 'a mapping with plant, move, ...', data)
    plain_tree('', data)
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise SpecError('spec', f'only the keys {sorted(_TOP_KEYS)}', unknown)
    for key in ('plant', 'move', 'input_limit'):
        if key not in data:
            raise SpecError(key, 'a value (required key)', None)
    plant = plant_from_data(data['plant'])
    move = _move(data['move'], plant)
    u_max = number('input_limit', data['input_limit'], positive=True,
                   within=(budget.MIN_MAGNITUDE, budget.MAX_MAGNITUDE))
    rate = data.get('input_rate_limit')
    if rate is not None:
        rate = number('input_rate_limit', rate, positive=True,
                      within=(budget.MIN_MAGNITUDE, budget.MAX_MAGNITUDE))
    constraints = _constraints(data.get('constraints', []), plant)
    uncertainty = _uncertainty(data.get('uncertainty'), plant)
    design = design_options(data.get('design', {}), uncertainty,
                            plant.rigid_body_time(move.end - move.start,
                                                  u_max))
    check_minimize(design, constraints)
    evaluation = data.get('evaluation') or {}
    if not isinstance(evaluation, Mapping) or set(evaluation) - {
            'sweep_points'}:
        raise SpecError('evaluation', 'a mapping with sweep_points',
                        evaluation)
    sweep_points = integer('evaluation.sweep_points',
                           evaluation.get('sweep_points', 61), 2,
                           budget.MAX_SWEEP_POINTS)
    name = file_stem('name', data.get('name', 'design'))
    budget.check_spec(plant, constraints, uncertainty, design)
    source = _normalized(data)
    return DesignSpec(plant=plant, move=move, input_limit=u_max,
                      constraints=constraints, design=design,
                      uncertainty=uncertainty, name=name,
                      sweep_points=sweep_points, source=source,
                      input_rate_limit=rate)


# -- sections -----------------------------------------------------------------
def plant_from_data(data: Any) -> Plant:
    """Validate the ``plant`` section of a spec into a Plant."""
    if not isinstance(data, Mapping):
        raise SpecError('plant', 'a mapping {masses, springs, dampers, '
                        'force_on} or {M, K, C, D}', data)
    plain_tree('plant', data)
    keys = set(data)
    if keys & _CHAIN_KEYS and keys & _MATRIX_KEYS:
        raise SpecError('plant', 'either chain keys (masses, springs, '
                        'dampers, force_on) or matrix keys (M, K, C, D), '
                        'not both', sorted(keys))
    if keys & _MATRIX_KEYS:
        unknown = sorted(keys - _MATRIX_KEYS)
        if unknown:
            raise SpecError('plant', f'only the keys {sorted(_MATRIX_KEYS)}',
                            unknown)
        for key in ('M', 'K'):
            if key not in data:
                raise SpecError(f'plant.{key}', 'a matrix (required key)',
                                None)
        return budget.representable(Plant.from_matrices(
            data['M'], data['K'], data.get('C'), data.get('D')), 'plant.M')
    unknown = sorted(keys - _CHAIN_KEYS)
    if unknown:
        raise SpecError('plant', f'only the keys {sorted(_CHAIN_KEYS)}',
                        unknown)
    if 'masses' not in data:
        raise SpecError('plant.masses', 'a list of masses (required key)',
                        None)
    for key in ('springs', 'dampers'):
        value = data.get(key, [])
        if value is not None and not isinstance(value, (list, tuple)):
            raise SpecError(f'plant.{key}', 'a list', value)
    at_most('plant', [*(data.get('springs') or ()),
                      *(data.get('dampers') or ())],
            budget.MAX_LINKS, 'springs and dampers')
    return budget.representable(Plant.chain(
        data['masses'], data.get('springs') or [], data.get('dampers') or [],
        data.get('force_on', 1)), 'plant.masses')


def _move(data: Any, plant: Plant) -> Move:
    if not isinstance(data, Mapping) or set(data) != {'from', 'to'}:
        raise SpecError('move', 'a mapping {from: [...], to: [...]}', data)
    n = plant.n
    start = vector('move.from', data['from'], n)
    end = vector('move.to', data['to'], n)
    for key, q in (('move.from', start), ('move.to', end)):
        if not plant.is_rest(q):
            raise SpecError(key, 'a rest position (K q = 0 for every '
                            'parameter value: springs unstretched)',
                            q.tolist())
    if np.allclose(start, end):
        raise SpecError('move.to', 'a position different from move.from',
                        end.tolist())
    return Move(start=start, end=end)


def _constraints(data: Any, plant: Plant) -> tuple[OutputLimit, ...]:
    if data is None:
        return ()
    if not isinstance(data, (list, tuple)):
        raise SpecError('constraints', 'a list of {output, limit}', data)
    at_most('constraints', data, budget.MAX_CONSTRAINTS, 'output limits')
    out = []
    r = plant.state_dim
    for i, item in enumerate(data):
        key = f'constraints[{i}]'
        if not isinstance(item, Mapping):
            raise SpecError(key, 'a mapping {output, limit}', item)
        unknown = sorted(set(item) - {'output', 'limit', 'name', 'objective'})
        if unknown:
            raise SpecError(key, 'keys among output, limit, name, objective',
                            unknown)
        if 'output' not in item or 'limit' not in item:
            raise SpecError(key, 'both output and limit', sorted(item))
        row = vector(f'{key}.output', item['output'], r)
        if not np.any(row):
            raise SpecError(f'{key}.output', 'a nonzero row over the '
                            f'{r} states (positions then velocities)',
                            row.tolist())
        limit = item['limit']
        if isinstance(limit, (list, tuple)):
            if len(limit) != 2:
                raise SpecError(f'{key}.limit', 'a number or [lower, upper]',
                                limit)
            lower = number(f'{key}.limit[0]', limit[0])
            upper = number(f'{key}.limit[1]', limit[1])
            if not lower < upper:
                raise SpecError(f'{key}.limit', 'lower < upper', limit)
        else:
            upper = number(f'{key}.limit', limit, positive=True)
            lower = -upper
        objective = item.get('objective', True)
        if not isinstance(objective, bool):
            raise SpecError(f'{key}.objective', 'true or false', objective)
        name = label(f'{key}.name', item.get('name', f'output{i + 1}'))
        out.append(OutputLimit(name=name, row=row, lower=lower, upper=upper,
                               objective=objective))
    names = [c.name for c in out]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise SpecError('constraints', 'unique names', dup)
    return tuple(out)


def _uncertainty(data: Any, plant: Plant) -> tuple[Uncertainty, ...]:
    if data is None:
        return ()
    items = [data] if isinstance(data, Mapping) else data
    if not isinstance(items, (list, tuple)):
        raise SpecError('uncertainty', 'a mapping {parameter, low, high, '
                        'samples} or a list of them', data)
    at_most('uncertainty', items, budget.MAX_UNCERTAIN, 'parameters')
    out = []
    for i, item in enumerate(items):
        key = 'uncertainty' if isinstance(data, Mapping) \
            else f'uncertainty[{i}]'
        if not isinstance(item, Mapping):
            raise SpecError(key, 'a mapping {parameter, low, high, samples}',
                            item)
        unknown = sorted(set(item) - {'parameter', 'low', 'high', 'samples',
                                      'adaptive'})
        if unknown:
            raise SpecError(key, 'keys among parameter, low, high, samples, '
                            'adaptive', unknown)
        name = item.get('parameter')
        if name not in plant.parameter_names:
            raise SpecError(f'{key}.parameter',
                            f'one of {list(plant.parameter_names)}', name)
        low = number(f'{key}.low', item.get('low'), minimum=0.0)
        high = number(f'{key}.high', item.get('high'), minimum=0.0)
        if not low < high:
            raise SpecError(f'{key}.high', f'a value above low ({low:g})',
                            high)
        nominal = plant.parameter(name).nominal
        if not low <= nominal <= high:
            raise SpecError(f'{key}', f'a range containing the nominal '
                            f'{name} = {nominal:g}', [low, high])
        if high > budget.MAX_RATIO * nominal:
            raise SpecError(f'{key}.high', f'at most {budget.MAX_RATIO:g} '
                            f'times the nominal {name}', high)
        samples = integer(f'{key}.samples', item.get('samples', 5), 1,
                          budget.MAX_SAMPLES)
        adaptive = item.get('adaptive', True)
        if not isinstance(adaptive, bool):
            raise SpecError(f'{key}.adaptive', 'true or false', adaptive)
        if out and adaptive != out[0].adaptive:
            raise SpecError(f'{key}.adaptive', 'the same value in every '
                            f'uncertainty block ({out[0].adaptive})',
                            adaptive)
        out.append(Uncertainty(name, low, high, samples, adaptive))
    names = [u.parameter for u in out]
    if len(set(names)) != len(names):
        raise SpecError('uncertainty', 'each parameter once', names)
    return tuple(out)


# -- normalized plain data ------------------------------------------------------
def _normalized(data: Mapping[str, Any]) -> dict:
    out = plain(dict(data))
    out.setdefault('name', 'design')
    out.setdefault('constraints', [])
    out.setdefault('design', {})
    return out


__all__ = ['DesignSpec', 'DesignOptions', 'Move', 'OutputLimit',
           'Uncertainty', 'load_spec', 'spec_from_dict', 'plant_from_data',
           'METHODS', 'SOLVERS', 'LIMITS']
