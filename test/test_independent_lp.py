# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The project's time-optimal search against the paper's own formulation.

The dense condensed LP of the paper (Eq. 9 terminal equality, Eq. 12
output inequalities, Eq. 13 input bounds) is built in test/builders.py from
the hand-written Eq. 53 model (and Eq. 22 for the robust design), solved
with scipy.optimize.linprog(method='highs') as a feasibility problem, and
bisected on tf as in the paper's section 3.  The project's certified
bracket must agree with it; the project's own LP (reach_lp) is also solved
independently through LinearProgram.to_linprog().
"""

from builders import (bisect_final_time, condensed_feasible,
                      condensed_matrices, DEFLECTION, DELTA, TARGET,
                      two_mass, two_mass_eq22)
import numpy as np
import pytest
import scipy.optimize

from shaper_ros.design import reach_lp

# Robust model (Eq. 22): states [x1, x2, s2, x1dot, x2dot, s2dot]; at tf
# x = [1, 1, 0, 0] and the sensitivities vanish (Eq. 19; with Eq. 20,
# s1 = -(m2/m1) s2, so s2 = s2dot = 0 is all of it).
ROBUST_TARGET = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
ROBUST_L = np.array([1.0, -1.0, 0.0, 0.0, 0.0, 0.0])
# Bisection stops at this relative width (the project's is 2e-5).
BISECT_TOL = 1e-7


def _models(kind):
    if kind == 'nonrobust':
        A, B = two_mass()
        return A, B, TARGET, DEFLECTION
    A, B = two_mass_eq22()
    return A, B, ROBUST_TARGET, ROBUST_L


def _feasible(kind, intervals):
    A, B, target, L = _models(kind)

    def check(tf):
        res = condensed_feasible(tf, intervals, A, B, target, L, DELTA)
        assert res.status in (0, 2), res.message
        return res.status == 0
    return check


@pytest.fixture(scope='module')
def independent_brackets():
    """Bisect the condensed LP on tf at N = 100 (paper section 3)."""
    # 2 sqrt(2) s is the rigid-body bang-bang time (total mass 2, move 1):
    # infeasible; 9 s is long enough for either design
    return {kind: bisect_final_time(_feasible(kind, 100), 2 * np.sqrt(2),
                                    9.0, BISECT_TOL)
            for kind in ('nonrobust', 'robust')}


@pytest.mark.parametrize('kind', ['nonrobust', 'robust'])
def test_brackets_overlap(independent_brackets, nonrobust_n100, robust_n100,
                          kind):
    result = {'nonrobust': nonrobust_n100, 'robust': robust_n100}[kind]
    lo, hi = result.bracket
    ind_lo, ind_hi = independent_brackets[kind]
    assert result.final_time == hi
    assert lo < hi <= lo * (1 + 2e-5 + 1e-12)     # design.time_tolerance
    # the two brackets of the same minimum time overlap (a relative 1e-9
    # slack for the two solvers' feasibility tolerances)
    assert ind_lo <= hi * (1 + 1e-9)
    assert lo <= ind_hi * (1 + 1e-9)


@pytest.mark.parametrize('kind', ['nonrobust', 'robust'])
def test_condensed_lp_at_project_bracket(nonrobust_n100, robust_n100, kind):
    result = {'nonrobust': nonrobust_n100, 'robust': robust_n100}[kind]
    feasible = _feasible(kind, 100)
    assert feasible(result.final_time)        # N Ts: feasible
    assert not feasible(result.bracket[0])    # certified infeasible end


def test_condensed_lp_at_project_bracket_n500(nonrobust):
    feasible = _feasible('nonrobust', 500)
    assert feasible(nonrobust.final_time)
    assert not feasible(nonrobust.bracket[0])
    # the paper's 5.9287 s (section 6) is (N - 1) Ts of its N = 500
    # design; as N Ts it is too short for the move (the optimum N Ts is
    # 5.9406 s)
    assert not feasible(5.9287)


@pytest.mark.parametrize('kind', ['nonrobust', 'robust'])
def test_project_profile_satisfies_condensed_constraints(
        nonrobust_n100, robust_n100, kind):
    result = {'nonrobust': nonrobust_n100, 'robust': robust_n100}[kind]
    A, B, target, L = _models(kind)
    u = result.raw_profile.values
    A_eq, T = condensed_matrices(result.final_time, 100, A, B, L)
    # Eq. 9 (states reach the target; robust: sensitivities vanish)
    assert np.abs(A_eq @ u - target).max() <= 1e-7
    # Eq. 12 at every sample, Eq. 13
    assert np.abs(T @ u).max() <= DELTA * (1 + 1e-6)
    assert np.abs(u).max() <= 1.0


@pytest.mark.parametrize('kind', ['nonrobust', 'robust'])
def test_reach_lp_solved_by_linprog(nonrobust_n100, robust_n100, kind):
    result = {'nonrobust': nonrobust_n100, 'robust': robust_n100}[kind]
    sens = ['k1'] if kind == 'robust' else []
    lo, hi = result.bracket
    gammas = {}
    for tf in (lo, hi):
        dlp = reach_lp(result.spec, tf, 100, sens)
        res = scipy.optimize.linprog(**dlp.lp.to_linprog())
        assert res.status == 0, res.message
        gammas[tf] = res.x[dlp.scalar]
        if tf == hi:
            w = res.x[dlp.inputs] / res.x[dlp.scalar]
    # gamma(tf) is the reachable fraction of the move: < 1 below, >= 1 at
    # the reported tf (a 1e-7 slack for linprog's tolerances)
    assert gammas[lo] < 1.0
    assert gammas[hi] >= 1.0 - 1e-7
    # the scaled inputs of linprog's answer make the move in the paper's
    # own formulation
    A, B, target, L = _models(kind)
    A_eq, T = condensed_matrices(hi, 100, A, B, L)
    assert np.abs(A_eq @ w - target).max() <= 1e-6
    assert np.abs(T @ w).max() <= DELTA * (1 + 1e-6)
