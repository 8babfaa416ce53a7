# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Adaptive minimax samples and the worst case over a box (issue 10, 2, 5, 6).

The reference is written here (builders.chain_sweep): the three-mass
chain built by hand, its exact ZOH (scipy expm) on a dense grid inside
every interval, at many parameter values.  No value of the fine sweep
may exceed the reported worst; the reported worst must be within the
tolerance of the fine sweep's; an adaptive design's worst over the range
must be within ``design.range_tolerance`` of its worst over the samples
used, both computed here.
"""

from pathlib import Path

from builders import chain_sweep
import numpy as np
import pytest

from shaper_ros.design import design_profile, spec_from_dict, SpecError

CONFIG = Path(__file__).resolve().parents[1] / 'config'
TF = 5.074        # the three-mass robust design's final time (s)
TOL = 5e-3        # range_tolerance of the adaptive designs here
SUBSTEPS = 16
# dense-grid error allowed on top of a tolerance (relative; the sweeps'
# parameter steps are 1/400 of the range, Ts/16 in time)
GRID = 1e-3


def _minimax_data(three_mass_data, uncertainty, **design):
    data = dict(three_mass_data)
    # the paper's samples convention and no smoothing keep the LPs small:
    # the adaptive loop is the same for every mode and limit convention
    data['design'] = {'method': 'minimax', 'intervals': 100,
                      'final_time': TF, 'energy_tolerance': 0.06,
                      'limits': 'samples', 'smoothing': 'none',
                      'range_tolerance': TOL, **design}
    data['uncertainty'] = uncertainty
    return data


def _relative(data, peaks):
    """Each point's worst output over its limit (all outputs objective)."""
    limits = np.array([c['limit'] for c in data['constraints']])
    return (peaks / limits).max(axis=1)


def _sweep(data, result, points):
    rows = [c['output'] for c in data['constraints']]
    prof = result.profile
    return chain_sweep(data['plant'], rows, data['move']['to'], prof.values,
                       prof.sample_time, points, SUBSTEPS)


@pytest.fixture(scope='module')
def issue_example(three_mass_data):
    """Minimax over k2 in [1, 5] from its 2 end samples (issue 10)."""
    unc = {'parameter': 'k2', 'low': 1.0, 'high': 5.0, 'samples': 2}
    data = _minimax_data(three_mass_data, unc)
    fixed = design_profile(spec_from_dict(
        _minimax_data(three_mass_data, {**unc, 'adaptive': False})))
    adaptive = design_profile(spec_from_dict(data))
    assert fixed.ok and adaptive.ok, (fixed.message, adaptive.message)
    return data, fixed, adaptive


K2 = [{'k2': float(v)} for v in np.linspace(1.0, 5.0, 401)]


def test_fixed_samples_miss_the_worst(issue_example):
    # the issue: 2 samples, and a plant between them fares far worse
    data, fixed, _ = issue_example
    report = fixed.to_dict()
    assert report['adaptive'] == {'enabled': False}
    assert report['samples_used'] == [{'k2': 1.0}, {'k2': 5.0}]
    fine = _relative(data, _sweep(data, fixed, K2)[0])
    at_samples = _relative(data, _sweep(data, fixed, [{'k2': 1.0},
                                                      {'k2': 5.0}])[0])
    assert fine.max() > 1.1 * at_samples.max()


def test_adaptive_worst_over_the_range_is_the_sampled_worst(issue_example):
    data, fixed, adaptive = issue_example
    report = adaptive.to_dict()
    info = report['adaptive']
    assert info['enabled'] and info['converged'], info['message']
    assert 'within' in report['message']
    used = report['samples_used']
    assert len(used) > 2 and info['rounds'] >= 2
    assert {'k2': 1.0} in used and {'k2': 5.0} in used
    assert [h['samples'] for h in info['history']][-1] == len(used)
    # the test's own sweep over the range and at the samples used
    peaks, energy = _sweep(data, adaptive, K2)
    fine = _relative(data, peaks)
    sampled = _relative(data, _sweep(data, adaptive, used)[0]).max()
    # no value over the range exceeds the reported (certified) worst ...
    limits = {c['name']: c['limit'] for c in data['constraints']}
    for i, (name, bound) in enumerate(report['worst_case_outputs'].items()):
        assert peaks[:, i].max() <= bound * (1 + 1e-9), name
    bound = max(report['worst_case_outputs'][n] / limits[n] for n in limits)
    assert fine.max() <= bound * (1 + 1e-9)
    assert energy.max() <= report['worst_case_residual_energy'] * (1 + 1e-9)
    # ... the reported worst is the sweep's to the tolerance ...
    assert bound <= fine.max() * (1 + TOL + GRID)
    # ... and the worst over the range is the worst over the samples
    assert bound <= sampled * (1 + TOL)
    assert fine.max() <= sampled * (1 + TOL)
    # the fixed design's range worst was far above; the adaptive one's
    # sampled worst is a little above the fixed one's (more plants held)
    fixed_fine = _relative(data, _sweep(data, fixed, K2)[0]).max()
    assert fine.max() < fixed_fine - 0.05
    worst = report['worst_case_parameter']
    assert set(worst) == {'k2'} and 1.0 <= worst['k2'] <= 5.0


def test_stopped_adaptive_design_does_not_claim(three_mass_data, monkeypatch):
    # one round only: the range's worst is far above the samples' and the
    # report says it is NOT within the tolerance
    from shaper_ros.design import adaptive as module
    monkeypatch.setattr(module, 'MAX_ROUNDS', 1)
    data = _minimax_data(three_mass_data, {'parameter': 'k2', 'low': 1.0,
                                           'high': 5.0, 'samples': 2})
    r = design_profile(spec_from_dict(data))
    report = r.to_dict()
    info = report['adaptive']
    assert r.ok and info['converged'] is False and info['rounds'] == 1
    assert 'NOT within' in info['message'] and 'NOT within' in r.message
    assert 'cap' in info['message']
    fine = _relative(data, _sweep(data, r, K2)[0])
    sampled = _relative(data, _sweep(data, r, report['samples_used'])[0])
    assert fine.max() > sampled.max() * (1 + TOL)


@pytest.mark.parametrize('minimize', ['time', 'energy'])
def test_hard_modes_keep_the_limits_over_the_whole_range(three_mass_data,
                                                         minimize):
    # time / energy: the limits are the user's hard limits, at every time
    # on every plant of the range (not only the samples): the test's sweep
    # of k2 over [1, 5] never exceeds them; at the fixed end samples it does
    unc = {'parameter': 'k2', 'low': 1.0, 'high': 5.0, 'samples': 2}
    design = {'minimize': minimize, 'limits': 'continuous', 'intervals': 50}
    if minimize == 'time':
        design['energy_tolerance'] = 0.1
    fixed = design_profile(spec_from_dict(_minimax_data(
        three_mass_data, {**unc, 'adaptive': False}, **design)))
    data = _minimax_data(three_mass_data, unc, **design)
    r = design_profile(spec_from_dict(data))
    assert fixed.ok and r.ok, (fixed.message, r.message)
    report = r.to_dict()
    assert report['adaptive']['converged'], report['adaptive']['message']
    fine = _relative(data, _sweep(data, r, K2)[0])
    assert fine.max() <= 1.0 + 1e-9
    limits = {c['name']: c['limit'] for c in data['constraints']}
    for name, bound in report['worst_case_outputs'].items():
        assert bound <= limits[name] * (1 + 1e-6), name
    # the price of holding the whole range: at most range_tolerance of the
    # limit below it at the samples used
    sampled = _relative(data, _sweep(data, r, report['samples_used'])[0])
    assert sampled.max() >= 1.0 - 2 * TOL - GRID
    assert _relative(data, _sweep(data, fixed, K2)[0]).max() > 1.0 + 1e-3


BOX = [{'parameter': 'k2', 'low': 2.0, 'high': 4.0, 'samples': 3},
       {'parameter': 'c1', 'low': 0.02, 'high': 0.2, 'samples': 3}]
BOX_TOL = 0.02
GRID_2D = [{'k2': float(a), 'c1': float(b)}
           for a in np.linspace(2.0, 4.0, 21)
           for b in np.linspace(0.02, 0.2, 11)]


def test_box_worst_case_of_a_robust_design(three_mass_data):
    data = dict(three_mass_data)
    data['design'] = {'method': 'robust', 'intervals': 100}
    data['uncertainty'] = [{k: v for k, v in u.items() if k != 'samples'}
                           for u in BOX]
    r = design_profile(spec_from_dict(data))
    report = r.to_dict()
    assert report['worst_case_certified'] is True
    rc = report['range_check']
    assert rc['parameters'] == ['k2', 'c1'] and 'curves' not in rc
    peaks, energy = _sweep(data, r, GRID_2D)
    for i, c in enumerate(data['constraints']):
        bound = report['worst_case_outputs'][c['name']]
        assert peaks[:, i].max() <= bound * (1 + 1e-9), c['name']
        # a coarse grid of the box: its worst is near, not at, the bound
        assert bound <= peaks[:, i].max() * (1 + 0.02)
    e_bound = report['worst_case_residual_energy']
    assert energy.max() <= e_bound * (1 + 1e-9)
    assert e_bound <= energy.max() * 1.05
    # the worst point names every parameter and is where the grid's is
    worst = report['worst_case_parameter']
    assert set(worst) == {'k2', 'c1'}
    rel = _relative(data, peaks)
    i = int(np.argmax(rel))
    assert worst['k2'] == pytest.approx(GRID_2D[i]['k2'], abs=0.3)
    assert worst['c1'] == pytest.approx(GRID_2D[i]['c1'], abs=0.03)
    # every simulated point lies in the box; the bounds cover them all
    pts = np.asarray(rc['box']['points'])
    assert pts.shape[1] == 2
    assert (pts >= [2.0, 0.02]).all() and (pts <= [4.0, 0.2]).all()


def test_box_adaptive_minimax(three_mass_data, tmp_path):
    # a looser tolerance: the box check's cost grows as its square root
    data = _minimax_data(three_mass_data, BOX, intervals=60,
                         range_tolerance=BOX_TOL)
    r = design_profile(spec_from_dict(data))
    assert r.ok, r.message
    report = r.to_dict()
    used = report['samples_used']
    # each parameter's grid through the nominal point (k2 = 3, c1 = 0.08)
    # and the 4 corners first, then points of the box: not the 3 x 3 grid
    first = {(2.0, 0.08), (3.0, 0.08), (4.0, 0.08), (3.0, 0.02),
             (3.0, 0.11), (3.0, 0.2), (2.0, 0.02), (2.0, 0.2), (4.0, 0.02),
             (4.0, 0.2)}
    got = [(round(s['k2'], 9), round(s['c1'], 9)) for s in used]
    assert set(got[:10]) == first
    assert (2.0, 0.11) not in got[:10]
    assert set(report['worst_case_parameter']) == {'k2', 'c1'}
    info = report['adaptive']
    peaks, _ = _sweep(data, r, GRID_2D)
    fine = _relative(data, peaks)
    limits = {c['name']: c['limit'] for c in data['constraints']}
    bound = max(report['worst_case_outputs'][n] / limits[n] for n in limits)
    assert fine.max() <= bound * (1 + 1e-9)
    sampled = _relative(data, _sweep(data, r, used)[0]).max()
    assert info['converged'], info['message']
    assert bound <= sampled * (1 + BOX_TOL)
    assert fine.max() <= sampled * (1 + BOX_TOL)
    # the figure: the box's points coloured, the samples marked
    from shaper_ros.plots import plot_range_check
    path = plot_range_check(r, tmp_path / 'box.png')
    assert path.stat().st_size > 10_000


def test_range_figure_marks_the_samples_used(issue_example, tmp_path):
    from shaper_ros.plots import plot_range_check
    _, _, adaptive = issue_example
    path = plot_range_check(adaptive, tmp_path / 'range.png')
    assert path.stat().st_size > 10_000


def test_paper_configs_keep_the_fixed_samples(minimax1):
    from shaper_ros.design import load_spec
    for name in ('paper_minimax1', 'paper_minimax2'):
        spec = load_spec(CONFIG / f'{name}.yaml')
        assert [u.adaptive for u in spec.uncertainty] == [False]
    report = minimax1.to_dict()
    assert report['adaptive'] == {'enabled': False}
    assert [s['k1'] for s in report['samples_used']] == pytest.approx(
        [0.7, 0.85, 1.0, 1.15, 1.3])


def testlocal_worsts_at_the_parabola_vertex():
    from shaper_ros.design.adaptive import local_worsts
    x = np.linspace(0.0, 1.0, 11)
    y = 1.0 - (x - 0.33) ** 2 + 0.5 * np.exp(-((x - 0.9) / 0.05) ** 2)
    found = local_worsts(x, y, level=0.9)
    assert found[0] == pytest.approx(0.9, abs=0.02)
    assert found[1] == pytest.approx(0.33, abs=1e-12)
    assert local_worsts(x, y, level=2.0) == []


@pytest.mark.parametrize('change, key, match', [
    ({'adaptive': 'yes'}, 'uncertainty.adaptive', 'true or false'),
    ({'range_tolerance': 0.9}, 'design.range_tolerance', '1e-6..0.5'),
    ({'range_tolerance': 0.0}, 'design.range_tolerance', 'positive'),
])
def test_option_errors(three_mass_data, change, key, match):
    unc = {'parameter': 'k2', 'low': 1.0, 'high': 5.0}
    design = {}
    if 'adaptive' in change:
        unc.update(change)
    else:
        design.update(change)
    data = _minimax_data(three_mass_data, unc, **design)
    with pytest.raises(SpecError, match=match) as err:
        spec_from_dict(data)
    assert key in str(err.value)


def test_adaptive_the_same_in_every_block(three_mass_data):
    data = _minimax_data(three_mass_data, [
        {**BOX[0], 'adaptive': False}, {**BOX[1], 'adaptive': True}])
    with pytest.raises(SpecError, match=r'uncertainty\[1\]\.adaptive'):
        spec_from_dict(data)


def test_node_parameters_carry_adaptive():
    from shaper_ros.nodes.parameters import (parameters_from_spec,
                                             SPEC_PARAMETERS, spec_data)
    values = {p.name: p.default for p in SPEC_PARAMETERS}
    assert values['uncertainty.adaptive'] is True
    assert values['design.range_tolerance'] == 1e-3
    values.update({'uncertainty.adaptive': False,
                   'design.range_tolerance': 0.01})
    data = spec_data(values)
    spec = spec_from_dict(data)
    assert spec.uncertainty[0].adaptive is False
    assert spec.design.range_tolerance == 0.01
    back = parameters_from_spec(data)
    assert back['uncertainty.adaptive'] is False
    assert back['design.range_tolerance'] == 0.01


def test_sampled_worst_is_the_output_worst_against_its_limit(
        three_mass_data):
    # deflection (m) and tip velocity (m/s) are both objective: the worst
    # reported is the peak of the one worst against its limit, never a
    # comparison of metres with metres per second
    unc = {'parameter': 'k2', 'low': 2.0, 'high': 4.0, 'samples': 3,
           'adaptive': False}
    data = _minimax_data(three_mass_data, unc)
    r = design_profile(spec_from_dict(data))
    assert r.ok, r.message
    report = r.to_dict()
    samples = report['samples_used']
    peaks = _sweep(data, r, samples)[0]             # the test's own sweep
    limits = np.array([c['limit'] for c in data['constraints']])
    i, j = np.unravel_index(np.argmax(peaks / limits), peaks.shape)
    assert report['worst_case_output_samples'] == pytest.approx(
        peaks[i, j], rel=GRID)
    assert report['worst_case_parameter_samples'] == samples[i]
