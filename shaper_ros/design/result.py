"""
The outcome of a design: :class:`DesignResult`, and its assembly.

:func:`finish_design` post-processes, evaluates and wraps the profile of
either design (time-optimal/robust and minimax) into a result.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import functools
from typing import Callable, Mapping, Sequence

import numpy as np

from .checks import certify_limits, postprocess_refusal
from .evaluate import evaluate, Evaluation
from .force_profile import Profile
from .formulation import DesignLP
from .lp import LPSolution
from .plain_data import plain
from .postprocess import arcs_summary, dechatter, Dechattered
from .smoothing import Smoothed, switches, total_variation
from .spec import DesignSpec

# Called with a short line of text at each step of long work.
Progress = Callable[[str], None]
# The LP solves of a design, in order: what was tried and how it went.
SolveLog = list[tuple['SearchPoint', LPSolution]]


@dataclass(frozen=True)
class SearchPoint:
    """
    One evaluation of gamma(tf) in the final-time search.

    Attributes
    ----------
    intervals : int
    final_time : float
        tf tried (s).
    gamma : float
        Reachable fraction of the move (>= 1: feasible).
    seconds : float
        Wall time of the build and solve.
    algorithm : str
        HiGHS attempt that answered.

    """

    intervals: int
    final_time: float
    gamma: float
    seconds: float
    algorithm: str


@dataclass(frozen=True, eq=False)
class DesignResult:
    """
    The outcome of a design.

    Attributes
    ----------
    status : str
        ``optimal``, ``infeasible``, ``numerical_error`` or ``time_limit``.
    message : str
        What was done or what went wrong (for a search: the bracket tried).
    method : str
    spec : DesignSpec
    profile : Profile or None
        The profile to deliver (post-processed when enabled).
    raw_profile : Profile or None
        The LP's profile before post-processing.
    final_time : float
        N Ts (s); NaN on failure.
    nominal : Evaluation or None
        Figures of ``profile`` on the nominal plant (continuous time).
    raw_nominal : Evaluation or None
        Figures of ``raw_profile`` on the nominal plant (taken when first
        asked for: the report does not need them).
    dechattered : Dechattered or None
        The post-processing and its before/after comparison.
    bracket : tuple of float or None
        Certified final-time bracket (time-optimal and robust).
    objective : float or None
        Minimax: worst sampled output as a fraction of its limit (LP).
    worst_case_output : float or None
        Minimax: largest continuous-time peak over the samples (output
        units).
    worst_case_parameter : dict or None
        Minimax: parameter values where it occurs.
    samples : tuple of Evaluation
        Minimax: figures at every sampled parameter value.
    terminal_sensitivity : float or None
        Robust: ``max |p dx/dp (tf)|`` relative to the move length.
    search : tuple of SearchPoint
    solve_seconds : float
        Wall time of the design (LP builds, solves, search).
    lp_seconds : float
        Time inside HiGHS.
    lp_solves : int
    iterations : int
        Simplex and interior-point iterations.
    lp_summary : str
        Size of the (last, finest) LP.

    """

    status: str
    message: str
    method: str
    spec: DesignSpec
    profile: Profile | None = None
    raw_profile: Profile | None = None
    final_time: float = float('nan')
    nominal: Evaluation | None = None
    dechattered: Dechattered | None = None
    bracket: tuple[float, float] | None = None
    objective: float | None = None
    worst_case_output: float | None = None
    worst_case_parameter: dict | None = None
    samples: tuple[Evaluation, ...] = ()
    terminal_sensitivity: float | None = None
    search: tuple[SearchPoint, ...] = ()
    solve_seconds: float = 0.0
    lp_seconds: float = 0.0
    lp_solves: int = 0
    iterations: int = 0
    lp_summary: str = ''
    extra: dict = field(default_factory=dict)

    @functools.cached_property
    def raw_nominal(self) -> Evaluation | None:
        """Figures of ``raw_profile`` on the nominal plant."""
        if self.raw_profile is None:
            return None
        if self.raw_profile is self.profile and self.nominal is not None:
            return self.nominal
        return evaluate(self.spec, self.raw_profile)

    @property
    def ok(self) -> bool:
        """Return True when a verified profile was designed."""
        return self.status == 'optimal'

    @property
    def intervals(self) -> int:
        """N of the profile (of the spec when there is none)."""
        for p in (self.profile, self.raw_profile):
            if p is not None:
                return p.intervals
        return self.spec.design.intervals

    @property
    def sample_time(self) -> float:
        """Ts = tf / N (s)."""
        return self.final_time / self.intervals

    @property
    def final_time_paper(self) -> float:
        """
        Return (N - 1) Ts, the final time as the paper reports it.

        The paper's figures give final times as (N - 1) Ts; the move
        itself lasts N Ts (:attr:`final_time`).
        """
        return (self.intervals - 1) * self.sample_time

    @property
    def max_output(self) -> float:
        """Worst |L x| of the first constraint on the nominal plant."""
        if self.nominal is None or not self.nominal.peaks:
            return float('nan')
        return next(iter(self.nominal.peaks.values()))

    def to_dict(self) -> dict:
        """Plain-data report (the ``--json`` object of shaper-design)."""
        nan = float('nan')
        out = {
            'status': self.status, 'message': self.message,
            'method': self.method, 'name': self.spec.name,
            'intervals': self.intervals,
            'sample_time': self.sample_time if self.ok else nan,
            'final_time': self.final_time,
            'final_time_paper_convention': self.final_time_paper
            if self.ok else nan,
            'max_output': self.max_output,
            'max_outputs': dict(self.nominal.peaks) if self.nominal else {},
            'residual_energy': self.nominal.residual_energy
            if self.nominal else nan,
            'sqrt_residual_energy': self.nominal.sqrt_energy
            if self.nominal else nan,
            'terminal_error': self.nominal.terminal_error
            if self.nominal else nan,
            'max_force': float(np.abs(self.profile.values).max())
            if self.profile is not None else nan,
            'solve_seconds': self.solve_seconds,
            'lp_seconds': self.lp_seconds, 'lp_solves': self.lp_solves,
            'lp_iterations': self.iterations, 'lp': self.lp_summary,
        }
        if self.bracket is not None:
            out['final_time_bracket'] = list(self.bracket)
        if self.search:
            out['search'] = [vars(p) for p in self.search]
        if self.terminal_sensitivity is not None:
            out['terminal_sensitivity'] = self.terminal_sensitivity
        if self.method == 'minimax':
            out['objective'] = self.objective
            out['worst_case_output'] = self.worst_case_output
            out['worst_case_parameter'] = self.worst_case_parameter
            out['samples'] = [{'values': e.values, 'peaks': e.peaks,
                               'sqrt_residual_energy': e.sqrt_energy}
                              for e in self.samples]
        for key, p in (('_lp', self.raw_profile), ('', self.profile)):
            if p is not None:
                out['total_variation' + key] = total_variation(p.values)
                out['switches' + key] = switches(p.values,
                                                 self.spec.input_limit)
        if self.dechattered is not None:
            d = self.dechattered
            out['postprocess'] = {
                'message': d.message,
                'arcs': arcs_summary(d.arcs, self.sample_time),
                'before': _eval_dict(d.before), 'after': _eval_dict(d.after)}
        out.update(self.extra)
        return plain(out)


def _eval_dict(e: Evaluation) -> dict:
    return {'values': e.values, 'peaks': e.peaks,
            'residual_energy': e.residual_energy,
            'sqrt_residual_energy': e.sqrt_energy,
            'terminal_error': e.terminal_error}


def solve_totals(log: SolveLog) -> dict:
    """
    Return the LP totals of a design's solves, as DesignResult fields.

    Returns
    -------
    dict
        ``lp_seconds``, ``lp_solves`` and ``iterations``.

    """
    sols = [s for _, s in log]
    return {'lp_seconds': float(sum(s.seconds for s in sols)),
            'lp_solves': len(sols),
            'iterations': int(sum(s.iterations for s in sols))}


def smoothing_mode(spec: DesignSpec) -> str:
    """Return the smoothing a design runs: ``tv``, ``coast`` or ``none``."""
    return spec.design.smoothing if spec.design.postprocess else 'none'


def finish_design(spec: DesignSpec, status: str, message: str, raw: Profile,
                  tf: float, log: SolveLog, solve_seconds: float,
                  dlp: DesignLP, *,
                  values: Mapping[str, float] | None = None,
                  levels: Mapping[str, tuple[float, float]] | None = None,
                  models: Sequence | None = None,
                  certify: tuple | None = None,
                  smoothed: Smoothed | None = None,
                  figures: tuple | None = None,
                  **fields) -> DesignResult:
    """
    Post-process, evaluate and wrap a designed profile.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    status, message : str
        Of the design so far (post-processing runs only if ``optimal``).
    raw : Profile
        The LP's profile.
    tf : float
        Its final time N Ts (s).
    log : list of (SearchPoint, LPSolution)
        The design's LP solves.
    solve_seconds : float
        Wall time of the design.
    dlp : DesignLP
        The last (finest) LP, for the report.
    values, levels, models : optional
        Passed to :func:`~shaper_ros.design.postprocess.dechatter`.
    certify : (samples, levels), optional
        The plants and levels the continuous-time certificate of a
        post-processed profile runs on (default: the nominal plant and
        the limits).
    smoothed : Smoothed, optional
        The smoothing stage's outcome (``design.smoothing: tv``): its
        profile, when there is one, is delivered (its final time too).
    figures : (Profile, sequence of Evaluation), optional
        A profile's figures the caller took (a minimax design's, on its
        sampled plants): the nominal plant's among them is not taken again.
    **fields
        Further DesignResult fields.

    Returns
    -------
    DesignResult

    """
    nominal_values = spec.plant.values()

    def nominal_of(p: Profile) -> Evaluation:
        if figures is not None and figures[0] is p:
            for e in figures[1]:
                if e.values == nominal_values:
                    return e
        return evaluate(spec, p)
    dech = None
    profile = raw
    mode = smoothing_mode(spec)
    extra = dict(fields.pop('extra', {}))
    extra['smoothing'] = {'method': mode}
    if smoothed is not None:
        extra['smoothing'].update(message=smoothed.message,
                                  seconds=smoothed.seconds,
                                  lp_solves=smoothed.lp_solves,
                                  slack=spec.design.smoothing_slack)
        if smoothed.level is not None:
            extra['smoothing']['level'] = smoothed.level
        solve_seconds += smoothed.seconds
        if smoothed.profile is not None and status == 'optimal':
            profile, tf = smoothed.profile, smoothed.final_time
        elif status == 'optimal':
            message += f'; smoothing {smoothed.message}'
    if mode == 'coast' and spec.constraints and status == 'optimal':
        dech = dechatter(spec, raw, values=values, levels=levels,
                         models=models)
        if dech.arcs:
            refusal = postprocess_refusal(spec, dech)
            if not refusal and spec.design.limits == 'continuous':
                # the delivered profile must hold the certificate too
                refusal = certify_limits(spec, dech.profile,
                                         *(certify or ((None,), None)))
            if refusal:
                dech = replace(dech, message=dech.message +
                               f'; not delivered: {refusal}')
            else:
                profile = dech.profile
    nominal = nominal_of(profile)
    return DesignResult(
        status=status, message=message, method=spec.design.method,
        spec=spec, profile=profile if status == 'optimal' else None,
        raw_profile=raw, final_time=tf, nominal=nominal,
        dechattered=dech,
        search=tuple(p for p, _ in log), solve_seconds=solve_seconds,
        lp_summary=dlp.lp.summary(), **solve_totals(log), extra=extra,
        **fields)


__all__ = ['SearchPoint', 'DesignResult', 'Progress', 'SolveLog',
           'solve_totals', 'smoothing_mode', 'finish_design']
