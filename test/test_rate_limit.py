# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The force rate limit ``input_rate_limit`` (issue 13, item 3).

``|u(k+1) - u(k)| / Ts <= input_rate_limit`` between the samples and at
both ends (the force steps from zero at t = 0 and back to zero at tf).
The designs must hold it whatever the smoothing, take at least as long as
without it, and be time-optimal under it: the test's own condensed LP
(terminal state Eq. 9, limits at the samples Eq. 12, the rate rows, the
robust design's sensitivity by central differences) finds no profile at
tf (1 - 1e-3) and finds one at tf.
"""

from builders import (condensed_matrices, DEFLECTION, least_variation,
                      TARGET, two_mass)
import numpy as np
import pytest

from shaper_ros import paper
from shaper_ros.design import design_profile, spec_from_dict, SpecError

N = 200
RATE = 2.0                 # N/s: a full swing of the force takes 1 s


def spec_data(method='time_optimal', limits='samples', rate=RATE,
              **design):
    """Return the paper's benchmark at N = 200 with a rate limit."""
    extra = dict(final_time=6.60575, **paper.MINIMAX1) \
        if method == 'minimax' else {}
    data = paper.benchmark_data(method, intervals=N, limits=limits,
                                **{**extra, 'smoothing': 'tv', **design})
    if rate is not None:
        data['input_rate_limit'] = rate
    return data


def max_rate(profile) -> float:
    """Largest |du| / Ts, the steps from and to zero included (N/s)."""
    du = np.abs(np.diff(np.r_[0.0, profile.values, 0.0]))
    return float(du.max()) / profile.sample_time


def feasible(tf: float, method: str, rate: float) -> bool:
    """Return whether the move fits in tf under the limits and the rate."""
    A, B = two_mass()
    A_end, T = condensed_matrices(tf, N, A, B, DEFLECTION)
    A_eq, b_eq = [A_end], [TARGET]
    if method == 'robust':
        h = 1e-4
        plus = condensed_matrices(tf, N, *two_mass(k=1 + h), DEFLECTION)
        minus = condensed_matrices(tf, N, *two_mass(k=1 - h), DEFLECTION)
        A_eq.append((plus[0] - minus[0]) / (2 * h))
        b_eq.append(np.zeros(4))
    out = least_variation(N, 1.0, np.vstack(A_eq), np.concatenate(b_eq),
                          np.vstack([T, -T]), np.full(2 * N, 0.15),
                          rate_step=rate * tf / N, feasibility=True)
    assert out.status in (0, 2), out.message
    return out.status == 0


CASES = [('time_optimal', 'samples', 'tv'),
         ('time_optimal', 'samples', 'coast'),
         ('time_optimal', 'samples', 'none'),
         ('time_optimal', 'continuous', 'tv'), ('robust', 'samples', 'tv'),
         ('robust', 'continuous', 'tv')]


@pytest.fixture(scope='module')
def designs():
    """Each case with the rate limit and without."""
    return {case: (design_profile(spec_from_dict(spec_data(
        case[0], case[1], smoothing=case[2]))),
        design_profile(spec_from_dict(spec_data(
            case[0], case[1], rate=None, smoothing=case[2]))))
        for case in CASES}


@pytest.mark.parametrize('case', CASES)
def test_rate_is_held(designs, case):
    result, free = designs[case]
    assert result.ok, result.message
    assert max_rate(result.profile) <= RATE * (1 + 1e-9)
    assert max_rate(result.raw_profile) <= RATE * (1 + 1e-9)
    # the limit binds: without it the force jumps far faster
    assert max_rate(free.profile) > 10 * RATE


@pytest.mark.parametrize('case', CASES)
def test_rate_costs_time_and_the_time_is_optimal(designs, case):
    result, free = designs[case]
    tf = result.final_time
    assert tf >= free.final_time
    assert result.extra['smoothing']['method'] == case[2]
    if case[1] == 'samples':
        # the test's LP: feasible at tf, infeasible 1e-3 earlier
        assert feasible(tf, case[0], RATE)
    # (in continuous time the samples LP is a relaxation: infeasible there
    # is infeasible under the continuous limits too)
    assert not feasible(tf * (1 - 1e-3), case[0], RATE)


def test_minimax_holds_the_rate():
    result = design_profile(spec_from_dict(spec_data('minimax', rate=4.0)))
    free = design_profile(spec_from_dict(spec_data('minimax', rate=None)))
    assert result.ok and free.ok, result.message
    assert max_rate(result.profile) <= 4.0 * (1 + 1e-9)
    assert result.objective >= free.objective
    # too slow a force cannot settle every mode in this time: the
    # relaxation says so
    slow = design_profile(spec_from_dict(spec_data('minimax', rate=2.0)))
    assert slow.status == 'infeasible'
    assert 'smallest feasible eps' in slow.message


@pytest.mark.parametrize('value, match', [
    (-1.0, 'input_rate_limit: expected'),
    (0, 'input_rate_limit: expected'),
    ('fast', 'input_rate_limit: expected'),
    (True, 'input_rate_limit: expected'),
    (float('nan'), 'input_rate_limit: expected'),
    (float('inf'), 'input_rate_limit: expected'),
    (1e13, 'input_rate_limit: expected'),
    ([1.0], 'input_rate_limit: expected'),
])
def test_bad_rate_limits_are_spec_errors(value, match):
    with pytest.raises(SpecError, match=match):
        spec_from_dict(spec_data(rate=value))


def test_no_rate_limit_is_none():
    assert spec_from_dict(spec_data(rate=None)).input_rate_limit is None
    assert spec_from_dict(spec_data(rate=3)).input_rate_limit == 3.0


def test_node_parameter_maps_to_the_spec():
    from shaper_ros.nodes.parameters import (parameters_from_spec,
                                             SPEC_PARAMETERS,
                                             spec_data as node_spec_data)
    from shaper_ros.nodes.value_checks import check_value
    values = {p.name: p.default for p in SPEC_PARAMETERS}
    assert values['input_rate_limit'] == 0.0          # unset
    assert spec_from_dict(node_spec_data(values)).input_rate_limit is None
    values['input_rate_limit'] = 2.5
    spec = spec_from_dict(node_spec_data(values))
    assert spec.input_rate_limit == 2.5
    assert parameters_from_spec(spec.to_dict())['input_rate_limit'] == 2.5
    check_value('input_rate_limit', 0.0)
    check_value('input_rate_limit', 2.5)
    for bad in (-1.0, float('nan'), 1e13):
        with pytest.raises(SpecError, match='input_rate_limit'):
            check_value('input_rate_limit', bad)
