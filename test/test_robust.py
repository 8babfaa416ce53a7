# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The robust design: zero terminal sensitivity, and Eq. 15 against Eq. 22.

d x(tf) / dk is measured by central finite differences of the plant (the
profile simulated on k = 1 +- h with the test's own ZOH), not read from the
package's sensitivity states.  The general sensitivity system of Eq. 15
(built by the package from dA/dk) is compared with the paper's hand-derived
Eq. 22 and its relation Eq. 20 on an asymmetric two-mass plant.
"""

from builders import (sample_states, SWEEP_GRID, terminal_derivative,
                      two_mass, two_mass_eq22)
import numpy as np
import pytest

from shaper_ros.design import Plant
from shaper_ros.design.discrete import sensitivity_system

H_FD = 1e-4       # central-difference step in k (truncation ~ h^2 x''')


def _dxdk(profile, k=1.0, h=H_FD):
    B = two_mass()[1]
    return terminal_derivative(lambda kk: two_mass(k=kk)[0], B,
                               profile.values, profile.sample_time,
                               np.zeros(4), k, h)


def test_robust_terminal_sensitivity_by_finite_differences(nonrobust,
                                                           robust):
    d_nonrobust = np.abs(_dxdk(nonrobust.raw_profile)).max()
    d_robust = np.abs(_dxdk(robust.raw_profile)).max()
    # the nonrobust profile's final state clearly depends on k
    assert d_nonrobust > 0.1
    # the robust LP profile forces it to zero (Eq. 19); what remains is the
    # central difference's O(h^2) truncation, ~1e-8 at h = 1e-4
    assert d_robust <= 1e-5 * d_nonrobust
    # the package's figure (max |k dx/dk| / move) says the same
    assert robust.terminal_sensitivity is not None
    assert robust.terminal_sensitivity <= 1e-6


def test_postprocessed_robust_profile_stays_insensitive(nonrobust, robust):
    # de-chattering alters the profile on the coast arcs only; the delivered
    # profile must keep most of the robustness: 1e-3 of the nonrobust level
    d_nonrobust = np.abs(_dxdk(nonrobust.profile)).max()
    d_robust = np.abs(_dxdk(robust.profile)).max()
    assert d_robust <= 1e-3 * d_nonrobust


def test_robust_flat_near_nominal(table1_sweeps):
    # paper Fig. 8: the nonrobust residual energy grows fast for small
    # errors in k, the robust one hardly (its first derivative is zero)
    near = (np.abs(SWEEP_GRID - 1.0) <= 0.05) & (np.abs(SWEEP_GRID - 1) > 0)
    e_nr = table1_sweeps['nonrobust'][0][near]
    e_r = table1_sweeps['robust'][0][near]
    assert np.all(e_r < 0.2 * e_nr)


@pytest.mark.parametrize('m1, m2, k', [(1.0, 1.0, 1.0), (1.5, 0.5, 2.0),
                                       (0.4, 2.5, 0.7)])
def test_state_space_derivative_is_dA_dk(m1, m2, k):
    plant = Plant.chain([m1, m2], [k])
    dA, dB = plant.state_space_derivative('k1')
    # d/dk of Eq. 53's A (by hand); B does not depend on k
    expected = np.zeros((4, 4))
    expected[2, :2] = [-1.0 / m1, 1.0 / m1]
    expected[3, :2] = [1.0 / m2, -1.0 / m2]
    assert dA == pytest.approx(expected, abs=1e-15)
    assert np.all(dB == 0)


@pytest.mark.parametrize('m1, m2, k', [(1.0, 1.0, 1.0), (1.5, 0.5, 2.0),
                                       (0.4, 2.5, 0.7)])
def test_eq15_matches_eq22(nonrobust, m1, m2, k):
    # any ZOH input will do: the benchmark's nonrobust profile
    u = nonrobust.raw_profile.values
    ts = nonrobust.raw_profile.sample_time
    plant = Plant.chain([m1, m2], [k])
    A, B = plant.state_space()
    A_aug, B_aug = sensitivity_system(
        A, B, [plant.state_space_derivative('k1')])
    X15 = sample_states(A_aug, B_aug, u, ts, np.zeros(8))
    # [x1, x2, x1dot, x2dot, s1, s2, s1dot, s2dot]
    A22, B22 = two_mass_eq22(m1, m2, k)
    X22 = sample_states(A22, B22, u, ts, np.zeros(6))
    # [x1, x2, s2, x1dot, x2dot, s2dot]
    scale = np.abs(X15).max()
    assert np.abs(X15[:, [0, 1, 2, 3]] - X22[:, [0, 1, 3, 4]]).max() <= \
        1e-10 * scale
    assert np.abs(X15[:, 5] - X22[:, 2]).max() <= 1e-10 * scale
    assert np.abs(X15[:, 7] - X22[:, 5]).max() <= 1e-10 * scale
    # Eq. 20 (from zero initial sensitivities, momentum m1 x1'' + m2 x2''
    # = u does not depend on k): dx1/dk = -(m2/m1) dx2/dk at all times
    assert np.abs(X15[:, 4] + (m2 / m1) * X15[:, 5]).max() <= 1e-10 * scale
    assert np.abs(X15[:, 5]).max() > 1e-3        # not trivially zero


def test_eq15_sensitivity_equals_finite_difference(nonrobust):
    u = nonrobust.raw_profile.values
    ts = nonrobust.raw_profile.sample_time
    m1, m2, k = 1.5, 0.5, 2.0
    plant = Plant.chain([m1, m2], [k])
    A, B = plant.state_space()
    A_aug, B_aug = sensitivity_system(
        A, B, [plant.state_space_derivative('k1')])
    S = sample_states(A_aug, B_aug, u, ts, np.zeros(8))[:, 4:]
    Bh = two_mass(m1, m2, k)[1]
    plus = sample_states(two_mass(m1, m2, k + H_FD)[0], Bh, u, ts,
                         np.zeros(4))
    minus = sample_states(two_mass(m1, m2, k - H_FD)[0], Bh, u, ts,
                          np.zeros(4))
    fd = (plus - minus) / (2 * H_FD)
    assert np.abs(S - fd).max() <= 1e-6 * np.abs(fd).max()
