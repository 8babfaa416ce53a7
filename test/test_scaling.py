# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Any magnitudes (issue 9, item 2): units, force limits, time scales.

A physical problem stated in other units is the same problem: with
lengths scaled by L, masses by M and times by T, springs scale by M/T^2,
dampers by M/T, forces by M L/T^2 and velocities by L/T; the final time
must come out T times as long and every output L (or L/T) times as large.
Property tests (hypothesis) draw chain plants and unit scalings and check
that, and that the certified peaks stay within the scaled limits.  Force
limits from 1e-9 to 1e9 N give the paper plant's move without a false
infeasibility; the move time then ranges from 10^5 s to the deflection-
limited 5.18 s, against the plant's period of 4.4 s.
"""

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from shaper_ros import paper
from shaper_ros.design import design_profile, spec_from_dict
from shaper_ros.design.checks import unreachable
from shaper_ros.design.search import bracket, GIVE_UP


def chain(masses, springs, dampers, move, deflection, u_max, L=1.0, M=1.0,
          T=1.0, method='time_optimal', intervals=60):
    """Return a chain spec in units scaled by L (length), M (mass), T."""
    n = len(masses)
    return spec_from_dict({
        'name': 'scaled',
        'plant': {'masses': [m * M for m in masses],
                  'springs': [k * M / T ** 2 for k in springs],
                  'dampers': [c * M / T for c in dampers]},
        'move': {'from': [0.0] * n, 'to': [move * L] * n},
        'input_limit': u_max * M * L / T ** 2,
        'constraints': [
            {'name': 'deflection',
             'output': [1.0, -1.0] + [0.0] * (2 * n - 2),
             'limit': deflection * L},
            {'name': 'tip_speed', 'output': [0.0] * (2 * n - 1) + [1.0],
             'limit': 3.0 * move * L / T}],
        'design': {'method': method, 'intervals': intervals,
                   'time_tolerance': 1e-7}})


plants = st.tuples(
    st.lists(st.floats(0.3, 3.0), min_size=2, max_size=3),
    st.floats(0.5, 8.0), st.one_of(st.just(0.0), st.floats(0.01, 0.2)),
    st.floats(0.2, 2.0),
    st.floats(0.05, 0.3), st.floats(0.5, 3.0))
units = st.tuples(*[st.floats(-3.0, 3.0).map(lambda e: 10.0 ** e)] * 3)


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(plant=plants, scale=units)
def test_same_problem_in_other_units_same_answer(plant, scale):
    masses, k, c, move, deflection, u_max = plant
    n = len(masses)
    springs = [k * (1 + 0.5 * i) for i in range(n - 1)]
    dampers = [c] * (n - 1)
    L, M, T = scale
    base = design_profile(chain(masses, springs, dampers, move,
                                deflection * move, u_max))
    other = design_profile(chain(masses, springs, dampers, move,
                                 deflection * move, u_max, L, M, T))
    assert base.status == 'optimal', base.message
    assert other.status == 'optimal', other.message
    assert other.final_time / T == pytest.approx(base.final_time,
                                                 rel=2e-6)
    for name, unit in (('deflection', L), ('tip_speed', L / T)):
        limit = next(c.bound for c in other.spec.constraints
                     if c.name == name)
        assert other.nominal.peaks[name] <= limit * (1 + 1e-6)
        assert other.nominal.peaks[name] / unit == pytest.approx(
            base.nominal.peaks[name], abs=1e-4 * limit / unit)
    # the force holds its limit in either units (the LP's optimum is not
    # unique on chattering arcs, so the profiles themselves may differ)
    force = M * L / T ** 2
    assert np.abs(other.profile.values).max() <= u_max * force * (1 + 1e-9)


@settings(max_examples=25, deadline=None)
@given(plant=plants, scale=units)
def test_controllable_chains_are_reachable_in_any_units(plant, scale):
    masses, k, c, move, deflection, u_max = plant
    n = len(masses)
    L, M, T = scale
    for u in (u_max * 1e-6, u_max, u_max * 1e6):
        if not 1e-12 <= u * M * L / T ** 2 <= 1e12:
            continue                    # outside what a spec may state
        spec = chain(masses, [k] * (n - 1), [c] * (n - 1), move, deflection,
                     u, L, M, T)
        assert unreachable(spec) == ''


def test_unconnected_mass_is_unreachable_in_any_units():
    for scale in (1e-3, 1.0, 1e3):
        spec = chain([1.0, 1.0, 1.0], [2.0, 0.0], [0.0, 0.0], 1.0, 0.2,
                     1.0, L=scale, M=1 / scale, T=scale)
        assert 'not controllable' in unreachable(spec)


@pytest.mark.parametrize('exponent', [-9, -6, -3, 0, 3, 4, 6, 9])
def test_force_limits_across_eighteen_decades(exponent):
    u_max = 10.0 ** exponent
    data = paper.benchmark_data('time_optimal', 'decades',
                                limits='continuous', intervals=100)
    data['input_limit'] = u_max
    r = design_profile(spec_from_dict(data))
    assert r.status == 'optimal', r.message
    # never faster than the rigid body alone, 2 sqrt(2 / u_max) for the
    # unit move of two unit masses
    assert r.final_time >= 2 * np.sqrt(2.0 / u_max) * (1 - 1e-9)
    assert r.nominal.peaks['deflection'] <= 0.15 * (1 + 1e-6)
    if exponent <= -3:
        # slow moves are rigid-body moves: within 0.1 % of that time
        assert r.final_time <= 2 * np.sqrt(2.0 / u_max) * 1.001
    if exponent >= 4:
        # the deflection limit, not the force, sets the time
        assert 5.1 < r.final_time < 5.3


def test_infeasible_search_gives_up_near_its_start():
    # gamma never reaches 1: the search stops GIVE_UP from its start in
    # log tf, not after its 60 evaluations (e^21 further, at 0.35 a step)
    calls = []

    def gamma(tf):
        calls.append(tf)
        return 0.5, True, None
    result = bracket(gamma, 0.0, 2.0, 1e-4)
    assert result.hi is None
    assert np.log(max(calls)) <= GIVE_UP + 1.0
    assert len(calls) < 60
