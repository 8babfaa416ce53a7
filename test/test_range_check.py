# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The worst case over the whole uncertainty range (issue 10, item 1).

References written here: for the paper's plant the deflection d = x1 - x2
of m1 = m2 = 1 obeys d'' = u - 2 k d, a scalar oscillator solved in
closed form on a fine grid for 2000 values of k at once, and the residual
energy E = (s'^2 + d'^2) / 4 + k d^2 / 2 (s = x1 + x2, s'' = u); for the
three-mass chain the hand-built model of builders.py and its exact ZOH on
a fine grid.  A fine sweep must never exceed the reported bound, and the
bound must be within the tolerance of the fine sweep's worst.
"""

from builders import (chain_matrices, fine_states, mechanical_energy,
                      second_order)
import numpy as np
import pytest

from shaper_ros.design import design_profile, spec_from_dict
from shaper_ros.design import range_check as range_check_module
from shaper_ros.design.range_check import range_check, RANGE_TOLERANCE

K_FINE = np.linspace(0.7, 1.3, 2000)
SUBSTEPS = 32
# sweep grid error allowed on top of the tolerance (relative; the k grid
# step is 3e-4 and the time grid Ts/32)
GRID = 1e-5


def oscillator_sweep(u, ts, ks, substeps=SUBSTEPS):
    """
    Max |x1 - x2| over [0, tf] and E(tf) of the paper's plant, per k.

    Closed form on every interval: d(t) = d0 cos(w t) + d0'/w sin(w t) +
    u/w^2 (1 - cos(w t)), w = sqrt(2 k), at ``substeps`` points.
    """
    ks = np.asarray(ks, float)
    w = np.sqrt(2.0 * ks)[:, None]
    tau = ts * np.arange(1, substeps + 1)[None, :] / substeps
    c, s = np.cos(w * tau), np.sin(w * tau)
    d = np.zeros((w.shape[0], 1))
    dv = np.zeros_like(d)
    peak = np.zeros(w.shape[0])
    for uk in u:
        path = d * c + dv / w * s + uk / w ** 2 * (1 - c)
        peak = np.maximum(peak, np.abs(path).max(axis=1))
        d, dv = path[:, -1:], (-d * w * s + dv * c + uk / w * s)[:, -1:]
    sv = ts * np.sum(u)
    energy = 0.25 * (sv ** 2 + dv[:, 0] ** 2) + 0.5 * ks * d[:, 0] ** 2
    return peak, energy


def test_oscillator_reference_is_the_plant():
    # the closed form against builders' exact ZOH of the 4-state plant
    from builders import mechanical_energy, two_mass
    u = np.sin(np.linspace(0, 9, 200))
    for k in (0.7, 1.3):
        A, B = two_mass(k=k)
        _, X, _ = fine_states(A, B, u, 0.03, np.zeros(4), 8)
        K = np.array([[k, -k], [-k, k]])
        peak, energy = oscillator_sweep(u, 0.03, [k], 8)
        assert peak[0] == pytest.approx(np.abs(X[:, 0] - X[:, 1]).max(),
                                        rel=1e-12)
        assert energy[0] == pytest.approx(mechanical_energy(
            X[-1], np.eye(2), K, np.ones(2)), rel=1e-12)


def _inside(rc, ks, values, upper):
    """Assert every fine value lies below its own interval's bound."""
    i = np.clip(np.searchsorted(rc.edges, ks, side='right') - 1, 0,
                rc.edges.size - 2)
    excess = values - upper[i]
    assert excess.max() <= 1e-9 * max(values.max(), 1e-300), \
        f'{excess.max():.3g} above the bound at k = {ks[excess.argmax()]}'


@pytest.mark.parametrize('design', ['nonrobust', 'robust', 'minimax1',
                                    'minimax2'])
def test_paper_designs_worst_case_over_k(request, design):
    r = request.getfixturevalue(design)
    prof = r.profile
    peak, energy = oscillator_sweep(prof.values, prof.sample_time, K_FINE)
    report = r.to_dict()
    rc = range_check(r.spec, prof)
    assert rc.certified
    # no value of the fine sweep exceeds the reported figures ...
    bound = report['worst_case_output']
    assert peak.max() <= bound + 1e-9 * bound
    e_bound = report['worst_case_residual_energy']
    assert energy.max() <= e_bound * (1 + 1e-9)
    # ... or its own interval's bound
    _inside(rc, K_FINE, peak, rc.upper['deflection'])
    _inside(rc, K_FINE, energy, rc.energy_upper)
    # and the bounds are within the tolerance of the fine sweep's worst
    assert bound <= peak.max() * (1 + RANGE_TOLERANCE + GRID)
    assert e_bound <= energy.max() * (1 + RANGE_TOLERANCE + GRID)
    assert report['worst_case_parameter']['k1'] == pytest.approx(
        K_FINE[peak.argmax()], abs=0.02)
    assert report['worst_case_certified'] is True
    assert report['range_points'] == rc.points.size
    # the design's own report: a minimax design's samples are a lower bound
    if design.startswith('minimax'):
        assert report['worst_case_output_samples'] <= bound * (1 + 1e-9)


@pytest.fixture(scope='module')
def three_mass_wide(three_mass_data, three_mass_robust):
    """Minimax over k2 in [1, 5] with only its 2 end samples (issue 10)."""
    data = dict(three_mass_data)
    data['design'] = {'method': 'minimax', 'intervals': 400,
                      'final_time': three_mass_robust.final_time}
    data['uncertainty'] = {'parameter': 'k2', 'low': 1.0, 'high': 5.0,
                           'samples': 2, 'adaptive': False}
    result = design_profile(spec_from_dict(data))
    assert result.ok, result.message
    return result


def _chain_sweep(data, profile, k2s, substeps=16, c1=False):
    """Peaks of every output over [0, tf] and E(tf) per k2 (c1), by hand."""
    p = data['plant']
    D = np.eye(3)[p['force_on'] - 1]
    rows = np.array([c['output'] for c in data['constraints']], float)
    target = np.array(data['move']['to'], float)
    peaks, energy = [], []
    for v in k2s:
        springs = [p['springs'][0], p['springs'][1] if c1 else v]
        dampers = [v, p['dampers'][1]] if c1 else p['dampers']
        M, C, K = chain_matrices(p['masses'], springs, dampers)
        A, B = second_order(M, C, K, D)
        _, X, _ = fine_states(A, B, profile.values, profile.sample_time,
                              np.zeros(6), substeps)
        peaks.append(np.abs(X @ rows.T).max(axis=0))
        energy.append(mechanical_energy(X[-1], M, K, target))
    return np.array(peaks), np.array(energy)


def test_three_mass_worst_case_lies_between_the_samples(
        three_mass_wide, three_mass_data):
    r = three_mass_wide
    report = r.to_dict()
    k2s = np.linspace(1.0, 5.0, 401)
    fine = _chain_sweep(three_mass_data, r.profile, k2s)[0][:, 0]
    # the samples (k2 = 1 and 5) miss the worst deflection by far
    at_samples = max(e.peaks['deflection1'] for e in r.samples)
    assert fine.max() > 1.1 * at_samples
    worst_k2 = k2s[fine.argmax()]
    assert 1.5 < worst_k2 < 4.5
    bound = report['worst_case_outputs']['deflection1']
    assert fine.max() <= bound * (1 + 1e-9)
    assert bound <= fine.max() * (1 + RANGE_TOLERANCE + 1e-4)
    assert report['worst_case_certified'] is True
    # deflection1 is the worst output relative to its limit
    assert report['worst_case_output'] == bound
    assert report['worst_case_parameter']['k2'] == pytest.approx(worst_k2,
                                                                 abs=0.05)


def test_bound_holds_between_the_points_when_not_refined(
        three_mass_wide, three_mass_data):
    # stopped after the first sweep: the worst lies between the simulated
    # points and the bound still covers it, interval by interval
    r = three_mass_wide
    rc = range_check(r.spec, r.profile, max_plants=10)
    assert not rc.certified
    assert rc.points.size == 10
    k2s = np.linspace(1.0, 5.0, 241)
    fine, energy = _chain_sweep(three_mass_data, r.profile, k2s, substeps=8)
    assert fine[:, 0].max() > rc.found('deflection1')[0] * (1 + 1e-3)
    for i, name in enumerate(rc.peaks):
        _inside(rc, k2s, fine[:, i], rc.upper[name])
    _inside(rc, k2s, energy, rc.energy_upper)


def test_time_budget_stops_after_a_complete_round(three_mass_wide,
                                                  monkeypatch):
    # out of time at once: the first sweep is finished (every interval has
    # its bound), no round of halving starts, and it says so
    from shaper_ros.design import range_check as module
    monkeypatch.setattr(module, 'RANGE_SECONDS', 0.0)
    r = three_mass_wide
    rc = range_check(r.spec, r.profile)
    assert not rc.certified
    assert rc.points.size == 10 and rc.edges.size == 9
    full = range_check(r.spec, r.profile, max_plants=10)
    for name in rc.upper:
        np.testing.assert_allclose(rc.upper[name], full.upper[name])


def test_three_mass_robust_over_its_own_range(three_mass_robust,
                                              three_mass_data):
    # damped chain, two outputs, k2 in [2.4, 3.6] (the config's range)
    r = three_mass_robust
    report = r.to_dict()
    k2s = np.linspace(2.4, 3.6, 121)
    fine, energy = _chain_sweep(three_mass_data, r.profile, k2s)
    for i, c in enumerate(three_mass_data['constraints']):
        bound = report['worst_case_outputs'][c['name']]
        assert fine[:, i].max() <= bound * (1 + 1e-9)
        assert bound <= fine[:, i].max() * (1 + RANGE_TOLERANCE + 1e-4)
    e_bound = report['worst_case_residual_energy']
    assert energy.max() <= e_bound * (1 + 1e-9)
    assert e_bound <= energy.max() * (1 + RANGE_TOLERANCE + 1e-4)


def test_several_parameters_one_at_a_time(three_mass_data):
    # the report covers the box (test_adaptive_minimax.py sweeps it);
    # range_check still runs along one parameter, the others nominal
    data = dict(three_mass_data)
    data['design'] = {'method': 'robust', 'intervals': 200}
    data['uncertainty'] = [{'parameter': 'k2', 'low': 2.4, 'high': 3.6},
                           {'parameter': 'c1', 'low': 0.04, 'high': 0.12}]
    r = design_profile(spec_from_dict(data))
    report = r.to_dict()
    assert report['range_check']['parameters'] == ['k2', 'c1']
    assert set(report['worst_case_parameter']) == {'k2', 'c1'}
    box = report['range_check']['box']
    assert report['range_points'] == len(box['points'])
    # along c1 (k2 nominal) the bound covers the test's own sweep
    c1s = np.linspace(0.04, 0.12, 41)
    fine, energy = _chain_sweep(data, r.profile, c1s, c1=True)
    rc = range_check(r.spec, r.profile, r.spec.uncertainty[1])
    assert rc.parameter == 'c1'
    for i, c in enumerate(data['constraints']):
        _inside(rc, c1s, fine[:, i], rc.upper[c['name']])
        assert fine[:, i].max() <= report['worst_case_outputs'][c['name']]
    _inside(rc, c1s, energy, rc.energy_upper)


def test_no_uncertainty_no_range_keys(three_mass_data):
    data = dict(three_mass_data)
    data.pop('uncertainty')
    data['design'] = {'method': 'time_optimal', 'intervals': 100}
    report = design_profile(spec_from_dict(data)).to_dict()
    assert 'worst_case_certified' not in report
    assert 'range_points' not in report


def test_range_figure(tmp_path, minimax1, three_mass_data):
    from shaper_ros.plots import plot_range_check
    path = plot_range_check(minimax1, tmp_path / 'range.png')
    assert path.stat().st_size > 10_000
    data = dict(three_mass_data)
    data.pop('uncertainty')
    data['design'] = {'method': 'time_optimal', 'intervals': 100}
    plain = design_profile(spec_from_dict(data))
    assert plot_range_check(plain, tmp_path / 'none.png') is None
    assert not (tmp_path / 'none.png').exists()


def test_stiff_plant_against_long_steps_is_skipped_not_swept():
    # a mass of 2e-11 kg on a 1 N/m spring (2e5 rad/s) under steps of
    # 0.1 s: every step splits into 32768 arcs for the continuous-time
    # bounds, 655,360 per plant of the sweep (gigabytes, minutes; a fuzzed
    # spec found it): the check says so and is skipped, the design stands
    from shaper_ros import paper
    from shaper_ros.design.range_check import MAX_ARCS
    data = paper.benchmark_data('time_optimal', 'stiff', intervals=20)
    data['plant'] = {'masses': [2.1255522269498093e-11, 1.0],
                     'springs': [1.0]}
    result = design_profile(spec_from_dict(data))
    assert result.ok, result.message
    report = result.to_dict()
    assert report['worst_case_certified'] is False
    message = report['range_check']['message']
    assert message.startswith('range check skipped') and \
        f'over {MAX_ARCS}' in message, message


@pytest.mark.parametrize('worst, cuts', [
    # the worst found on the face at 0 (the paper's k1 = 0.7): a quarter,
    # a quarter and a half of the box, the narrowest at that face
    ([[0.0, 0.5]], [0.0, 0.25, 0.5, 1.0]),
    ([[1.0, 0.2]], [0.0, 0.5, 0.75, 1.0]),
    # inside the box, outside it, or none: the halves
    ([[0.3, 0.5]], [0.0, 0.5, 1.0]),
    ([[0.0, 3.0]], [0.0, 0.5, 1.0]),
    ([], [0.0, 0.5, 1.0]),
])
def test_failing_boxes_split_toward_a_worst_case_on_their_face(worst, cuts):
    # across the widest side relative to the range: the first, 1 of a
    # span of 2, against the second's 1 of 4
    a, b, span = np.array([0.0, 0.0]), np.array([1.0, 1.0]), np.array(
        [2.0, 4.0])
    parts = range_check_module._split(a, b, span, [np.array(q) for q in
                                                   worst])
    assert [p[0][0] for p in parts] + [parts[-1][1][0]] == cuts
    assert all(p[0][1] == 0.0 and p[1][1] == 1.0 for p in parts)
