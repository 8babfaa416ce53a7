# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Independent models, simulation and LPs shared by the design-core tests.

Everything here is written from the paper and from textbook mechanics, not
from the package: the state-space matrices of the benchmark (paper Eq. 53)
and of chains are typed out by hand, the zero-order hold is the matrix
exponential of the augmented matrix ``[[A, B], [0, 0]]`` (scipy.linalg.expm),
and the paper's condensed LPs (time-optimal, Eqs. 9, 12, 13; minimax,
Eqs. 28-52) are assembled from impulse responses.  Nothing imports
shaper_ros.design.discrete, .evaluate or shaper_ros.bench.paper_method, so
the tests can compare the package against these.
"""

import copy

import numpy as np
import scipy.linalg
import scipy.optimize

# Paper section 6: deflection limit, stiffness range and its five samples.
DELTA = 0.15
K_LOW, K_HIGH, K_SAMPLES = 0.7, 1.3, 5
# k grid of the Table 1 maxima: 121 points over [0.7, 1.3] (step 0.005).
SWEEP_GRID = np.linspace(K_LOW, K_HIGH, 121)
DEFLECTION = np.array([1.0, -1.0, 0.0, 0.0])
TARGET = np.array([1.0, 1.0, 0.0, 0.0])


# -- models written out by hand ------------------------------------------------
def two_mass(m1=1.0, m2=1.0, k=1.0):
    """
    Return A, B of the floating oscillator, paper Eq. 53, by hand.

    State x = [x1, x2, x1dot, x2dot], force on mass 1:
    m1 x1'' = -k x1 + k x2 + u and m2 x2'' = k x1 - k x2.
    """
    A = np.array([[0.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [-k / m1, k / m1, 0.0, 0.0],
                  [k / m2, -k / m2, 0.0, 0.0]])
    B = np.array([0.0, 0.0, 1.0 / m1, 0.0])
    return A, B


def two_mass_eq22(m1=1.0, m2=1.0, k=1.0):
    """
    Return A, B of the paper's hand-derived robust model, Eq. 22.

    Generalized coordinates [x1, x2, s2] with s2 = dx2/dk:
    diag(m1, m2, 1) [x1'', x2'', s2''] + K3 [x1, x2, s2] = [1, 0, 0] u,
    K3 = [[k, -k, 0], [-k, k, 0], [-1/m2, 1/m2, k/m1 + k/m2]].
    State [x1, x2, s2, x1dot, x2dot, s2dot].
    """
    M3 = np.diag([m1, m2, 1.0])
    K3 = np.array([[k, -k, 0.0],
                   [-k, k, 0.0],
                   [-1.0 / m2, 1.0 / m2, k / m1 + k / m2]])
    D3 = np.array([1.0, 0.0, 0.0])
    return second_order(M3, np.zeros((3, 3)), K3, D3)


def chain_matrices(masses, springs, dampers=()):
    """
    Return M, C, K of masses in a line joined to their neighbours, by hand.

    Spring i (1-based) joins masses i and i + 1; so does damper i.
    """
    n = len(masses)
    M = np.diag(np.asarray(masses, float))
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for mat, links in ((K, springs), (C, dampers)):
        for i, value in enumerate(links):
            mat[i, i] += value
            mat[i + 1, i + 1] += value
            mat[i, i + 1] -= value
            mat[i + 1, i] -= value
    return M, C, K


def second_order(M, C, K, D):
    """Return A, B of M q'' + C q' + K q = D u with x = [q, q']."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    B = np.concatenate([np.zeros(n), Minv @ np.asarray(D, float)])
    return A, B


# -- exact zero-order-hold simulation ---------------------------------------
def zoh(A, B, dt):
    """
    Return G = e^(A dt) and H = int_0^dt e^(A s) ds B.

    Both are blocks of expm([[A, B], [0, 0]] dt) (Van Loan).
    """
    r = A.shape[0]
    block = np.zeros((r + 1, r + 1))
    block[:r, :r] = A
    block[:r, r] = B
    E = scipy.linalg.expm(block * dt)
    return E[:r, :r], E[:r, r]


def stamped_states(A, B, x0, t0_ns, force_ns, force_values, eval_ns):
    """
    States at ``eval_ns`` under forces held from their stamps (ns), exactly.

    From ``x0`` at rest time ``t0_ns`` with zero force until the first stamp
    after it; each force acts from its stamp to the next (the send stamps a
    simulator applies them at).  One expm per interval: slow, obvious.
    """
    order = np.argsort(force_ns, kind='stable')
    force_ns = np.asarray(force_ns, dtype=np.int64)[order]
    force_values = np.asarray(force_values, float)[order]
    keep = force_ns > t0_ns
    events = list(zip(force_ns[keep], force_values[keep]))
    x, t, u, i = np.array(x0, float), int(t0_ns), 0.0, 0
    out = []
    for te in np.asarray(eval_ns, dtype=np.int64):
        while i < len(events) and events[i][0] <= te:
            G, H = zoh(A, B, (int(events[i][0]) - t) * 1e-9)
            x = G @ x + H * u
            t, u = int(events[i][0]), float(events[i][1])
            i += 1
        G, H = zoh(A, B, (int(te) - t) * 1e-9)
        x, t = G @ x + H * u, int(te)
        out.append(x)
    return np.array(out)


def sample_states(A, B, u, dt, x0):
    """
    States x_0 .. x_N at the samples of the ZOH input u, shape (N+1, r).

    x_k+1 = G x_k + H u_k, evaluated as a prefix sum by doubling:
    S_k = sum_(j <= k) G^(k-j) d_j with d_0 = G x_0 + H u_0, d_j = H u_j,
    in log2(N) vectorized steps (S_k += G^s S_k-s, s = 1, 2, 4, ...).
    """
    G, H = zoh(A, B, dt)
    u = np.asarray(u, float)
    S = np.outer(u, H)
    S[0] += G @ np.asarray(x0, float)
    P = G
    s = 1
    while s < u.size:
        S[s:] = S[s:] + S[:-s] @ P.T
        P = P @ P
        s *= 2
    return np.vstack([x0, S])


def fine_states(A, B, u, dt, x0, substeps):
    """
    States on a grid of ``substeps`` points per interval.

    Returns
    -------
    t : ndarray, shape (N substeps + 1,)
    X : ndarray, shape (N substeps + 1, r)
        X[k * substeps] is the state at sample k.
    U : ndarray, shape (N substeps + 1,)
        Force acting just after each grid time (u_k on interval k; the
        force of the last interval at t_N).

    """
    u = np.asarray(u, float)
    N = u.size
    r = A.shape[0]
    Xs = sample_states(A, B, u, dt, x0)
    h = dt / substeps
    g, hh = zoh(A, B, h)
    Phi = np.empty((substeps, r, r))
    Gam = np.empty((substeps, r))
    Phi[0], Gam[0] = np.eye(r), np.zeros(r)
    for j in range(1, substeps):
        Phi[j] = g @ Phi[j - 1]
        Gam[j] = g @ Gam[j - 1] + hh
    # point j of interval k: Phi_j x_k + Gam_j u_k
    inner = (np.einsum('jab,kb->kja', Phi, Xs[:-1])
             + u[:, None, None] * Gam[None, :, :])
    X = np.vstack([inner.reshape(N * substeps, r), Xs[-1:]])
    t = np.arange(N * substeps + 1) * h
    U = np.concatenate([np.repeat(u, substeps), u[-1:]])
    return t, X, U


def mechanical_energy(X, M, K, q_ref=None):
    """Kinetic plus spring energy 1/2 v'Mv + 1/2 (q-q_ref)'K(q-q_ref) (J)."""
    n = M.shape[0]
    q = X[..., :n] - (0.0 if q_ref is None else q_ref)
    v = X[..., n:]
    return 0.5 * (np.einsum('...i,ij,...j->...', v, M, v)
                  + np.einsum('...i,ij,...j->...', q, K, q))


def benchmark_sweep(u, dt, ks, substeps=16):
    """
    Table 1's figures of a profile across k, by independent simulation.

    Returns
    -------
    sqrt_energy : ndarray
        sqrt(E(tf)) per k, E = 1/2 v'Mv + 1/2 (q - qf)'K(k)(q - qf).
    max_deflection : ndarray
        max |x1 - x2| over [0, tf] per k (grid of ``substeps`` per
        interval).

    """
    M = np.eye(2)
    out_e, out_d = [], []
    for k in ks:
        A, B = two_mass(k=k)
        _, X, _ = fine_states(A, B, u, dt, np.zeros(4), substeps)
        K = np.array([[k, -k], [-k, k]])
        out_e.append(np.sqrt(mechanical_energy(X[-1], M, K, TARGET[:2])))
        out_d.append(np.abs(X @ DEFLECTION).max())
    return np.array(out_e), np.array(out_d)


def terminal_derivative(A_of, B, u, dt, x0, theta, h):
    """Central difference d x(tf) / d theta of a profile (plant A_of(theta))."""
    plus = sample_states(A_of(theta + h), B, u, dt, x0)[-1]
    minus = sample_states(A_of(theta - h), B, u, dt, x0)[-1]
    return (plus - minus) / (2.0 * h)


# -- the paper's condensed LP (Eqs. 9, 12, 13) ---------------------------------
def condensed_matrices(final_time, intervals, A, B, L):
    """
    Return the paper's condensed constraint matrices at one final time.

    ``A_eq`` (r x N) is Eq. 9's ``[G^(N-1)H ... GH H]`` and ``T`` (N x N)
    Eq. 12's lower-triangular Toeplitz matrix of the impulse response
    ``L G^j H``: row k is the output at sample k + 1.
    """
    N = intervals
    G, H = zoh(A, B, final_time / N)
    resp = np.empty((N, A.shape[0]))          # G^j H, j = 0..N-1
    resp[0] = H
    for j in range(1, N):
        resp[j] = G @ resp[j - 1]
    A_eq = resp[::-1].T                        # column i: G^(N-1-i) H
    T = scipy.linalg.toeplitz(resp @ L, np.zeros(N))  # T[k, i] = L G^(k-i) H
    return A_eq, T


def condensed_feasible(final_time, intervals, A, B, target, L, delta,
                       terminal_rows=None):
    """
    Solve the paper's feasibility LP at one final time with linprog.

    Terminal equality Eq. 9 ``[G^(N-1)H ... GH H] u = x_f`` (rest start at
    the origin), output inequalities Eq. 12 ``|T u| <= delta`` (outputs at
    the samples 1..N), and |u| <= 1 (Eq. 13); zero cost.

    Parameters
    ----------
    final_time : float
        N Ts (s).
    intervals : int
        N.
    A, B : ndarray
        Continuous model (state starts at 0).
    target : ndarray
        Required terminal state.
    L : ndarray
        Output row.
    delta : float
        Output limit.
    terminal_rows : sequence of int, optional
        Rows of the state constrained at tf (default: all).

    Returns
    -------
    scipy.optimize.OptimizeResult
        status 0: feasible (x is a profile), 2: infeasible.

    """
    N = intervals
    A_eq, T = condensed_matrices(final_time, N, A, B, L)
    b_eq = np.asarray(target, float)
    if terminal_rows is not None:
        A_eq, b_eq = A_eq[list(terminal_rows)], b_eq[list(terminal_rows)]
    return scipy.optimize.linprog(
        np.zeros(N), A_ub=np.vstack([T, -T]), b_ub=np.full(2 * N, delta),
        A_eq=A_eq, b_eq=b_eq, bounds=(-1.0, 1.0), method='highs')


def bisect_final_time(feasible, lo, hi, rel_tol):
    """
    Bisection on tf as the paper does (section 3): return [lo, hi].

    ``feasible(tf)`` must be False at lo and True at hi.
    """
    assert not feasible(lo) and feasible(hi)
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


# -- the paper's condensed minimax LP (Eqs. 28-52) ---------------------------
def condensed_minimax(final_time, intervals, ks, eps, pseudo_spring,
                      L=DEFLECTION, target=TARGET, corners_on_axes=True):
    """
    Solve the paper's condensed minimax LP for the benchmark with linprog.

    Variables ``[u_1 .. u_N, F]``, cost F (Eq. 28).  For every sampled
    stiffness k: ``-F <= L x(k + 1) <= F`` at the samples 1..N through
    Eq. 12's Toeplitz matrix (Eqs. 29-33), and the residual energy of each
    decoupled mode inside the paper's 4-sided polygon (Eqs. 43-51):
    ``|a + b| <= eps`` and ``|a - b| <= eps`` with ``a = etadot / sqrt 2``,
    ``b = omega (eta - eta_f) / sqrt 2`` (Eq. 46's rows), i.e. the square
    inscribed in the circle ``a^2 + b^2 = eps^2`` with its corners on the
    axes (Fig. 2).  Modes from scipy.linalg.eigh(K, M), mass-normalized
    (``V'MV = I``), rigid mode with ``omega^2 = kp`` (Eq. 42a).
    ``|u| <= 1`` (Eq. 13); the state starts at rest at the origin.

    Parameters
    ----------
    final_time : float
        N Ts (s).
    intervals : int
        N.
    ks : sequence of float
        Sampled stiffnesses.
    eps : float
        Residual-energy tolerance (sqrt J).
    pseudo_spring : float
        kp of the rigid mode.
    L : ndarray
        Output row (default the deflection x1 - x2).
    target : ndarray
        Rest state at tf.
    corners_on_axes : bool
        False replaces the paper's polygon by the square circumscribing
        the circle, ``|a| <= eps`` and ``|b| <= eps`` (another reading of
        Fig. 2, for the tests that rule it out).

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``fun`` is F, the worst sampled |L x| (m); ``x[:-1]`` the profile.

    """
    N = intervals
    M = np.eye(2)
    rows, upper = [], []
    for k in ks:
        A, B = two_mass(k=k)
        A_end, T = condensed_matrices(final_time, N, A, B, L)
        for sign in (1.0, -1.0):                     # Eqs. 32a, 32b
            rows.append(np.hstack([sign * T, -np.ones((N, 1))]))
            upper.append(np.zeros(N))
        lam, V = scipy.linalg.eigh(np.array([[k, -k], [-k, k]]), M)
        stiff = np.where(lam <= 1e-9 * lam.max(), pseudo_spring, lam)
        W = V.T @ M                                  # eta = V' M q
        for i in range(2):
            w = np.sqrt(stiff[i] / 2.0)
            a = W[i] @ A_end[2:] / np.sqrt(2.0)      # per unit u
            b = w * (W[i] @ A_end[:2])
            b_f = w * (W[i] @ target[:2])
            signs = ((1, 1), (1, -1), (-1, 1), (-1, -1)) if corners_on_axes \
                else ((1, 0), (-1, 0), (0, 1), (0, -1))
            for sa, sb in signs:
                rows.append(np.r_[sa * a + sb * b, 0.0][None, :])
                upper.append([eps + sb * b_f])       # Eq. 47
    cost = np.r_[np.zeros(N), 1.0]
    return scipy.optimize.linprog(
        cost, A_ub=np.vstack(rows), b_ub=np.concatenate(upper),
        bounds=[(-1.0, 1.0)] * N + [(0.0, None)], method='highs')


# -- analytic time-optimal bang-bang ------------------------------------------
def bang_bang_final_state(times, A, B, x0, first_sign=1.0):
    """Propagate u = +-1 switching at ``times`` (last entry tf) exactly."""
    x = np.asarray(x0, float)
    t_prev = 0.0
    sign = first_sign
    for t in times:
        G, H = zoh(A, B, t - t_prev)
        x = G @ x + H * sign
        sign = -sign
        t_prev = t
    return x


def unconstrained_time_optimal(guess=(1.0, 2.1, 3.2, 4.2)):
    """
    Solve the rest-to-rest bang-bang move 0 -> 1 of the benchmark.

    Three switches (+, -, +, -) and tf: four unknowns, four terminal
    conditions x(tf) = [1, 1, 0, 0].  Returns (t1, t2, t3, tf).
    """
    A, B = two_mass()

    def residual(p):
        return bang_bang_final_state(p, A, B, np.zeros(4)) - TARGET

    sol, info, ier, msg = scipy.optimize.fsolve(residual, guess, xtol=1e-13,
                                                full_output=True)
    assert ier == 1, msg
    assert np.abs(residual(sol)).max() < 1e-10
    return sol


def minimax_modes_lp(final_time, intervals, ks, delta, eps=None,
                     rigid='at_rest', pseudo_spring=0.7, L=DEFLECTION,
                     target=TARGET):
    """
    Condensed LP of the minimax modes for the benchmark, with linprog.

    Variables ``[u_1 .. u_N, e]``.  For every sampled stiffness k:
    ``|L x(j)| <= delta`` at the samples 1..N (Eq. 12's Toeplitz rows), and
    the residual energy of the flexible mode inside the paper's polygon
    ``|a +- b| <= e`` (Eqs. 43-47); the rigid-body mode either ends at the
    target at rest (``rigid='at_rest'``: ``eta = eta_f``, ``etadot = 0``,
    rows for every k) or sits in the polygon with ``omega^2 = kp``
    (``'pseudo_spring'``).  ``|u| <= 1``, rest start at the origin.

    Parameters
    ----------
    final_time : float
        N Ts (s).
    intervals : int
        N.
    ks : sequence of float
        Sampled stiffnesses.
    delta : float
        Bound of |L x| (m).
    eps : float or None
        Given eps (feasibility LP, e fixed, zero cost); None: minimize e.
    rigid : str
        ``at_rest`` or ``pseudo_spring``.
    pseudo_spring : float
        kp of the rigid mode.
    L, target : ndarray
        Output row and rest state at tf.

    Returns
    -------
    scipy.optimize.OptimizeResult
        status 0 feasible (``fun`` the least e when ``eps`` is None), 2
        infeasible.

    """
    N = intervals
    M = np.eye(2)
    rows, upper, eq_rows, eq_rhs = [], [], [], []
    for k in ks:
        A, B = two_mass(k=k)
        A_end, T = condensed_matrices(final_time, N, A, B, L)
        for sign in (1.0, -1.0):
            rows.append(np.hstack([sign * T, np.zeros((N, 1))]))
            upper.append(np.full(N, delta))
        lam, V = scipy.linalg.eigh(np.array([[k, -k], [-k, k]]), M)
        rigid_mode = lam <= 1e-9 * lam.max()
        W = V.T @ M
        for i in range(2):
            if rigid_mode[i] and rigid == 'at_rest':
                eq_rows += [np.r_[W[i] @ A_end[:2], 0.0],
                            np.r_[W[i] @ A_end[2:], 0.0]]
                eq_rhs += [W[i] @ target[:2], 0.0]
                continue
            w = np.sqrt((pseudo_spring if rigid_mode[i] else lam[i]) / 2.0)
            a = W[i] @ A_end[2:] / np.sqrt(2.0)
            b = w * (W[i] @ A_end[:2])
            b_f = w * (W[i] @ target[:2])
            for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                rows.append(np.r_[sa * a + sb * b, -1.0][None, :])
                upper.append([sb * b_f])
    e_bounds = (0.0, None) if eps is None else (eps, eps)
    return scipy.optimize.linprog(
        np.r_[np.zeros(N), 1.0 if eps is None else 0.0],
        A_ub=np.vstack(rows), b_ub=np.concatenate(upper),
        A_eq=np.array(eq_rows) if eq_rows else None,
        b_eq=np.array(eq_rhs) if eq_rhs else None,
        bounds=[(-1.0, 1.0)] * N + [e_bounds], method='highs')


# -- mode energies for the minimax checks -----------------------------------------
def mode_energy_terms(M, K, state, q_target, pseudo_spring):
    """
    Return the paper's Eq. 43 coordinates (a, b) of every mode at a state.

    Modes from scipy.linalg.eigh(K, M) (mass-normalized, V'MV = I);
    a = etadot / sqrt 2, b = omega (eta - eta_f) / sqrt 2 with omega^2 = kp
    on rigid-body modes (Eq. 42a).  Mode energy is a^2 + b^2.
    """
    n = M.shape[0]
    lam, V = scipy.linalg.eigh(K, M)
    rigid = lam <= 1e-9 * np.abs(lam).max()
    stiff = np.where(rigid, pseudo_spring, lam)
    eta = V.T @ M @ (state[:n] - q_target)
    etad = V.T @ M @ state[n:]
    return etad / np.sqrt(2.0), np.sqrt(stiff) * eta / np.sqrt(2.0)


# -- plain-data specs -------------------------------------------------------
def set_path(data, path, value):
    """
    Return a deep copy of ``data`` with ``path`` set (or deleted).

    ``path`` is a tuple of keys and indices; ``value`` DELETE removes it.
    """
    out = copy.deepcopy(data)
    node = out
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


DELETE = object()


# -- outputs between the samples, and the least total variation ---------------
def output_matrix(final_time, intervals, A, B, L, substeps=1):
    """
    Return the outputs ``L x`` at ``t_k + j Ts / substeps`` as rows over u.

    Row ``k substeps + j - 1`` (k = 0..N-1, j = 1..substeps) is the output
    at ``t_k + j Ts / substeps`` from rest at 0: ``L Phi(tau) x_k + L
    Gamma(tau) u_k`` with ``x_k = sum_(i<k) G^(k-1-i) H u_i``; j =
    substeps is the sample k + 1 (Eq. 12's rows).
    """
    N = intervals
    dt = final_time / N
    G, H = zoh(A, B, dt)
    resp = np.empty((N, A.shape[0]))          # G^m H
    resp[0] = H
    for m in range(1, N):
        resp[m] = G @ resp[m - 1]
    out = np.empty((N, substeps, N))
    for j in range(1, substeps + 1):
        Phi, Gam = zoh(A, B, dt * j / substeps)
        h = resp @ (L @ Phi)                   # L Phi G^m H
        T = scipy.linalg.toeplitz(np.r_[0.0, h[:-1]], np.zeros(N))
        T[np.arange(N), np.arange(N)] = L @ Gam
        out[:, j - 1, :] = T
    return out.reshape(N * substeps, N)


def least_variation(N, u_max, A_eq, b_eq, A_ub=None, b_ub=None,
                    rate_step=None, feasibility=False):
    """
    Minimize ``sum |u(k+1) - u(k)|`` with linprog (or test feasibility).

    Variables ``[u (N), p (N-1), q (N-1)]`` with ``u(k+1) - u(k) = p_k -
    q_k``, ``p, q >= 0``, cost ``sum p + q``; ``|u| <= u_max``; ``A_eq u =
    b_eq``, ``A_ub u <= b_ub``; with ``rate_step`` also ``|u(k+1) - u(k)|
    <= rate_step`` and ``|u(0)|, |u(N-1)| <= rate_step`` (the force steps
    from and to zero).  ``feasibility``: zero cost.
    """
    m = N - 1
    D = np.diff(np.eye(N), axis=0)             # (u(k+1) - u(k)) rows
    eq = [np.hstack([A_eq, np.zeros((A_eq.shape[0], 2 * m))]),
          np.hstack([D, -np.eye(m), np.eye(m)])]
    beq = [b_eq, np.zeros(m)]
    ub, bub = [], []
    if A_ub is not None:
        ub.append(np.hstack([A_ub, np.zeros((A_ub.shape[0], 2 * m))]))
        bub.append(b_ub)
    bounds = [(-u_max, u_max)] * N + [(0, None)] * (2 * m)
    if rate_step is not None:
        ub.append(np.hstack([np.vstack([D, -D]), np.zeros((2 * m, 2 * m))]))
        bub.append(np.full(2 * m, rate_step))
        for k in (0, N - 1):
            bounds[k] = (max(-u_max, -rate_step), min(u_max, rate_step))
    cost = np.r_[np.zeros(N), np.zeros(2 * m) if feasibility
                 else np.ones(2 * m)]
    return scipy.optimize.linprog(
        cost, A_ub=np.vstack(ub) if ub else None,
        b_ub=np.concatenate(bub) if bub else None, A_eq=np.vstack(eq),
        b_eq=np.concatenate(beq), bounds=bounds, method='highs')


def chain_sweep(plant, rows, target, u, dt, points, substeps=16):
    """
    Peaks of outputs over [0, tf] and E(tf) of a chain plant, per point.

    Parameters
    ----------
    plant : dict
        A spec's chain ``plant`` section (masses, springs, dampers,
        force_on).
    rows : array, shape (p, 2n)
        Output rows.
    target : array, shape (n,)
        Rest position at tf (m).
    u, dt :
        The profile: force held on each interval (N), Ts (s).
    points : list of dict
        Parameter values ``{'k2': .., 'c1': ..}`` overriding the chain's.
    substeps : int
        Points per interval of the dense evaluation.

    Returns
    -------
    peaks : ndarray, shape (P, p)
    energy : ndarray, shape (P,)

    """
    n = len(plant['masses'])
    D = np.eye(n)[plant.get('force_on', 1) - 1]
    rows = np.atleast_2d(np.asarray(rows, float))
    peaks, energy = [], []
    for point in points:
        springs = list(plant.get('springs', []))
        dampers = list(plant.get('dampers', []))
        for name, value in point.items():
            links = springs if name[0] == 'k' else dampers
            links[int(name[1:]) - 1] = value
        M, C, K = chain_matrices(plant['masses'], springs, dampers)
        A, B = second_order(M, C, K, D)
        _, X, _ = fine_states(A, B, u, dt, np.zeros(2 * n), substeps)
        peaks.append(np.abs(X @ rows.T).max(axis=0))
        energy.append(mechanical_energy(X[-1], M, K, np.asarray(target)))
    return np.array(peaks), np.array(energy)
