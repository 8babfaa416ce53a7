"""
Terminal rows of the minimax LP: residual-energy polygons, rest at the end.

Every mode's residual energy at tf is held inside a polygon inscribed in
its energy circle (the paper's Eqs. 42-47); with ``design.rigid_body:
at_rest`` the rigid-body modes instead end exactly at the target at rest
(:func:`add_rest_rows`).  Their motion does not depend on the uncertain
springs and dampers, so the rows are added once for all the sampled
plants that share them (:func:`same_rigid`).
"""

from __future__ import annotations

import numpy as np

from .blocks import Block
from .lp import INF, LPBuilder
from .spec import DesignSpec


def rigid_rows(block: Block) -> np.ndarray:
    """Return the block-state indices of its rigid modes (pos, vel)."""
    co = block.model.coords
    rigid = np.nonzero(co.rigid)[0]
    return np.r_[rigid, co.frequencies.size + rigid]


def same_rigid(first: Block, other: Block) -> bool:
    """
    Whether two plants' rigid-body motions are the same under every input.

    Their rigid coordinates are the same rows of the state (up to sign),
    their dynamics (A, B rows) alike and decoupled from the other modes:
    then ending one at rest ends the other.
    """
    a, o = rigid_rows(first), rigid_rows(other)
    if a.size != o.size:
        return False
    ma, mo = first.model, other.model
    Sa, So = ma.T[a], mo.T[o]
    sign = np.where(np.einsum('ij,ij->i', Sa, So) < 0, -1.0, 1.0)
    tol = 1e-9 * max(float(np.abs(Sa).max(initial=0.0)), 1e-300)
    coupled = np.delete(mo.A[o], o, axis=1)
    return bool(np.allclose(Sa, sign[:, None] * So, rtol=0, atol=tol)
                and np.allclose(ma.B[a], sign * mo.B[o], rtol=1e-9,
                                atol=1e-12)
                and np.abs(coupled).max(initial=0.0)
                <= 1e-12 * max(np.abs(mo.A).max(), 1e-300))


def add_rest_rows(b: LPBuilder, block: Block, name: str) -> None:
    """Rows ``z_N = z_f`` of the rigid modes: at the target, at rest."""
    rows = rigid_rows(block)
    if rows.size:
        end = int(block.node_column(block.nodes.size - 1))
        target = block.model.target[rows]
        b.add_rows(f'rest[{name}]', rows.size, np.arange(rows.size),
                   end + rows, np.ones(rows.size), target, target)


def add_energy_polygon(b: LPBuilder, spec: DesignSpec, block: Block,
                       name: str, relax: int | None = None,
                       relative: bool = True) -> None:
    """
    Residual-energy polygon of every mode at tf (Eqs. 42-47).

    Mode i's residual energy is ``a^2 + b^2`` with ``a = etadot/sqrt 2`` and
    ``b = omega (eta - eta_f)/sqrt 2`` (``omega^2 = kp`` for rigid modes).
    The circle ``sqrt(a^2 + b^2) <= eps`` is replaced by the inscribed
    regular polygon with vertices at radius eps on the axes; for four sides
    this is the paper's ``|a +- b| <= eps``.  With ``relax`` the radius is
    ``eps (1 + s)`` (``relative``) or ``eps s``.  Rows are in units of eps.
    Rigid modes with ``design.rigid_body: at_rest`` have none.
    """
    opts = spec.design
    co = block.model.coords
    n = co.frequencies.size
    eps = opts.energy_tolerance
    sides = opts.polygon_sides
    phi = (2 * np.arange(sides) + 1) * np.pi / sides
    end = int(block.node_column(block.nodes.size - 1))
    target = block.model.target
    ri, ci, vi, upper = [], [], [], []
    row = 0
    radius = np.cos(np.pi / sides)
    for mode in range(n):
        if co.rigid[mode] and opts.rigid_body == 'at_rest':
            continue
        if co.rigid[mode]:
            omega = np.sqrt(opts.pseudo_spring)
            a_per_z = co.length / co.time / np.sqrt(2)
        else:
            omega = co.frequencies[mode]
            a_per_z = co.length * omega / np.sqrt(2)
        b_per_z = co.length * omega / np.sqrt(2)
        for ph in phi:
            # cos(ph) a + sin(ph) b <= eps cos(pi/sides), divided by eps:
            # the coefficients stay of order one whatever eps is
            ca = np.cos(ph) * a_per_z / eps
            cb = np.sin(ph) * b_per_z / eps
            ri += [row, row]
            ci += [end + n + mode, end + mode]
            vi += [ca, cb]
            if relax is not None:
                ri.append(row)
                ci.append(relax)
                vi.append(-radius)
            upper.append(radius * relative + cb * target[mode])
            row += 1
    if row:
        b.add_rows(f'energy[{name}]', row, ri, ci, vi, -INF,
                   np.array(upper))


__all__ = ['rigid_rows', 'same_rigid', 'add_rest_rows',
           'add_energy_polygon']
