"""
Plant instances as LP blocks: state variables, dynamics, outputs.

Every plant instance (the nominal plant, the nominal plant with sensitivity
states, or one sampled parameter value) becomes a *block*: state variables
``z_1 .. z_K`` tied to the shared scaled inputs ``w_0 .. w_{K-1}`` (``u =
u_max w``, ``|w| <= 1``) by the exact ZOH recursion ``z_{k+1} = G z_k + H
w_k`` over the intervals of a :class:`~shaper_ros.design.grid.Grid`.
The paper's condensed form (Eqs. 9, 12) puts the dense Toeplitz matrix of
impulse responses in every output row instead; keeping the states makes
the LP sparse and banded (nonzeros grow linearly in N).

The states are in the scaled modal coordinates of
:mod:`~shaper_ros.design.modal`.  Output rows are divided by the limit's
bound, so their bounds are of order one too and the solver's absolute
tolerances are relative to the limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .discrete import zoh, zoh_at
from .grid import Grid
from .lp import LPBuilder
from .modal import (block_model, BlockModel, CLEAN, Coordinates,
                    coordinates, input_scale)

# Breakpoints per segment: states are LP variables only at every SPAN-th
# breakpoint (multiple shooting); the states in between are the node's
# state propagated with the inputs of the segment.  HiGHS factors a basis
# with a chain of N states in time growing like N^2; with nodes every 8
# intervals its warm solves are 5 to 8 times faster, for rows of at most
# 8 more input entries.
SPAN = 8


@dataclass(frozen=True, eq=False)
class Block:
    """
    Where a block's variables sit in the LP, and how its states follow.

    States are variables at the nodes (every ``SPAN``-th breakpoint and the
    last); at breakpoint k the state is ``x_k = Phi[k] z_node + sum_i
    Psi[k, i] w_{base + i}`` with ``node = owner[k]``, ``base =
    nodes[owner[k]]`` (breakpoint 0 is node 0 with z = 0).

    Attributes
    ----------
    model : BlockModel
    steps : dict of int to (G, H)
        Discrete model over an interval of that many samples.
    states : slice
        Columns of the node states z_1 .. z_J (row-major, J x r).
    nodes : ndarray of int, shape (J + 1,)
        Breakpoint of each node, ``nodes[0] = 0``, ``nodes[-1] = K``.
    owner : ndarray of int, shape (K + 1,)
        Node each breakpoint's state is written from (the breakpoint's own
        node for nodes).
    Phi : ndarray, shape (K + 1, r, r)
    Psi : ndarray, shape (K + 1, SPAN, r)
    Phi_in, Psi_in : ndarray
        The same for the nodes, from the previous node (for the dynamics
        rows), shape (J + 1, r, r) and (J + 1, SPAN, r).

    """

    model: BlockModel
    steps: dict
    states: slice
    nodes: np.ndarray
    owner: np.ndarray
    Phi: np.ndarray
    Psi: np.ndarray
    Phi_in: np.ndarray
    Psi_in: np.ndarray

    @property
    def G(self) -> np.ndarray:
        """G over one sample (the uniform grid's)."""
        return self.steps[min(self.steps)][0]

    @property
    def H(self) -> np.ndarray:
        """H over one sample."""
        return self.steps[min(self.steps)][1]

    def node_column(self, j) -> np.ndarray:
        """First column of node j's state (j >= 1)."""
        return self.states.start + (np.asarray(j) - 1) * self.model.r

    def state_terms(self, k: np.ndarray, rows: np.ndarray,
                    weights: np.ndarray, w: slice):
        """
        Triplets of ``weights[p] . x_{k[p]}`` in row ``rows[p]``.

        Parameters
        ----------
        k : ndarray of int, shape (P,)
            Breakpoints.
        rows : ndarray of int, shape (P,)
            Row of each term (numbered from 0).
        weights : ndarray, shape (P, r)
            Row vectors over the state at the breakpoint.
        w : slice
            Input columns.

        Returns
        -------
        i, j, v : ndarray

        """
        r = self.model.r
        node = self.owner[k]
        base = self.nodes[node]
        cz = np.einsum('pa,pab->pb', weights, self.Phi[k])
        cw = np.einsum('pa,pia->pi', weights, self.Psi[k])
        has = node > 0
        i = [np.repeat(rows[has], r)]
        j = [(self.node_column(node[has])[:, None]
              + np.arange(r)[None, :]).ravel()]
        v = [cz[has].ravel()]
        offs = np.arange(SPAN)[None, :]
        live = offs < (k - base)[:, None]
        i.append(np.broadcast_to(rows[:, None], live.shape)[live])
        j.append((w.start + base[:, None] + offs)[live])
        v.append(cw[live])
        return np.concatenate(i), np.concatenate(j), np.concatenate(v)

    def trajectory(self, z: np.ndarray, x0: np.ndarray,
                   w: np.ndarray | None = None) -> np.ndarray:
        """
        Physical states x_0 .. x_K of this block from an LP solution.

        Parameters
        ----------
        z : ndarray
            The LP solution (all columns).
        x0 : ndarray, shape (2n,)
            Physical start state.
        w : ndarray, optional
            The inputs (default: the first K columns of ``z``).

        Returns
        -------
        ndarray, shape (K + 1, 2n)

        """
        K = self.owner.size - 1
        w = z[:K] if w is None else w
        r = self.model.r
        Znode = np.vstack([np.zeros(r), z[self.states].reshape(-1, r)])
        base = self.nodes[self.owner]
        idx = np.clip(base[:, None] + np.arange(SPAN)[None, :], 0, K - 1)
        live = np.arange(SPAN)[None, :] < (np.arange(K + 1) - base)[:, None]
        W = np.where(live, w[idx], 0.0)
        Z = np.einsum('kab,kb->ka', self.Phi, Znode[self.owner]) \
            + np.einsum('kia,ki->ka', self.Psi, W)
        n2 = self.model.coords.S.shape[0]
        return Z[:, :n2] @ self.model.coords.S_inv.T + x0


def _tables(model: BlockModel, grid: Grid, steps: dict):
    """Nodes and the propagation tables of :class:`Block`."""
    K = grid.count
    r = model.r
    nodes = np.r_[np.arange(0, K, SPAN), K]
    J = nodes.size - 1
    owner = np.r_[np.repeat(np.arange(J), np.diff(nodes)), J]
    Phi = np.empty((K + 1, r, r))
    Psi = np.zeros((K + 1, SPAN, r))
    Phi_in = np.empty((J + 1, r, r))
    Psi_in = np.zeros((J + 1, SPAN, r))
    Phi_in[0] = np.eye(r)
    # segments with the same steps share their tables: group them (a
    # uniform grid has one pattern, and a shorter last segment)
    pad = np.zeros((J, SPAN), dtype=int)
    length = np.diff(nodes)
    lane = np.arange(SPAN)[None, :] < length[:, None]
    pad[lane] = grid.steps
    patterns, which = np.unique(pad, axis=0, return_inverse=True)
    for p, key in enumerate(patterns):
        segs = np.nonzero(which.ravel() == p)[0]
        P = np.eye(r)
        cols = np.zeros((SPAN, r))
        seg_P, seg_C = [P], [cols.copy()]
        for i, s in enumerate(key[key > 0]):
            G, H = steps[int(s)]
            P = G @ P
            cols = cols @ G.T
            cols[i] = H
            seg_P.append(P)
            seg_C.append(cols.copy())
        seg_P, seg_C = np.array(seg_P), np.array(seg_C)
        n = seg_P.shape[0] - 1
        at = (nodes[segs][:, None] + np.arange(n)[None, :]).ravel()
        Phi[at] = np.tile(seg_P[:-1], (segs.size, 1, 1))
        Psi[at] = np.tile(seg_C[:-1], (segs.size, 1, 1))
        Phi_in[segs + 1] = seg_P[-1]
        Psi_in[segs + 1] = seg_C[-1]
    Phi[K] = np.eye(r)
    Psi[K] = 0.0
    return nodes, owner, Phi, Psi, Phi_in, Psi_in


def add_block(b: LPBuilder, name: str, model: BlockModel, grid: Grid,
              w: slice) -> Block:
    """Add the node states and dynamics rows of one block."""
    r = model.r
    steps = {int(s): zoh(model.A, model.B, s * grid.sample_time)
             for s in np.unique(grid.steps)}
    nodes, owner, Phi, Psi, Phi_in, Psi_in = _tables(model, grid, steps)
    J = nodes.size - 1
    states = b.add_columns(f'state[{name}]', J * r)
    block = Block(model=model, steps=steps, states=states, nodes=nodes,
                  owner=owner, Phi=Phi, Psi=Psi, Phi_in=Phi_in,
                  Psi_in=Psi_in)
    # rows (j-1)*r + a: z_j - Phi_in[j] z_{j-1} - Psi_in[j] . w = 0
    jj = np.arange(1, J + 1)
    rows = [((jj - 1)[:, None] * r + np.arange(r)[None, :]).ravel()]
    cols = [states.start + rows[0]]
    vals = [np.ones(J * r)]
    prev = jj[jj > 1]
    ii, kk = np.nonzero(np.ones((r, r)))
    P = Phi_in[prev][:, ii, kk]                       # (J', r*r)
    rows.append((((prev - 1) * r)[:, None] + ii[None, :]).ravel())
    cols.append((block.node_column(prev - 1)[:, None] + kk[None, :]).ravel())
    vals.append(-P.ravel())
    base = nodes[jj - 1]
    count = nodes[jj] - base
    for i in range(SPAN):
        sel = count > i
        jsel = jj[sel]
        rows.append((((jsel - 1) * r)[:, None] + np.arange(r)[None, :]
                     ).ravel())
        cols.append(np.repeat(w.start + base[sel] + i, r))
        vals.append(-Psi_in[jsel, i, :].ravel())
    i_all, j_all, v_all = (np.concatenate(rows), np.concatenate(cols),
                           np.concatenate(vals))
    keep = v_all != 0
    b.add_rows(f'dynamics[{name}]', J * r, i_all[keep], j_all[keep],
               v_all[keep], 0.0, 0.0)
    return block


def sample_terms(block: Block, c: np.ndarray, grid: Grid, w: slice,
                 stride: int = 1
                 ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """
    Triplets of the output ``c . z`` at the breakpoints t_1 .. t_K.

    With ``stride`` only at every stride-th breakpoint and the last.

    Returns
    -------
    count : int
        Rows.
    i, j, v : ndarray
        Row (0-based), column, coefficient.

    """
    K = grid.count
    k = np.unique(np.r_[np.arange(stride, K + 1, stride), K])
    i, j, v = block.state_terms(k, np.arange(k.size),
                                np.broadcast_to(c, (k.size, c.size)), w)
    K = k.size
    keep = np.abs(v) > CLEAN * max(1.0, float(np.abs(v).max(initial=0.0)))
    return K, i[keep], j[keep], v[keep]


def point_terms(block: Block, c: np.ndarray, grid: Grid, times: np.ndarray,
                w: slice) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """
    Triplets of the output ``c . z(t)`` at times inside the intervals.

    ``z(t_k + tau) = Phi(tau) z_k + Gamma(tau) w_k`` with z_k written from
    its node.

    Parameters
    ----------
    block : Block
        The plant instance.
    c : ndarray, shape (r,)
        Output row over the block state.
    grid : Grid
        The LP's intervals.
    times : ndarray, shape (P,)
        Times (s) in [0, tf].
    w : slice
        Input columns.

    Returns
    -------
    count, i, j, v
        As :func:`sample_terms`, one row per time.

    """
    k, tau = grid.locate(times)
    P = k.size
    if P == 0:
        return 0, np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    Phi, Gam = zoh_at(block.model.A, block.model.B, tau)
    cz = np.einsum('a,pab->pb', c, Phi)              # (P, r) on x_k
    rows = np.arange(P)
    i, j, v = block.state_terms(k, rows, cz, w)
    i = np.concatenate([i, rows])
    j = np.concatenate([j, w.start + k])
    v = np.concatenate([v, Gam @ c])
    keep = np.abs(v) > CLEAN * max(1.0, float(np.abs(v).max(initial=0.0)))
    return P, i[keep], j[keep], v[keep]


__all__ = ['CLEAN', 'SPAN', 'input_scale', 'Coordinates', 'coordinates',
           'BlockModel', 'block_model', 'Block', 'add_block',
           'sample_terms', 'point_terms']  # modal's names re-exported
