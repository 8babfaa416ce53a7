# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Infeasible problems: a result with status 'infeasible' and a reason.

design_profile() must never raise on a valid spec: a start or target violating a
limit, a minimax tolerance or hard limit that cannot be met, or a move the
force cannot make at all are all reported as 'infeasible' with a message
saying what (not as 'numerical_error', which is for solver trouble).
"""

from builders import set_path
import pytest

from shaper_ros import paper
from shaper_ros.design import design_profile, spec_from_dict


def _with_constraint(limit, method='time_optimal', **design_options):
    data = paper.benchmark_data(method, 'infeasible', intervals=100,
                                **design_options)
    data['constraints'].append({'name': 'position1',
                                'output': [1.0, 0.0, 0.0, 0.0],
                                'limit': limit})
    return spec_from_dict(data)


@pytest.mark.parametrize('limit, where', [
    ([0.2, 2.0], 'move.from'),      # x1 = 0 at the start is below 0.2
    ([-0.5, 0.5], 'move.to'),       # x1 = 1 at the target is above 0.5
])
@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_rest_state_violating_a_limit(limit, where, method):
    result = design_profile(_with_constraint(limit, method))
    assert result.status == 'infeasible'
    assert where in result.message
    assert 'position1' in result.message
    assert result.profile is None


def test_minimax_hard_limit_too_tight():
    # moving 1 m in 6.6 s needs a mean speed of 0.15 m/s: a hard limit
    # |x1dot| <= 0.1 on every sampled plant cannot be met
    data = paper.benchmark_data('minimax', 'mm_hard', intervals=100,
                                final_time=6.6, **paper.MINIMAX1)
    data['constraints'].append({'name': 'speed1',
                                'output': [0.0, 0.0, 1.0, 0.0],
                                'limit': 0.1, 'objective': False})
    result = design_profile(spec_from_dict(data))
    assert result.status == 'infeasible', result.message
    assert 'speed1' in result.message
    assert result.profile is None


def test_minimax_eps_too_tight():
    spec = paper.benchmark_spec('minimax', 'mm_eps', intervals=100,
                                final_time=6.6, energy_tolerance=1e-4,
                                pseudo_spring=0.7)
    result = design_profile(spec)
    assert result.status == 'infeasible', result.message
    assert 'eps = 0.0001' in result.message


def test_move_the_force_cannot_make():
    # two masses and no spring: the force on mass 1 never reaches mass 2,
    # so x2: 0 -> 1 is impossible in any time (gamma(tf) = 0 for all tf)
    data = paper.benchmark_data('time_optimal', 'uncoupled', intervals=100)
    data = set_path(data, ('plant',), {'masses': [1.0, 1.0], 'force_on': 1})
    data['constraints'] = []
    del data['uncertainty']
    result = design_profile(spec_from_dict(data))
    assert result.status == 'infeasible', \
        f'{result.status}: {result.message}'
    assert result.profile is None
