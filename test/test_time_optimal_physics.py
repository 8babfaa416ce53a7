# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Time-optimal (and robust) benchmark designs checked against physics.

The LP profiles are simulated with the test's own expm-based ZOH of the
hand-written paper Eq. 53 model (test/builders.py): terminal rest state,
the work-energy balance, the deflection limit between samples with an
interpolation bound derived below, |u| <= u_max, and the unconstrained
bang-bang move whose switch times are solved for analytically here.
"""

from builders import (DEFLECTION, DELTA, fine_states, mechanical_energy,
                      sample_states, TARGET, two_mass,
                      unconstrained_time_optimal)
import numpy as np
import pytest

from shaper_ros import paper
from shaper_ros.design import design_profile, simulate, spec_from_dict

M2 = np.eye(2)                              # m1 = m2 = 1 (section 6)
K2 = np.array([[1.0, -1.0], [-1.0, 1.0]])   # k = 1


@pytest.fixture(scope='module', params=['samples', 'continuous'])
def unconstrained(request):
    """Design the benchmark move with no output limit at all, N = 500."""
    # with no output limits the two conventions are the same LP (the
    # continuous one once crashed on the empty set of limits)
    data = paper.benchmark_data('time_optimal', 'unconstrained',
                                intervals=500, limits=request.param)
    data['constraints'] = []
    result = design_profile(spec_from_dict(data))
    assert result.status == 'optimal', result.message
    return result


@pytest.fixture(scope='module')
def analytic_bang_bang():
    """Solve the continuous bang-bang move (t1, t2, t3, tf) exactly."""
    return unconstrained_time_optimal()


def _lp_designs(nonrobust, robust, nonrobust_n100):
    return {'nonrobust': nonrobust, 'robust': robust,
            'nonrobust_n100': nonrobust_n100}


@pytest.mark.parametrize('name', ['nonrobust', 'robust', 'nonrobust_n100'])
def test_terminal_state_reached(nonrobust, robust, nonrobust_n100, name):
    r = _lp_designs(nonrobust, robust, nonrobust_n100)[name]
    A, B = two_mass()
    X = sample_states(A, B, r.raw_profile.values, r.raw_profile.sample_time,
                      np.zeros(4))
    # rest at x1 = x2 = 1 (Eq. 54); the LP's equality holds to ~1e-9, the
    # package's own verification accepts 1e-5 of the move: ask for 1e-6
    assert np.abs(X[-1] - TARGET).max() <= 1e-6


@pytest.mark.parametrize('simulator', ['test', 'package'])
@pytest.mark.parametrize('name', ['nonrobust', 'robust'])
def test_work_equals_energy(nonrobust, robust, name, simulator):
    r = {'nonrobust': nonrobust, 'robust': robust}[name]
    prof = r.raw_profile
    if simulator == 'test':
        A, B = two_mass()
        X = sample_states(A, B, prof.values, prof.sample_time, np.zeros(4))
    else:
        X = simulate(r.spec.plant, prof, substeps=1).state
    # Work of a force held at u_k while mass 1 moves from x1(t_k) to
    # x1(t_k+1) is exactly u_k (x1(t_k+1) - x1(t_k)); the undamped plant
    # stores it all: W(t_k) = E(t_k), E = 1/2 v'Mv + 1/2 q'Kq.
    work = np.concatenate([[0.0], np.cumsum(prof.values * np.diff(X[:, 0]))])
    energy = mechanical_energy(X, M2, K2)
    peak = energy.max()
    assert peak > 0.05          # the move does store energy on the way
    assert np.abs(work - energy).max() <= 1e-9 * peak
    # rest to rest: the net work is zero (up to the same tolerance)
    assert abs(work[-1]) <= 1e-9 * peak


@pytest.mark.parametrize('name', ['nonrobust', 'robust', 'nonrobust_n100'])
def test_deflection_limit_at_and_between_samples(nonrobust, robust,
                                                 nonrobust_n100, name):
    r = _lp_designs(nonrobust, robust, nonrobust_n100)[name]
    prof = r.raw_profile
    ts = prof.sample_time
    A, B = two_mass()
    t, X, U = fine_states(A, B, prof.values, ts, np.zeros(4), 32)
    y = X @ DEFLECTION
    samples = y[::32]
    # at the samples the LP holds |x1 - x2| <= delta (solver tolerance)
    assert np.abs(samples).max() <= DELTA * (1 + 1e-6)
    # Between samples: on [t_k, t_k+1] the input is constant, y = L x is
    # smooth, and its linear interpolant through y(t_k), y(t_k+1) stays in
    # [-delta, delta]; the interpolation error is at most
    # max|y''| (t - t_k)(t_k+1 - t) / 2 <= max|y''| Ts^2 / 8, with
    # y'' = L (A x + B u)' = L A^2 x + L A B u on the interval (L B = 0).
    ydd = X @ (DEFLECTION @ A @ A) + U * (DEFLECTION @ A @ B)
    bound = 1.05 * np.abs(ydd).max() * ts ** 2 / 8   # 5 %: grid max of y''
    assert np.abs(y).max() <= DELTA * (1 + 1e-6) + bound
    # the package's continuous-time peak agrees with this grid's
    assert r.raw_nominal.peaks['deflection'] == pytest.approx(
        np.abs(y).max(), abs=1e-8)


def test_input_limit_everywhere(nonrobust, robust, minimax1, minimax2,
                                robust_n100, unconstrained):
    for r in (nonrobust, robust, minimax1, minimax2, robust_n100,
              unconstrained):
        u_max = r.spec.input_limit
        for prof in (r.raw_profile, r.profile):
            assert np.abs(prof.values).max() <= u_max * (1 + 1e-12), r.spec.name


def test_unconstrained_switch_times_solved_analytically(analytic_bang_bang):
    # The unconstrained time-optimal move (no deflection limit) is
    # bang-bang with switches at 1.0027, 2.1089, 3.2152 s and tf = 4.2179 s
    # (figures of an independent HiGHS LP); the bang-bang solve here must
    # agree to those digits, and be symmetric about tf / 2.
    t1, t2, t3, tf = analytic_bang_bang
    assert [t1, t2, t3, tf] == pytest.approx([1.0027, 2.1089, 3.2152, 4.2179],
                                             abs=6e-5)
    assert t2 == pytest.approx(tf / 2, abs=1e-9)
    assert t1 + t3 == pytest.approx(tf, abs=1e-9)


def _switch_times(values, ts, u_max):
    """Return the times where a near bang-bang ZOH input changes sign."""
    out = []
    v = np.asarray(values) / u_max
    k = 0
    while k < v.size - 1:
        if abs(v[k]) < 1 - 1e-3 and 0 < k < v.size - 1:
            s1, s2 = np.sign(v[k - 1]), np.sign(v[k + 1])
            # u_max s1 (t_s - t_k) + u_max s2 (t_k+1 - t_s) = v_k u_max Ts
            out.append(k * ts + ts * (v[k] - s2) / (s1 - s2))
        elif np.sign(v[k]) != np.sign(v[k + 1]) and abs(v[k + 1]) > 1 - 1e-3:
            out.append((k + 1) * ts)
        k += 1
    return out


def test_unconstrained_lp_is_bang_bang(unconstrained, analytic_bang_bang):
    prof = unconstrained.raw_profile
    ts = prof.sample_time
    t1, t2, t3, tf = analytic_bang_bang
    # A ZOH input is an admissible continuous input, so the discrete
    # optimum cannot beat the continuous one; the grid costs little more
    # than a fraction of Ts (switches fall inside intervals).
    assert unconstrained.final_time >= tf * (1 - 1e-9)
    assert unconstrained.final_time <= tf + 0.1 * ts
    v = prof.values
    # saturated except at most one interval per switch; u = w / gamma with
    # gamma - 1 within the 2e-5 relative final-time tolerance (slope ~2)
    assert np.count_nonzero(np.abs(v) < 1 - 1e-4) <= 3
    signs = np.sign(v[np.abs(v) > 0.5])
    runs = signs[np.r_[True, signs[1:] != signs[:-1]]]
    assert runs.tolist() == [1.0, -1.0, 1.0, -1.0]
    # switch times to half an interval
    assert _switch_times(v, ts, 1.0) == pytest.approx([t1, t2, t3],
                                                      abs=0.5 * ts)


def test_unconstrained_peak_deflection(unconstrained):
    # the unconstrained move deflects the spring by 0.548 (an independent
    # HiGHS LP; 3 digits: 0.1 %); own simulation, 32 points per interval
    prof = unconstrained.raw_profile
    A, B = two_mass()
    _, X, _ = fine_states(A, B, prof.values, prof.sample_time, np.zeros(4),
                          32)
    assert np.abs(X @ DEFLECTION).max() == pytest.approx(0.548, abs=6e-4)
    assert np.abs(X[-1] - TARGET).max() <= 1e-6


def test_limit_makes_the_move_slower(unconstrained, nonrobust):
    # Adding |x1 - x2| <= 0.15 cannot shorten the move; section 6: 5.94 s
    # against 4.22 s.
    assert nonrobust.final_time > unconstrained.final_time + 1.0
