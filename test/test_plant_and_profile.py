# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Building blocks: plants and modes, ZOH, simulation, peaks, profiles.

Plant matrices against the hand-written Eq. 53; modes mass-normalized and
the two-mass frequency of Eq. 56; the ZOH against a quadrature of the
convolution integral; the peak refinement against a free oscillation with
a known amplitude between samples; Profile's CSV files and its at(t)
convention; and the oversampled limits (design.oversample).
"""

from builders import (benchmark_sweep, DEFLECTION, DELTA, fine_states,
                      K_HIGH, K_LOW, mechanical_energy, second_order, TARGET,
                      two_mass)
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from shaper_ros import paper
from shaper_ros.design import (design_profile, evaluate, Plant, Profile, simulate,
                               SpecError, sweep)
from shaper_ros.design.discrete import zoh

MASSES_SPRINGS = [((1.0, 1.0), 1.0), ((2.0, 0.5), 3.0), ((0.3, 1.7), 0.8)]


# -- plants and modes -----------------------------------------------------------
@pytest.mark.parametrize('masses, k', MASSES_SPRINGS)
def test_two_mass_state_space_is_eq53(masses, k):
    plant = Plant.chain(list(masses), [k])
    A, B = plant.state_space()
    A_hand, B_hand = two_mass(masses[0], masses[1], k)
    assert A == pytest.approx(A_hand, abs=1e-15)
    assert B == pytest.approx(B_hand, abs=1e-15)


@pytest.mark.parametrize('masses, k', MASSES_SPRINGS)
def test_two_mass_modes_eq56(masses, k):
    m1, m2 = masses
    modes = Plant.chain([m1, m2], [k]).modes()
    # Eq. 56: omega = sqrt(k (m1 + m2) / (m1 m2)), plus the rigid mode
    assert modes.frequencies == pytest.approx(
        [0.0, np.sqrt(k * (m1 + m2) / (m1 * m2))], rel=1e-12, abs=1e-12)
    assert modes.rigid.tolist() == [True, False]
    V = modes.shapes
    M = np.diag([m1, m2])
    assert V.T @ M @ V == pytest.approx(np.eye(2), abs=1e-12)
    # shapes: rigid [1, 1]; flexible keeps the momentum zero,
    # m1 v1 + m2 v2 = 0, i.e. Eq. 56's column [-m2/m1, 1]
    assert V[0, 0] == pytest.approx(V[1, 0], rel=1e-12)
    assert m1 * V[0, 1] + m2 * V[1, 1] == pytest.approx(0.0, abs=1e-12)


def test_chain_modes_mass_normalized():
    masses, springs = [2.0, 1.0, 0.5], [8.0, 3.0]
    plant = Plant.chain(masses, springs, [0.08, 0.03])
    M, _, K = plant.matrices()
    modes = plant.modes()
    V = modes.shapes
    assert V.T @ M @ V == pytest.approx(np.eye(3), abs=1e-12)
    assert V.T @ K @ V == pytest.approx(np.diag(modes.frequencies ** 2),
                                        abs=1e-10)
    lam = scipy.linalg.eigh(K, M, eigvals_only=True)
    assert modes.frequencies[1:] == pytest.approx(np.sqrt(lam[1:]), rel=1e-12)
    assert modes.rigid.tolist() == [True, False, False]


def test_with_values_and_energy():
    plant = Plant.chain([1.0, 1.0], [1.0])
    soft = plant.with_values({'k1': 0.7})
    assert soft.state_space()[0] == pytest.approx(two_mass(k=0.7)[0])
    assert plant.state_space({'k1': 0.7})[0] == pytest.approx(
        two_mass(k=0.7)[0])
    x = np.array([0.3, 0.1, 0.2, -0.4])
    K = np.array([[0.7, -0.7], [-0.7, 0.7]])
    expected = mechanical_energy(x, np.eye(2), K, TARGET[:2])
    assert soft.energy(x, TARGET[:2]) == pytest.approx(expected, rel=1e-14)
    assert plant.energy(x, TARGET[:2], {'k1': 0.7}) == pytest.approx(
        expected, rel=1e-14)
    with pytest.raises(SpecError, match='^parameter: expected one of'):
        plant.with_values({'k9': 1.0})


def test_matrix_plant_matches_chain():
    M, K = np.diag([2.0, 0.5]), np.array([[3.0, -3.0], [-3.0, 3.0]])
    plant = Plant.from_matrices(M, K)
    assert plant.state_space()[0] == pytest.approx(two_mass(2.0, 0.5, 3.0)[0])
    assert plant.parameter_names == ('K',)
    # the scale parameter K multiplies the whole stiffness matrix
    assert plant.state_space({'K': 0.5})[0] == pytest.approx(
        two_mass(2.0, 0.5, 1.5)[0])


# -- zero-order hold and simulation ---------------------------------------------
@pytest.mark.parametrize('dt', [1e-3, 0.05, 0.7])
def test_zoh_against_quadrature(dt):
    A, B = second_order(np.diag([2.0, 1.0, 0.5]),
                        np.array([[0.1, -0.1, 0], [-0.1, 0.2, -0.1],
                                  [0, -0.1, 0.1]]),
                        np.array([[8.0, -8.0, 0], [-8.0, 11.0, -3.0],
                                  [0, -3.0, 3.0]]), [1.0, 0.0, 0.0])
    G, H = zoh(A, B, dt)
    assert G == pytest.approx(scipy.linalg.expm(A * dt), rel=1e-12,
                              abs=1e-14)
    # H = int_0^dt e^(A s) B ds
    H_quad, _ = scipy.integrate.quad_vec(
        lambda s: scipy.linalg.expm(A * s) @ B, 0.0, dt, epsabs=1e-15,
        epsrel=1e-12)
    assert H == pytest.approx(H_quad, rel=1e-9, abs=1e-15)


def test_zoh_is_kept_read_only_per_plant_and_step():
    # the same (A, B, dt) gives the same arrays, which no caller can
    # change; another plant or step is computed afresh
    A, B = two_mass()
    G, H = zoh(A, B, 0.05)
    assert zoh(A.copy(), B.copy(), 0.05)[0] is G
    assert not G.flags.writeable and not H.flags.writeable
    with pytest.raises(ValueError, match='read-only'):
        G[0, 0] = 0.0
    assert zoh(A, B, 0.06)[0] is not G
    A2 = A.copy()
    A2[2, 0] *= 2.0
    G2, _ = zoh(A2, B, 0.05)
    assert G2 == pytest.approx(scipy.linalg.expm(A2 * 0.05), rel=1e-12,
                               abs=1e-14)
    assert not np.array_equal(G2, G)


def test_simulate_matches_own_zoh(nonrobust):
    prof = nonrobust.raw_profile
    tr = simulate(nonrobust.spec.plant, prof, substeps=8, tail=1.0)
    A, B = two_mass()
    n_tail = int(np.ceil(1.0 / prof.sample_time - 1e-9))
    u = np.concatenate([prof.values, np.zeros(n_tail)])
    t, X, _ = fine_states(A, B, u, prof.sample_time, np.zeros(4), 8)
    assert tr.time == pytest.approx(t, abs=1e-12)
    assert tr.state == pytest.approx(X, abs=1e-12)
    # rest to rest: nothing happens in the tail
    tail = tr.state[tr.samples[prof.intervals]:]
    assert np.abs(tail - TARGET).max() <= 1e-6


def test_peak_refined_between_samples():
    # free oscillation of y = x1 - x2 (m1 = m2 = k = 1, omega = sqrt 2),
    # centre of mass at rest: y = y0 cos wt + (v0 / w) sin wt, amplitude
    # sqrt(y0^2 + (v0/w)^2) at t* = atan2(v0/w, y0) / w = 0.6755 s, between
    # the grid points 0.625 and 0.75 (Ts = 0.25, 2 substeps)
    spec = paper.benchmark_spec()
    y0, v0, w = 0.1, 0.2, np.sqrt(2.0)
    x0 = np.array([y0 / 2, -y0 / 2, v0 / 2, -v0 / 2])
    amplitude = np.hypot(y0, v0 / w)
    t_peak = np.arctan2(v0 / w, y0) / w
    prof = Profile(0.25, np.zeros(4))
    tr = simulate(spec.plant, prof, start=x0, substeps=2)
    ev = evaluate(spec, prof, trajectory=tr)
    grid_error = amplitude - np.abs(tr.output(DEFLECTION)).max()
    assert grid_error > 1e-4                        # the grid misses it
    refined_error = abs(ev.peaks['deflection'] - amplitude)
    assert refined_error <= 1e-2 * grid_error
    assert refined_error <= 1e-4 * amplitude
    assert ev.peak_times['deflection'] == pytest.approx(t_peak, abs=1e-3)


def test_sweep_matches_own_simulation(nonrobust):
    grid = np.linspace(K_LOW, K_HIGH, 13)
    sw = sweep(nonrobust.spec, nonrobust.profile, grid=grid, parameter='k1')
    sqrt_e, dx = benchmark_sweep(nonrobust.profile.values,
                                 nonrobust.profile.sample_time, grid, 16)
    assert sw.sqrt_energy == pytest.approx(sqrt_e, rel=1e-6, abs=1e-12)
    # the package refines peaks between its grid points; ours is the grid
    assert sw.peaks['deflection'] == pytest.approx(dx, rel=1e-6)
    worst = sw.worst()
    assert worst['sqrt_energy'] == pytest.approx(sqrt_e.max(), rel=1e-6)
    assert worst['peak:deflection_at'] == pytest.approx(grid[np.argmax(dx)])


# -- oversampled limits -----------------------------------------------------
@pytest.fixture(scope='module')
def oversampled():
    """Design the nonrobust benchmark with limits at 4 points an interval."""
    result = design_profile(paper.benchmark_spec(oversample=4))
    assert result.status == 'optimal', result.message
    return result


def _fine_peak(profile, substeps=64):
    A, B = two_mass()
    _, X, _ = fine_states(A, B, profile.values, profile.sample_time,
                          np.zeros(4), substeps)
    return np.abs(X @ DEFLECTION).max()


def test_oversample_keeps_the_peak_closer_to_delta(nonrobust, oversampled):
    peak1 = _fine_peak(nonrobust.raw_profile)
    peak4 = _fine_peak(oversampled.raw_profile)
    assert peak1 > DELTA                 # one point per interval: overshoot
    assert abs(peak4 - DELTA) < abs(peak1 - DELTA)
    assert peak4 - DELTA < 0.25 * (peak1 - DELTA)
    # more constraints cannot make the move faster
    assert oversampled.final_time >= nonrobust.bracket[0]


# -- profiles ---------------------------------------------------------------------
def test_profile_csv_round_trip(tmp_path):
    values = np.array([0.5, -1.0, 0.25, 1.0 / 3.0, 0.0, -0.125])
    prof = Profile(0.0123, values)
    path = tmp_path / 'p.csv'
    text = prof.to_csv(path)
    lines = text.strip().splitlines()
    assert lines[0] == 'time,force'
    assert len(lines) == values.size + 2
    end_t, end_u = map(float, lines[-1].split(','))
    assert end_t == pytest.approx(6 * 0.0123, rel=1e-12) and end_u == 0.0
    back = Profile.from_csv(path)
    assert back.sample_time == pytest.approx(0.0123, rel=1e-12)
    assert np.array_equal(back.values, values)
    assert back.final_time == pytest.approx(prof.final_time, rel=1e-12)


def test_profile_at_semantics():
    ts = 0.1
    prof = Profile(ts, [1.0, 2.0, 3.0])
    # zero before 0 and from N Ts on; u_k held on [k Ts, (k+1) Ts)
    assert prof.at(-1e-6) == 0.0
    assert prof.at(0.0) == 1.0
    assert prof.at(0.05) == 1.0
    assert prof.at(ts) == 2.0
    assert prof.at(2 * ts - 1e-6) == 2.0
    assert prof.at(2 * ts) == 3.0
    assert prof.at(3 * ts - 1e-6) == 3.0
    assert prof.at(3 * ts) == 0.0
    assert prof.at(10.0) == 0.0
    got = prof.at(np.array([-1.0, 0.0, 0.15, 0.25, 0.3, 1.0]))
    assert got.tolist() == [0.0, 1.0, 2.0, 3.0, 0.0, 0.0]


@pytest.mark.parametrize('text, expected', [
    ('t,u\n0,1\n0.1,0\n', "a header line 'time,force'"),
    ('time,force\n0,abc\n0.1,0\n', 'rows of two numbers'),
    ('time,force\n0,1\n', 'at least two rows'),
    ('time,force\n0,1\n0.1,2\n0.3,0\n', 'uniformly spaced increasing times'),
    ('time,force\n0.1,1\n0.2,2\n0.3,0\n', 'a first time of 0'),
    ('time,force\n0,1\n0,2\n0,0\n', 'uniformly spaced increasing times'),
])
def test_profile_from_csv_errors(tmp_path, text, expected):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(SpecError, match=f'expected {expected}'):
        Profile.from_csv(path)


def test_profile_from_missing_csv(tmp_path):
    with pytest.raises(SpecError, match='expected a readable CSV file'):
        Profile.from_csv(tmp_path / 'missing.csv')


@pytest.mark.parametrize('ts, values, key', [
    (0.0, [1.0], 'profile.sample_time'),
    (-0.1, [1.0], 'profile.sample_time'),
    (0.1, [], 'profile.values'),
    (0.1, [1.0, float('nan')], 'profile.values'),
])
def test_profile_validation(ts, values, key):
    with pytest.raises(SpecError, match=f'^{key}: expected'):
        Profile(ts, values)


@pytest.mark.parametrize('group, count', [(1, 40), (6, 50), (20, 13)])
def test_held_profile_is_the_same_signal(group, count):
    # a profile held over groups of g samples is the profile of g Ts steps
    rng = np.random.default_rng(group)
    p = Profile(0.01, np.repeat(rng.uniform(-1.0, 1.0, count), group))
    h = p.held()
    assert h.intervals == count
    assert h.sample_time == pytest.approx(group * 0.01, rel=1e-15)
    assert h.final_time == pytest.approx(p.final_time, rel=1e-15)
    t = rng.uniform(0.0, p.final_time, 2000)
    assert np.array_equal(h.at(t), p.at(t))


def test_grouped_profile_peaks_are_the_exact_extremes():
    # the peak of a profile held over groups (bounded on the group steps)
    # against the test's own dense simulation of every sample interval
    from shaper_ros.paper import benchmark_spec
    spec = benchmark_spec()
    rng = np.random.default_rng(7)
    p = Profile(6.0 / 1200, np.repeat(rng.uniform(-1.0, 1.0, 200), 6))
    A, B = two_mass()
    _, X, _ = fine_states(A, B, p.values, p.sample_time, np.zeros(4), 32)
    ev = evaluate(spec, p)
    assert ev.peaks['deflection'] == pytest.approx(
        float(np.abs(X @ DEFLECTION).max()), rel=1e-6)
