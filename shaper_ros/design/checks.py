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
import scipy.linalg

from .continuous import output_bounds
from .discrete import sensitivity_system, simulate_samples, zoh
from .evaluate import profile_states
from .force_profile import Profile
from .modal import block_model
from .plant import rigid_body_time
from .postprocess import Dechattered
from .spec import DesignSpec

# Verification of answers by exact simulation, relative to the move / limit.
VERIFY_TOL = 1e-5
# Continuous-time limits are certified to this fraction of their bound.
CERTIFY_TOL = 1e-6
# Most radians the fastest mode may turn through during the move, and the
# multiple of the rigid-body time taken as the move's length for it.
MAX_PHASE = 1e8
_FIRST_FACTOR = 1.5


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

    Rest positions satisfy K q = 0, so a move displaces only the rigid-body
    modes; the flexible modes start and end at rest, which the input can
    always manage (a mode it does not drive stays at rest).  When the
    rigid modes are undamped and decoupled (C annihilates them, as with
    dampers between masses), they are double integrators of one input:
    ``eta_r'' = b_r u``, so the modal move must be parallel to the modal
    input gains ``b_r``.  Otherwise a Popov-Belevitch-Hautus test on the
    modal state space decides: the move must have no component along a
    left eigenvector the input does not reach.  Both tests compare
    mass-normalized modal quantities, so no unit and no ratio of time
    scales enters them (the Krylov test it replaces lost controllable
    modes when tf was short against the plant's periods).
    """
    plant = spec.plant
    modes = plant.modes()
    V = modes.shapes
    disp = spec.move.end - spec.move.start
    eta = V.T @ plant.mass @ disp            # modal move, sqrt(kg) m
    b = V.T @ plant.forcing                  # modal input gain, 1/sqrt(kg)
    _, C, _ = plant.matrices()
    rigid = modes.rigid
    scale_c = max(np.abs(C).max(initial=0.0), 1e-300)
    decoupled = not np.any(C) or np.abs(C @ V[:, rigid]).max(
        initial=0.0) <= 1e-12 * scale_c * np.abs(V[:, rigid]).max(
            initial=1.0)
    size = float(np.abs(eta).max())
    if decoupled:
        er, br = eta[rigid], b[rigid]
        nb = float(np.linalg.norm(br))
        if nb <= 1e-12 * max(float(np.abs(b).max()), 1e-300):
            miss = float(np.abs(er).max(initial=0.0)) / size
        else:
            miss = float(np.abs(er - (er @ br) / nb ** 2 * br).max()) / size
    else:
        miss = _pbh_miss(spec)
    if miss > 1e-9:
        return ('infeasible: the force cannot reach the target rest state '
                f'{spec.move.end.tolist()} from {spec.move.start.tolist()} '
                '(part of the move is not controllable from the input, '
                'e.g. a mass not connected to the one driven)')
    return ''


def _pbh_miss(spec: DesignSpec) -> float:
    """
    Return the move's largest unreachable component.

    Its component along a left eigenvector the input does not reach,
    relative to the move (scaled modal coordinates).
    """
    model = block_model(spec, None, rigid_body_time(spec))
    A, B, target = model.A, model.B, model.target
    lam, W, _ = scipy.linalg.eig(A, left=True, right=True)
    scale = max(float(np.abs(lam).max()), 1e-300)
    nb = float(np.linalg.norm(B)) or 1.0
    nt = float(np.linalg.norm(target)) or 1.0
    worst = 0.0
    done = np.zeros(lam.size, bool)
    for i in range(lam.size):
        if done[i]:
            continue
        near = np.abs(lam - lam[i]) <= 1e-8 * scale
        done |= near
        # left null space of A - lambda I (covers repeated eigenvalues)
        M = (A - lam[i] * np.eye(A.shape[0])).conj().T
        u, sv, vh = np.linalg.svd(M)
        left = vh[sv <= 1e-8 * max(sv.max(), scale)].conj()
        if not left.size:
            left = W[:, near].conj().T
        gains = left @ B / nb
        proj = left @ target / nt
        # combinations of the eigenvectors the input does not reach
        if left.shape[0] == 1:
            if abs(gains[0]) <= 1e-9:
                worst = max(worst, abs(proj[0]))
            continue
        _, gs, gv = np.linalg.svd(gains[None, :])
        blind = gv[1:] if abs(gs[0]) > 1e-9 else gv
        if blind.size:
            worst = max(worst, float(np.abs(blind.conj() @ proj).max()))
    return worst


def beyond_precision(spec: DesignSpec) -> str:
    """
    Return a message if the move turns the fastest mode too far, else ''.

    Over the move the fastest mode turns through ``omega_max tf`` radians;
    the exact ZOH and the simulations carry a phase error of about 1e-16
    of that, which must stay well below the 1e-6 the limits are certified
    to.  Past MAX_PHASE radians (e.g. a force limit so small that the move
    lasts 1e8 periods) no design can be certified in double precision.
    """
    omega = float(spec.plant.modes().frequencies.max())
    tf = float(spec.design.final_time or 0.0) or \
        _FIRST_FACTOR * rigid_body_time(spec)
    if not np.isfinite(tf) or omega * tf > MAX_PHASE:
        return (f'the move lasts about {tf:.3g} s, '
                f'{omega * tf / (2 * np.pi):.3g} periods of the fastest mode '
                f'({omega:.3g} rad/s): beyond {MAX_PHASE:.0e} radians the '
                'phase of the exact solution is lost to rounding (a larger '
                'input_limit or a shorter move brings it back)')
    return ''


def rate_excess(spec: DesignSpec, profile: Profile) -> str:
    """
    Return a message if the force changes faster than input_rate_limit.

    ``|u(k+1) - u(k)| / Ts`` over the samples and at both ends, where the
    force steps from and to zero; '' if within the limit (or none is set).
    """
    rate = spec.input_rate_limit
    if not rate:
        return ''
    du = np.abs(np.diff(np.r_[0.0, profile.values, 0.0]))
    worst = float(du.max()) / profile.sample_time
    if worst > rate * (1 + 1e-9):
        return (f'force rate {worst:.6g} N/s above input_rate_limit '
                f'{rate:g} N/s')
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
    errors.append(rate_excess(spec, profile))
    out['error'] = '; '.join(e for e in errors if e)
    return out


# Minimax with design.rigid_body: at_rest: the rigid body ends within this
# fraction of the move of the target, its speed times tf likewise.
REST_TOL = 1e-6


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
        X = profile_states(plant, profile, values, x0)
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
        if opts.rigid_body == 'at_rest' and modes.rigid.any():
            # the rigid body at the target at rest: errors relative to the
            # move and to its mean speed
            size = max(float(np.abs(Vinv @ (spec.move.end
                                            - spec.move.start)).max()),
                       1e-300)
            off = max(float(np.abs(eta[modes.rigid]).max()),
                      float(np.abs(etad[modes.rigid]).max())
                      * profile.final_time)
            if off > REST_TOL * size:
                errors.append(f'rigid body not at rest at the target '
                              f'({off / size:.2e} of the move) at {values}')
    if np.abs(profile.values).max() > spec.input_limit * (1 + 1e-9):
        errors.append('force above input_limit')
    errors.append(rate_excess(spec, profile))
    return '; '.join(e for e in errors if e)


def certify_limits(spec: DesignSpec, profile: Profile,
                   samples: Sequence[Mapping[str, float] | None] = (None,),
                   levels: Mapping[str, tuple[float, float]] | None = None
                   ) -> str:
    """
    Check the output limits at every time in [0, tf], exactly.

    The profile is simulated on each plant and every output bounded on
    every interval by :func:`~shaper_ros.design.continuous.output_bounds`
    (a rigorous upper bound of the continuous-time extreme).

    Parameters
    ----------
    spec : DesignSpec
        The design's spec (plant, move, constraints).
    profile : Profile
        The profile to check.
    samples : sequence of mapping or None
        Parameter values of the plants (None: nominal).
    levels : mapping of str to (lower, upper), optional
        Levels in place of a constraint's limits (minimax: +-F bound).

    Returns
    -------
    str
        Each limit exceeded by more than CERTIFY_TOL of its bound, with
        where; '' if none.

    """
    if not spec.constraints:
        return ''
    rows = np.array([c.row for c in spec.constraints])
    bounds = np.array([c.bound for c in spec.constraints])
    x0 = spec.move.state('start')
    errors = []
    # the same signal on its longest step: g times fewer arcs to bound
    held = profile.held()
    g = profile.intervals // held.intervals
    for values in samples:
        A, B = spec.plant.state_space(values)
        X = profile_states(spec.plant, profile, values, x0)[::g]
        lv = np.array([(levels or {}).get(c.name, (c.lower, c.upper))
                       for c in spec.constraints])
        ob = output_bounds(A, B, rows, X, held.values,
                           held.sample_time, 1e-2 * CERTIFY_TOL * bounds,
                           above=lv[:, 1] + CERTIFY_TOL * bounds,
                           below=lv[:, 0] - CERTIFY_TOL * bounds)
        for i, c in enumerate(spec.constraints):
            lo, up = lv[i]
            over_up = ob.upper[:, i] - up
            over_lo = lo - ob.lower[:, i]
            k = int(np.argmax(np.maximum(over_up, over_lo)))
            over = max(over_up[k], over_lo[k])
            if over > CERTIFY_TOL * c.bound:
                where = '' if values is None else f' at {dict(values)}'
                errors.append(f'{c.name} exceeds its limit by {over:.3g} '
                              f'({over / c.bound:.2e} of it) near t = '
                              f'{k * held.sample_time:.6g} s in '
                              f'continuous time{where}')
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
    reasons.append(rate_excess(spec, dech.profile))
    return '; '.join(r for r in reasons if r)


__all__ = ['VERIFY_TOL', 'CERTIFY_TOL', 'MAX_PHASE', 'limits_at_rest',
           'unreachable', 'beyond_precision',
           'rate_excess', 'verify_reach', 'verify_minimax', 'certify_limits',
           'postprocess_refusal']
