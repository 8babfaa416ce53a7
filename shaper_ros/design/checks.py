"""
Checks of a design's input and answers.

Before any LP: the rest states must hold the limits
(:func:`limits_at_rest`) and the target must be reachable from the input
(:func:`unreachable`).  After: an LP's profile is verified by an exact
simulation that does not use the LP's state variables
(:func:`verify_reach`, :func:`verify_minimax`), and a post-processed
profile replaces the LP's only if it is as good (:func:`postprocess_refusal`).
Each returns a message, empty when all is well.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from .discrete import sensitivity_system, simulate_samples, zoh
from .force_profile import Profile
from .formulation import block_model
from .plant import rigid_body_time
from .postprocess import Dechattered
from .spec import DesignSpec

# Verification of answers by exact simulation, relative to the move / limit.
VERIFY_TOL = 1e-5


def limits_at_rest(spec: DesignSpec) -> str:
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


def unreachable(spec: DesignSpec) -> str:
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


def verify_reach(spec: DesignSpec, profile: Profile,
                 sens: Sequence[str]) -> dict:
    """
    Check a reach-LP profile by exact simulation (not the LP's states).

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    profile : Profile
        The LP's profile, scaled to make the whole move.
    sens : sequence of str
        Parameters whose terminal sensitivity must vanish (robust).

    Returns
    -------
    dict
        ``error``: what fails (terminal state, sensitivity, a limit at a
        sample, the force limit), '' if nothing; ``sensitivity`` (with
        ``sens``): ``max |p dx/dp (tf)|`` relative to the move length.

    """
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
    if term > VERIFY_TOL:
        errors.append(f'terminal state off by {term:.2e} of the move')
    if sens:
        vals = plant.values()
        s = np.concatenate([X[-1, r * (i + 1):r * (i + 2)] * vals[p]
                            for i, p in enumerate(sens)])
        out['sensitivity'] = float(np.abs(s).max()) / length
        if out['sensitivity'] > VERIFY_TOL:
            errors.append(f'terminal sensitivity {out["sensitivity"]:.2e}')
    for c in spec.constraints:
        y = X[:, :r] @ c.row
        over = max(float(y.max() - c.upper), float(c.lower - y.min()))
        if over > VERIFY_TOL * c.bound:
            errors.append(f'{c.name} exceeds its limit by {over:.2e} at a '
                          'sample')
    if np.abs(profile.values).max() > spec.input_limit * (1 + 1e-9):
        errors.append('force above input_limit')
    out['error'] = '; '.join(errors)
    return out


def verify_minimax(spec: DesignSpec, profile: Profile,
                   samples: Sequence[Mapping[str, float]], F: float) -> str:
    """
    Check a minimax profile by exact simulation at every sample.

    Parameters
    ----------
    spec : DesignSpec
        The design's spec.
    profile : Profile
        The minimax LP's profile.
    samples : sequence of mapping
        The sampled parameter values.
    F : float
        The LP's worst objective output as a fraction of its bound.

    Returns
    -------
    str
        What fails (an output above F times its bound or a hard limit, a
        mode's residual energy above eps, the force limit), '' if nothing.

    """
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
            if over > VERIFY_TOL * c.bound:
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


def postprocess_refusal(spec: DesignSpec, dech: Dechattered) -> str:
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


__all__ = ['VERIFY_TOL', 'limits_at_rest', 'unreachable', 'verify_reach',
           'verify_minimax', 'postprocess_refusal']
