# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The minimax design (paper section 5) checked by independent simulation.

At the five sampled stiffnesses (k = 0.7 ... 1.3, section 6) the objective
F must equal the worst sampled |x1 - x2| / delta, and every mode's residual
energy (modes from scipy.linalg.eigh(K, M), rigid mode with the
pseudo-spring kp, Eqs. 42-43) must lie inside the eps polygon.  Over the
whole k range the minimax worst deflection must beat the nonrobust and
robust designs (paper Fig. 9).
"""

import re

from builders import (benchmark_sweep, condensed_minimax, DEFLECTION, DELTA,
                      fine_states, K_HIGH, K_LOW, K_SAMPLES,
                      mode_energy_terms, sample_states, SWEEP_GRID,
                      two_mass)
import numpy as np
import pytest
import scipy.optimize

from shaper_ros import paper
from shaper_ros.design import (design_profile, minimax, minimax_lp,
                               parameter_samples, spec_from_dict)

SAMPLES = np.linspace(K_LOW, K_HIGH, K_SAMPLES)   # section 6: five samples
M2 = np.eye(2)
Q_TARGET = np.ones(2)


def _stiffness(k):
    return np.array([[k, -k], [-k, k]])


def _minimax(minimax1, minimax2, name):
    return {'minimax1': minimax1, 'minimax2': minimax2}[name]


def test_samples_are_the_papers(minimax1):
    got = [v['k1'] for v in parameter_samples(minimax1.spec)]
    assert got == pytest.approx(SAMPLES.tolist(), abs=1e-12)


def test_inside_samples_are_the_grids_not_at_the_ends(minimax1):
    spec = minimax1.spec
    grid = parameter_samples(spec)
    assert minimax.inside_samples(spec, grid) == [1, 2, 3]
    # a sample a caller adds (adaptive: where the range check found worse)
    # starts with all its rows
    assert minimax.inside_samples(spec, grid[:2] + [{'k1': 0.93}]) == [1]


def test_rows_of_inside_samples_come_back_where_needed(monkeypatch):
    # k1 in [0.9, 1.1], three samples: the middle one reaches F too (by
    # the test's dense simulation), on rows the lazy loop added; the same
    # F as with every sample's rows from the start
    data = paper.benchmark_data('minimax', intervals=200,
                                limits='continuous', final_time=6.6057,
                                smoothing='none', **paper.MINIMAX1)
    data['uncertainty'] = dict(data['uncertainty'], low=0.9, high=1.1,
                               samples=3)
    spec = spec_from_dict(data)
    deferred = design_profile(spec)
    assert deferred.ok, deferred.message
    monkeypatch.setattr(minimax, 'inside_samples', lambda *args: [])
    every = design_profile(spec)
    assert deferred.objective == pytest.approx(every.objective, rel=1e-8)
    A, B = two_mass(k=1.0)
    _, X, _ = fine_states(A, B, deferred.raw_profile.values,
                          deferred.raw_profile.sample_time, np.zeros(4), 64)
    middle = np.abs(X @ DEFLECTION).max() / DELTA
    assert middle == pytest.approx(deferred.objective, rel=1e-4)


def test_nominal_figures_are_the_delivered_profiles():
    # the nominal plant is one of the samples: the smoothed profile's
    # figures on it are taken once, and are those of the delivered profile
    # (the test's own dense simulation of the deflection)
    r = design_profile(paper.benchmark_spec(
        'minimax', intervals=200, final_time=6.6057, smoothing='tv',
        **paper.MINIMAX1))
    assert r.ok and r.profile is not r.raw_profile
    nominal = r.spec.plant.values()
    assert any(e.values == nominal and e is r.nominal for e in r.samples)
    _, X, _ = fine_states(*two_mass(), r.profile.values,
                          r.profile.sample_time, np.zeros(4), 256)
    dense = np.abs(X @ DEFLECTION).max()
    # a bound, within the dense grid's miss of the peak (1e-5 here)
    assert dense * (1 - 1e-12) <= r.nominal.peaks['deflection'] <= \
        dense * (1 + 1e-5)


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_objective_is_worst_sampled_output(minimax1, minimax2, name):
    r = _minimax(minimax1, minimax2, name)
    prof = r.raw_profile
    worst = 0.0
    for k in SAMPLES:
        A, B = two_mass(k=k)
        X = sample_states(A, B, prof.values, prof.sample_time, np.zeros(4))
        worst = max(worst, np.abs(X @ DEFLECTION).max())
    # Eq. 29: -F <= Lx <= F at every sample of every sampled plant, F as a
    # fraction of the limit; at the optimum some sample is on it
    assert r.objective == pytest.approx(worst / DELTA, rel=1e-6)


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_worst_case_output_in_continuous_time(minimax1, minimax2, name):
    r = _minimax(minimax1, minimax2, name)
    prof = r.raw_profile
    peaks = {}
    for k in SAMPLES:
        A, B = two_mass(k=k)
        _, X, _ = fine_states(A, B, prof.values, prof.sample_time,
                              np.zeros(4), 32)
        peaks[k] = np.abs(X @ DEFLECTION).max()
    k_worst = max(peaks, key=peaks.get)
    # the reported worst case is the continuous-time peak over the samples
    # (32 points per interval: grid error ~ 1e-7 of the peak)
    assert r.worst_case_output == pytest.approx(peaks[k_worst], rel=1e-5)
    assert r.worst_case_output >= r.objective * DELTA * (1 - 1e-9)
    # the worst case is on the sampled plant named
    assert peaks[r.worst_case_parameter['k1']] == pytest.approx(
        peaks[k_worst], rel=1e-4)


def _polygon_excess(profile, eps, kp=0.7):
    """Return max over samples and modes of (|a| + |b|) / eps, and sqrt(E)."""
    worst_poly = worst_circle = 0.0
    for k in SAMPLES:
        A, B = two_mass(k=k)
        X = sample_states(A, B, profile.values, profile.sample_time,
                          np.zeros(4))
        a, b = mode_energy_terms(M2, _stiffness(k), X[-1], Q_TARGET, kp)
        worst_poly = max(worst_poly, (np.abs(a) + np.abs(b)).max() / eps)
        worst_circle = max(worst_circle, np.sqrt(a ** 2 + b ** 2).max() / eps)
    return worst_poly, worst_circle


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_mode_energies_within_eps_at_samples(minimax1, minimax2, name):
    r = _minimax(minimax1, minimax2, name)
    eps = r.spec.design.energy_tolerance
    assert eps == {'minimax1': 0.03, 'minimax2': 0.005}[name]
    poly, circle = _polygon_excess(r.raw_profile, eps)
    # Eq. 43: |a +- b| <= eps, i.e. |a| + |b| <= eps, for every mode
    assert poly <= 1 + 1e-6
    # so the inscribed polygon keeps sqrt(mode energy) <= eps
    assert circle <= 1 + 1e-6
    # and the tolerance binds (the LP trades energy for deflection)
    assert poly >= 0.99


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_delivered_minimax_profile_keeps_energy_tolerance(minimax1,
                                                          minimax2, name):
    # The profile handed to the user (post-processed) must still meet the
    # spec's energy_tolerance at the sampled plants (0.1 % slack).
    r = _minimax(minimax1, minimax2, name)
    poly, circle = _polygon_excess(r.profile, r.spec.design.energy_tolerance)
    assert circle <= 1 + 1e-3
    assert poly <= 1 + 1e-3


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_minimax_beats_nonrobust_and_robust_over_the_range(table1_sweeps,
                                                           name):
    # paper Fig. 9 and Table 1: the minimax worst |x1 - x2| over
    # 0.7 <= k <= 1.3 is below both time-optimal designs'
    worst = {n: d.max() for n, (_, d) in table1_sweeps.items()}
    assert worst[name] < worst['robust'] < worst['nonrobust']
    # Fig. 8 / Table 1: its worst residual energy is below the robust one
    energy = {n: e.max() for n, (e, _) in table1_sweeps.items()}
    assert energy[name] < energy['robust'] < energy['nonrobust']


def test_minimax_lp_solved_by_linprog():
    # the project's minimax LP (Eqs. 28-52), solved by scipy's HiGHS
    # interface, has the optimum the design reports (N = 100, short)
    spec = paper.benchmark_spec('minimax', 'mm_small', intervals=100,
                                final_time=6.6, **paper.MINIMAX1)
    result = design_profile(spec)
    assert result.status == 'optimal', result.message
    dlp = minimax_lp(spec, 6.6, 100, parameter_samples(spec))
    res = scipy.optimize.linprog(**dlp.lp.to_linprog())
    assert res.status == 0, res.message
    assert res.x[dlp.scalar] == pytest.approx(result.objective, rel=1e-6)


@pytest.mark.parametrize('design, final_time', [
    (paper.MINIMAX1, 6.6),            # minimax 1: eps = 0.03
    (paper.MINIMAX2, 1.2 * 6.6),      # minimax 2: eps = 0.005, 20 % longer
])
@pytest.mark.parametrize('intervals', [100, 200])
def test_minimax_agrees_with_the_papers_condensed_lp(design, final_time,
                                                     intervals):
    # The paper's own form (Eqs. 28-52: dense Toeplitz output rows, the
    # 4-sided polygon of Eq. 43 on mass-normalized modes, kp = 0.7),
    # written in builders.py and solved by linprog, against the project's
    # sparse state-as-variable LP: the same optimum F.  Both are LPs solved
    # to HiGHS's 1e-7 feasibility tolerance; they agree to ~1e-9.
    spec = paper.benchmark_spec('minimax', 'mm_cross', intervals=intervals,
                                final_time=final_time, **design)
    result = design_profile(spec)
    assert result.status == 'optimal', result.message
    ref = condensed_minimax(final_time, intervals, SAMPLES,
                            design['energy_tolerance'],
                            design['pseudo_spring'])
    assert ref.status == 0, ref.message
    # the project's objective is F as a fraction of delta; ref.fun is in m
    assert result.objective * DELTA == pytest.approx(ref.fun, rel=1e-6)


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_minimax_gap_causes_ruled_out(robust, name):
    # shaper-reproduce explains the gap between the project's minimax
    # deflections and Table 1 by what it is not; each claim, checked with
    # the independent condensed LP (builders.py) at N = 200.
    design = paper.MINIMAX1 if name == 'minimax1' else paper.MINIMAX2
    eps, kp = design['energy_tolerance'], design['pseudo_spring']
    factor = 1.0 if name == 'minimax1' else paper.MINIMAX2_TIME_FACTOR
    tf = factor * robust.final_time

    def solve(t=tf, n=200, e=eps, p=kp, **kw):
        res = condensed_minimax(t, n, SAMPLES, e, p, **kw)
        assert res.status == 0, res.message
        return res
    base = solve()
    # kp has no effect (the flexible mode's polygon binds)
    for p in (0.1, 5.0):
        assert solve(p=p).fun == pytest.approx(base.fun, rel=1e-6)
    # N: less than 0.5 % from N = 100 to 500
    assert solve(n=100).fun == pytest.approx(solve(n=500).fun, rel=5e-3)
    # the paper's 6.5924 s taken as N Ts (not (N - 1) Ts) makes F larger
    assert solve(t=factor * 6.5924).fun > base.fun
    # F falls about 7 % per 1 % of tf; Table 1's F would need a tf 0.3 %
    # (minimax 1) or 0.7 % (minimax 2) longer: no one consistent offset
    slope = (solve(t=1.01 * tf).fun / base.fun - 1) / 0.01
    assert -9 < slope < -5
    longer = {'minimax1': 1.003, 'minimax2': 1.007}[name]
    assert solve(t=longer * tf).fun == pytest.approx(
        paper.paper_value('max_deflection', name), rel=5e-3)
    # the polygon: Eq. 43 (corners on the axes) reproduces Table 1's
    # sqrt(E) within 1 %; a circumscribed square, or eps scaled by sqrt 2
    # either way (unnormalized modes), misses it by 6 % or more
    table = paper.paper_value('sqrt_energy', name)

    def sqrt_energy(res):
        return benchmark_sweep(res.x[:-1], tf / 200, SWEEP_GRID, 8)[0].max()
    assert sqrt_energy(base) == pytest.approx(table, rel=0.01)
    for other in (solve(corners_on_axes=False),
                  solve(e=eps / np.sqrt(2), corners_on_axes=False),
                  solve(e=eps * np.sqrt(2))):
        assert abs(sqrt_energy(other) / table - 1) >= 0.06
    # eps / sqrt 2 with the paper's polygon is infeasible
    res = condensed_minimax(tf, 200, SAMPLES, eps / np.sqrt(2), kp)
    assert res.status == 2


def test_infeasible_eps_reports_a_feasible_one():
    # eps = 1e-5 cannot be met at N = 100 in 6.6 s: 'infeasible' (not
    # solver trouble); the message's claimed smallest feasible eps must be
    # right: 2 % above it designs, 2 % below it does not.
    base = {'intervals': 100, 'final_time': 6.6, 'pseudo_spring': 0.7}
    tight = design_profile(paper.benchmark_spec('minimax', 'mm_tight',
                                                energy_tolerance=1e-5, **base))
    assert tight.status == 'infeasible', tight.message
    assert 'eps' in tight.message
    found = re.search(r'smallest feasible eps is about ([0-9.eE+-]+)',
                      tight.message)
    assert found, tight.message
    eps_min = float(found.group(1))
    above = design_profile(paper.benchmark_spec('minimax', 'mm_above',
                                                energy_tolerance=1.02 * eps_min,
                                                **base))
    below = design_profile(paper.benchmark_spec('minimax', 'mm_below',
                                                energy_tolerance=0.98 * eps_min,
                                                **base))
    assert above.status == 'optimal', above.message
    assert below.status == 'infeasible', below.message


def test_minimax_with_only_hard_limits_reports_no_worst_case():
    # every limit hard (objective: false): F is in no row, so there is no
    # worst case to report; the deflection limit holds on every sampled
    # plant at every time, simulated here on 16 points per sample
    # (builders.fine_states)
    data = paper.benchmark_data('minimax', 'hard_only', intervals=200,
                                final_time=7.0, limits='continuous',
                                **paper.MINIMAX1)
    for c in data['constraints']:
        c['objective'] = False
    result = design_profile(spec_from_dict(data))
    assert result.status == 'optimal', result.message
    assert 'no objective output' in result.message
    assert 'F = ' not in result.message
    prof = result.profile
    for k in SAMPLES:
        A, B = two_mass(k=k)
        _, X, _ = fine_states(A, B, prof.values, prof.sample_time,
                              np.zeros(4), 16)
        assert np.abs(X @ DEFLECTION).max() <= DELTA * (1 + 1e-6)
