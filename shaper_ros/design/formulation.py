"""
The LPs of the designs, in scaled modal coordinates with states as variables.

Every plant instance (the nominal plant, the nominal plant with sensitivity
states, or one sampled parameter value) becomes a *block*: state variables
``z_1 .. z_N`` tied to the shared scaled inputs ``w_0 .. w_{N-1}`` (``u =
u_max w``, ``|w| <= 1``) by the exact ZOH recursion ``z_{k+1} = G z_k + H
w_k``.  The paper's condensed form (Eqs. 9, 12) puts the dense Toeplitz
matrix of impulse responses in every output row instead; keeping the states
makes the LP sparse and banded (nonzeros grow linearly in N).

Coordinates: ``z = S (x - x_0)`` with the mass-normalized modes of the
block's own plant, modal velocities divided by the mode's frequency (rigid
modes: multiplied by tf/2) and everything divided by the length of the
move, so the entries of G, H and the targets are all of order one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .discrete import sensitivity_system, zoh, zoh_fractions
from .lp import INF, LinearProgram, LPBuilder
from .plant import Plant
from .spec import DesignSpec, OutputLimit

# Entries of the modal A below this fraction of its largest are structural
# zeros lost to rounding; keeping them would couple decoupled modes.
_CLEAN = 1e-12


@dataclass(frozen=True, eq=False)
class Coordinates:
    """
    Scaled modal coordinates ``z = S (x - x_0)`` of one plant instance.

    Attributes
    ----------
    S, S_inv : ndarray, shape (r, r)
    frequencies : ndarray, shape (n,)
        Mode frequencies (rad/s), 0 for rigid modes.
    rigid : ndarray of bool, shape (n,)
    length : float
        Length scale of the move (sqrt(kg) m, modal units).
    time : float
        Time scale of rigid-mode velocities (s).

    """

    S: np.ndarray
    S_inv: np.ndarray
    frequencies: np.ndarray
    rigid: np.ndarray
    length: float
    time: float


def coordinates(plant: Plant, values: Mapping[str, float] | None,
                displacement: np.ndarray, final_time: float) -> Coordinates:
    """
    Return scaled modal coordinates for ``plant`` at parameter ``values``.

    Parameters
    ----------
    plant : Plant
        The plant.
    values : mapping or None
        Parameter values (nominal when None).
    displacement : ndarray, shape (n,)
        Move ``q_f - q_0`` (m), sets the length scale.
    final_time : float
        Maneuver time (s), sets the rigid-mode velocity scale.

    """
    modes = plant.modes(values)
    n = plant.n
    Vinv = modes.shapes.T @ plant.mass          # eta = V^-1 q
    eta_f = Vinv @ displacement
    length = float(np.abs(eta_f).max()) or 1.0
    time = final_time / 2.0
    vel_scale = np.where(modes.rigid, time,
                         1.0 / np.where(modes.rigid, 1.0, modes.frequencies))
    S = np.zeros((2 * n, 2 * n))
    S[:n, :n] = Vinv / length
    S[n:, n:] = (vel_scale[:, None] * Vinv) / length
    S_inv = np.linalg.inv(S)
    return Coordinates(S=S, S_inv=S_inv, frequencies=modes.frequencies,
                       rigid=modes.rigid, length=length, time=time)


@dataclass(frozen=True, eq=False)
class BlockModel:
    """
    A plant instance ready for the LP.

    Attributes
    ----------
    A, B : ndarray
        Continuous model in block coordinates, B per unit w.
    T, T_inv : ndarray
        Block state ``z = T [x - x0, (p dx/dp)...]``.
    coords : Coordinates
        Coordinates of the plant part.
    target : ndarray, shape (r_block,)
        z at the target rest state (sensitivities: 0).
    n_sens : int
        Number of sensitivity groups appended.
    values : dict
        Parameter values of this instance.

    """

    A: np.ndarray
    B: np.ndarray
    T: np.ndarray
    T_inv: np.ndarray
    coords: Coordinates
    target: np.ndarray
    n_sens: int
    values: dict

    @property
    def r(self) -> int:
        """Block state dimension."""
        return self.A.shape[0]


def block_model(spec: DesignSpec, values: Mapping[str, float] | None,
                final_time: float, sensitivities: Sequence[str] = ()
                ) -> BlockModel:
    """
    Build the block model of one plant instance.

    Parameters
    ----------
    spec : DesignSpec
        The design spec (plant, move, input limit).
    values : mapping, optional
        Parameter values (nominal when omitted).
    final_time : float
        Maneuver time (s) (sets scaling only).
    sensitivities : sequence of str
        Parameters whose sensitivity states ``p dx/dp`` are appended
        (Eq. 15); the factor p makes them commensurate with x.

    """
    plant = spec.plant
    vals = plant.values(values)
    disp = spec.move.end - spec.move.start
    co = coordinates(plant, vals, disp, final_time)
    A, B = plant.state_space(vals)
    derivs = [plant.state_space_derivative(p) for p in sensitivities]
    A_aug, B_aug = sensitivity_system(A, B, derivs)
    r = A.shape[0]
    blocks = [co.S] + [co.S * vals[p] for p in sensitivities]
    T = np.zeros((r * len(blocks), r * len(blocks)))
    T_inv = np.zeros_like(T)
    for i, blk in enumerate(blocks):
        sl = slice(i * r, (i + 1) * r)
        T[sl, sl] = blk
        T_inv[sl, sl] = np.linalg.inv(blk)
    Az = T @ A_aug @ T_inv
    Az[np.abs(Az) < _CLEAN * np.abs(Az).max()] = 0.0
    Bz = T @ B_aug * spec.input_limit
    Bz[np.abs(Bz) < _CLEAN * np.abs(Bz).max()] = 0.0
    target = np.zeros(T.shape[0])
    target[:r] = co.S @ np.concatenate([disp, np.zeros(plant.n)])
    target[np.abs(target) < _CLEAN] = 0.0
    return BlockModel(A=Az, B=Bz, T=T, T_inv=T_inv, coords=co,
                      target=target, n_sens=len(sensitivities), values=vals)


@dataclass(frozen=True, eq=False)
class Block:
    """
    Where a block's variables sit in the LP.

    Attributes
    ----------
    model : BlockModel
    G, H : ndarray
        Discrete model over one interval.
    states : slice
        Columns of ``z_1 .. z_N`` (row-major, N x r).

    """

    model: BlockModel
    G: np.ndarray
    H: np.ndarray
    states: slice

    def trajectory(self, z: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """
        Physical states x_0 .. x_N of this block from an LP solution.

        Returns
        -------
        ndarray, shape (N + 1, 2n)

        """
        Z = z[self.states].reshape(-1, self.model.r)
        n2 = self.model.coords.S.shape[0]
        X = Z[:, :n2] @ self.model.coords.S_inv.T + x0
        return np.vstack([x0, X])


def _add_block(b: LPBuilder, name: str, model: BlockModel, N: int,
               dt: float, w: slice) -> Block:
    """Add the state variables and dynamics rows of one block."""
    G, H = zoh(model.A, model.B, dt)
    r = model.r
    states = b.add_columns(f'state[{name}]', N * r)
    s0 = states.start
    # rows k*r + i: z_{k+1,i} - sum_j G_ij z_{k,j} - H_i w_k = 0
    kk = np.arange(N)
    ii, jj = np.nonzero(G)
    rows = [(kk[:, None] * r + np.arange(r)[None, :]).ravel()]
    cols = [s0 + rows[0]]
    vals = [np.ones(N * r)]
    k1 = kk[1:]
    rows.append((k1[:, None] * r + ii[None, :]).ravel())
    cols.append((s0 + (k1[:, None] - 1) * r + jj[None, :]).ravel())
    vals.append(np.tile(-G[ii, jj], N - 1))
    hi = np.nonzero(H)[0]
    rows.append((kk[:, None] * r + hi[None, :]).ravel())
    cols.append((w.start + np.repeat(kk, hi.size)))
    vals.append(np.tile(-H[hi], N))
    b.add_rows(f'dynamics[{name}]', N * r, np.concatenate(rows),
               np.concatenate(cols), np.concatenate(vals), 0.0, 0.0)
    return Block(model=model, G=G, H=H, states=states)


def _output_terms(block: Block, limit: OutputLimit, N: int, dt: float,
                  oversample: int, w: slice):
    """
    Triplets of ``L (x - x_0)`` at every sample (and sub-sample point).

    Returns
    -------
    count : int
        Number of output points (N * oversample).
    i, j, v : ndarray
        Row index (0-based within the output), column, coefficient.

    """
    m = block.model
    r = m.r
    c = np.zeros(r)
    c[:m.coords.S.shape[0]] = limit.row @ m.coords.S_inv
    c[np.abs(c) < _CLEAN * np.abs(c).max()] = 0.0
    s0 = block.states.start
    nzc = np.nonzero(c)[0]
    k = np.arange(N)
    # sample points k = 1..N: row (k-1)*oversample + (oversample-1)
    last = oversample - 1
    rows_i = [((k * oversample + last)[:, None] + 0 * nzc[None, :]).ravel()]
    J = [(s0 + k[:, None] * r + nzc[None, :]).ravel()]
    V = [np.tile(c[nzc], N)]
    if oversample > 1:
        Phi, Gam = zoh_fractions(m.A, m.B, dt, oversample)
        for j in range(oversample - 1):
            cz = c @ Phi[j]          # on z_k (k = 0 is zero: skip)
            cw = c @ Gam[j]          # on w_k
            nz = np.nonzero(np.abs(cz) > _CLEAN * max(1.0, np.abs(cz).max())
                            )[0]
            kk = k[1:]
            rows_i.append(((kk * oversample + j)[:, None]
                           + 0 * nz[None, :]).ravel())
            J.append((s0 + (kk[:, None] - 1) * r + nz[None, :]).ravel())
            V.append(np.tile(cz[nz], N - 1))
            if cw != 0.0:
                rows_i.append(k * oversample + j)
                J.append(w.start + k)
                V.append(np.full(N, cw))
    return (N * oversample, np.concatenate(rows_i), np.concatenate(J),
            np.concatenate(V))


@dataclass(frozen=True, eq=False)
class DesignLP:
    """
    An assembled design LP and how to read its solution.

    Attributes
    ----------
    lp : LinearProgram
    blocks : tuple of Block
    inputs : slice
        Columns of the scaled inputs w.
    scalar : int
        Column of gamma (reach LP) or F (minimax LP).
    intervals : int
    final_time : float
    kind : str
        ``reach`` or ``minimax``.

    """

    lp: LinearProgram
    blocks: tuple[Block, ...]
    inputs: slice
    scalar: int
    intervals: int
    final_time: float
    kind: str

    @property
    def sample_time(self) -> float:
        """Ts = tf / N (s)."""
        return self.final_time / self.intervals


def reach_lp(spec: DesignSpec, final_time: float, intervals: int,
             sensitivities: Sequence[str] = ()) -> DesignLP:
    """
    Build the LP of the time-optimal search: how far can the move go in tf.

    ``max gamma`` subject to the ZOH dynamics of the nominal plant (with
    sensitivity states when given), ``|u| <= u_max``, every output limit at
    every sample, and the terminal condition ``z_N = gamma z_f`` (the
    sensitivity states end at zero).  ``gamma >= 1`` means the full move is
    feasible in ``final_time``; then ``u / gamma`` is a feasible profile
    (the zero trajectory stays within the limits, and the problem is
    linear).  ``gamma = 0`` is always feasible, so this LP never is
    infeasible unless the start violates a limit.

    Parameters
    ----------
    spec : DesignSpec
        The design spec.
    final_time : float
        tf = N Ts (s).
    intervals : int
        N.
    sensitivities : sequence of str
        Parameters of the robust design (Eq. 15).

    Returns
    -------
    DesignLP

    """
    dt = final_time / intervals
    model = block_model(spec, None, final_time, sensitivities)
    b = LPBuilder()
    w = b.add_columns('u', intervals, -1.0, 1.0)
    gamma = b.add_columns('gamma', 1, 0.0, INF, cost=-1.0).start
    block = _add_block(b, 'nominal', model, intervals, dt, w)
    _add_limits(b, spec, block, spec.constraints, intervals, dt, w, 'nominal')
    r = model.r
    end = block.states.start + (intervals - 1) * r
    b.add_rows('terminal', r, np.r_[np.arange(r), np.arange(r)],
               np.r_[end + np.arange(r), np.full(r, gamma)],
               np.r_[np.ones(r), -model.target], 0.0, 0.0)
    return DesignLP(lp=b.build(), blocks=(block,), inputs=w, scalar=gamma,
                    intervals=intervals, final_time=final_time, kind='reach')


def _add_limits(b: LPBuilder, spec: DesignSpec, block: Block,
                limits: Sequence[OutputLimit], N: int, dt: float, w: slice,
                name: str, column: int | None = None,
                objective: bool = False) -> None:
    """
    Add ``lower <= L x <= upper`` rows for each limit.

    With ``column`` (a column index c) the limits widen by ``c * bound``,
    as two one-sided rows each: the relaxation's widening s of the hard
    limits, or with ``objective`` the minimax band ``|L x| <= F bound``
    (Eq. 29) in place of the limits.
    """
    x0 = spec.move.state('start')
    kind = 'objective' if objective else 'output'
    for limit in limits:
        count, i, j, v = _output_terms(block, limit, N, dt,
                                       spec.design.oversample, w)
        offset = float(limit.row @ x0)
        lo, up = (-offset, -offset) if objective else \
            (limit.lower - offset, limit.upper - offset)
        label = f'{kind}[{name}:{limit.name}'
        if column is None:
            b.add_rows(label + ']', count, i, j, v, lo, up)
            continue
        for sign, rlo, rup, tag in ((-1.0, -INF, up, 'upper'),
                                    (1.0, lo, INF, 'lower')):
            b.add_rows(f'{label}:{tag}]', count, np.r_[i, np.arange(count)],
                       np.r_[j, np.full(count, column)],
                       np.r_[v, np.full(count, sign * limit.bound)], rlo, rup)


def minimax_lp(spec: DesignSpec, final_time: float, intervals: int,
               samples: Sequence[Mapping[str, float]],
               relax: bool = False) -> DesignLP:
    """
    Build the minimax LP (Eqs. 28-52) at a fixed final time.

    ``min F`` subject to, for every sampled parameter value: the ZOH
    dynamics of that plant, ``|L_i x| <= F * bound_i`` for the objective
    outputs at every sample (Eq. 29; F is the worst output as a fraction of
    its limit), the hard limits of the other outputs, and the residual-energy
    polygon of every mode at tf (Eqs. 43-47, mass-normalized modes, rigid
    modes with the pseudo-spring kp).  ``|u| <= u_max`` throughout.

    With ``relax`` the LP instead minimizes ``s >= 0``, the relative
    widening of eps and of the hard limits that makes the problem feasible
    (``eps (1 + s)``, ``bound (1 + s)``): an always-feasible LP whose optimum
    ``s > 0`` certifies that the original one is infeasible, and by how
    much.

    Parameters
    ----------
    spec : DesignSpec
        A minimax spec.
    final_time : float
        tf = N Ts (s).
    intervals : int
        N.
    samples : sequence of mapping
        Parameter values of the sampled plants.
    relax : bool
        Build the relaxation instead (see above).

    Returns
    -------
    DesignLP
        ``scalar`` is the column of F (of s with ``relax``).

    """
    dt = final_time / intervals
    b = LPBuilder()
    w = b.add_columns('u', intervals, -1.0, 1.0)
    F = b.add_columns('F', 1, 0.0, INF, cost=0.0 if relax else 1.0).start
    slack = b.add_columns('relax', 1, 0.0, INF, cost=1.0).start if relax \
        else None
    objective = [c for c in spec.constraints if c.objective]
    hard = [c for c in spec.constraints if not c.objective]
    blocks = []
    for s, values in enumerate(samples):
        model = block_model(spec, values, final_time)
        block = _add_block(b, f'sample{s}', model, intervals, dt, w)
        blocks.append(block)
        _add_limits(b, spec, block, hard, intervals, dt, w, f'sample{s}',
                    slack)
        _add_limits(b, spec, block, objective, intervals, dt, w,
                    f'sample{s}', F, objective=True)
        _add_energy_polygon(b, spec, block, intervals, f'sample{s}', slack)
    return DesignLP(lp=b.build(), blocks=tuple(blocks), inputs=w,
                    scalar=F if slack is None else slack,
                    intervals=intervals, final_time=final_time,
                    kind='minimax-relaxed' if relax else 'minimax')


def _add_energy_polygon(b: LPBuilder, spec: DesignSpec, block: Block, N: int,
                        name: str, relax: int | None = None) -> None:
    """
    Residual-energy polygon of every mode at tf (Eqs. 42-47).

    Mode i's residual energy is ``a^2 + b^2`` with ``a = etadot/sqrt 2`` and
    ``b = omega (eta - eta_f)/sqrt 2`` (``omega^2 = kp`` for rigid modes).
    The circle ``sqrt(a^2 + b^2) <= eps`` is replaced by the inscribed
    regular polygon with vertices at radius eps on the axes; for four sides
    this is the paper's ``|a +- b| <= eps``.  With ``relax`` the radius is
    ``eps (1 + s)``.
    """
    opts = spec.design
    co = block.model.coords
    n = co.frequencies.size
    eps = opts.energy_tolerance
    sides = opts.polygon_sides
    phi = (2 * np.arange(sides) + 1) * np.pi / sides
    end = block.states.start + (N - 1) * block.model.r
    target = block.model.target
    ri, ci, vi, upper = [], [], [], []
    row = 0
    for mode in range(n):
        if co.rigid[mode]:
            omega = np.sqrt(opts.pseudo_spring)
            a_per_z = co.length / co.time / np.sqrt(2)
        else:
            omega = co.frequencies[mode]
            a_per_z = co.length * omega / np.sqrt(2)
        b_per_z = co.length * omega / np.sqrt(2)
        for ph in phi:
            # cos(ph) a + sin(ph) b <= eps cos(pi/sides), in sqrt(J): the
            # coefficients stay of order one whatever eps is
            ca = np.cos(ph) * a_per_z
            cb = np.sin(ph) * b_per_z
            ri += [row, row]
            ci += [end + n + mode, end + mode]
            vi += [ca, cb]
            if relax is not None:
                ri.append(row)
                ci.append(relax)
                vi.append(-eps * np.cos(np.pi / sides))
            upper.append(eps * np.cos(np.pi / sides) + cb * target[mode])
            row += 1
    b.add_rows(f'energy[{name}]', row, ri, ci, vi, -INF, np.array(upper))
