"""
The seed paper's benchmark (section 6) and its published figures.

Minimax State/Residual-Energy Constrained Shapers for Flexible Structures:
Linear Programming Approach, ASME J. Dyn. Sys., Meas., Control 132, 031010
(2010).  The specs here are the same as ``config/paper_*.yaml`` (a test
keeps them equal).
"""

from __future__ import annotations

import copy

from .design.spec import DesignSpec, spec_from_dict

# Section 6: m1 = m2 = k = 1, force on mass 1, |u| <= 1, x: 0 -> 1,
# |x1 - x2| <= 0.15, 0.7 <= k <= 1.3 with five samples.
BENCHMARK = {
    'name': 'paper_nonrobust',
    'plant': {'masses': [1.0, 1.0], 'springs': [1.0], 'force_on': 1},
    'move': {'from': [0.0, 0.0], 'to': [1.0, 1.0]},
    'input_limit': 1.0,
    'constraints': [{'name': 'deflection', 'output': [1.0, -1.0, 0.0, 0.0],
                     'limit': 0.15}],
    'design': {'method': 'time_optimal', 'intervals': 500},
    'uncertainty': {'parameter': 'k1', 'low': 0.7, 'high': 1.3,
                    'samples': 5},
}

# Minimax designs: eps and kp of section 6; minimax 2 runs 20 % longer.
# The printed eps = 0.0005 of minimax 2 makes the LP infeasible (the
# smallest feasible eps is about 0.0044); 0.005 reproduces the published
# residual energy.
# The paper holds the rigid-body mode in the pseudo-spring energy polygon
# (not at rest: design.rigid_body: at_rest is the project's default).
MINIMAX1 = {'energy_tolerance': 0.03, 'pseudo_spring': 0.7,
            'rigid_body': 'pseudo_spring'}
MINIMAX2 = {'energy_tolerance': 0.005, 'pseudo_spring': 0.7,
            'rigid_body': 'pseudo_spring'}
MINIMAX2_PRINTED_EPS = 0.0005
MINIMAX2_TIME_FACTOR = 1.2

# Table 1 and the text of section 6.  tf is the paper's (N - 1) Ts; the
# percentages of tf are ratios to the nonrobust tf, those of sqrt(E) and
# max deflection are reductions from the nonrobust value.
TABLE1 = {
    'final_time': {'nonrobust': 5.9287, 'robust': 111.2, 'minimax1': 111.2,
                   'minimax2': 133.4},
    'sqrt_energy': {'nonrobust': 0.1485, 'robust': 59.4, 'minimax1': 71.3,
                    'minimax2': 95.2},
    'max_deflection': {'nonrobust': 0.3809, 'robust': 31.7,
                       'minimax1': 52.7, 'minimax2': 57.4},
}
TEXT = {'final_time_robust': 6.5924, 'minimax1_F': 0.18,
        'minimax1_worst_k': 0.7}
DESIGNS = ('nonrobust', 'robust', 'minimax1', 'minimax2')


def paper_value(row: str, design: str) -> float:
    """
    Return the paper's absolute figure for a Table 1 cell.

    Parameters
    ----------
    row : str
        ``final_time``, ``sqrt_energy`` or ``max_deflection``.
    design : str
        One of DESIGNS.

    Returns
    -------
    float
        tf in the paper's convention (s), sqrt(E) (sqrt J) or max |x1 - x2|
        (m), converted from the table's percentages.

    """
    base = TABLE1[row]['nonrobust']
    if design == 'nonrobust':
        return base
    pct = TABLE1[row][design]
    if row == 'final_time':
        return base * pct / 100.0
    return base * (1.0 - pct / 100.0)


def benchmark_data(method: str = 'time_optimal', name: str | None = None,
                   **design: object) -> dict:
    """
    Return the benchmark spec as plain data with design changes.

    The limits hold at the samples, as in the paper (``design.limits:
    samples``), and the profile is post-processed as the paper does, by
    the coasting force on active-limit arcs (``design.smoothing: coast``),
    and minimax samples the fixed grid (``uncertainty.adaptive: false``),
    unless ``design`` says otherwise; BENCHMARK itself (the shaper node's
    defaults) keeps the default continuous-time limits and smoothing.
    """
    data = copy.deepcopy(BENCHMARK)
    data['design'].update({'method': method, 'limits': 'samples',
                           'smoothing': 'coast', **design})
    if method == 'minimax':
        # the paper's fixed samples, not the adaptive ones
        data['uncertainty']['adaptive'] = False
    data['name'] = name or {'time_optimal': 'paper_nonrobust',
                            'robust': 'paper_robust',
                            'minimax': 'paper_minimax'}[method]
    return data


def benchmark_spec(method: str = 'time_optimal', name: str | None = None,
                   **design: object) -> DesignSpec:
    """Return the validated benchmark spec (see :func:`benchmark_data`)."""
    return spec_from_dict(benchmark_data(method, name, **design))
