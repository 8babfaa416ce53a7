"""
ROS parameters that mirror the design spec, and their conversion.

ROS parameters are flat scalars and arrays, so the spec's nested keys
become dotted names and its lists of rows become flattened arrays:

=============================  =============================================
parameter                      spec
=============================  =============================================
plant.masses, .springs,        plant: {masses, springs, dampers, force_on}
plant.dampers, .force_on
plant.M, .K, .C, .D            plant: {M, K, C, D}, row-major, used when
                               plant.M is not empty
move.from, move.to             move: {from, to}
input_limit                    input_limit
input_rate_limit               input_rate_limit (0 means unset)
constraints.names              constraints[i].name
constraints.outputs            constraints[i].output, concatenated rows
constraints.limits             constraints[i].limit (symmetric)
constraints.objective          constraints[i].objective (empty: all true)
design.*                       design: {...}; final_time and sample_time 0
                               mean unset (a set sample_time replaces
                               intervals)
uncertainty.parameter, .low,   uncertainty (parameter '' means none)
.high, .samples, .adaptive
=============================  =============================================

The nodes declare their parameters from these tables with :func:`declare`
and convert them with :func:`spec_data`; :func:`coerce_numbers`,
:func:`values`, :func:`reject` and :func:`accept` are the rclpy plumbing
around their parameter callbacks.
"""

from __future__ import annotations

import array
from dataclasses import dataclass
import math
from typing import Any, Callable, Iterable, Mapping

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange,
                                ParameterDescriptor, SetParametersResult)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..design.budget import MAX_MASSES
from ..design.errors import cut, SpecError
from ..design.plain_data import plain

#: Longest reason of a rejected parameter set (characters).
REASON_LIMIT = 400


@dataclass(frozen=True)
class ParamInfo:
    """
    One declared parameter.

    Attributes
    ----------
    name : str
        Dotted parameter name.
    default : object
        Default value (its Python type sets the ROS type; see ``kind``).
    kind : str
        ``double``, ``integer``, ``bool``, ``string``, ``double_array``,
        ``bool_array`` or ``string_array``.
    description : str
        Text of the parameter descriptor, with units.
    low, high : float or None
        Range enforced by the descriptor (scalars).
    read_only : bool
        Set at start-up only (the descriptor's ``read_only``).

    """

    name: str
    default: Any
    kind: str
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False


def _p(name, default, kind, description, low=None, high=None) -> ParamInfo:
    return ParamInfo(name, default, kind, description, low, high)


PLANT_PARAMETERS: tuple[ParamInfo, ...] = (
    _p('plant.masses', [1.0, 1.0], 'double_array',
       'masses of a chain plant (kg), numbered from 1'),
    _p('plant.springs', [1.0], 'double_array',
       'chain springs between neighbours (N/m), named k1, k2, ...'),
    _p('plant.dampers', [], 'double_array',
       'chain dampers between neighbours (N s/m), named c1, c2, ...'),
    _p('plant.force_on', 1, 'integer', 'mass the force acts on (1-based)',
       1, MAX_MASSES),
    _p('plant.M', [], 'double_array',
       'full mass matrix, row-major (kg); if set, M/K/C/D replace the chain'),
    _p('plant.K', [], 'double_array', 'full stiffness matrix, row-major '
       '(N/m)'),
    _p('plant.C', [], 'double_array', 'full damping matrix, row-major '
       '(N s/m); empty: none'),
    _p('plant.D', [], 'double_array', 'force distribution over the masses; '
       'empty: mass 1'),
)

SPEC_PARAMETERS: tuple[ParamInfo, ...] = PLANT_PARAMETERS + (
    _p('move.from', [0.0, 0.0], 'double_array', 'start rest position (m)'),
    _p('move.to', [1.0, 1.0], 'double_array', 'target rest position (m)'),
    _p('input_limit', 1.0, 'double', 'force limit u_max (N)', 1e-9, 1e9),
    _p('input_rate_limit', 0.0, 'double',
       'force rate limit: change of the force between samples over Ts '
       '(N/s), also from and to zero at the ends; 0: unset', 0.0, 1e12),
    _p('constraints.names', ['deflection'], 'string_array',
       'names of the output limits'),
    _p('constraints.outputs', [1.0, -1.0, 0.0, 0.0], 'double_array',
       'output rows L over [positions, velocities], concatenated'),
    _p('constraints.limits', [0.15], 'double_array',
       'symmetric limit of each output (m or m/s)'),
    _p('constraints.objective', [], 'bool_array',
       'minimax: which outputs are minimized (empty: all)'),
    _p('design.method', 'time_optimal', 'string',
       'time_optimal | robust | minimax'),
    _p('design.intervals', 500, 'integer', 'ZOH intervals N', 10, 200000),
    _p('design.final_time', 0.0, 'double',
       'minimax maneuver time N Ts (s); 0: unset', 0.0, 1e6),
    _p('design.sample_time', 0.0, 'double',
       "the controller's step Ts (s): the search runs over N, tf = N Ts "
       '(replaces design.intervals); 0: unset', 0.0, 1e6),
    _p('design.limits', 'continuous', 'string',
       'continuous (limits certified at every time) | samples (the '
       "paper's convention)"),
    _p('design.minimize', 'output', 'string', 'minimax: output|time|energy'),
    _p('design.rigid_body', 'at_rest', 'string', 'at_rest | pseudo_spring'),
    _p('design.energy_tolerance', 0.03, 'double',
       'minimax: eps on sqrt(mode residual energy) (sqrt J)', 1e-12, 1e6),
    _p('design.pseudo_spring', 0.7, 'double',
       'minimax: pseudo-spring kp of rigid modes (1/s^2)', 1e-12, 1e6),
    _p('design.polygon_sides', 4, 'integer', 'minimax: energy polygon sides',
       3, 64),
    _p('design.time_tolerance', 2e-5, 'double',
       'relative width of the final-time bracket', 1e-12, 0.01),
    _p('design.oversample', 1, 'integer',
       'output limits imposed at this many points per interval', 1, 64),
    _p('design.postprocess', True, 'bool',
       "post-process the LP's profile at all (false: as design.smoothing "
       'none)'),
    _p('design.smoothing', 'tv', 'string',
       'tv (least total variation at the final time) | coast (holding '
       "input on active arcs, the paper's) | none"),
    _p('design.smoothing_slack', 0.0, 'double',
       'tv: relative slack on tf (on F for minimax) the smoothing may take',
       0.0, 0.5),
    _p('design.solver', 'auto', 'string', 'auto | simplex | ipm (HiGHS)'),
    _p('design.time_limit', 120.0, 'double', 'seconds per LP solve',
       0.01, 1e6),
    _p('design.range_tolerance', 1e-3, 'double',
       'relative gap of the certified worst case over the range; adaptive '
       'minimax: between the sampled worst and the range worst', 1e-6, 0.5),
    _p('uncertainty.parameter', 'k1', 'string',
       "uncertain spring/damper name (k1, c1; K or C for matrices); '' none"),
    _p('uncertainty.low', 0.7, 'double', 'lower end of the parameter range',
       0.0, 1e12),
    _p('uncertainty.high', 1.3, 'double', 'upper end of the parameter range',
       0.0, 1e12),
    _p('uncertainty.samples', 5, 'integer', 'minimax samples over the range',
       1, 10000),
    _p('uncertainty.adaptive', True, 'bool',
       "minimax: add samples where the range's worst lies and re-solve "
       "(false: the fixed samples, the paper's)"),
)


def _square(key: str, flat: list, n: int | None = None) -> list:
    size = len(flat)
    side = int(round(math.sqrt(size)))
    if side * side != size or side == 0 or (n is not None and side != n):
        want = f'{n * n} numbers ({n}x{n})' if n else 'n*n numbers'
        raise SpecError(key, f'a row-major square matrix of {want}', flat)
    return [list(flat[i * side:(i + 1) * side]) for i in range(side)]


def plant_data(p: Mapping[str, Any]) -> dict:
    """
    Return the spec's ``plant`` section from parameter values.

    Raises
    ------
    SpecError
        Keys are the parameter names (``plant.M`` ...).

    """
    if p.get('plant.M'):
        M = _square('plant.M', list(p['plant.M']))
        n = len(M)
        data = {'M': M, 'K': _square('plant.K', list(p.get('plant.K') or []),
                                     n)}
        if p.get('plant.C'):
            data['C'] = _square('plant.C', list(p['plant.C']), n)
        if p.get('plant.D'):
            data['D'] = list(p['plant.D'])
        return data
    return {'masses': list(p.get('plant.masses') or []),
            'springs': list(p.get('plant.springs') or []),
            'dampers': list(p.get('plant.dampers') or []),
            'force_on': p.get('plant.force_on', 1)}


def spec_data(p: Mapping[str, Any], name: str = 'shaper') -> dict:
    """
    Return spec plain data (for ``spec_from_dict``) from parameters.

    Parameters
    ----------
    p : mapping
        Parameter name to value (all of :data:`SPEC_PARAMETERS`).
    name : str
        Spec name.

    Returns
    -------
    dict

    Raises
    ------
    SpecError
        When the flattened arrays do not split into rows.

    """
    plant = plant_data(p)
    n = len(plant['M']) if 'M' in plant else len(plant['masses'])
    names = list(p['constraints.names'])
    outputs = list(p['constraints.outputs'])
    limits = list(p['constraints.limits'])
    objective = list(p.get('constraints.objective') or [])
    r = 2 * n
    if len(outputs) != r * len(names):
        raise SpecError('constraints.outputs', f'{len(names)} row(s) of {r} '
                        f'numbers (one per name in constraints.names)',
                        outputs)
    if len(limits) != len(names):
        raise SpecError('constraints.limits', f'{len(names)} limit(s), one '
                        'per name in constraints.names', limits)
    if objective and len(objective) != len(names):
        raise SpecError('constraints.objective', f'empty or {len(names)} '
                        'booleans', objective)
    constraints = []
    for i, cname in enumerate(names):
        item = {'name': cname, 'output': outputs[i * r:(i + 1) * r],
                'limit': limits[i]}
        if objective:
            item['objective'] = bool(objective[i])
        constraints.append(item)
    design = {k.split('.', 1)[1]: p[k] for k in p if k.startswith('design.')}
    if not design.get('final_time'):
        design.pop('final_time', None)
    # Ts and N are alternatives: a set Ts replaces N
    if design.get('sample_time'):
        design.pop('intervals', None)
    else:
        design.pop('sample_time', None)
    data = {'name': name, 'plant': plant,
            'move': {'from': list(p['move.from']), 'to': list(p['move.to'])},
            'input_limit': p['input_limit'], 'constraints': constraints,
            'design': design}
    if p.get('input_rate_limit'):
        data['input_rate_limit'] = p['input_rate_limit']
    if p.get('uncertainty.parameter'):
        data['uncertainty'] = {'parameter': p['uncertainty.parameter'],
                               'low': p['uncertainty.low'],
                               'high': p['uncertainty.high'],
                               'samples': p['uncertainty.samples'],
                               'adaptive': p.get('uncertainty.adaptive',
                                                 True)}
    return data


def parameters_from_spec(data: Mapping[str, Any]) -> dict:
    """
    Return parameter values that reproduce a spec (inverse of spec_data).

    Parameters
    ----------
    data : mapping
        Spec plain data (as in a YAML spec; assumed valid).

    Returns
    -------
    dict
        Only the parameters the spec sets; symmetric limits only.

    """
    out: dict[str, Any] = {}
    plant = data['plant']
    if 'M' in plant:
        for key in ('M', 'K', 'C'):
            if key in plant:
                out[f'plant.{key}'] = [float(v) for row in plant[key]
                                       for v in row]
        if 'D' in plant:
            out['plant.D'] = [float(v) for v in plant['D']]
    else:
        out['plant.masses'] = [float(v) for v in plant['masses']]
        for key in ('springs', 'dampers'):
            values = plant.get(key) or []
            if any(isinstance(v, Mapping) for v in values):
                raise SpecError(f'plant.{key}', 'plain numbers (chain '
                                'neighbours) to map to ROS parameters',
                                values)
            out[f'plant.{key}'] = [float(v) for v in values]
        out['plant.force_on'] = int(plant.get('force_on', 1))
    out['move.from'] = [float(v) for v in data['move']['from']]
    out['move.to'] = [float(v) for v in data['move']['to']]
    out['input_limit'] = float(data['input_limit'])
    if data.get('input_rate_limit') is not None:
        out['input_rate_limit'] = float(data['input_rate_limit'])
    cons = data.get('constraints') or []
    for c in cons:
        if isinstance(c['limit'], (list, tuple)):
            raise SpecError('constraints.limits', 'symmetric limits to map '
                            'to ROS parameters', c['limit'])
    out['constraints.names'] = [str(c.get('name', f'output{i + 1}'))
                                for i, c in enumerate(cons)]
    out['constraints.outputs'] = [float(v) for c in cons for v in c['output']]
    out['constraints.limits'] = [float(c['limit']) for c in cons]
    if any('objective' in c for c in cons):
        out['constraints.objective'] = [bool(c.get('objective', True))
                                        for c in cons]
    kinds = {p.name: p.kind for p in SPEC_PARAMETERS}
    for key, value in (data.get('design') or {}).items():
        name = f'design.{key}'
        out[name] = float(value) if kinds.get(name) == 'double' else value
    unc = data.get('uncertainty')
    if isinstance(unc, (list, tuple)):
        if len(unc) != 1:
            raise SpecError('uncertainty', 'a single parameter to map to '
                            'ROS parameters', unc)
        unc = unc[0]
    if unc:
        out['uncertainty.parameter'] = unc['parameter']
        out['uncertainty.low'] = float(unc['low'])
        out['uncertainty.high'] = float(unc['high'])
        out['uncertainty.samples'] = int(unc.get('samples', 5))
        if 'adaptive' in unc:
            out['uncertainty.adaptive'] = bool(unc['adaptive'])
    return out


def parameter_for_key(key: str) -> str:
    """
    Return the parameter name a SpecError key refers to.

    ``plant.masses[1]`` -> ``plant.masses``; ``constraints[0].limit`` ->
    ``constraints.limits``; ``uncertainty.low`` -> ``uncertainty.low``.
    """
    base = key.split('[', 1)[0]
    if base == 'constraints' and '].' in key:
        field = key.split('].', 1)[1].split('[', 1)[0]
        return {'output': 'constraints.outputs', 'limit': 'constraints.limits',
                'name': 'constraints.names',
                'objective': 'constraints.objective'}.get(field,
                                                          'constraints.names')
    if base.startswith('plant.') and base.count('.') > 1:
        base = '.'.join(base.split('.')[:2])
    return base


# ------------------------------------------------------- rclpy plumbing

_TYPES = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'string': Parameter.Type.STRING,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
    'bool_array': Parameter.Type.BOOL_ARRAY,
    'string_array': Parameter.Type.STRING_ARRAY,
}


def declare(node: Node, infos: Iterable[ParamInfo]) -> None:
    """
    Declare typed parameters with descriptors and ranges.

    Empty array defaults cannot carry their type in rclpy, so such a
    parameter is declared by type and then set to its default unless a
    parameters file already gave it a value.

    Parameters
    ----------
    node : Node
        The node.
    infos : iterable of ParamInfo
        What to declare.

    """
    for info in infos:
        _coerce_override(node, info)
        desc = ParameterDescriptor(description=info.description,
                                   read_only=info.read_only)
        if info.kind == 'double' and info.low is not None:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(info.low), to_value=float(info.high),
                step=0.0)]
        if info.kind == 'integer' and info.low is not None:
            desc.integer_range = [IntegerRange(
                from_value=int(info.low), to_value=int(info.high), step=1)]
        ptype = _TYPES[info.kind]
        if isinstance(info.default, list) and not info.default:
            node.declare_parameter(info.name, ptype, desc)
            try:
                node.get_parameter(info.name)
            except ParameterUninitializedException:
                node.set_parameters([Parameter(info.name, ptype, [])])
        else:
            default = float(info.default) if info.kind == 'double' \
                else info.default
            if info.kind == 'double_array':
                default = [float(v) for v in default]
            node.declare_parameter(info.name, default, desc)


def _coerce_override(node: Node, info: ParamInfo) -> None:
    """
    Convert an integer start-up override of a double parameter.

    rclpy takes an override as it was parsed (``-p publish_rate:=100`` is an
    integer) and refuses it for a double; a later set is converted by
    :func:`coerce_numbers`, so the start-up value is too.  rclpy keeps the
    overrides in the node's ``_parameter_overrides`` (a dict by name).
    """
    overrides = getattr(node, '_parameter_overrides', None)
    given = overrides.get(info.name) if isinstance(overrides, dict) else None
    if given is None:
        return
    if info.kind == 'double' and given.type_ == Parameter.Type.INTEGER:
        overrides[info.name] = Parameter(info.name, Parameter.Type.DOUBLE,
                                         float(given.value))
    elif info.kind == 'double_array' and \
            given.type_ == Parameter.Type.INTEGER_ARRAY:
        overrides[info.name] = Parameter(
            info.name, Parameter.Type.DOUBLE_ARRAY,
            [float(v) for v in given.value])


def coerce_numbers(node: Node) -> Callable[[list], list]:
    """
    Return a pre-set callback turning integers into declared doubles.

    ``ros2 param set /shaper input_limit 2`` sends an integer; the
    parameter is a double.  Converting here beats rejecting the value.
    """
    def callback(params: list) -> list:
        out = []
        for p in params:
            if node.has_parameter(p.name):
                want = node.get_parameter(p.name).type_
                if want == Parameter.Type.DOUBLE and \
                        p.type_ == Parameter.Type.INTEGER:
                    p = Parameter(p.name, Parameter.Type.DOUBLE,
                                  float(p.value))
                elif want == Parameter.Type.DOUBLE_ARRAY and \
                        p.type_ == Parameter.Type.INTEGER_ARRAY:
                    p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in p.value])
            out.append(p)
        return out
    return callback


def parameter_value(value: Any) -> Any:
    """
    Return a parameter value as plain Python data (arrays as lists).

    Values set over the parameter services arrive as ``array.array``; NaN
    and inf are kept, so that the spec's checks name them.
    """
    if isinstance(value, array.array):
        value = value.tolist()
    return plain(value, keep_nonfinite=True)


def values(node: Node, names: Iterable[str]) -> dict:
    """Return the current values of parameters as plain Python data."""
    return {name: parameter_value(node.get_parameter(name).value)
            for name in names}


def reject(reason: str) -> SetParametersResult:
    """Return a failed SetParametersResult (reason cut to a readable line)."""
    return SetParametersResult(successful=False,
                               reason=cut(reason, REASON_LIMIT))


def accept() -> SetParametersResult:
    """Return a successful SetParametersResult."""
    return SetParametersResult(successful=True)
