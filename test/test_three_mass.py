# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
A three-mass damped chain (config/three_mass_damped.yaml), beyond the paper.

The plant is rebuilt by hand from the numbers in the YAML file (masses,
springs k1 k2 and dampers c1 c2 between neighbours, force on mass 1) and
the designs are simulated with the test's own ZOH: rest at the target,
both limits (first spring's deflection, tip velocity) at and between the
samples, the work-energy balance with dissipation, and zero sensitivity to
k2 by finite differences.  The delivered (post-processed) profiles are held
to the criteria the benchmark's are (test_postprocess.py).
"""

from builders import (chain_matrices, fine_states, mechanical_energy,
                      sample_states, second_order, terminal_derivative)
import numpy as np
import pytest

SUBSTEPS = 16          # even: Simpson panels stay inside ZOH intervals


@pytest.fixture(scope='module')
def model(three_mass_data):
    """Return the hand-built model of the YAML chain."""
    p = three_mass_data['plant']
    M, C, K = chain_matrices(p['masses'], p['springs'], p['dampers'])
    D = np.eye(len(p['masses']))[p['force_on'] - 1]
    A, B = second_order(M, C, K, D)
    q_end = np.array(three_mass_data['move']['to'], float)
    assert not np.any(three_mass_data['move']['from'])   # starts at rest, 0
    limits = [(c['name'], np.array(c['output'], float), float(c['limit']))
              for c in three_mass_data['constraints']]
    return {'M': M, 'C': C, 'K': K, 'D': D, 'A': A, 'B': B,
            'x_end': np.concatenate([q_end, np.zeros(q_end.size)]),
            'limits': limits, 'data': three_mass_data}


@pytest.fixture(scope='module')
def designs(three_mass_time_optimal, three_mass_robust):
    """Return both three-mass designs by method."""
    return {'time_optimal': three_mass_time_optimal,
            'robust': three_mass_robust}


def _a_of_k2(model):
    p = model['data']['plant']

    def a(k2):
        M, C, K = chain_matrices(p['masses'], [p['springs'][0], k2],
                                 p['dampers'])
        return second_order(M, C, K, model['D'])[0]
    return a


def test_package_model_is_the_chain(three_mass_spec, model):
    M, C, K = three_mass_spec.plant.matrices()
    assert M == pytest.approx(model['M'], abs=1e-15)
    assert C == pytest.approx(model['C'], abs=1e-15)
    assert K == pytest.approx(model['K'], abs=1e-15)
    A, B = three_mass_spec.plant.state_space()
    assert A == pytest.approx(model['A'], abs=1e-12)
    assert B == pytest.approx(model['B'], abs=1e-15)


def test_both_designs_optimal(designs):
    assert designs['time_optimal'].status == 'optimal'
    assert designs['robust'].status == 'optimal'
    # robustness costs time (as in the paper's benchmark)
    assert designs['robust'].final_time > designs['time_optimal'].final_time


@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_terminal_state_on_damped_plant(designs, model, method):
    prof = designs[method].raw_profile
    X = sample_states(model['A'], model['B'], prof.values, prof.sample_time,
                      np.zeros(6))
    move = np.abs(model['x_end']).max()
    assert np.abs(X[-1] - model['x_end']).max() <= 1e-6 * move


@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_limits_at_and_between_samples(designs, model, method):
    prof = designs[method].raw_profile
    ts = prof.sample_time
    A, B = model['A'], model['B']
    _, X, U = fine_states(A, B, prof.values, ts, np.zeros(6), 32)
    for name, L, limit in model['limits']:
        y = X @ L
        assert np.abs(y[::32]).max() <= limit * (1 + 1e-6), name
        # between samples: |y| <= limit + max|y''| Ts^2 / 8 (linear
        # interpolation error; y'' = L A^2 x + L A B u inside an interval)
        ydd = X @ (L @ A @ A) + U * (L @ A @ B)
        bound = 1.05 * np.abs(ydd).max() * ts ** 2 / 8
        assert np.abs(y).max() <= limit * (1 + 1e-6) + bound, name


def _simpson_per_interval(f, h, substeps):
    """Cumulative integral of f at the samples, Simpson inside intervals."""
    panels = np.concatenate([f[:-1].reshape(-1, substeps),
                             f[substeps::substeps, None]], axis=1)
    w = np.ones(substeps + 1)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return np.concatenate([[0.0], np.cumsum(panels @ (w * h / 3.0))])


@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_energy_balance_with_dissipation(designs, model, method):
    prof = designs[method].raw_profile
    ts = prof.sample_time
    _, X, _ = fine_states(model['A'], model['B'], prof.values, ts,
                          np.zeros(6), SUBSTEPS)
    samples = X[::SUBSTEPS]
    # work of the force: exact for ZOH, u_k (x1(t_k+1) - x1(t_k))
    work = np.concatenate([[0.0], np.cumsum(prof.values
                                            * np.diff(samples[:, 0]))])
    # energy stored (kinetic + springs) and dissipated, int xdot' C xdot dt
    stored = mechanical_energy(samples, model['M'], model['K'])
    v = X[:, 3:]
    power = np.einsum('ki,ij,kj->k', v, model['C'], v)
    dissipated = _simpson_per_interval(power, ts / SUBSTEPS, SUBSTEPS)
    peak = stored.max()
    # Simpson's error here is ~(Ts/16)^4 relative: far below 1e-9
    assert np.abs(work - stored - dissipated).max() <= 1e-9 * peak
    # the dissipation matters: leaving it out would miss by > 1e-3 peak
    assert dissipated[-1] > 1e-3 * peak
    # at rest at tf: all the work went into the dampers
    assert work[-1] == pytest.approx(dissipated[-1], rel=1e-6)


def test_robust_zero_sensitivity_to_k2(designs, model):
    # the spring named in the uncertainty: k2, the second chain spring
    name = model['data']['uncertainty']['parameter']
    assert name == 'k2'
    k2 = model['data']['plant']['springs'][int(name[1:]) - 1]
    sens = {}
    for method, r in designs.items():
        prof = r.raw_profile
        sens[method] = np.abs(terminal_derivative(
            _a_of_k2(model), model['B'], prof.values, prof.sample_time,
            np.zeros(6), k2, 1e-4)).max()
    assert sens['time_optimal'] > 1e-2
    assert sens['robust'] <= 1e-5 * sens['time_optimal']


def test_robust_flat_near_nominal_k2(designs, model):
    # paper Fig. 8 behaviour on this plant: near the nominal k2 the robust
    # LP profile leaves far less residual energy than the time-optimal one
    k2 = model['data']['plant']['springs'][1]
    q_end = model['x_end'][:3]
    for dk in (-0.05 * k2, -0.02 * k2, 0.02 * k2, 0.05 * k2):
        a = _a_of_k2(model)(k2 + dk)
        p = model['data']['plant']
        K = chain_matrices(p['masses'], [p['springs'][0], k2 + dk],
                           p['dampers'])[2]
        e = {}
        for method, r in designs.items():
            X = sample_states(a, model['B'], r.raw_profile.values,
                              r.raw_profile.sample_time, np.zeros(6))
            e[method] = mechanical_energy(X[-1], model['M'], K, q_end)
        assert e['robust'] < 0.04 * e['time_optimal']    # sqrt: 0.2


# -- the delivered (post-processed) profiles ------------------------------
@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_delivered_profile_holds_limits(designs, model, method):
    # as for the benchmark (test_postprocess.py): within 0.1 % of the limit
    prof = designs[method].profile
    X = sample_states(model['A'], model['B'], prof.values, prof.sample_time,
                      np.zeros(6))
    for name, L, limit in model['limits']:
        peak = float(np.abs(X @ L).max())
        assert peak <= limit * (1 + 1e-3), \
            f'{name}: {peak:.6g} at the samples, limit {limit:g}'


@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_delivered_profile_ends_at_rest(designs, model, method):
    # as for the benchmark: end within 0.1 % of the move, and a residual
    # vibration below 0.1 % of the deflection limit in the first spring,
    # 1/2 k1 (1e-3 delta1)^2
    prof = designs[method].profile
    X = sample_states(model['A'], model['B'], prof.values, prof.sample_time,
                      np.zeros(6))
    move = np.abs(model['x_end']).max()
    miss = float(np.abs(X[-1, :3] - model['x_end'][:3]).max())
    k1 = model['data']['plant']['springs'][0]
    delta1 = model['limits'][0][2]
    energy = float(mechanical_energy(X[-1], model['M'], model['K'],
                                     model['x_end'][:3]))
    bound = 0.5 * k1 * (1e-3 * delta1) ** 2
    assert miss <= 1e-3 * move, f'end position off by {miss:.3g} m'
    assert energy <= bound, f'residual energy {energy:.3g} J > {bound:.3g}'
