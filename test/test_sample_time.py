# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The controller's sample time (issue 9, item 3): ``design.sample_time``.

With Ts fixed the search runs over the integer number of steps N: the
profile's steps are exactly Ts, tf = N Ts, and N is the least that works.
In the paper's sample convention the paper's own condensed LP (written in
builders.py, solved by scipy's linprog) must find N feasible and N - 1
infeasible; in the continuous convention the profile must hold the limit
at every time (the test's own dense simulation).  The spec refuses
``sample_time`` beside ``intervals``, and the node's parameters turn a set
``design.sample_time`` into a spec without ``intervals``.
"""

from builders import (condensed_feasible, DEFLECTION, DELTA, fine_states,
                      TARGET, two_mass)
import numpy as np
import pytest

from shaper_ros import paper
from shaper_ros.design import design_profile, spec_from_dict, SpecError

TS = 0.05


@pytest.fixture(scope='module')
def fixed_ts():
    """Design the benchmark at Ts = 0.05 s in both conventions."""
    out = {}
    for limits in ('samples', 'continuous'):
        spec = paper.benchmark_spec(limits=limits).with_design(
            sample_time=TS)
        out[limits] = design_profile(spec)
    return out


@pytest.mark.parametrize('limits', ['samples', 'continuous'])
def test_steps_are_the_sample_time(fixed_ts, limits):
    r = fixed_ts[limits]
    assert r.status == 'optimal', r.message
    d = r.to_dict()
    assert d['sample_time'] == TS                       # exactly
    assert r.profile.sample_time == TS
    assert d['intervals'] == r.profile.intervals
    assert d['final_time'] == pytest.approx(d['intervals'] * TS, rel=1e-15)
    lo, hi = d['final_time_bracket']
    assert hi - lo == pytest.approx(TS, rel=1e-9)       # [N - 1, N] steps


def test_least_number_of_steps_by_the_papers_lp(fixed_ts):
    r = fixed_ts['samples']
    N = r.profile.intervals
    A, B = two_mass()
    ok = condensed_feasible(N * TS, N, A, B, TARGET, DEFLECTION, DELTA)
    short = condensed_feasible((N - 1) * TS, N - 1, A, B, TARGET,
                               DEFLECTION, DELTA)
    assert ok.status == 0
    assert short.status == 2


def test_continuous_profile_at_ts_holds_the_limit(fixed_ts):
    r = fixed_ts['continuous']
    A, B = two_mass()
    _, X, _ = fine_states(A, B, r.profile.values, TS, np.zeros(4), 256)
    assert np.abs(X @ DEFLECTION).max() <= DELTA * (1 + 1e-6)
    assert np.abs(X[-1] - TARGET).max() <= 1e-5
    # holding the limit between samples costs steps, never saves any
    assert r.profile.intervals >= fixed_ts['samples'].profile.intervals


def test_minimax_at_ts_rounds_the_final_time():
    spec = paper.benchmark_spec('minimax', final_time=6.6057,
                                **paper.MINIMAX1).with_design(
                                    sample_time=TS)
    assert spec.design.intervals == round(6.6057 / TS)
    r = design_profile(spec)
    assert r.status == 'optimal', r.message
    assert r.profile.sample_time == TS
    assert r.final_time == pytest.approx(round(6.6057 / TS) * TS)


@pytest.mark.parametrize('design, expected', [
    ({'sample_time': 0.01, 'intervals': 500},
     'design.sample_time: expected either design.sample_time or '
     'design.intervals, not both'),
    ({'sample_time': -0.01}, 'design.sample_time: expected a positive'),
    ({'sample_time': 1e-7},
     'design.sample_time: expected a step of which the move needs at most '
     '200000'),
    ({'limits': 'sometimes'},
     'design.limits: expected continuous | samples'),
])
def test_spec_errors(design, expected):
    data = paper.benchmark_data()
    data['design'] = {k: v for k, v in data['design'].items()
                      if k != 'intervals'}
    data['design'].update(design)
    with pytest.raises(SpecError, match='^' + expected.replace('|', r'\|')):
        spec_from_dict(data)


def test_node_parameters_with_a_sample_time():
    from shaper_ros.nodes.parameters import (parameters_from_spec,
                                             SPEC_PARAMETERS, spec_data)
    values = {p.name: p.default for p in SPEC_PARAMETERS}
    assert values['design.limits'] == 'continuous'
    assert values['design.sample_time'] == 0.0
    assert 'sample_time' not in spec_data(values, 'node')['design']
    values['design.sample_time'] = 0.002
    data = spec_data(values, 'node')
    assert data['design']['sample_time'] == 0.002
    assert 'intervals' not in data['design']
    spec = spec_from_dict(data)
    assert spec.design.sample_time == 0.002
    # and back: the spec's parameters reproduce it
    again = {**values, **parameters_from_spec(spec.to_dict())}
    assert spec_from_dict(spec_data(again, 'node')).design == spec.design


def test_budget_is_checked_at_every_number_of_steps_tried(monkeypatch):
    # the spec is checked at the rigid-body N (tf >= 2 sqrt(2 * 1 / 1) s,
    # unit masses and force: about 57 steps of 0.05 s); the search needs
    # about 119 (tf = 5.94 s, the paper)
    from shaper_ros.design import budget
    spec = paper.benchmark_spec(limits='samples').with_design(
        sample_time=TS)
    size = budget.estimate(
        masses=2, method='time_optimal', intervals=119, oversample=1,
        constraints=1, sensitivities=0, samples=1, damped=False,
        polygon_sides=8)
    monkeypatch.setattr(budget, 'MAX_TRAJECTORY_VALUES',
                        size.trajectory_values // 2)
    with pytest.raises(SpecError, match=r'^design\.sample_time: expected a '
                       r'step that keeps the design within its size limits'):
        design_profile(spec)
