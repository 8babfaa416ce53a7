"""The ``design`` section of a spec: how to design, and its validation."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

from .errors import SpecError
from .lp import SolverOptions
from .validators import integer, number

METHODS = ('time_optimal', 'robust', 'minimax')
SOLVERS = ('auto', 'simplex', 'ipm')
LIMITS = ('continuous', 'samples')
SMOOTHING = ('tv', 'coast', 'none')
MINIMIZE = ('output', 'time', 'energy')
RIGID_BODY = ('at_rest', 'pseudo_spring')
DESIGN_KEYS = {'method', 'intervals', 'final_time', 'energy_tolerance',
               'minimize', 'rigid_body',
               'pseudo_spring', 'polygon_sides', 'time_tolerance',
               'oversample', 'postprocess', 'solver', 'time_limit',
               'limits', 'sample_time', 'smoothing', 'smoothing_slack',
               'range_tolerance'}


@dataclass(frozen=True)
class DesignOptions:
    """
    How to design: method and numerics.

    Attributes
    ----------
    method : str
        ``time_optimal``, ``robust`` or ``minimax``.
    intervals : int
        Number N of zero-order-hold intervals.  With ``sample_time`` the
        search finds N; this is then N of the minimax final time, or for
        the time-optimal designs the rigid-body bound tf_rb / Ts, the
        fewest the search can end with (for size estimates).
    final_time : float or None
        Maneuver duration N Ts (s); required for minimax, ignored otherwise.
    sample_time : float or None
        Ts (s) of the controller that plays the profile: the steps are
        exactly Ts and the search runs over the integer N (tf = N Ts).
        None: Ts = tf / intervals.
    limits : str
        ``continuous`` (default): the output limits hold at every time in
        [0, tf], certified by an exact bound; ``samples``: at the samples
        only, the paper's convention.
    minimize : str
        Minimax: what is minimized: ``output`` (the paper's: tf and eps
        given, the worst objective output), ``time`` (the objective
        outputs' bounds as limits and eps given, the shortest tf) or
        ``energy`` (tf and the bounds given, the smallest eps).
    rigid_body : str
        Minimax: ``at_rest`` (default): the rigid-body modes end exactly at
        the target at rest on every plant; ``pseudo_spring``: the paper's
        energy polygon with the pseudo-spring ``pseudo_spring``.
    energy_tolerance : float
        Minimax: bound eps on the square root of each mode's residual
        energy, sqrt(J) (with ``minimize: energy`` found, not given).
    pseudo_spring : float
        Minimax: pseudo-spring kp of the rigid-body modes (1/s^2 on
        mass-normalized coordinates).
    polygon_sides : int
        Sides of the polygon inscribed in each mode's energy circle (4 is
        the paper's).
    time_tolerance : float
        Relative width of the final-time bracket of the tf search.
    oversample : int
        Output limits are imposed at this many points per interval
        (1: at the samples, as in the paper).
    postprocess : bool
        Post-process the LP's profile at all (False: as ``smoothing:
        none``).
    smoothing : str
        ``tv`` (default): the least total variation of the force at the
        final time found (:mod:`~shaper_ros.design.smoothing`); ``coast``:
        the holding input on active-limit arcs
        (:mod:`~shaper_ros.design.postprocess`, the paper's); ``none``.
    smoothing_slack : float
        ``tv``: relative slack the smoothing may take, on tf (time-optimal
        and robust: tf (1 + slack)) or on F (minimax); 0: none.
    solver : str
        ``auto``, ``simplex`` or ``ipm`` (HiGHS algorithm for cold solves).
    time_limit : float
        Wall-clock limit per LP solve (s).
    range_tolerance : float
        Relative gap asked of the certified worst case over the range
        (:mod:`~shaper_ros.design.range_check`) and, for an adaptive
        minimax, between the sampled worst and the range's worst
        (:mod:`~shaper_ros.design.adaptive`).

    """

    method: str = 'time_optimal'
    intervals: int = 500
    final_time: float | None = None
    sample_time: float | None = None
    limits: str = 'continuous'
    minimize: str = 'output'
    rigid_body: str = 'at_rest'
    energy_tolerance: float = 0.03
    pseudo_spring: float = 0.7
    polygon_sides: int = 4
    time_tolerance: float = 2e-5
    oversample: int = 1
    postprocess: bool = True
    smoothing: str = 'tv'
    smoothing_slack: float = 0.0
    solver: str = 'auto'
    time_limit: float = 120.0
    range_tolerance: float = 1e-3

    def solver_options(self, crossover: bool = False,
                       prefer: str = 'auto') -> SolverOptions:
        """
        Return the HiGHS options of the design's LP solves.

        ``prefer`` is the algorithm tried first when ``solver`` is
        ``auto`` (the caller knows which suits its LP).
        """
        algorithm = prefer if self.solver == 'auto' else self.solver
        return SolverOptions(algorithm=algorithm,
                             time_limit=self.time_limit, crossover=crossover)


def design_options(data: Any, uncertainty: Sequence[Any],
                   rigid_time: float) -> DesignOptions:
    """
    Validate the ``design`` section of a spec.

    Parameters
    ----------
    data : mapping
        The section as parsed.
    uncertainty : sequence of Uncertainty
        The spec's uncertain parameters (robust and minimax need one).
    rigid_time : float
        Rigid-body bound of the final time (s), for ``sample_time``.

    Raises
    ------
    SpecError
        Naming the key, the expectation and the value.

    """
    if not isinstance(data, Mapping):
        raise SpecError('design', 'a mapping {method, intervals, ...}', data)
    unknown = sorted(set(data) - DESIGN_KEYS)
    if unknown:
        raise SpecError('design', f'keys among {sorted(DESIGN_KEYS)}',
                        unknown)
    d = DesignOptions()
    method = data.get('method', d.method)
    if method not in METHODS:
        raise SpecError('design.method', ' | '.join(METHODS), method)
    intervals = integer('design.intervals', data.get('intervals',
                                                     d.intervals), 10,
                        200000)
    final_time = data.get('final_time')
    if final_time is not None:
        final_time = number('design.final_time', final_time, positive=True)
    minimize = data.get('minimize', d.minimize)
    if minimize not in MINIMIZE:
        raise SpecError('design.minimize', ' | '.join(MINIMIZE), minimize)
    rigid_body = data.get('rigid_body', d.rigid_body)
    if rigid_body not in RIGID_BODY:
        raise SpecError('design.rigid_body', ' | '.join(RIGID_BODY),
                        rigid_body)
    # minimize: time finds tf (a given one is the search's first guess)
    fixed_time = method == 'minimax' and minimize != 'time'
    if fixed_time and final_time is None:
        raise SpecError('design.final_time', 'a positive duration in s '
                        f'(required by the minimax design minimizing '
                        f'{minimize})', None)
    limits = data.get('limits', d.limits)
    if limits not in LIMITS:
        raise SpecError('design.limits', ' | '.join(LIMITS), limits)
    sample_time = data.get('sample_time')
    if sample_time is not None:
        if 'intervals' in data:
            raise SpecError('design.sample_time', 'either design.sample_time'
                            ' or design.intervals, not both',
                            {'sample_time': sample_time,
                             'intervals': data['intervals']})
        sample_time = number('design.sample_time', sample_time,
                             positive=True)
        span = final_time if fixed_time else rigid_time
        steps = span / sample_time
        if fixed_time and not 10 <= round(steps) <= 200000:
            raise SpecError('design.sample_time', 'a step that makes '
                            'design.final_time 10..200000 steps',
                            sample_time, detail=f'{steps:.4g} steps')
        if not steps <= 200000:
            raise SpecError('design.sample_time', 'a step of which the move '
                            'needs at most 200000 (it needs at least '
                            f'{steps:.4g})', sample_time)
        intervals = max(10, int(round(steps)) if fixed_time
                        else int(math.ceil(steps)))
    if method in ('robust', 'minimax') and not uncertainty:
        raise SpecError('uncertainty', 'an uncertain parameter (required by '
                        f'the {method} design)', None)
    solver = data.get('solver', d.solver)
    if solver not in SOLVERS:
        raise SpecError('design.solver', ' | '.join(SOLVERS), solver)
    postprocess = data.get('postprocess', d.postprocess)
    if not isinstance(postprocess, bool):
        raise SpecError('design.postprocess', 'true or false', postprocess)
    smoothing = data.get('smoothing', d.smoothing)
    if smoothing not in SMOOTHING:
        raise SpecError('design.smoothing', ' | '.join(SMOOTHING), smoothing)
    slack = number('design.smoothing_slack',
                   data.get('smoothing_slack', d.smoothing_slack),
                   minimum=0.0)
    if slack > 0.5:
        raise SpecError('design.smoothing_slack', 'a relative slack in '
                        '0..0.5', slack)
    tol = number('design.time_tolerance',
                 data.get('time_tolerance', d.time_tolerance), positive=True)
    if tol > 0.01:
        raise SpecError('design.time_tolerance', 'a relative tolerance '
                        '<= 0.01', tol)
    range_tol = number('design.range_tolerance',
                       data.get('range_tolerance', d.range_tolerance),
                       positive=True)
    if not 1e-6 <= range_tol <= 0.5:
        raise SpecError('design.range_tolerance', 'a relative tolerance '
                        'in 1e-6..0.5', range_tol)
    return DesignOptions(
        method=method, intervals=intervals, final_time=final_time,
        sample_time=sample_time, limits=limits, minimize=minimize,
        rigid_body=rigid_body,
        energy_tolerance=number('design.energy_tolerance',
                                data.get('energy_tolerance',
                                         d.energy_tolerance), positive=True),
        pseudo_spring=number('design.pseudo_spring',
                             data.get('pseudo_spring', d.pseudo_spring),
                             positive=True),
        polygon_sides=integer('design.polygon_sides',
                              data.get('polygon_sides', d.polygon_sides),
                              3, 64),
        time_tolerance=tol,
        oversample=integer('design.oversample',
                           data.get('oversample', d.oversample), 1, 64),
        postprocess=postprocess, smoothing=smoothing,
        smoothing_slack=slack, solver=solver,
        time_limit=number('design.time_limit',
                          data.get('time_limit', d.time_limit),
                          positive=True),
        range_tolerance=range_tol)


def check_minimize(design: DesignOptions, constraints: Sequence[Any]
                   ) -> None:
    """
    Refuse a minimax mode the constraints leave without its limits.

    ``minimize: time`` and ``energy`` hold the objective outputs within
    their bounds: they need at least one.

    Raises
    ------
    SpecError
        Naming ``design.minimize``.

    """
    if design.method != 'minimax' or design.minimize == 'output':
        return
    if not any(c.objective for c in constraints):
        raise SpecError('design.minimize', 'output, or an objective output '
                        'limit in constraints (minimize '
                        f'{design.minimize} holds them as limits)',
                        design.minimize)


__all__ = ['DesignOptions', 'design_options', 'check_minimize', 'METHODS',
           'SOLVERS', 'LIMITS', 'SMOOTHING', 'MINIMIZE', 'RIGID_BODY',
           'DESIGN_KEYS']
