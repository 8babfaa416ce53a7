"""
Checks of one parameter value on its own, before the spec as a whole.

A node's on-set callback validates the whole spec the parameters make; when
that spec is inconsistent because of *another* parameter (three masses set,
the move still for two), the new value is accepted with a warning.  It must
still be valid in itself: its type, enum, sign, range and length, as the
spec's validation of that key says (the same validators and limits).  That
is what :func:`check_value` checks: nothing here depends on another
parameter.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from ..design import budget
from ..design.errors import SpecError
from ..design.options import LIMITS, MINIMIZE, RIGID_BODY, SMOOTHING
from ..design.spec import METHODS, SOLVERS
from ..design.validators import at_most, integer, label, number

_N = budget.MAX_MASSES

#: Why both nodes refuse ``use_sim_time: true`` (at start-up and on set).
SIM_TIME_REFUSED = (
    'use_sim_time is not supported: the force stream runs on the system '
    'clock and the simulator applies each force at its send stamp; run '
    'without /clock')


class Unsupported(SpecError):
    """A parameter value the nodes refuse, with the reason as its text."""

    def __init__(self, key: str, reason: str, got: Any) -> None:
        super().__init__(key, 'a supported value', got)
        self.args = (reason,)


def _numbers(key: str, values: Any, maximum: int, *,
             minimum: float | None = None, positive: bool = False,
             nonempty: bool = False, element: str = '{key}[{i}]') -> None:
    if not isinstance(values, (list, tuple)):
        raise SpecError(key, 'a list of numbers', values)
    at_most(key, values, maximum, 'numbers')
    if nonempty and not values:
        raise SpecError(key, 'a non-empty list of numbers', values)
    for i, v in enumerate(values):
        number(element.format(key=key, i=i), v, minimum=minimum,
               positive=positive)


def _matrix(key: str, values: Any) -> None:
    _numbers(key, values, _N * _N)
    side = math.isqrt(len(values))
    if side * side != len(values):
        raise SpecError(key, 'a row-major square matrix (n*n numbers) or '
                        'empty', values, shown=f'{len(values)} numbers')


def _names(key: str, values: Any) -> None:
    if not isinstance(values, (list, tuple)):
        raise SpecError(key, 'a list of names', values)
    at_most(key, values, budget.MAX_CONSTRAINTS, 'constraints')
    for i, v in enumerate(values):
        label(f'constraints[{i}].name', v)
    if len(set(values)) != len(values):
        raise SpecError('constraints', 'unique names', values)


def _choice(options: tuple[str, ...]) -> Callable[[str, Any], None]:
    def check(key: str, value: Any) -> None:
        if value not in options:
            raise SpecError(key, ' | '.join(options), value)
    return check


def _parameter_name(key: str, value: Any) -> None:
    if value != '':
        label(key, value)


def _seconds_or_unset(key: str, value: Any) -> None:
    number(key, value, minimum=0.0)


def _tolerance(key: str, value: Any) -> None:
    if number(key, value, positive=True) > 0.01:
        raise SpecError(key, 'a relative tolerance <= 0.01', value)


def _system_clock(key: str, value: Any) -> None:
    if value:
        raise Unsupported(key, SIM_TIME_REFUSED, value)


def _positive(key: str, value: Any) -> None:
    number(key, value, positive=True)


def _rate_or_unset(key: str, value: Any) -> None:
    # 0 is unset; else the spec's check of input_rate_limit
    if number(key, value, minimum=0.0) != 0.0:
        _magnitude(key, value)


def _slack(key: str, value: Any) -> None:
    if number(key, value, minimum=0.0) > 0.5:
        raise SpecError(key, 'a relative slack in 0..0.5', value)


def _magnitude(key: str, value: Any) -> None:
    number(key, value, positive=True,
           within=(budget.MIN_MAGNITUDE, budget.MAX_MAGNITUDE))


def _nonnegative(key: str, value: Any) -> None:
    number(key, value, minimum=0.0)


def _integer(low: int, high: int) -> Callable[[str, Any], None]:
    def check(key: str, value: Any) -> None:
        integer(key, value, low, high)
    return check


def _bools(key: str, values: Any) -> None:
    if not isinstance(values, (list, tuple)) or any(
            not isinstance(v, bool) for v in values):
        raise SpecError(key, 'a list of true/false', values)
    at_most(key, values, budget.MAX_CONSTRAINTS, 'values')


_CHECKS: dict[str, Callable[[str, Any], None]] = {
    'plant.masses': lambda k, v: _numbers(k, v, _N, positive=True,
                                          nonempty=True),
    'plant.springs': lambda k, v: _numbers(k, v, budget.MAX_LINKS,
                                           minimum=0.0),
    'plant.dampers': lambda k, v: _numbers(k, v, budget.MAX_LINKS,
                                           minimum=0.0),
    'plant.force_on': _integer(1, _N),
    'plant.M': _matrix,
    'plant.K': _matrix,
    'plant.C': _matrix,
    'plant.D': lambda k, v: _numbers(k, v, _N),
    'move.from': lambda k, v: _numbers(k, v, _N, nonempty=True),
    'move.to': lambda k, v: _numbers(k, v, _N, nonempty=True),
    'input_limit': _magnitude,
    'input_rate_limit': _rate_or_unset,
    'constraints.names': _names,
    'constraints.outputs': lambda k, v: _numbers(
        k, v, budget.MAX_CONSTRAINTS * 2 * _N),
    'constraints.limits': lambda k, v: _numbers(
        k, v, budget.MAX_CONSTRAINTS, positive=True,
        element='constraints[{i}].limit'),
    'constraints.objective': _bools,
    'design.method': _choice(METHODS),
    'design.limits': _choice(LIMITS),
    'design.minimize': _choice(MINIMIZE),
    'design.rigid_body': _choice(RIGID_BODY),
    'design.sample_time': _seconds_or_unset,
    'design.intervals': _integer(10, 200000),
    'design.final_time': _seconds_or_unset,
    'design.energy_tolerance': _positive,
    'design.pseudo_spring': _positive,
    'design.polygon_sides': _integer(3, 64),
    'design.time_tolerance': _tolerance,
    'design.oversample': _integer(1, 64),
    'design.solver': _choice(SOLVERS),
    'design.smoothing': _choice(SMOOTHING),
    'design.smoothing_slack': _slack,
    'design.time_limit': _positive,
    'uncertainty.parameter': _parameter_name,
    'uncertainty.low': _nonnegative,
    'uncertainty.high': _nonnegative,
    'uncertainty.samples': _integer(1, budget.MAX_SAMPLES),
    # the simulator's own
    'output': lambda k, v: _numbers(k, v, 2 * _N),
    'initial_position': lambda k, v: _numbers(k, v, _N),
    'max_force': _positive,
    # both nodes: rclpy's own parameter, refused when true
    'use_sim_time': _system_clock,
}


def check_value(name: str, value: Any) -> None:
    """
    Check one parameter value on its own.

    Parameters
    ----------
    name : str
        Parameter name (parameters without a check of their own pass).
    value : Any
        Its value as plain data (:func:`.parameters.parameter_value`).

    Raises
    ------
    SpecError
        Naming the key (``plant.masses[1]``), what was expected and what
        came, as the spec's validation does.

    """
    check = _CHECKS.get(name)
    if check is not None:
        check(name, value)


__all__ = ['check_value', 'SIM_TIME_REFUSED', 'Unsupported']
