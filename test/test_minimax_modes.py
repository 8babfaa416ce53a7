# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The minimax design's modes (design.minimize) and the rigid body at rest.

References written here or in builders.py, not taken from the package:

- ``minimize: time``: the condensed LP over the sampled plants (exact ZOH
  by scipy's expm, the deflection bound and the energy polygon at the
  samples only, ``design.limits: samples``) is a feasibility test of tf;
  bisection on tf (N fixed) or on the integer N (Ts fixed) finds the
  shortest one;
- ``minimize: energy``: the same LP minimizing the polygon's radius;
- ``rigid_body: at_rest``: the delivered profile simulated exactly on
  plants across and beyond the range (not only the samples) ends with
  the centre of mass at the target at rest, while the paper's
  pseudo-spring polygon leaves it drifting at eps = 0.03 m/s (issue 10).
"""

import math
from pathlib import Path

from builders import (bisect_final_time, chain_matrices, minimax_modes_lp,
                      sample_states, second_order, set_path, two_mass)
import numpy as np
import pytest
from shaper_ros import paper
from shaper_ros.design import design_profile
from shaper_ros.design.errors import SpecError
from shaper_ros.design.spec import spec_from_dict
import yaml

KS = (0.7, 1.0, 1.3)          # three samples over the paper's range
BOUND = 0.2                   # deflection bound held by time and energy (m)
EPS = 0.03                    # paper minimax 1
N = 100


def _data(**design):
    """Paper benchmark, three samples, deflection bound BOUND, N = 100."""
    design = {'intervals': N, 'energy_tolerance': EPS, 'smoothing': 'none',
              **design}
    data = paper.benchmark_data('minimax', 'modes', **design)
    data = set_path(data, ('uncertainty', 'samples'), len(KS))
    return set_path(data, ('constraints', 0, 'limit'), BOUND)


def _design(**design):
    r = design_profile(spec_from_dict(_data(**design)))
    assert r.ok, r.message
    return r


def _feasible(tf, rigid):
    return minimax_modes_lp(tf, N, KS, BOUND, EPS, rigid).status == 0


@pytest.mark.parametrize('rigid', ['at_rest', 'pseudo_spring'])
def test_shortest_time_matches_bisection_of_the_dense_lp(rigid):
    r = _design(minimize='time', rigid_body=rigid, final_time=7.0)
    lo, hi = bisect_final_time(lambda tf: _feasible(tf, rigid), 3.0, 12.0,
                               1e-7)
    report = r.to_dict()
    # the certified feasible end is not below the reference root, and
    # within the search's relative tolerance (2e-5) above it
    assert report['final_time'] >= lo * (1 - 1e-6)
    assert report['final_time'] <= hi * (1 + 2e-5 + 1e-6)
    lo_p, hi_p = report['final_time_bracket']
    assert hi_p == pytest.approx(report['final_time'], rel=1e-12)
    assert lo_p <= hi * (1 + 1e-6) and hi_p - lo_p <= 2e-5 * hi_p
    assert report['minimize'] == 'time' and report['rigid_body'] == rigid
    assert report['energy_tolerance'] == EPS
    # the design at it keeps the bound at the samples of every sampled
    # plant (design.limits: samples)
    assert r.objective <= 1 + 1e-6
    for k in KS:
        A, B = two_mass(k=k)
        X = sample_states(A, B, r.profile.values, r.profile.sample_time,
                          np.zeros(4))
        assert np.abs(X[:, 0] - X[:, 1]).max() <= BOUND * (1 + 1e-6)


def test_shortest_time_at_a_fixed_sample_time_is_the_least_integer_n():
    ts = 0.06
    data = _data(minimize='time', sample_time=ts)
    del data['design']['intervals']
    r = design_profile(spec_from_dict(data))
    assert r.ok, r.message

    def feasible(n):
        return minimax_modes_lp(n * ts, n, KS, BOUND, EPS,
                                'at_rest').status == 0
    n = r.intervals
    assert r.sample_time == pytest.approx(ts, rel=1e-12)
    assert feasible(n) and not feasible(n - 1)
    assert r.bracket == pytest.approx(((n - 1) * ts, n * ts), rel=1e-12)


@pytest.mark.parametrize('rigid', ['at_rest', 'pseudo_spring'])
def test_least_energy_matches_the_dense_lp(rigid):
    tf = 6.6
    r = _design(minimize='energy', rigid_body=rigid, final_time=tf)
    ref = minimax_modes_lp(tf, N, KS, BOUND, None, rigid)
    assert ref.status == 0
    report = r.to_dict()
    # reported eps: the least found, 1e-5 above (relative) for the design
    assert report['energy_tolerance'] == pytest.approx(ref.fun, rel=1e-4)
    assert report['energy_tolerance'] >= ref.fun * (1 - 1e-6)
    assert report['final_time'] == pytest.approx(tf, rel=1e-12)
    assert r.objective <= 1 + 1e-6
    # below the least eps the dense LP is infeasible: the figure is tight
    assert minimax_modes_lp(tf, N, KS, BOUND, 0.999 * ref.fun,
                            rigid).status == 2


def test_shortest_time_with_continuous_limits_holds_them_between_samples():
    r = _design(minimize='time', limits='continuous', final_time=7.0)
    report = r.to_dict()
    # the certified continuous-time peak over the sampled plants
    assert report['worst_case_output_samples'] <= BOUND * (1 + 1e-6)
    lo, hi = bisect_final_time(lambda tf: _feasible(tf, 'at_rest'), 3.0,
                               12.0, 1e-7)
    # stricter than the limits at the samples: not shorter than their tf
    assert report['final_time'] >= lo * (1 - 1e-6)


def test_output_mode_reports_all_three_figures():
    r = _design(final_time=6.6)
    report = r.to_dict()
    assert report['minimize'] == 'output'
    assert report['rigid_body'] == 'at_rest'       # the new default
    assert report['energy_tolerance'] == EPS
    assert report['final_time'] == pytest.approx(6.6, rel=1e-12)
    assert math.isfinite(report['worst_case_output'])


def _rigid_end(profile, k):
    """Centre-of-mass position and speed at tf on the plant k (exact)."""
    A, B = two_mass(k=k)
    x = sample_states(A, B, profile.values, profile.sample_time,
                      np.zeros(4))[-1]
    return 0.5 * (x[0] + x[1]), 0.5 * (x[2] + x[3])


# plants across and beyond the sampled range [0.7, 1.3]
PLANTS = np.linspace(0.5, 1.6, 12)


@pytest.mark.parametrize('smoothing', ['tv', 'coast', 'none'])
def test_at_rest_rigid_body_ends_at_the_target_at_rest(smoothing):
    r = _design(final_time=6.6, smoothing=smoothing,
                energy_tolerance=0.03)
    if smoothing == 'tv':
        # the smoothed profile is the one delivered, and it carries the
        # design's rest rows
        assert r.to_dict()['smoothing']['message'].startswith('least')
        assert r.profile is not r.raw_profile
    for k in PLANTS:
        pos, vel = _rigid_end(r.profile, k)
        assert pos == pytest.approx(1.0, abs=1e-8)
        assert abs(vel) <= 1e-8           # m/s


def test_at_rest_on_a_damped_three_mass_chain():
    # config/three_mass_damped.yaml as a minimax design over k2; the
    # dampers join neighbours, so the rigid body is free of them too
    path = Path(__file__).parents[1] / 'config' / 'three_mass_damped.yaml'
    data = yaml.safe_load(path.read_text())
    data['design'] = {'method': 'minimax', 'intervals': 100,
                      'final_time': 4.0, 'energy_tolerance': 0.05,
                      'limits': 'samples', 'smoothing': 'tv'}
    data['uncertainty'] = {'parameter': 'k2', 'low': 2.4, 'high': 3.6,
                           'samples': 3, 'adaptive': False}
    r = design_profile(spec_from_dict(data))
    assert r.ok, r.message
    masses = np.array([2.0, 1.0, 0.5])
    for k2 in np.linspace(1.5, 4.5, 7):
        for c1 in (0.0, 0.08, 0.5):
            M, C, K = chain_matrices(masses, [8.0, k2], [c1, 0.03])
            A, B = second_order(M, C, K, [1.0, 0.0, 0.0])
            x = sample_states(A, B, r.profile.values, r.profile.sample_time,
                              np.zeros(6))[-1]
            assert masses @ x[:3] / masses.sum() == pytest.approx(
                0.5, abs=1e-8)
            assert abs(masses @ x[3:] / masses.sum()) <= 1e-8


def test_pseudo_spring_leaves_the_paper_plant_drifting():
    # the paper's minimax 1 as shaper-reproduce runs it (N = 500)
    r = design_profile(paper.benchmark_spec('minimax', intervals=500,
                                            final_time=6.60575,
                                            **paper.MINIMAX1))
    assert r.ok and r.to_dict()['rigid_body'] == 'pseudo_spring'
    for k in (0.7, 1.0, 1.3, 1.6):
        _, vel = _rigid_end(r.profile, k)
        # issue 10: 0.03 m/s, the eps of the rigid mode's energy polygon
        assert abs(vel) == pytest.approx(0.03, rel=0.02)


def test_at_rest_with_a_final_time_below_the_rigid_body_time():
    # the rigid body alone needs 2 sqrt(2) s bang-bang at 1 N
    r = design_profile(spec_from_dict(_data(final_time=2.7)))
    assert r.status == 'infeasible'
    assert 'rigid-body time 2.82843 s' in r.message
    # the paper's pseudo-spring polygon admits it (with a larger eps)
    r = design_profile(spec_from_dict(_data(final_time=2.7,
                                            rigid_body='pseudo_spring')))
    assert r.status == 'infeasible' and 'smallest feasible eps' in r.message


@pytest.mark.parametrize('path, value, key, expected', [
    (('design', 'minimize'), 'speed', 'design.minimize',
     'output | time | energy'),
    (('design', 'minimize'), 3, 'design.minimize', 'output | time'),
    (('design', 'rigid_body'), 'floating', 'design.rigid_body',
     'at_rest | pseudo_spring'),
    (('design', 'rigid_body'), True, 'design.rigid_body', 'at_rest'),
    (('design', 'final_time'), None, 'design.final_time',
     'required by the minimax design minimizing energy'),
    (('constraints', 0, 'objective'), False, 'design.minimize',
     'an objective output limit'),
])
def test_bad_mode_values_are_refused(path, value, key, expected):
    data = _data(minimize='energy', final_time=6.6)
    data = set_path(data, path, value)
    with pytest.raises(SpecError, match=key) as err:
        spec_from_dict(data)
    assert expected in str(err.value)


def test_time_mode_needs_no_final_time_and_refuses_no_objective():
    data = _data(minimize='time')
    assert 'final_time' not in data['design']
    assert spec_from_dict(data).design.final_time is None
    data = set_path(data, ('constraints', 0, 'objective'), False)
    with pytest.raises(SpecError, match=r'design\.minimize: .*objective'):
        spec_from_dict(data)


def test_node_parameters_carry_the_modes():
    from shaper_ros.nodes.parameters import (parameters_from_spec,
                                             SPEC_PARAMETERS, spec_data)
    from shaper_ros.nodes.value_checks import check_value
    params = {p.name: p.default for p in SPEC_PARAMETERS}
    assert params['design.minimize'] == 'output'
    assert params['design.rigid_body'] == 'at_rest'
    params.update(parameters_from_spec(_data(minimize='time',
                                             rigid_body='pseudo_spring')))
    spec = spec_from_dict(spec_data(params))
    assert spec.design.minimize == 'time'
    assert spec.design.rigid_body == 'pseudo_spring'
    for name, bad in (('design.minimize', 'speed'),
                      ('design.rigid_body', 'floating')):
        with pytest.raises(SpecError, match=name):
            check_value(name, bad)


def test_redesign_runs_every_mode(ros, pool):
    """Every mode through the node's parameters and ~/redesign (DDS)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from ros_helpers import Probe, shaper, wait_designed, wait_for
    from shaper_ros.client import spinning
    from shaper_ros.interface import decode_report, LATCHED
    from std_srvs.srv import Trigger
    node = shaper(pool, publish_rate=100.0)
    probe = Probe('probe_minimax_modes')
    reports = probe.record(DiagnosticStatus, '/shaper/design_report',
                           LATCHED)
    with spinning(node, probe):
        wait_designed(node)
        results = probe.set_params('shaper', {
            'design.method': 'minimax', 'design.intervals': N,
            'design.limits': 'samples', 'design.final_time': 6.6,
            'constraints.limits': [BOUND], 'uncertainty.samples': len(KS),
            'uncertainty.adaptive': False})
        assert all(r.successful for r in results), results
        found = {}
        for mode in ('output', 'energy', 'time'):
            count = len(reports)
            results = probe.set_params('shaper', {'design.minimize': mode})
            assert results[0].successful, results[0].reason
            resp = probe.call(Trigger, '/shaper/redesign')
            assert resp.success, resp.message
            wait_for(lambda: len(reports) > count, 60,
                     what=f'the {mode} design report')
            found[mode] = report = decode_report(reports[-1][1])
            assert report['minimize'] == mode
            assert report['rigid_body'] == 'at_rest'
            assert {'final_time', 'worst_case_output',
                    'energy_tolerance'} <= set(report)
        # the figures found are the dense LPs' (as in the tests above)
        ref = minimax_modes_lp(6.6, N, KS, BOUND, None, 'at_rest').fun
        assert found['energy']['energy_tolerance'] == pytest.approx(
            ref, rel=1e-4)
        assert found['output']['energy_tolerance'] == EPS
        assert _feasible(found['time']['final_time'], 'at_rest')
        # a bad value is refused with the spec's message
        results = probe.set_params('shaper', {'design.rigid_body': 'free'})
        assert not results[0].successful
        assert 'design.rigid_body: expected at_rest | pseudo_spring' in \
            results[0].reason
