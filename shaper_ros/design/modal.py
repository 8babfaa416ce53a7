"""
Scaled modal coordinates of a plant instance, and its model for the LP.

``z = S (x - x_0)`` with the mass-normalized modes of the instance's own
plant, modal velocities divided by the mode's frequency (rigid modes:
multiplied by tf/2) and everything divided by the length of the move, so
the entries of the LP's matrices and targets are all of order one whatever
the units; the input is counted in units of :func:`input_scale`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .discrete import sensitivity_system
from .plant import Plant
from .spec import DesignSpec

# Entries of the modal A below this fraction of its largest are structural
# zeros lost to rounding; keeping them would couple decoupled modes.
CLEAN = 1e-12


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
    # S is block diagonal: invert the blocks (V^-1 = V^T M)
    V = modes.shapes
    S_inv = np.zeros_like(S)
    S_inv[:n, :n] = V * length
    S_inv[n:, n:] = (V / vel_scale[None, :]) * length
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

    def output_row(self, row: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """``row . (x - x0) / scale`` as a row over the block state."""
        c = np.zeros(self.r)
        c[:self.coords.S.shape[0]] = row @ self.coords.S_inv / scale
        c[np.abs(c) < CLEAN * np.abs(c).max()] = 0.0
        return c


def input_scale(spec: DesignSpec, final_time: float) -> float:
    """
    Force (N) of one unit of the LP's input w.

    ``input_limit``, unless it is more than 100 times the force that moves
    the rigid-body modes bang-bang in ``final_time`` (``|eta_f| / (|b|
    (tf/2)^2)``): then that multiple, so the LP's inputs stay of order one
    whatever the limit (a huge limit with w = u / u_max would leave the
    solver's tolerances larger than the forces it uses).
    """
    modes = spec.plant.modes()
    V = modes.shapes[:, modes.rigid]
    eta = V.T @ spec.plant.mass @ (spec.move.end - spec.move.start)
    b = np.abs(V.T @ spec.plant.forcing)
    used = b > 1e-12 * max(float(b.max(initial=0.0)), 1e-300)
    if not used.any():
        return spec.input_limit
    natural = float((np.abs(eta[used]) / b[used]).max()) \
        / (0.5 * final_time) ** 2
    return min(spec.input_limit, 100.0 * natural) if natural > 0 \
        else spec.input_limit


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
    blocks = [(co.S, co.S_inv)] + [(co.S * vals[p], co.S_inv / vals[p])
                                   for p in sensitivities]
    T = np.zeros((r * len(blocks), r * len(blocks)))
    T_inv = np.zeros_like(T)
    for i, (blk, inv) in enumerate(blocks):
        sl = slice(i * r, (i + 1) * r)
        T[sl, sl] = blk
        T_inv[sl, sl] = inv
    Az = T @ A_aug @ T_inv
    Az[np.abs(Az) < CLEAN * np.abs(Az).max()] = 0.0
    Bz = T @ B_aug * input_scale(spec, final_time)
    Bz[np.abs(Bz) < CLEAN * np.abs(Bz).max()] = 0.0
    target = np.zeros(T.shape[0])
    target[:r] = co.S @ np.concatenate([disp, np.zeros(plant.n)])
    target[np.abs(target) < CLEAN] = 0.0
    return BlockModel(A=Az, B=Bz, T=T, T_inv=T_inv, coords=co,
                      target=target, n_sens=len(sensitivities), values=vals)


__all__ = ['CLEAN', 'Coordinates', 'coordinates', 'BlockModel',
           'input_scale', 'block_model']
