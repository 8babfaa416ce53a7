"""
Size limits of a design, checked before any memory is taken.

A spec names a few integers (masses, N, samples, oversampling) whose
products set the size of the LP and of the simulations.  :func:`estimate`
computes those sizes from the integers alone, and :func:`check_budget`
refuses a spec whose LP or simulations would exceed the limits below with
a :class:`SpecError` that names the limit, the figure and what to lower.
``spec_from_dict`` calls it, so the command-line tools and the node's
on-set validation refuse before a single matrix is built.

The limits keep a design within about 2 GB of memory: every shipped config
and the paper's benchmark at N = 20 000 (all three methods, five samples)
are far inside them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np

from .errors import SpecError

#: Most masses (degrees of freedom) of a plant: n x n matrices are built
#: per spring and damper.
MAX_MASSES = 100
#: Most springs plus dampers of a chain plant.
MAX_LINKS = 500
#: Most output constraints.
MAX_CONSTRAINTS = 64
#: Most uncertain parameters.
MAX_UNCERTAIN = 16
#: Most sampled plants of a minimax design (the product of the samples).
MAX_SAMPLES = 10_000
#: Most points of a parameter sweep in evaluation.
MAX_SWEEP_POINTS = 1001
#: Longest name, label or parameter name (characters).
MAX_NAME = 64
#: Largest block state dimension (states plus sensitivity states): the
#: ZOH takes a dense matrix exponential of this size.
MAX_BLOCK_STATES = 1200
#: Most nonzeros of one design LP: building it takes about 100 bytes per
#: nonzero, HiGHS's interior point up to about 300 at its peak.
MAX_LP_NONZEROS = 10_000_000
#: Most LP variables.
MAX_LP_VARIABLES = 2_000_000
#: Most values of the LP's propagation tables (N x states^2 per plant).
MAX_TABLE_VALUES = 25_000_000
#: Breakpoints per LP segment: states are variables every LP_SPAN steps
#: (blocks.SPAN; a test holds them equal).
LP_SPAN = 8
#: Most state values of one simulated trajectory (N x 16 x 2n): about 35
#: bytes each at the peak.
MAX_TRAJECTORY_VALUES = 25_000_000
#: Most work of a design's exact simulations (multiply-adds, about 7 ns
#: each: some two minutes).
MAX_SIMULATION_WORK = 2e10

#: Largest magnitude of any number of a spec (validators.number).
MAX_NUMBER = 1e15
#: Range of masses (kg) and of nonzero spring and damper values.
MIN_MAGNITUDE = 1e-12
MAX_MAGNITUDE = 1e12
#: Largest ratio of the largest to the smallest mass (eigenvalues of M),
#: and of an uncertainty's high end to its nominal value.
MAX_RATIO = 1e12
#: Range of the plant's natural frequencies (rad/s) the designs resolve.
MIN_FREQUENCY = 1e-6
MAX_FREQUENCY = 1e6

# Points per interval of the continuous-time evaluation (evaluate.py), and
# the fixed cost of one simulated interval in multiply-adds (the Python
# step of the recursion: about 20 us, as 3000 multiply-adds of 7 ns).
_SUBSTEPS = 16
_STEP_COST = 3000


@dataclass(frozen=True)
class DesignSize:
    """
    Estimated size of a design (upper bounds, from the spec's integers).

    Attributes
    ----------
    block_states : int
        States per LP block, 2 n (1 + sensitivity groups).
    blocks : int
        Plant instances in the LP (sampled plants for minimax, else 1).
    variables, rows, nonzeros : int
        LP columns, rows and matrix nonzeros at the finest N.
    table_values : int
        Values of the propagation tables (per breakpoint, the transition
        from its node and the segment's input columns).
    trajectory_values : int
        Values of one simulated trajectory with sub-sampling.
    simulation_work : float
        Multiply-adds (equivalent) of the exact simulations of a design.

    """

    block_states: int
    blocks: int
    variables: int
    rows: int
    nonzeros: int
    table_values: int
    trajectory_values: int
    simulation_work: float


def estimate(*, masses: int, method: str, intervals: int, oversample: int,
             constraints: int, sensitivities: int, samples: int,
             damped: bool = True, polygon_sides: int = 64) -> DesignSize:
    """
    Estimate the size of a design from its integers (no matrix is built).

    Parameters
    ----------
    masses : int
        Number n of masses.
    method : str
        ``time_optimal``, ``robust`` or ``minimax``.
    intervals, oversample : int
        N and the output points per interval.
    constraints : int
        Output limits.
    sensitivities : int
        Sensitivity groups of a robust design (uncertain parameters).
    samples : int
        Sampled plants of a minimax design.
    damped : bool
        Whether the plant has damping (its modal ZOH matrix is then dense,
        else two by two blocks per mode).
    polygon_sides : int
        Sides of each mode's residual-energy polygon (minimax rows).

    Returns
    -------
    DesignSize

    """
    n2 = 2 * masses
    k = sensitivities if method == 'robust' else 0
    r = n2 * (1 + k)
    blocks = samples if method == 'minimax' else 1
    K = intervals
    J = -(-K // LP_SPAN)                    # nodes: every LP_SPAN-th step
    # one plant's transition matrix in modal coordinates; sensitivity
    # groups add a copy on the diagonal and a dense coupling to the plant
    plant_g = n2 * n2 if damped else 2 * n2
    g = (1 + k) * plant_g + k * n2 * n2
    two = 2 if method == 'minimax' else 1   # one-sided pairs with F or s
    out_rows = K * oversample * constraints * two
    # dynamics per node: identity, transition, inputs of the segment;
    # an output row: the node's plant states, the segment's inputs, F
    energy = masses * polygon_sides if method == 'minimax' else 0
    nonzeros = blocks * (J * (r + g + LP_SPAN * r)
                         + out_rows * (n2 + LP_SPAN + 1)
                         + energy * 3 + 2 * r)
    variables = K + blocks * J * r + 2
    rows = blocks * (J * r + out_rows + energy + r)
    tables = blocks * (K + 1) * (r * r + LP_SPAN * r)
    points = K * _SUBSTEPS + 1
    # exact simulations: nominal, LP and post-processed profiles, and for
    # minimax each sample about three times (LP figures, checks, report)
    runs = 4 + (3 * samples if method == 'minimax' else 0)
    work = float(runs) * K * (_STEP_COST + _SUBSTEPS * n2 * n2)
    return DesignSize(block_states=r, blocks=blocks, variables=variables,
                      rows=rows, nonzeros=nonzeros, table_values=tables,
                      trajectory_values=points * n2, simulation_work=work)


def sample_count(samples: list[int]) -> int:
    """Product of the samples per parameter, capped just past MAX_SAMPLES."""
    total = 1
    for s in samples:
        total = min(total * s, MAX_SAMPLES + 1)
    return total


def check_budget(size: DesignSize) -> None:
    """
    Refuse a design whose estimated size exceeds a limit.

    Raises
    ------
    SpecError
        Naming the limit, the estimate and what to lower.

    """
    lower = 'lower design.intervals, design.oversample, uncertainty.samples ' \
        'or the number of masses'
    checks = (
        ('design', size.block_states, MAX_BLOCK_STATES,
         'states per plant (2 x masses x (1 + uncertain parameters of a '
         'robust design))', 'use fewer masses or uncertain parameters'),
        ('design', size.nonzeros, MAX_LP_NONZEROS, 'LP nonzeros', lower),
        ('design', size.variables, MAX_LP_VARIABLES, 'LP variables', lower),
        ('design', size.table_values, MAX_TABLE_VALUES,
         'values of the LP propagation tables (N x states^2 per plant)',
         lower),
        ('design.intervals', size.trajectory_values, MAX_TRAJECTORY_VALUES,
         'values per simulated trajectory (N x 16 x 2 masses)',
         'lower design.intervals or the number of masses'),
        ('design', size.simulation_work, MAX_SIMULATION_WORK,
         'multiply-adds of the exact simulations (samples x N x 16 x '
         'states^2)', lower),
    )
    for key, figure, limit, what, hint in checks:
        if figure > limit:
            raise SpecError(key, f'at most {limit:.3g} {what}', figure,
                            shown=f'about {_figure(figure)}', detail=hint)


def check_spec(plant: Any, constraints: Sequence, uncertainty: Sequence,
               design: Any) -> None:
    """
    :func:`check_budget` of a validated spec's parts.

    Parameters
    ----------
    plant : Plant
        The validated plant (masses, damping).
    constraints : sequence of OutputLimit
        The output limits.
    uncertainty : sequence of Uncertainty
        The uncertain parameters (sensitivity groups, samples).
    design : DesignOptions
        Method, N and oversampling.

    Raises
    ------
    SpecError
        If a limit is exceeded.

    """
    damped = bool(np.any(plant.damping_fixed)) or any(
        np.any(p.damping) for p in plant.parameters)
    check_budget(estimate(
        masses=plant.n, method=design.method, intervals=design.intervals,
        oversample=design.oversample, constraints=len(constraints),
        sensitivities=len(uncertainty),
        samples=sample_count([u.samples for u in uncertainty]),
        damped=damped, polygon_sides=design.polygon_sides))


def check_intervals(spec: Any, intervals: int) -> None:
    """
    :func:`check_spec` of a validated spec at ``intervals`` steps.

    With ``design.sample_time`` the number of steps is found by the search,
    so the budget is checked again for each N it tries.

    Raises
    ------
    SpecError
        Keyed ``design.sample_time``, if a limit is exceeded at that N.

    """
    try:
        check_spec(spec.plant, spec.constraints, spec.uncertainty,
                   dataclasses.replace(spec.design, intervals=int(intervals)))
    except SpecError as exc:
        raise SpecError('design.sample_time', f'a step that keeps the design '
                        f'within its size limits ({exc})', spec.design.
                        sample_time, detail=f'N = {int(intervals)} steps'
                        ) from None


def representable(plant: Any, key: str) -> Any:
    """
    Return ``plant`` if its numbers are in the range the design resolves.

    Masses (eigenvalues of M) in MIN_MAGNITUDE..MAX_MAGNITUDE with a ratio
    of at most MAX_RATIO, every spring and damper 0 or in that range, and
    natural frequencies in MIN_FREQUENCY..MAX_FREQUENCY: beyond them the
    modal scaling of the LP leaves the floating-point range.

    Raises
    ------
    SpecError
        Naming what is out of range.

    """
    lo, hi = MIN_MAGNITUDE, MAX_MAGNITUDE
    masses = np.linalg.eigvalsh(plant.mass)
    if masses.min() < lo or masses.max() > hi \
            or masses.max() > MAX_RATIO * masses.min():
        raise SpecError(key, f'masses in {lo:g}..{hi:g} kg with a ratio of '
                        f'at most {MAX_RATIO:g}', masses.tolist(),
                        detail='eigenvalues of M' if key == 'plant.M'
                        else None)
    for p in plant.parameters:
        value = float(p.nominal * max(np.abs(p.stiffness).max(),
                                      np.abs(p.damping).max()))
        if value and not lo <= value <= hi:
            where = f'plant.{p.name}' if p.kind == 'scale' \
                else f'plant.{p.kind}s ({p.name})'
            raise SpecError(where, f'0 or a {p.kind} value in '
                            f'{lo:g}..{hi:g}', value,
                            detail='largest entry' if p.kind == 'scale'
                            else None)
    try:
        omega = plant.modes().frequencies
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        raise SpecError('plant', 'matrices whose modes can be computed',
                        plant.matrices()[2]) from None
    omega = omega[omega > 0]
    if omega.size and not (MIN_FREQUENCY <= omega.min()
                           and omega.max() <= MAX_FREQUENCY):
        raise SpecError('plant', 'natural frequencies in '
                        f'{MIN_FREQUENCY:g}..{MAX_FREQUENCY:g} rad/s',
                        omega.tolist())
    return plant


def _figure(x: float) -> str:
    return f'{x:.2g}' if math.isfinite(x) else str(x)


__all__ = ['DesignSize', 'estimate', 'check_budget', 'check_spec',
           'representable', 'sample_count', 'MAX_NUMBER', 'MIN_MAGNITUDE', 'MAX_MAGNITUDE',
           'MAX_RATIO', 'MIN_FREQUENCY', 'MAX_FREQUENCY',
           'MAX_MASSES', 'MAX_LINKS', 'MAX_CONSTRAINTS', 'MAX_UNCERTAIN',
           'MAX_SAMPLES', 'MAX_SWEEP_POINTS', 'MAX_NAME', 'MAX_BLOCK_STATES',
           'MAX_LP_NONZEROS', 'MAX_LP_VARIABLES', 'MAX_TABLE_VALUES',
           'LP_SPAN', 'MAX_TRAJECTORY_VALUES',
           'MAX_SIMULATION_WORK']
