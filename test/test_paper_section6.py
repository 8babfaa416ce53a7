# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The seed paper's section 6 figures, reproduced within stated tolerances.

Golden values come from the paper (Table 1 and the text of section 6); the
project's figures are recomputed here by an independent simulation
(test/builders.py), not read from the package's own sweeps.  Where the
project differs from the paper (the minimax worst deflections), the paper's
condensed minimax LP, written independently in test/builders.py, pins the
project's figure and the gap to the paper is stated with its size.
"""

from builders import (condensed_minimax, DELTA, K_HIGH, K_LOW, K_SAMPLES,
                      SWEEP_GRID)
import numpy as np
import pytest

from shaper_ros import paper

# Paper section 6 text: "a total maneuver time of tf = 5.9287 s" (Fig. 3)
# and "tf = 6.5924 s" (Fig. 6); both are (N - 1) Ts at N = 500: the
# paper's final times are (N - 1) Ts, while the move lasts N Ts.
TF_NONROBUST_PAPER = 5.9287
TF_ROBUST_PAPER = 6.5924
# Paper Table 1, nonrobust column: Maximum Delta E (the square root of the
# residual energy E(tf) of Eq. 34, maximized over 0.7 <= k <= 1.3) and
# Maximum Delta x(t) (max |x1 - x2| over t and k).
SQRT_E_NONROBUST = 0.1485
DX_NONROBUST = 0.3809
# Paper Table 1, percent reductions from the nonrobust column.
REDUCTION = {'sqrt_energy': {'robust': 59.4, 'minimax1': 71.3,
                             'minimax2': 95.2},
             'max_deflection': {'robust': 31.7, 'minimax1': 52.7,
                                'minimax2': 57.4}}


def test_paper_value_decodes_table1():
    # Table 1: tf percentages are ratios to the nonrobust tf (111.2 % =
    # 6.5924 / 5.9287), the others reductions from the nonrobust column.
    assert paper.paper_value('final_time', 'nonrobust') == TF_NONROBUST_PAPER
    assert paper.paper_value('final_time', 'robust') == pytest.approx(
        TF_NONROBUST_PAPER * 1.112, rel=1e-12)
    assert paper.paper_value('sqrt_energy', 'nonrobust') == SQRT_E_NONROBUST
    assert paper.paper_value('max_deflection', 'nonrobust') == DX_NONROBUST
    for row, cells in REDUCTION.items():
        base = SQRT_E_NONROBUST if row == 'sqrt_energy' else DX_NONROBUST
        for name, pct in cells.items():
            assert paper.paper_value(row, name) == pytest.approx(
                base * (1 - pct / 100), rel=1e-12)


@pytest.mark.parametrize('name, golden', [
    ('nonrobust', TF_NONROBUST_PAPER),     # paper section 6 text, Fig. 3
    ('robust', TF_ROBUST_PAPER),           # paper section 6 text, Fig. 6
])
def test_final_time_paper_convention(paper_designs, name, golden):
    result = paper_designs[name]
    N = result.intervals
    assert N == 500
    # the paper reports (N - 1) Ts; the move lasts N Ts
    ts = result.profile.sample_time
    assert result.final_time == pytest.approx(N * ts, rel=1e-12)
    assert result.final_time_paper == pytest.approx((N - 1) * ts, rel=1e-12)
    # within 0.05 % of the paper's figure (issue requirement)
    assert result.final_time_paper == pytest.approx(golden, rel=5e-4)


def test_robust_final_time_against_table1_ratio(robust):
    # Table 1 prints the robust tf as 111.2 % of 5.9287 s: a 4-digit ratio,
    # so +-0.05 % / 111.2 % ~ 0.045 % rounding on top of the 0.05 %.
    assert robust.final_time_paper == pytest.approx(
        paper.paper_value('final_time', 'robust'), rel=1e-3)


def test_robust_costs_time(nonrobust, robust):
    # paper section 6: robust tf is 0.6637 s longer than the nonrobust
    # (6.5924 - 5.9287); allow 1 % of the difference plus the 0.05 %
    # agreement of each figure.
    diff = robust.final_time_paper - nonrobust.final_time_paper
    assert diff == pytest.approx(0.6637, abs=0.0066 + 2 * 5e-4 * 6.6)


@pytest.mark.parametrize('name', ['nonrobust', 'robust'])
@pytest.mark.parametrize('row', ['sqrt_energy', 'max_deflection'])
def test_table1_within_one_percent(table1_sweeps, name, row):
    sqrt_e, dx = table1_sweeps[name]
    ours = (sqrt_e if row == 'sqrt_energy' else dx).max()
    # Table 1 (paper), via paper.paper_value: nonrobust 0.1485 / 0.3809;
    # robust = nonrobust * (1 - 59.4 %) and * (1 - 31.7 %)
    assert ours == pytest.approx(paper.paper_value(row, name), rel=0.01)


def test_table1_worst_case_at_domain_edge(table1_sweeps):
    # paper Figs. 8 and 9: nonrobust and robust are worst at the domain
    # limits; for the deflection it is k = 0.7 (section 6 text, F at 0.7).
    for name in ('nonrobust', 'robust'):
        sqrt_e, dx = table1_sweeps[name]
        assert SWEEP_GRID[np.argmax(dx)] == pytest.approx(K_LOW)
        assert SWEEP_GRID[np.argmax(sqrt_e)] in (
            pytest.approx(K_LOW), pytest.approx(K_HIGH))


def test_minimax1_residual_energy(table1_sweeps):
    # Table 1, minimax 1: sqrt E = 0.1485 (1 - 71.3 %) = 0.0426; a looser
    # 2 % (the max over k is interior and the polygon approximates the
    # energy circle).
    sqrt_e, _ = table1_sweeps['minimax1']
    assert sqrt_e.max() == pytest.approx(
        paper.paper_value('sqrt_energy', 'minimax1'), rel=0.02)


def test_minimax1_worst_case_is_at_k_07(minimax1, table1_sweeps):
    # Section 6 text: "F = 0.18, which occurred at k = 0.7".
    _, dx = table1_sweeps['minimax1']
    assert SWEEP_GRID[np.argmax(dx)] == pytest.approx(0.7)
    assert minimax1.worst_case_parameter == {'k1': pytest.approx(0.7)}


# Known gaps to Table 1's minimax deflections (0.3809 (1 - 52.7 %) = 0.1802
# and 0.3809 (1 - 57.4 %) = 0.1623; the 3-digit percentages make them
# +-0.0002): the project's worst deflections are about 2.3 % and 6.3 %
# higher.  The paper's condensed LP written independently in builders.py
# gives the project's F, so the gap is not the project's formulation or
# solver; the bounds below keep it from growing unnoticed.
KNOWN_GAP = {'minimax1': 0.03, 'minimax2': 0.07}


@pytest.mark.parametrize('name', ['minimax1', 'minimax2'])
def test_minimax_worst_deflection_against_table1(paper_designs,
                                                 table1_sweeps, name):
    result = paper_designs[name]
    design = paper.MINIMAX1 if name == 'minimax1' else paper.MINIMAX2
    assert result.intervals == 500
    ks = np.linspace(K_LOW, K_HIGH, K_SAMPLES)
    ref = condensed_minimax(result.final_time, 500, ks,
                            design['energy_tolerance'],
                            design['pseudo_spring'])
    assert ref.status == 0, ref.message
    # the independent LP's optimum F (worst sampled |x1 - x2|, m) is the
    # project's objective (F / delta)
    assert result.objective * DELTA == pytest.approx(ref.fun, rel=1e-6)
    # the delivered (post-processed) profile's worst |x1 - x2| over t and
    # 0.7 <= k <= 1.3, by independent simulation, is that F up to the peaks
    # between samples (Ts = 13 ms: ~0.1 %)
    _, dx = table1_sweeps[name]
    assert dx.max() == pytest.approx(ref.fun, rel=2e-3)
    table = paper.paper_value('max_deflection', name)
    assert table == pytest.approx({'minimax1': 0.1802,
                                   'minimax2': 0.1623}[name], abs=1e-4)
    assert table < dx.max() < table * (1 + KNOWN_GAP[name])


def test_minimax2_residual_energy(table1_sweeps):
    # Table 1, minimax 2: sqrt E = 0.1485 (1 - 95.2 %) = 0.00713.  The
    # design uses eps = 0.005, not the printed 0.0005 (infeasible, see
    # test_minimax2_printed_eps_is_infeasible).
    # The 3-digit percentage alone is +-0.05 % of 0.1485 = +-1.0 % of the
    # value, so the tolerance here is 2 %.
    sqrt_e, _ = table1_sweeps['minimax2']
    assert sqrt_e.max() == pytest.approx(
        paper.paper_value('sqrt_energy', 'minimax2'), rel=0.02)


def test_minimax2_printed_eps_is_infeasible(minimax2_printed_eps):
    # Section 6 prints eps = 0.0005 for minimax 2: with it the LP is
    # infeasible (so the printed value is taken as a misprint of 0.005); it
    # must be reported as such, not as solver trouble.
    result = minimax2_printed_eps
    assert result.status == 'infeasible', result.message
    assert 'infeasible' in result.message
    assert 'eps' in result.message
    assert result.profile is None
