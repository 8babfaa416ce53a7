# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
De-chattering (paper section 6): coast force and the holding input.

While |x1 - x2| = delta is held, x1'' = x2'' and y'' = 0; with
y = x1 - x2:  y'' = u / m1 - k y (1/m1 + 1/m2) = 0  gives the coasting force
u = k (1 + m1/m2) y, i.e. k (1 + m1/m2) delta = 0.3 for the benchmark
(paper section 6, after Robertson and Singhose).  The general holding input
u = -(L A^d x) / (L A^(d-1) B) is checked against hand derivations, and
the post-processed profile against the limit and the terminal state by
the test's own simulation.
"""

from builders import (DEFLECTION, DELTA, fine_states, mechanical_energy,
                      second_order, TARGET, two_mass)
import numpy as np
import pytest

from shaper_ros import paper
from shaper_ros.design import dechatter, holding_gain, Profile, spec_from_dict

COAST_FORCE = 1.0 * (1 + 1.0 / 1.0) * DELTA      # k (1 + m1/m2) delta


def test_two_coast_arcs(nonrobust):
    # paper Fig. 4: the deflection "includes two coasting periods"
    arcs = nonrobust.dechattered.arcs
    assert len(arcs) == 2
    levels = sorted(a.level for a in arcs)
    # one at -delta, one at +delta (samples within 1e-4 of the limit)
    assert levels == pytest.approx([-DELTA, DELTA], rel=1e-4)
    assert all(a.constraint == 'deflection' for a in arcs)


def test_coast_force_is_k_1_plus_m1_over_m2_delta(nonrobust):
    # The package holds the coast with the paper's force plus a small smooth
    # correction spread over the arc that lands the state exactly on the LP
    # trajectory at the arc's end (so the terminal state stays exact); the
    # force's mean is the paper's 0.3 N and it no longer chatters.
    for arc in nonrobust.dechattered.arcs:
        inner = np.array(arc.force[1:-1])
        assert inner.size >= 50
        expected = np.sign(arc.level) * COAST_FORCE
        assert inner.mean() == pytest.approx(expected, rel=1e-2)
        assert np.abs(inner - expected).max() <= 0.1 * COAST_FORCE
        raw = nonrobust.raw_profile.values[arc.start + 1:arc.stop - 1]
        # steps between intervals: under 2 % of the LP's chatter swing
        assert np.abs(np.diff(inner)).max() <= 0.02 * np.ptp(raw)
        # the delivered profile carries them
        got = nonrobust.profile.values[arc.start + 1:arc.stop - 1]
        assert got == pytest.approx(inner, abs=1e-15)


def test_chattering_averages_to_the_coast_force(nonrobust):
    # the LP's chattering input on the arc has the coast force as its
    # mean (the average acceleration of both masses must be equal)
    for arc in nonrobust.dechattered.arcs:
        raw = nonrobust.raw_profile.values[arc.start + 1:arc.stop - 1]
        assert np.std(raw) > 0.05                   # it does chatter
        assert raw.mean() == pytest.approx(np.sign(arc.level) * COAST_FORCE,
                                           rel=1e-3)


def test_minimax_coast_force_uses_F(minimax1):
    # section 6: the minimax profile is post-processed with
    # u = k (1 + m1/m2) F on the worst plant (k = 0.7), F in metres
    k = minimax1.worst_case_parameter['k1']
    F = minimax1.objective * DELTA
    arcs = minimax1.dechattered.arcs
    assert arcs
    for arc in arcs:
        inner = np.array(arc.force[1:-1])
        expected = np.sign(arc.level) * k * 2.0 * F
        # mean of the held force (the correction that restores every
        # sampled plant's state at the arc's end is smooth, zero-mean-ish)
        assert inner.mean() == pytest.approx(expected, rel=1e-2)
        raw = minimax1.raw_profile.values[arc.start + 1:arc.stop - 1]
        assert np.abs(np.diff(inner)).max() <= 0.15 * np.ptp(raw)


def test_postprocessed_profile_limit_and_rest(nonrobust):
    prof = nonrobust.profile
    A, B = two_mass()
    _, X, _ = fine_states(A, B, prof.values, prof.sample_time, np.zeros(4),
                          32)
    # max deflection within 0.1 % of delta (issue requirement)
    assert np.abs(X @ DEFLECTION).max() == pytest.approx(DELTA, rel=1e-3)
    # Residual energy: a residual oscillation of 0.1 % of delta in the
    # spring alone stores 1/2 k (1e-3 delta)^2 = 1.1e-8 J; stay below it.
    K = np.array([[1.0, -1.0], [-1.0, 1.0]])
    energy = mechanical_energy(X[-1], np.eye(2), K, TARGET[:2])
    assert energy <= 0.5 * (1e-3 * DELTA) ** 2
    # the rigid-body end position within 0.1 % of the 1 m move
    assert np.abs(X[-1, :2] - 1.0).max() <= 1e-3
    # the package's figures agree with this simulation
    assert nonrobust.nominal.residual_energy == pytest.approx(energy,
                                                              rel=1e-6)


def test_postprocessing_hardly_alters_the_response(nonrobust):
    # paper Fig. 5: "little or no alteration on the simulated response":
    # every state within 1 % of its peak magnitude
    A, B = two_mass()
    ts = nonrobust.raw_profile.sample_time
    _, X_lp, _ = fine_states(A, B, nonrobust.raw_profile.values, ts,
                             np.zeros(4), 16)
    _, X_pp, _ = fine_states(A, B, nonrobust.profile.values, ts,
                             np.zeros(4), 16)
    peak = np.abs(X_lp).max(axis=0)
    assert np.all(np.abs(X_pp - X_lp).max(axis=0) <= 0.01 * peak)


def test_dechatter_reproduces_the_design(nonrobust):
    again = dechatter(nonrobust.spec, nonrobust.raw_profile)
    assert again.profile.values == pytest.approx(nonrobust.profile.values,
                                                 abs=1e-12)
    assert again.before.peaks['deflection'] == pytest.approx(
        nonrobust.raw_nominal.peaks['deflection'], rel=1e-12)


def test_dechatter_leaves_inactive_limits_alone(nonrobust):
    # with delta = 0.5 the nonrobust profile (peak 0.15) never reaches the
    # limit: nothing to replace
    spec = paper.benchmark_spec()
    data = spec.to_dict()
    data['constraints'][0]['limit'] = 0.5
    loose = spec_from_dict(data)
    result = dechatter(loose, nonrobust.raw_profile)
    assert result.arcs == ()
    assert np.array_equal(result.profile.values, nonrobust.raw_profile.values)
    assert 'no active-limit arc' in result.message


@pytest.mark.parametrize('m1, m2, k', [(1.0, 1.0, 1.0), (2.0, 0.5, 3.0),
                                       (0.3, 1.7, 0.8)])
def test_holding_gain_deflection(m1, m2, k):
    # y = x1 - x2: L B = 0, y'' = L A^2 x + L A B u with L A B = 1/m1 and
    # L A^2 x = -k (1/m1 + 1/m2)(x1 - x2), so u = -m1 L A^2 x
    # = k (1 + m1/m2)(x1 - x2): gain k (1/m1 + 1/m2) m1 [1, -1, 0, 0]
    A, B = two_mass(m1, m2, k)
    gain, degree = holding_gain(A, B, DEFLECTION)
    assert degree == 2
    expected = k * (1 / m1 + 1 / m2) * m1 * np.array([1.0, -1.0, 0.0, 0.0])
    assert gain == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize('m1, m2, k', [(1.0, 1.0, 1.0), (2.0, 0.5, 3.0)])
def test_holding_gain_velocity_degree_one(m1, m2, k):
    # y = x1dot: y' = (u - k (x1 - x2)) / m1, so holding it needs
    # u = k (x1 - x2): gain [k, -k, 0, 0], relative degree 1
    A, B = two_mass(m1, m2, k)
    gain, degree = holding_gain(A, B, np.array([0.0, 0.0, 1.0, 0.0]))
    assert degree == 1
    assert gain == pytest.approx([k, -k, 0.0, 0.0], rel=1e-12, abs=1e-12)


def test_holding_gain_far_velocity_degree_three():
    # y = x2dot: y' = k (x1 - x2) / m2, y'' = k (x1dot - x2dot) / m2,
    # y''' = k (x1'' - x2'') / m2 contains u / (m1 m2) k: degree 3, and
    # holding needs the same feedback as the deflection
    m1, m2, k = 2.0, 0.5, 3.0
    A, B = two_mass(m1, m2, k)
    gain, degree = holding_gain(A, B, np.array([0.0, 0.0, 0.0, 1.0]))
    assert degree == 3
    assert gain == pytest.approx(k * (1 + m1 / m2) * DEFLECTION, rel=1e-12,
                                 abs=1e-12)


def test_holding_gain_holds_outputs_of_a_three_mass_chain():
    # for any output of relative degree d, u = g x makes
    # d^d y / dt^d = L A^(d-1) (A + B g) x vanish identically
    M = np.diag([2.0, 1.0, 0.5])
    K = np.array([[8.0, -8.0, 0.0], [-8.0, 11.0, -3.0], [0.0, -3.0, 3.0]])
    C = 0.01 * K
    A, B = second_order(M, C, K, [1.0, 0.0, 0.0])
    rows = [np.eye(6)[i] for i in range(6)] + [
        np.array([1.0, -1.0, 0.0, 0.0, 0.0, 0.0]),
        np.array([0.0, 1.0, -1.0, 0.0, 0.0, 0.0])]
    for row in rows:
        gain, degree = holding_gain(A, B, row)
        assert 1 <= degree <= 6
        top = row @ np.linalg.matrix_power(A, degree - 1)
        assert abs(top @ B) > 1e-12
        assert np.abs(top @ (A + np.outer(B, gain))).max() <= 1e-9 * max(
            1.0, np.abs(top @ A).max())


def test_holding_gain_unreachable_output():
    # two free masses with no spring: the force never reaches mass 2
    A, B = second_order(np.eye(2), np.zeros((2, 2)), np.zeros((2, 2)),
                        [1.0, 0.0])
    gain, degree = holding_gain(A, B, np.array([0.0, 1.0, 0.0, 0.0]))
    assert gain is None and degree == 0


def test_dechatter_profile_is_a_profile(nonrobust):
    d = nonrobust.dechattered
    assert isinstance(d.profile, Profile)
    assert d.profile.sample_time == nonrobust.raw_profile.sample_time
    assert d.profile.intervals == nonrobust.raw_profile.intervals
