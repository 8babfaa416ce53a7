"""Plots of designs, sweeps and recorded runs (matplotlib, imported lazily, Agg backend)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence, TYPE_CHECKING

import numpy as np

from .design.evaluate import simulate, Sweep
from .design.force_profile import Profile
from .design.spec import DesignSpec

if TYPE_CHECKING:
    from .analysis import Analysis


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _response(spec: DesignSpec, profile: Profile,
              values: Mapping[str, float] | None = None,
              tail: float = 0.0):
    return simulate(spec.plant, profile, values, spec.move.state('start'),
                    substeps=8, tail=tail)


def _force_axes(ax, profiles: Sequence[tuple[str, Profile]],
                u_max: float) -> None:
    for label, p in profiles:
        t = np.r_[p.times, p.final_time]
        ax.step(t, np.r_[p.values, 0.0], where='post', label=label, lw=1)
    ax.axhline(u_max, color='0.6', ls=':', lw=0.8)
    ax.axhline(-u_max, color='0.6', ls=':', lw=0.8)
    ax.set_ylabel('force u (N)')
    if len(profiles) > 1:
        ax.legend(loc='best', fontsize=8)
    ax.grid(alpha=0.3)


def plot_design(result, path: str | Path, tail: float | None = None) -> Path:
    """
    Plot a design: force, positions, constrained outputs, energy.

    Parameters
    ----------
    result : DesignResult
        A successful design.
    path : str or Path
        PNG file to write.
    tail : float, optional
        Seconds shown after the move (default: 15 % of tf).

    Returns
    -------
    Path

    """
    plt = _pyplot()
    spec = result.spec
    tf = result.final_time
    tail = 0.15 * tf if tail is None else tail
    report = result.to_dict()
    how = report.get('smoothing', {}).get('method', 'none')
    profiles = [(f'delivered ({how}), total variation '
                 f'{report["total_variation"]:.4g} N', result.profile)]
    if result.raw_profile is not result.profile:
        profiles.insert(0, (f'LP, total variation '
                            f'{report["total_variation_lp"]:.4g} N',
                            result.raw_profile))
    traj = _response(spec, result.profile, tail=tail)
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    _force_axes(axes[0], profiles, spec.input_limit)
    axes[0].set_title(f'{spec.name}: {result.method}, tf = {tf:.4f} s '
                      f'(N = {result.intervals})')
    n = spec.plant.n
    for i in range(n):
        axes[1].plot(traj.time, traj.state[:, i], label=f'x{i + 1}')
    axes[1].set_ylabel('position (m)')
    axes[1].legend(fontsize=8)
    for c in spec.constraints:
        axes[2].plot(traj.time, traj.output(c.row), label=c.name)
        axes[2].axhline(c.upper, color='0.5', ls='--', lw=0.8)
        axes[2].axhline(c.lower, color='0.5', ls='--', lw=0.8)
    axes[2].set_ylabel('constrained output')
    if spec.constraints:
        axes[2].legend(fontsize=8)
    energy = spec.plant.energy(traj.state, spec.move.end)
    axes[3].semilogy(traj.time, np.maximum(energy, 1e-16))
    axes[3].set_ylabel('energy about target (J)')
    axes[3].set_xlabel('time (s)')
    for ax in axes:
        ax.axvline(tf, color='k', lw=0.6, alpha=0.5)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_profile_response(spec: DesignSpec,
                          profiles: Sequence[tuple[str, Profile]],
                          path: str | Path, title: str,
                          values: Mapping[str, float] | None = None,
                          show: str = 'positions') -> Path:
    """
    Force profile(s) over the response of the last one.

    Parameters
    ----------
    spec : DesignSpec
        Plant and constraints.
    profiles : sequence of (label, Profile)
        Profiles drawn in the force panel; the last one is simulated.
    path : str or Path
        PNG file.
    title : str
        Figure title.
    values : mapping, optional
        Plant parameters of the simulated response.
    show : str
        ``positions`` or ``outputs`` in the lower panel.

    Returns
    -------
    Path

    """
    plt = _pyplot()
    traj = _response(spec, profiles[-1][1], values,
                     tail=0.1 * profiles[-1][1].final_time)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _force_axes(axes[0], profiles, spec.input_limit)
    axes[0].set_title(title)
    if show == 'positions':
        for i in range(spec.plant.n):
            axes[1].plot(traj.time, traj.state[:, i], label=f'x{i + 1}')
        axes[1].set_ylabel('position (m)')
    else:
        for c in spec.constraints:
            axes[1].plot(traj.time, traj.output(c.row), label=c.name)
            axes[1].axhline(c.upper, color='0.5', ls='--', lw=0.8)
            axes[1].axhline(c.lower, color='0.5', ls='--', lw=0.8)
        axes[1].set_ylabel('output')
    axes[1].legend(fontsize=8)
    axes[1].set_xlabel('time (s)')
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_sweeps(sweeps: Sequence[tuple[str, Sweep]], quantity: str,
                path: str | Path, title: str,
                markers: Sequence[float] = ()) -> Path:
    """
    Plot a figure of merit against the uncertain parameter (Figs. 8, 9).

    Parameters
    ----------
    sweeps : sequence of (label, Sweep)
        One curve each.
    quantity : str
        ``sqrt_energy`` or the name of a constraint (its peak).
    path : str or Path
        PNG file.
    title : str
        Figure title.
    markers : sequence of float
        Parameter values to mark (the design samples).

    Returns
    -------
    Path

    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    styles = ['-', '--', '-.', ':']
    for i, (label, s) in enumerate(sweeps):
        y = s.sqrt_energy if quantity == 'sqrt_energy' else s.peaks[quantity]
        ax.plot(s.grid, y, styles[i % len(styles)], label=label)
    for m in markers:
        ax.axvline(m, color='0.8', lw=0.6)
    ax.set_xlabel(sweeps[0][1].parameter)
    ax.set_ylabel('sqrt residual energy (sqrt J)' if quantity ==
                  'sqrt_energy' else f'max |{quantity}|')
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_postprocess(spec: DesignSpec, raw: Profile, post: Profile,
                     sweep_raw: Sweep, sweep_post: Sweep,
                     path: str | Path) -> Path:
    """
    Plot the post-processed profile and the residual energy (Fig. 5).

    Parameters
    ----------
    spec : DesignSpec
        Plant and constraints.
    raw, post : Profile
        The LP profile and the post-processed one.
    sweep_raw, sweep_post : Sweep
        Their residual energy across the uncertain parameter.
    path : str or Path
        PNG file.

    Returns
    -------
    Path

    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6))
    _force_axes(axes[0], [('LP profile', raw), ('post-processed', post)],
                spec.input_limit)
    axes[0].set_xlabel('time (s)')
    axes[0].set_title('Fig. 5: post-processed profile and residual energy')
    axes[1].plot(sweep_raw.grid, sweep_raw.sqrt_energy, label='LP profile')
    axes[1].plot(sweep_post.grid, sweep_post.sqrt_energy, '--',
                 label='post-processed')
    axes[1].set_xlabel(sweep_raw.parameter)
    axes[1].set_ylabel('sqrt residual energy')
    axes[1].legend()
    axes[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def plot_analysis(analysis: Analysis, directory: str | Path) -> list[str]:
    """
    Draw force, positions, output and energy per maneuver (PNG files).

    Parameters
    ----------
    analysis : shaper_ros.analysis.Analysis
        The analyzed run.
    directory : str or Path
        Where the files go.

    Returns
    -------
    list of str
        The files written.

    """
    plt = _pyplot()
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for m in analysis.maneuvers:
        s = m.series
        fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
        axes[0].step(s['force_t'], s['force'], where='post', lw=0.8)
        axes[0].set_ylabel('force (N)')
        values = ', '.join(f'{k} = {v:g}' for k, v in m.plant_values.items())
        axes[0].set_title(f'maneuver {m.index}: {m.method}, plant {values}')
        for i in range(s['x'].shape[1]):
            axes[1].plot(s['t'], s['x'][:, i], label=f'x{i + 1}')
        axes[1].set_ylabel('position (m)')
        axes[1].legend(fontsize=8)
        axes[2].plot(s['t'], s['y'], label=s['output'])
        for level in (s['bound'], -s['bound']):
            axes[2].axhline(level, color='0.5', ls='--', lw=0.8)
        axes[2].set_ylabel(s['output'])
        axes[3].semilogy(s['t'], np.maximum(s['energy'], 1e-16))
        axes[3].set_ylabel('energy about target (J)')
        axes[3].set_xlabel('time since start (s)')
        for ax in axes:
            ax.axvline(m.final_time, color='k', lw=0.6, alpha=0.5)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        name = out / f'maneuver_{m.index:02d}_{m.method}.png'
        fig.savefig(name, dpi=110)
        plt.close(fig)
        files.append(str(name))
    return files


def plot_range_check(result, path: str | Path) -> Path | None:
    """
    Plot a design's worst case across its uncertainty range.

    Per uncertain parameter: each output's continuous-time peak at the
    plants the range check simulated (points) and its certified bound on
    every interval (steps), as fractions of its limit; below, the residual energy at
    tf the same way.  The samples the design used (``samples_used``: for
    an adaptive minimax those it added too) or the nominal value are
    marked.  Over a box of several parameters, :func:`_plot_box`.

    Parameters
    ----------
    result : DesignResult
        A design whose report has ``range_check`` curves.
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path or None
        None when the report has no curves.

    """
    from .design.minimax import parameter_samples
    report = result.to_dict()
    curves = report.get('range_check', {}).get('curves')
    spec = result.spec
    used = report.get('samples_used') or (
        parameter_samples(spec) if spec.design.method == 'minimax' else [])
    if report.get('range_check', {}).get('box'):
        return _plot_box(result, report['range_check']['box'], used, path)
    if not curves:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(2, len(curves), figsize=(7 * len(curves), 7),
                             squeeze=False)
    for j, cv in enumerate(curves):
        name = cv['parameter']
        marks = sorted({s[name] for s in used}) or [
            spec.plant.parameter(name).nominal]
        edges = np.asarray(cv['edges'])
        top, bottom = axes[0, j], axes[1, j]
        for c in spec.constraints:
            line, = top.plot(cv['points'],
                             np.asarray(cv['peaks'][c.name]) / c.bound, 'o',
                             ms=3, label=f'{c.name}: found')
            top.stairs(np.asarray(cv['upper'][c.name]) / c.bound, edges,
                       baseline=None, color=line.get_color(),
                       label=f'{c.name}: certified bound')
        top.axhline(1.0, color='0.4', ls='--', lw=0.8)
        top.set_ylabel('max over [0, tf] |output| / its limit')
        top.set_title(f'{spec.name}: worst case over {name} in '
                      f'[{cv["low"]:g}, {cv["high"]:g}]'
                      + ('' if cv['certified'] else ' (not certified)'))
        bottom.semilogy(cv['points'], np.maximum(cv['residual_energy'],
                                                 1e-300), 'o', ms=3,
                        label='found')
        bottom.stairs(np.maximum(cv['residual_energy_upper'], 1e-300),
                      edges, baseline=None, label='certified bound')
        bottom.set_ylabel('residual energy at tf (J)')
        bottom.set_xlabel(name)
        for ax in (top, bottom):
            for m in marks:
                ax.axvline(m, color='0.6', lw=0.8, ls=':')
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _plot_box(result, box: dict, used: list, path: str | Path) -> Path:
    """
    Plot the worst case over a box of two or more parameters.

    Over the first two parameters: the plants the range check simulated,
    coloured by the worst output over its limit (left) and the residual
    energy (right); the design's samples as crosses, the worst point
    found as a star.
    """
    plt = _pyplot()
    spec = result.spec
    names = box['parameters']
    pts = np.asarray(box['points'], float).reshape(-1, len(names))
    worst = np.max([np.asarray(box['peaks'][c.name]) / c.bound
                    for c in spec.constraints], axis=0) \
        if spec.constraints else np.zeros(len(pts))
    energy = np.maximum(np.asarray(box['residual_energy']), 1e-300)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5), squeeze=False)
    for ax, values, label in ((axes[0, 0], worst,
                               'max over [0, tf] |output| / its limit'),
                              (axes[0, 1], energy,
                               'residual energy at tf (J)')):
        sc = ax.scatter(pts[:, 0], pts[:, 1], c=values, s=14,
                        cmap='viridis')
        fig.colorbar(sc, ax=ax, label=label)
        if used:
            ax.plot([s[names[0]] for s in used], [s[names[1]] for s in used],
                    'x', color='red', ms=7, label='samples')
        i = int(np.argmax(values))
        ax.plot(pts[i, 0], pts[i, 1], '*', color='white', mec='black',
                ms=14, label=f'worst found {values[i]:.4g}')
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.legend(fontsize=8)
    box_names = ' x '.join(names)
    fig.suptitle(f'{spec.name}: worst case over {box_names}'
                 + ('' if box['certified'] else ' (not certified)'))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
