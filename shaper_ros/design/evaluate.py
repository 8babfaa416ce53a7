"""
Simulate profiles on plants: exact ZOH, sub-sample trajectories, figures.

:func:`simulate` gives a trajectory on a sub-sample grid (for plots and
sweeps); :func:`evaluate` measures a profile: the reported ``max |L x|``
is the continuous-time one, bounded exactly on every interval by
:mod:`~shaper_ros.design.continuous`.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from typing import Mapping, Sequence

import numpy as np

from .continuous import output_bounds
from .discrete import simulate_samples, zoh, zoh_fractions
from .force_profile import Profile
from .plant import Plant
from .spec import DesignSpec, OutputLimit

DEFAULT_SUBSTEPS = 16


@dataclass(frozen=True, eq=False)
class Trajectory:
    """
    A simulated response.

    Attributes
    ----------
    time : ndarray, shape (K,)
        Times (s), including every sample and ``substeps - 1`` points in
        between.
    state : ndarray, shape (K, 2n)
        States [positions (m), velocities (m/s)].
    force : ndarray, shape (K,)
        Force (N) held at each time (the value on the interval ending
        there; 0 at t = 0).
    samples : ndarray of int
        Indices into ``time`` of the samples ``k Ts``, k = 0..N(+tail).

    """

    time: np.ndarray
    state: np.ndarray
    force: np.ndarray
    samples: np.ndarray

    def output(self, row: np.ndarray) -> np.ndarray:
        """``row . x`` at every time."""
        return self.state @ row


def simulate(plant: Plant, profile: Profile,
             values: Mapping[str, float] | None = None,
             start: np.ndarray | None = None,
             substeps: int = DEFAULT_SUBSTEPS,
             tail: float = 0.0) -> Trajectory:
    """
    Simulate ``profile`` on ``plant`` exactly (matrix exponentials).

    Parameters
    ----------
    plant : Plant
        The plant.
    profile : Profile
        Force profile; zero force after it ends.
    values : mapping, optional
        Parameter values (nominal when omitted), e.g. ``{'k1': 0.7}``.
    start : ndarray, shape (2n,), optional
        Initial state; rest at the origin when omitted.
    substeps : int
        Points per interval (>= 1).
    tail : float
        Seconds simulated after the profile ends, with zero force.

    Returns
    -------
    Trajectory

    """
    A, B = plant.state_space(values)
    ts = profile.sample_time
    n_tail = int(np.ceil(tail / ts - 1e-9)) if tail > 0 else 0
    u = np.concatenate([profile.values, np.zeros(n_tail)])
    x0 = np.zeros(plant.state_dim) if start is None else np.asarray(
        start, float)
    G, H = zoh(A, B, ts)
    X = simulate_samples(G, H, u, x0)
    N = u.size
    if substeps > 1:
        Phi, Gam = zoh_fractions(A, B, ts, substeps)
        # (N, m, r): point j of interval k
        sub = (np.einsum('jab,kb->kja', Phi[:-1], X[:-1])
               + u[:, None, None] * Gam[None, :-1, :])
        inner = np.concatenate([sub, X[1:, None, :]], axis=1)
        state = np.vstack([x0, inner.reshape(-1, x0.size)])
        frac = np.arange(1, substeps + 1) / substeps
        time = np.concatenate([[0.0], ((np.arange(N)[:, None] + frac[None])
                                       * ts).ravel()])
        force = np.concatenate([[0.0], np.repeat(u, substeps)])
        samples = np.arange(N + 1) * substeps
    else:
        state = X
        time = np.arange(N + 1) * ts
        force = np.concatenate([[0.0], u])
        samples = np.arange(N + 1)
    return Trajectory(time=time, state=state, force=force, samples=samples)


def profile_states(plant: Plant, profile: Profile,
                   values: Mapping[str, float] | None = None,
                   start: np.ndarray | None = None) -> np.ndarray:
    """
    States at the samples of ``profile`` on ``plant`` (read-only, cached).

    A design simulates its answer on the same plants several times (checks,
    certificate, figures, post-processing); the last few results are kept.

    Returns
    -------
    ndarray, shape (N + 1, 2n)

    """
    vals = tuple(sorted(plant.values(values).items()))
    x0 = None if start is None else tuple(np.asarray(start, float))
    return _states(plant, profile, vals, x0)


def planned_motion(spec: DesignSpec, profile: Profile
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the motion of every mass at the profile's sample boundaries.

    The nominal plant of ``spec``, at rest at ``move.from``, under
    ``profile`` (exact ZOH, :func:`profile_states`).

    Returns
    -------
    times : ndarray, shape (N + 1,)
        ``k Ts`` (s).
    positions : ndarray, shape (N + 1, n)
        Positions of the masses (m).
    velocities : ndarray, shape (N + 1, n)
        Their velocities (m/s).

    """
    X = profile_states(spec.plant, profile, None, spec.move.state('start'))
    n = spec.plant.n
    times = np.arange(profile.intervals + 1) * profile.sample_time
    return times, X[:, :n].copy(), X[:, n:].copy()


@functools.lru_cache(maxsize=32)
def _states(plant: Plant, profile: Profile, vals: tuple, x0) -> np.ndarray:
    A, B = plant.state_space(dict(vals))
    G, H = zoh(A, B, profile.sample_time)
    start = np.zeros(plant.state_dim) if x0 is None else np.array(x0)
    X = simulate_samples(G, H, profile.values, start)
    X.flags.writeable = False
    return X


def peak(values: np.ndarray, time: np.ndarray) -> tuple[float, float]:
    """
    Largest ``|values|`` and its time, refined between grid points.

    A parabola through the grid maximum and its neighbours gives the peak
    between points (error third order in the grid step).

    Returns
    -------
    magnitude : float
    time : float

    """
    a = np.abs(values)
    i = int(np.argmax(a))
    if 0 < i < a.size - 1:
        y0, y1, y2 = a[i - 1], a[i], a[i + 1]
        denom = y0 - 2 * y1 + y2
        if denom < 0:
            s = 0.5 * (y0 - y2) / denom
            if abs(s) <= 1:
                dt = 0.5 * (time[i + 1] - time[i - 1])
                return float(y1 - 0.25 * (y0 - y2) * s), float(time[i]
                                                               + s * dt)
    return float(a[i]), float(time[i])


@dataclass(frozen=True, eq=False)
class Evaluation:
    """
    Figures of a profile on one plant.

    Attributes
    ----------
    values : dict
        Parameter values of the plant.
    final_state : ndarray, shape (2n,)
        x(tf).
    residual_energy : float
        E(tf) about the target rest position (J), Eq. 34.
    terminal_error : float
        ``max |x(tf) - x_f|`` (m, m/s).
    peaks : dict of str to float
        ``max over [0, tf] |L x|`` per constraint (continuous time).
    peak_times : dict of str to float

    """

    values: dict
    final_state: np.ndarray
    residual_energy: float
    terminal_error: float
    peaks: dict
    peak_times: dict

    @property
    def sqrt_energy(self) -> float:
        """sqrt(E(tf)), the paper's Table 1 figure."""
        return float(np.sqrt(max(self.residual_energy, 0.0)))


def evaluate(spec: DesignSpec, profile: Profile,
             values: Mapping[str, float] | None = None,
             constraints: Sequence[OutputLimit] | None = None,
             substeps: int = DEFAULT_SUBSTEPS,
             trajectory: Trajectory | None = None) -> Evaluation:
    """
    Simulate ``profile`` on the spec's plant at ``values`` and measure it.

    The move starts at rest at ``move.from`` (or as ``trajectory`` does);
    energy and terminal error are taken about the rest state at
    ``move.to``.  The peaks are the continuous-time extremes over [0, tf]
    from the exact states at the samples
    (:func:`~shaper_ros.design.continuous.output_bounds`, rigorous upper
    bounds within 1e-9 of the bound), at the time the interpolant peaks.
    ``substeps`` is kept for callers that pass it; no grid is needed.
    """
    plant = spec.plant
    vals = plant.values(values)
    xf = spec.move.state('end')
    A, B = plant.state_space(vals)
    N = profile.intervals
    if trajectory is not None:
        X = trajectory.state[trajectory.samples[:N + 1]]
    else:
        X = profile_states(plant, profile, vals, spec.move.state('start'))
    end = X[N]
    cons = list(spec.constraints if constraints is None else constraints)
    peaks, times = {}, {}
    if cons:
        rows = np.array([c.row for c in cons])
        scale = np.array([max(c.bound, float(np.abs(X @ c.row).max()))
                          for c in cons])
        # the same signal on its longest step: g times fewer arcs
        held = profile.held()
        g = N // held.intervals
        ob = output_bounds(A, B, rows, X[:N + 1:g], held.values,
                           held.sample_time, 1e-9 * scale)
        starts = np.arange(held.intervals) * held.sample_time
        for i, c in enumerate(cons):
            k_up = int(np.argmax(ob.upper[:, i]))
            k_lo = int(np.argmin(ob.lower[:, i]))
            if ob.upper[k_up, i] >= -ob.lower[k_lo, i]:
                peaks[c.name] = abs(float(ob.upper[k_up, i]))
                times[c.name] = float(starts[k_up] + ob.at_upper[k_up, i])
            else:
                peaks[c.name] = abs(float(ob.lower[k_lo, i]))
                times[c.name] = float(starts[k_lo] + ob.at_lower[k_lo, i])
    return Evaluation(
        values=vals, final_state=end,
        residual_energy=float(plant.energy(end, spec.move.end, vals)),
        terminal_error=float(np.abs(end - xf).max()), peaks=peaks,
        peak_times=times)


@dataclass(frozen=True, eq=False)
class Sweep:
    """
    Figures of a profile across a parameter range (Figs. 8 and 9).

    Attributes
    ----------
    parameter : str
    grid : ndarray, shape (P,)
        Parameter values.
    sqrt_energy : ndarray, shape (P,)
        sqrt(E(tf)) at each value.
    peaks : dict of str to ndarray, shape (P,)
        max |L x| over [0, tf] per constraint.

    """

    parameter: str
    grid: np.ndarray
    sqrt_energy: np.ndarray
    peaks: dict

    def worst(self) -> dict:
        """Worst figures over the grid, with the parameter value."""
        i = int(np.argmax(self.sqrt_energy))
        out = {'sqrt_energy': float(self.sqrt_energy[i]),
               'sqrt_energy_at': float(self.grid[i])}
        for name, p in self.peaks.items():
            j = int(np.argmax(p))
            out[f'peak:{name}'] = float(p[j])
            out[f'peak:{name}_at'] = float(self.grid[j])
        return out


def sweep(spec: DesignSpec, profile: Profile, parameter: str | None = None,
          grid: np.ndarray | None = None, points: int | None = None,
          substeps: int = DEFAULT_SUBSTEPS) -> Sweep:
    """
    Evaluate ``profile`` over a parameter range.

    Defaults: the spec's first uncertain parameter over its range with
    ``evaluation.sweep_points`` points.
    """
    if parameter is None or grid is None:
        unc = spec.uncertainty[0] if spec.uncertainty else None
        if unc is None:
            raise ValueError('sweep: the spec has no uncertainty; pass '
                             'parameter and grid')
        parameter = parameter or unc.parameter
        if grid is None:
            grid = unc.grid(points or spec.sweep_points)
    grid = np.asarray(grid, dtype=float)
    energy = np.empty(grid.size)
    peaks = {c.name: np.empty(grid.size) for c in spec.constraints}
    for i, v in enumerate(grid):
        ev = evaluate(spec, profile, {parameter: v}, substeps=substeps)
        energy[i] = ev.sqrt_energy
        for name in peaks:
            peaks[name][i] = ev.peaks[name]
    return Sweep(parameter=parameter, grid=grid, sqrt_energy=energy,
                 peaks=peaks)
