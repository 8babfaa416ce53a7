"""
The paper's three designs: time-optimal, robust and minimax.

``design_profile(spec)`` validates nothing further (the spec is already valid),
builds the LPs, solves them with HiGHS, checks the answer by an exact
simulation that does not use the LP's state variables, post-processes it,
and returns a :class:`DesignResult`.  Malformed input raised
:class:`SpecError` earlier; here every outcome, including infeasibility and
solver trouble, is a result with ``status`` and ``message``.

Time-optimal search
-------------------
The paper bisects on tf with a feasibility LP.  Here the LP
:func:`~shaper_ros.design.formulation.reach_lp` returns gamma(tf), how
large a fraction of the move can be made in tf under all limits; the move
is feasible iff gamma >= 1, and ``log gamma`` is smooth in ``log tf``, so a
safeguarded secant finds the crossing in a few solves.  The search runs on
a ladder of resolutions (steps of 6 down to a few dozen intervals, with an
extra N/3 level for N >= 1000): each coarse level predicts the root and its slope for the
next, so the finest level typically needs two to four solves,
warm-started from each other.  The final bracket ``[tf_lo, tf_hi]`` is certified at the requested
N: gamma(tf_lo) < 1 and gamma(tf_hi) >= 1, with a relative width at most
``design.time_tolerance``.  The reported final time is ``tf_hi = N Ts``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import itertools
import math
import time
from typing import Callable, Mapping, Sequence

import numpy as np

from .discrete import sensitivity_system, simulate_samples, zoh
from .evaluate import evaluate, Evaluation
from .force_profile import Profile
from .formulation import block_model, DesignLP, minimax_lp, reach_lp
from .lp import LPSolution, solve_lp, SolverOptions
from .postprocess import arcs_summary, dechatter, Dechattered
from .spec import DesignSpec

Progress = Callable[[str], None]

# Coarse levels of the final-time search: ratio between levels and the
# fewest intervals of the coarsest.
_LEVEL_RATIO = 6
_MIN_LEVEL = 24
_CLOSE_LEVEL = 1000
# Verification of answers by exact simulation, relative to the move / limit.
_VERIFY_TOL = 1e-5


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
        Figures of ``raw_profile`` on the nominal plant.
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
    raw_nominal: Evaluation | None = None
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

    @property
    def ok(self) -> bool:
        """Return True when a verified profile was designed."""
        return self.status == 'optimal'

    @property
    def intervals(self) -> int:
        """N."""
        return self.spec.design.intervals

    @property
    def sample_time(self) -> float:
        """Ts = tf / N (s)."""
        return self.final_time / self.intervals

    @property
    def final_time_paper(self) -> float:
        """
        Return (N - 1) Ts, the final time as the paper reports it.

        See REFERENCE.md 2.1: the move itself lasts N Ts.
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
        if self.dechattered is not None:
            d = self.dechattered
            out['postprocess'] = {
                'message': d.message,
                'arcs': arcs_summary(d.arcs, self.sample_time),
                'before': _eval_dict(d.before), 'after': _eval_dict(d.after)}
        out.update(self.extra)
        return _finite(out)


def _eval_dict(e: Evaluation) -> dict:
    return {'values': e.values, 'peaks': e.peaks,
            'residual_energy': e.residual_energy,
            'sqrt_residual_energy': e.sqrt_energy,
            'terminal_error': e.terminal_error}


def _finite(value):
    """Replace NaN and inf by None so the report is valid JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


# -- entry point ------------------------------------------------------------
def design_profile(spec: DesignSpec, progress: Progress | None = None
                   ) -> DesignResult:
    """
    Design the profile the spec asks for.

    Parameters
    ----------
    spec : DesignSpec
        A validated specification (:func:`load_spec`).
    progress : callable, optional
        Called with a short line of text at each step of long work.

    Returns
    -------
    DesignResult

    """
    say = progress or (lambda _msg: None)
    trouble = _limits_at_rest(spec) or _unreachable(spec)
    if trouble:
        return DesignResult(status='infeasible', message=trouble,
                            method=spec.design.method, spec=spec)
    if spec.design.method == 'minimax':
        return _minimax(spec, say)
    return _time_optimal(spec, say)


def _limits_at_rest(spec: DesignSpec) -> str:
    """Return a message if the start or the target violates a limit."""
    for which in ('start', 'end'):
        x = spec.move.state(which)
        for c in spec.constraints:
            if spec.design.method == 'minimax' and c.objective:
                continue
            y = float(c.row @ x)
            if not c.lower <= y <= c.upper:
                where = 'move.from' if which == 'start' else 'move.to'
                return (f'the rest state at {where} already violates '
                        f'constraint {c.name!r}: output {y:g} outside '
                        f'[{c.lower:g}, {c.upper:g}]')
    return ''


def _unreachable(spec: DesignSpec) -> str:
    """
    Return a message if no force profile can reach the target, else ''.

    The target must lie in the reachable subspace of the plant: the range of
    ``[G^(N-1) H ... H]`` for a few intervals (any N >= 2n intervals of a
    controllable sampling span it), taken in the LP's scaled coordinates.
    """
    tf = rigid_body_time(spec)
    model = block_model(spec, None, tf)
    steps = 4 * model.r
    G, H = zoh(model.A, model.B, tf / steps)
    cols = np.empty((model.r, steps))
    v = H.copy()
    for j in range(steps):
        cols[:, j] = v
        v = G @ v
    U, s, _ = np.linalg.svd(cols, full_matrices=False)
    basis = U[:, s > 1e-9 * s[0]] if s.size and s[0] > 0 else U[:, :0]
    target = model.target
    miss = target - basis @ (basis.T @ target)
    if np.abs(miss).max() > 1e-6 * max(np.abs(target).max(), 1e-300):
        return ('infeasible: the force cannot reach the target rest state '
                f'{spec.move.end.tolist()} from {spec.move.start.tolist()} '
                '(part of the move is not controllable from the input, '
                'e.g. a mass not connected to the one driven)')
    return ''


def _solver(spec: DesignSpec, crossover: bool = False) -> SolverOptions:
    return SolverOptions(algorithm=spec.design.solver,
                         time_limit=spec.design.time_limit,
                         crossover=crossover)


# -- time-optimal and robust --------------------------------------------------
class _Reach:
    """gamma(tf) at one resolution, warm-starting each solve from the last."""

    def __init__(self, spec: DesignSpec, intervals: int,
                 sensitivities: Sequence[str], log: list) -> None:
        self.spec = spec
        self.intervals = intervals
        self.sensitivities = tuple(sensitivities)
        self.basis = None
        self.log = log

    def __call__(self, tf: float) -> tuple[float, DesignLP, LPSolution]:
        t0 = time.perf_counter()
        dlp = reach_lp(self.spec, tf, self.intervals, self.sensitivities)
        # the first solve at a level runs crossover so later ones can be
        # warm-started from its basis
        sol = solve_lp(dlp.lp, _solver(self.spec, crossover=True),
                       warm_basis=self.basis)
        if sol.basis is not None:
            self.basis = sol.basis
        gamma = float(sol.x[dlp.scalar]) if sol.ok else float('nan')
        self.log.append((SearchPoint(self.intervals, tf, gamma,
                                     time.perf_counter() - t0,
                                     sol.algorithm), sol))
        return gamma, dlp, sol


def _levels(spec: DesignSpec, guess: float) -> list[int]:
    """Resolutions of the search ladder, coarsest first."""
    N = spec.design.intervals
    omega = float(spec.plant.modes().frequencies.max())
    floor = max(_MIN_LEVEL, int(math.ceil(1.5 * omega * guess)))
    # for large N the level just below is N/3: its root predicts N's within
    # the tolerance, so the (costly) finest level needs only the two solves
    # that straddle the prediction; otherwise levels step by 6
    levels = [N]
    if N >= _CLOSE_LEVEL and N // 3 >= floor:
        levels.insert(0, N // 3)
    while levels[0] // _LEVEL_RATIO >= floor:
        levels.insert(0, levels[0] // _LEVEL_RATIO)
    return levels


def rigid_body_time(spec: DesignSpec) -> float:
    """
    Return the bang-bang time of the rigid-body part of the move (s).

    ``2 sqrt(|eta_f| / (|b| u_max))`` per rigid mode: a lower bound on the
    final time.
    """
    modes = spec.plant.modes()
    V = modes.shapes
    eta_f = V.T @ spec.plant.mass @ (spec.move.end - spec.move.start)
    b = V.T @ spec.plant.forcing
    times = [2.0 * math.sqrt(abs(eta_f[i]) / (abs(b[i]) * spec.input_limit))
             for i in np.nonzero(modes.rigid)[0]
             if abs(b[i]) > 1e-12 and abs(eta_f[i]) > 0]
    return max(times) if times else 1.0


@dataclass
class _Point:
    s: float        # log tf
    g: float        # log gamma
    payload: tuple  # (gamma, DesignLP, LPSolution)


def _next_trial(lo: _Point | None, hi: _Point | None, slope: float,
                tol: float, stalled: bool) -> float:
    """
    Return the next log tf to try.

    Aim just past the estimated root so that one more solve closes the
    bracket; bisect when secant steps stall.
    """
    if lo is not None and hi is not None:
        width = hi.s - lo.s
        if stalled or hi.g == lo.g:
            return lo.s + 0.5 * width
        est = lo.s - lo.g * width / (hi.g - lo.g)
        if hi.s - (est - tol / 3) <= tol:
            trial = est - tol / 3
        elif (est + tol / 3) - lo.s <= tol:
            trial = est + tol / 3
        else:
            trial = est
        margin = 0.05 * width
        return min(max(trial, lo.s + margin), hi.s - margin)
    if lo is not None:
        est = lo.s - lo.g / slope
        return min(max(est + tol / 3, lo.s + tol / 2), lo.s + 1.0)
    est = hi.s - hi.g / slope
    return max(min(est - tol / 3, hi.s - tol / 2), hi.s - 1.0)


def _bracket(f: Callable[[float], tuple], s0: float, slope: float,
             tol: float, max_evals: int = 60, straddle: bool = False):
    """
    Find lo (gamma < 1) and hi (gamma >= 1) with hi.s - lo.s <= tol.

    With ``straddle`` (a good prediction ``s0`` of the root, from coarser
    levels) the first two trials are ``s0 + tol/3`` and ``s0 - tol/3``:
    two solves close the bracket when the prediction is within tol/3.

    Returns
    -------
    (lo, hi, slope, failure)
        ``failure`` is None or an LPSolution that did not solve.

    """
    lo = hi = None
    s = s0 + tol / 3 if straddle else s0
    widths: list[float] = []
    for count in range(max_evals):
        gamma, dlp, sol = f(math.exp(s))
        if not sol.ok:
            return lo, hi, slope, sol
        g = math.log(max(gamma, 1e-300))
        p = _Point(s, g, (gamma, dlp, sol))
        if g >= 0:
            hi = p if hi is None or s < hi.s else hi
        else:
            lo = p if lo is None or s > lo.s else lo
        if lo is not None and hi is not None:
            width = hi.s - lo.s
            if width <= tol:
                return lo, hi, slope, None
            if hi.g > lo.g:
                slope = (hi.g - lo.g) / width
            widths.append(width)
        stalled = len(widths) >= 3 and widths[-1] > 0.5 * widths[-3]
        if stalled:
            widths.clear()
        if straddle and count == 0 and hi is not None:
            s = s0 - tol / 3
            continue
        s = _next_trial(lo, hi, slope, tol, stalled)
        if lo is None and s > s0 + 12 or hi is None and s < s0 - 12:
            break
    return lo, hi, slope, None


def _predict(roots: Sequence[tuple[int, float]], n: int,
             fallback: float) -> float:
    """
    Predict log tf* at N = n from the roots of coarser levels.

    The discrete optimum converges like ``tf*(N) = tf* + c N^-p``; with two
    coarser roots this extrapolates with p = 1.3 (measured on the paper's
    benchmark between N = 250 and 2000).  The prediction only places the
    first trials; the bracket is certified by the solves.
    """
    if not roots:
        return fallback
    (n1, r1), (n2, r2) = roots[-2] if len(roots) > 1 else roots[-1], \
        roots[-1]
    if n1 == n2 or abs(r1 - r2) > 1e-3:
        return r2           # not yet in the asymptotic regime
    p = 1.3
    c = (r1 - r2) / (n1 ** -p - n2 ** -p)
    return r2 + c * (n ** -p - n2 ** -p)


def _time_optimal(spec: DesignSpec, say: Progress) -> DesignResult:
    opts = spec.design
    robust = opts.method == 'robust'
    sens = [u.parameter for u in spec.uncertainty] if robust else []
    t_start = time.perf_counter()
    guess = rigid_body_time(spec)
    levels = _levels(spec, guess)
    log: list = []
    s_pred, slope = math.log(guess * 1.5), 2.0
    lo = hi = None
    roots: list[tuple[int, float]] = []
    for n in levels:
        say(f'final-time search at N = {n}' + (
            f' (sensitivity to {", ".join(sens)})' if sens else ''))
        lo, hi, slope, failure = _bracket(_Reach(spec, n, sens, log),
                                          _predict(roots, n, s_pred), slope,
                                          opts.time_tolerance,
                                          straddle=bool(roots))
        if failure is not None:
            return _failed(spec, failure, log, t_start, n)
        if lo is None or hi is None:
            return _search_failed(spec, lo, hi, log, t_start, n)
        s_pred = lo.s - lo.g * (hi.s - lo.s) / (hi.g - lo.g)
        roots.append((n, s_pred))
    gamma, dlp, sol = hi.payload
    tf = math.exp(hi.s)
    w = sol.x[dlp.inputs] / gamma
    raw = Profile(tf / opts.intervals, w * spec.input_limit)
    bracket = (math.exp(lo.s), tf)
    solve_seconds = time.perf_counter() - t_start
    message = (f'time-optimal tf = {tf:.6g} s in the certified bracket '
               f'[{bracket[0]:.7g}, {bracket[1]:.7g}] s at N = '
               f'{opts.intervals} ({len(log)} LP solves on levels '
               f'{levels})')
    check = _verify_reach(spec, raw, sens)
    status = 'optimal'
    if check['error']:
        status = 'numerical_error'
        message = 'the LP answer failed verification: ' + check['error']
    say(f'final time {tf:.6g} s; post-processing and evaluation')
    A, B = spec.plant.state_space()
    A, B = sensitivity_system(A, B, [spec.plant.state_space_derivative(p)
                                     for p in sens])
    x0 = np.zeros(A.shape[0])
    x0[:spec.plant.state_dim] = spec.move.state('start')
    return _finish(spec, status, message, raw, tf, log, solve_seconds,
                   dlp, models=[(A, B, x0)], bracket=bracket,
                   terminal_sensitivity=check.get('sensitivity'))


def _verify_reach(spec: DesignSpec, profile: Profile,
                  sens: Sequence[str]) -> dict:
    """Check a reach-LP profile by exact simulation (not the LP's states)."""
    plant = spec.plant
    A, B = plant.state_space()
    derivs = [plant.state_space_derivative(p) for p in sens]
    A_aug, B_aug = sensitivity_system(A, B, derivs)
    G, H = zoh(A_aug, B_aug, profile.sample_time)
    x0 = np.zeros(A_aug.shape[0])
    x0[:plant.state_dim] = spec.move.state('start')
    X = simulate_samples(G, H, profile.values, x0)
    r = plant.state_dim
    xf = spec.move.state('end')
    length = float(np.abs(spec.move.end - spec.move.start).max())
    out: dict = {'error': ''}
    term = float(np.abs(X[-1, :r] - xf).max()) / length
    errors = []
    if term > _VERIFY_TOL:
        errors.append(f'terminal state off by {term:.2e} of the move')
    if sens:
        vals = plant.values()
        s = np.concatenate([X[-1, r * (i + 1):r * (i + 2)] * vals[p]
                            for i, p in enumerate(sens)])
        out['sensitivity'] = float(np.abs(s).max()) / length
        if out['sensitivity'] > _VERIFY_TOL:
            errors.append(f'terminal sensitivity {out["sensitivity"]:.2e}')
    for c in spec.constraints:
        y = X[:, :r] @ c.row
        over = max(float(y.max() - c.upper), float(c.lower - y.min()))
        if over > _VERIFY_TOL * c.bound:
            errors.append(f'{c.name} exceeds its limit by {over:.2e} at a '
                          'sample')
    if np.abs(profile.values).max() > spec.input_limit * (1 + 1e-9):
        errors.append('force above input_limit')
    out['error'] = '; '.join(errors)
    return out


def _totals(log: list) -> dict:
    sols = [s for _, s in log]
    return {'lp_seconds': float(sum(s.seconds for s in sols)),
            'lp_solves': len(sols),
            'iterations': int(sum(s.iterations for s in sols))}


def _failed(spec: DesignSpec, sol: LPSolution, log: list, t_start: float,
            n: int) -> DesignResult:
    status = sol.status if sol.status in ('time_limit', 'infeasible') \
        else 'numerical_error'
    if status == 'infeasible':
        # gamma = 0 is always feasible: an infeasible reach LP is trouble
        status = 'numerical_error'
    tf = log[-1][0].final_time if log else float('nan')
    return DesignResult(
        status=status, method=spec.design.method, spec=spec,
        message=f'LP at N = {n}, tf = {tf:.6g} s: {sol.message}',
        search=tuple(p for p, _ in log),
        solve_seconds=time.perf_counter() - t_start, **_totals(log))


def _search_failed(spec: DesignSpec, lo, hi, log: list, t_start: float,
                   n: int) -> DesignResult:
    tried = [p.final_time for p, _ in log if p.intervals == n]
    span = f'[{min(tried):.6g}, {max(tried):.6g}] s' if tried else '[]'
    if hi is None:
        best = max((p.gamma for p, _ in log if p.intervals == n),
                   default=float('nan'))
        message = (f'infeasible: no final time in {span} makes the move '
                   f'under the limits at N = {n} (at most {best:.3g} of the '
                   'move is reachable)')
    else:
        message = (f'infeasible: the move is feasible for every final time '
                   f'tried in {span}; the search could not bracket the '
                   'minimum')
    return DesignResult(status='infeasible', message=message,
                        method=spec.design.method, spec=spec,
                        search=tuple(p for p, _ in log),
                        solve_seconds=time.perf_counter() - t_start,
                        **_totals(log))


def _finish(spec: DesignSpec, status: str, message: str, raw: Profile,
            tf: float, log: list, solve_seconds: float, dlp: DesignLP,
            *, values: Mapping[str, float] | None = None,
            levels: Mapping[str, tuple[float, float]] | None = None,
            models: Sequence | None = None,
            **fields) -> DesignResult:
    """Post-process, evaluate and wrap a designed profile."""
    raw_nominal = evaluate(spec, raw)
    dech = None
    profile = raw
    if spec.design.postprocess and spec.constraints and status == 'optimal':
        dech = dechatter(spec, raw, values=values, levels=levels,
                         models=models)
        if dech.arcs:
            refusal = _postprocess_refusal(spec, dech)
            if refusal:
                dech = replace(dech, message=dech.message +
                               f'; not delivered: {refusal}')
            else:
                profile = dech.profile
    nominal = evaluate(spec, profile) if profile is not raw else raw_nominal
    return DesignResult(
        status=status, message=message, method=spec.design.method,
        spec=spec, profile=profile if status == 'optimal' else None,
        raw_profile=raw, final_time=tf, nominal=nominal,
        raw_nominal=raw_nominal, dechattered=dech,
        search=tuple(p for p, _ in log), solve_seconds=solve_seconds,
        lp_summary=dlp.lp.summary(), **_totals(log), **fields)


def _postprocess_refusal(spec: DesignSpec, dech: Dechattered) -> str:
    """
    Return why a post-processed profile must not replace the LP's, or ''.

    The post-processed profile must hold the limits as well as the LP's
    (within 1e-3 of the limit, continuous time) and end where it ends.
    """
    length = float(np.abs(spec.move.end - spec.move.start).max())
    reasons = []
    for c in spec.constraints:
        before = dech.before.peaks[c.name]
        after = dech.after.peaks[c.name]
        if after > max(before, c.bound) * (1 + 1e-3):
            reasons.append(f'{c.name} peak {after:.6g} > {before:.6g}')
    if dech.after.terminal_error > dech.before.terminal_error + 1e-6 * length:
        reasons.append(f'terminal error {dech.after.terminal_error:.2e}')
    return '; '.join(reasons)


# -- minimax ------------------------------------------------------------------
def parameter_samples(spec: DesignSpec) -> list[dict]:
    """Return the sampled parameter values: the grid of every uncertainty."""
    grids = [u.grid() for u in spec.uncertainty]
    names = [u.parameter for u in spec.uncertainty]
    return [dict(zip(names, map(float, combo)))
            for combo in itertools.product(*grids)]


def _minimax(spec: DesignSpec, say: Progress) -> DesignResult:
    opts = spec.design
    tf = float(opts.final_time)
    samples = parameter_samples(spec)
    t_start = time.perf_counter()
    say(f'building the minimax LP: {len(samples)} sampled plants, '
        f'N = {opts.intervals}, tf = {tf:.6g} s')
    dlp = minimax_lp(spec, tf, opts.intervals, samples)
    say(f'solving {dlp.lp.summary()}')
    sol = solve_lp(dlp.lp, _solver(spec), confirm=False)
    log = [(SearchPoint(opts.intervals, tf, float('nan'),
                        time.perf_counter() - t_start, sol.algorithm), sol)]
    solve_seconds = time.perf_counter() - t_start
    if not sol.ok and sol.status != 'time_limit':
        # Settle infeasibility with an LP that is always feasible: the
        # smallest widening of eps and the hard limits that admits a
        # profile.  A positive optimum certifies infeasibility.
        say('checking feasibility with the relaxed minimax LP')
        rlp = minimax_lp(spec, tf, opts.intervals, samples, relax=True)
        rsol = solve_lp(rlp.lp, _solver(spec))
        log.append((SearchPoint(opts.intervals, tf, float('nan'),
                                rsol.seconds, rsol.algorithm), rsol))
        solve_seconds = time.perf_counter() - t_start
        widen = float(rsol.x[rlp.scalar]) if rsol.ok else float('nan')
        hard = [c.name for c in spec.constraints if not c.objective]
        if rsol.ok and widen > 1e-6:
            status = 'infeasible'
            message = (f'infeasible: no profile of N = {opts.intervals} '
                       f'intervals over tf = {tf:.6g} s keeps the residual '
                       f'energy of every mode within eps = '
                       f'{opts.energy_tolerance:g} at all {len(samples)} '
                       'sampled parameter values'
                       + (f' while holding {hard}' if hard else '')
                       + f'; the smallest feasible eps is about '
                       f'{opts.energy_tolerance * (1 + widen):.3g}'
                       + (' (with the hard limits widened alike)'
                          if hard else ''))
        else:
            status = 'numerical_error'
            message = (f'minimax LP: {sol.message}; relaxed LP: '
                       f'{rsol.message}' + (f' (widening {widen:.2g})'
                                            if rsol.ok else ''))
        return DesignResult(status=status, message=message, method='minimax',
                            spec=spec, final_time=float('nan'),
                            solve_seconds=solve_seconds,
                            lp_summary=dlp.lp.summary(), **_totals(log))
    if not sol.ok:
        return DesignResult(status='time_limit',
                            message=f'minimax LP: {sol.message}',
                            method='minimax', spec=spec,
                            final_time=float('nan'),
                            solve_seconds=solve_seconds,
                            lp_summary=dlp.lp.summary(), **_totals(log))
    F = float(sol.x[dlp.scalar])
    raw = Profile(tf / opts.intervals, sol.x[dlp.inputs] * spec.input_limit)
    evals = tuple(evaluate(spec, raw, v) for v in samples)
    objective = [c for c in spec.constraints if c.objective]

    def worst(e: Evaluation) -> float:
        return max((e.peaks[c.name] / c.bound for c in objective),
                   default=0.0)

    i_worst = int(np.argmax([worst(e) for e in evals]))
    worst_values = samples[i_worst]
    worst_output = max((evals[i_worst].peaks[c.name] for c in objective),
                       default=float('nan'))
    error = _verify_minimax(spec, raw, samples, F)
    status = 'numerical_error' if error else 'optimal'
    message = (f'minimax F = {F:.6g} of the limit at tf = {tf:.6g} s, worst '
               f'at {worst_values}' if not error else
               'the LP answer failed verification: ' + error)
    levels = {c.name: (-F * c.bound, F * c.bound) for c in objective}
    say('post-processing and evaluation')
    x0 = spec.move.state('start')
    models = [(*spec.plant.state_space(v), x0) for v in samples]
    return _finish(spec, status, message, raw, tf, log, solve_seconds, dlp,
                   values=worst_values, levels=levels, models=models,
                   objective=F,
                   worst_case_output=worst_output,
                   worst_case_parameter=worst_values, samples=evals)


def _verify_minimax(spec: DesignSpec, profile: Profile,
                    samples: Sequence[Mapping[str, float]], F: float) -> str:
    """Check a minimax profile by exact simulation at every sample."""
    plant = spec.plant
    opts = spec.design
    errors = []
    x0 = spec.move.state('start')
    for values in samples:
        A, B = plant.state_space(values)
        G, H = zoh(A, B, profile.sample_time)
        X = simulate_samples(G, H, profile.values, x0)
        for c in spec.constraints:
            y = X @ c.row
            lo, up = (-F * c.bound, F * c.bound) if c.objective \
                else (c.lower, c.upper)
            over = max(float(y.max() - up), float(lo - y.min()))
            if over > _VERIFY_TOL * c.bound:
                errors.append(f'{c.name} above its bound by {over:.2e} at '
                              f'{values}')
        modes = plant.modes(values)
        Vinv = modes.shapes.T @ plant.mass
        n = plant.n
        eta = Vinv @ (X[-1, :n] - spec.move.end)
        etad = Vinv @ X[-1, n:]
        stiff = np.where(modes.rigid, opts.pseudo_spring,
                         modes.frequencies ** 2)
        energy = 0.5 * etad ** 2 + 0.5 * stiff * eta ** 2
        if np.sqrt(energy.max()) > opts.energy_tolerance * (1 + 1e-4):
            errors.append(f'mode energy sqrt {np.sqrt(energy.max()):.4g} > '
                          f'eps at {values}')
    if np.abs(profile.values).max() > spec.input_limit * (1 + 1e-9):
        errors.append('force above input_limit')
    return '; '.join(errors)
