# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Least total variation at the optimal time (issue 13, items 1, 2, 5).

Each design is smoothed by the package (``design.smoothing: tv``); the
test builds its own condensed LP of the same problem from the builders'
ZOH (terminal state Eq. 9, outputs at the samples Eq. 12 and, for the
continuous convention, at sub-sample points, the robust design's terminal
sensitivity by central differences, the minimax polygons of Eqs. 43-47)
and minimizes ``sum |u(k+1) - u(k)|`` with scipy's linprog.  The delivered
profile's variation must be within 2 % of that least value (and not below
it: it is feasible for the test's LP), and the profile must meet every
limit by the test's own dense simulation, end at the target, and last as
long as the unsmoothed design.
"""

from builders import (chain_matrices, condensed_matrices, DEFLECTION,
                      fine_states, K_HIGH, K_LOW, K_SAMPLES, least_variation,
                      mode_energy_terms, sample_states, second_order, TARGET,
                      terminal_derivative, two_mass, zoh)
import numpy as np
import pytest
import scipy.optimize
import scipy.sparse as sp

from shaper_ros import paper
from shaper_ros.design import design_profile, smoothing, spec_from_dict
from shaper_ros.design import minimax, time_optimal, tv_levels
from shaper_ros.design import tv_lp as smoothing_lp

N_PAPER = 200              # the paper's plant at N = 200 keeps the LPs small
DENSE = 32                 # points per interval of the dense simulation
TV_REL = 0.02              # issue 13: within 2 % of the least variation
# The continuous convention: the design holds the limits 1e-6 of the bound
# inside (README, "Continuous-time limits"), the test's LP holds them as
# far inside at the samples and SUB points per interval.  At the optimal
# time the feasible set shrinks to a point, and the least variation is
# sensitive to the last 1e-6 of the limit: the exact limit at 8 points
# per interval gives 5 % less on the paper's plant, 1e-6 inside at 32 points
# 0.2 % more than the design's; 1e-5 inside is infeasible.
SUB = 32
MARGIN = 1e-6

# The general plant: four masses in a damped chain, the force on
# mass 2, an asymmetric limit on the deflection x2 - x3 and a velocity
# limit on mass 4, N = 400, continuous-time limits.
CHAIN = {
    'name': 'chain4',
    'plant': {'masses': [1.0, 0.8, 0.6, 0.5], 'springs': [4.0, 3.0, 2.0],
              'dampers': [0.05, 0.04, 0.03], 'force_on': 2},
    'move': {'from': [0.0] * 4, 'to': [1.0] * 4},
    'input_limit': 1.0,
    'constraints': [
        {'name': 'deflection', 'output': [0, 1, -1, 0, 0, 0, 0, 0],
         'limit': [-0.05, 0.08]},
        {'name': 'velocity', 'output': [0, 0, 0, 0, 0, 0, 0, 1],
         'limit': 0.3}],
    'design': {'method': 'time_optimal', 'intervals': 400},
}


def case_data(name: str, **design) -> dict:
    """Return the spec data of a test case with design changes."""
    if name == 'chain':
        data = {**CHAIN, 'design': {**CHAIN['design'], **design}}
        return data
    method, limits = {'nonrobust': ('time_optimal', 'samples'),
                      'nonrobust_continuous': ('time_optimal',
                                               'continuous'),
                      'robust': ('robust', 'samples'),
                      'minimax': ('minimax', 'samples')}[name]
    extra = dict(final_time=6.60575, **paper.MINIMAX1) \
        if method == 'minimax' else {}
    return paper.benchmark_data(method, limits=limits, **{
        'intervals': N_PAPER, **extra, 'smoothing': 'tv', **design})


def model(data: dict, values: dict | None = None):
    """Return A, B, the limits and the target of a case, built by hand."""
    p = data['plant']
    springs = list(p['springs'])
    if values:
        springs[0] = values['k1']
    M, C, K = chain_matrices(p['masses'], springs, p.get('dampers', ()))
    D = np.eye(len(p['masses']))[p['force_on'] - 1]
    A, B = second_order(M, C, K, D)
    limits = []
    for c in data['constraints']:
        lim = c['limit']
        lo, up = (lim[0], lim[1]) if isinstance(lim, list) else (-lim, lim)
        limits.append((np.array(c['output'], float), lo, up))
    q = np.array(data['move']['to'], float)
    return A, B, limits, np.r_[q, np.zeros(q.size)]


def reference_variation(data: dict, result) -> float:
    """Return the least total variation at the design's tf (own LP)."""
    tf, N = result.final_time, result.intervals
    u_max = data['input_limit']
    continuous = data['design'].get('limits', 'continuous') == 'continuous'
    sub = SUB if continuous else 1
    method = data['design']['method']
    A, B, limits, target = model(data)
    if method == 'minimax':
        rows, upper = minimax_rows(data, tf, N, result.extra['smoothing'][
            'level'])
        out = least_variation(N, u_max, np.zeros((0, N)), np.zeros(0),
                              rows, upper)
    else:
        extra = None
        if method == 'robust':
            # the terminal state's derivative in k by the five-point
            # central difference (error of order h^4, 1e-12 here): at the
            # optimal time the feasible set is thin, and the least
            # variation moves with the last 1e-8 of these rows
            h = 1e-3

            def terminal(dk):
                return condensed_matrices(tf, N, *two_mass(k=1 + dk),
                                          DEFLECTION)[0]
            extra = (8 * (terminal(h) - terminal(-h))
                     - (terminal(2 * h) - terminal(-2 * h))) / (12 * h)
        out = state_lp(tf, N, A, B, limits, target, u_max, sub,
                       MARGIN if continuous else 0.0, extra,
                       result.profile.values)
    assert out.status == 0, out.message
    return float(np.abs(np.diff(out.x[:N])).sum())


def state_lp(tf, N, A, B, limits, target, u_max, sub, margin, extra=None,
             hint=None):
    """
    Least total variation with the states as variables (sparse rows).

    Variables ``[u (N), x_1 .. x_N (N r), p, q (N - 1 each)]``: ``x_(k+1)
    = G x_k + H u_k`` from rest at 0 (builders.zoh), ``x_N = target``,
    ``u(k+1) - u(k) = p_k - q_k``, cost ``sum p + q``; each limit ``margin``
    of its bound inside at ``t_k + j Ts / sub``, j = 1..sub (``L Phi(tau)
    x_k + L Gamma(tau) u_k``); ``extra u = 0`` (the robust design's
    terminal sensitivity).  ``hint``, a profile, only chooses the rows the
    cutting planes start with.
    """
    r = A.shape[0]
    m = N - 1
    nv = N + N * r + 2 * m
    G, H = zoh(A, B, tf / N)

    def xcol(k):                       # first column of x_k, k >= 1
        return N + (k - 1) * r
    eq_i, eq_j, eq_v, eq_b = [], [], [], []
    row = 0
    for k in range(N):                 # x_(k+1) - G x_k - H u_k = 0
        for a in range(r):
            eq_i += [row] * (2 + (r if k else 0))
            eq_j += [xcol(k + 1) + a, k]
            eq_v += [1.0, -H[a]]
            if k:
                eq_j += list(range(xcol(k), xcol(k) + r))
                eq_v += list(-G[a])
            eq_b.append(0.0)
            row += 1
    for a in range(r):                 # x_N = target
        eq_i.append(row)
        eq_j.append(xcol(N) + a)
        eq_v.append(1.0)
        eq_b.append(target[a])
        row += 1
    for k in range(m):                 # u(k+1) - u(k) - p_k + q_k = 0
        eq_i += [row] * 4
        eq_j += [k + 1, k, N + N * r + k, N + N * r + m + k]
        eq_v += [1.0, -1.0, -1.0, 1.0]
        eq_b.append(0.0)
        row += 1
    A_eq = sp.csr_matrix((eq_v, (eq_i, eq_j)), shape=(row, nv))
    if extra is not None:
        A_eq = sp.vstack([A_eq, sp.csr_matrix(np.hstack(
            [extra, np.zeros((extra.shape[0], nv - N))]))])
        eq_b += [0.0] * extra.shape[0]
    blocks, ub_b = [], []
    k = np.arange(N)
    for L, lo, up in limits:
        inside = margin * max(abs(lo), abs(up))
        for j in range(1, sub + 1):
            Phi, Gam = zoh(A, B, tf / N * j / sub)
            # row k: (L Gamma) u_k + (L Phi) x_k, x_0 = 0
            rows = sp.lil_matrix((N, nv))
            rows[k, k] = L @ Gam
            X = sp.csr_matrix((np.tile(L @ Phi, N - 1),
                               (np.repeat(k[1:], r),
                                (xcol(k[1:])[:, None]
                                 + np.arange(r)[None, :]).ravel())),
                              shape=(N, nv))
            rows = rows.tocsr() + X
            blocks += [rows, -rows]
            ub_b += [np.full(N, up - inside), np.full(N, -lo - inside)]
    A_ub = sp.vstack(blocks).tocsr()
    b_ub = np.concatenate(ub_b)
    bounds = [(-u_max, u_max)] * N + [(None, None)] * (N * r) \
        + [(0, None)] * (2 * m)
    cost = np.r_[np.zeros(N + N * r), np.ones(2 * m)]
    # cutting planes: the rows at the samples and those within 1 % of the
    # bound at ``hint`` (the design's profile: a guess of where the limits
    # bind), then the rows the answer violates, until it violates none
    # (the optimum with every row, in a fraction of the time)
    at_sample = np.zeros((len(limits), sub, 2, N), bool)
    at_sample[:, sub - 1] = True
    active = at_sample.ravel()
    if hint is not None:
        x = np.zeros((N + 1, r))
        for k in range(N):
            x[k + 1] = G @ x[k] + H * hint[k]
        z = np.r_[hint, x[1:].ravel(), np.zeros(2 * m)]
        scale = np.repeat([max(abs(lo), abs(up)) for _, lo, up in limits],
                          2 * sub * N)
        active |= A_ub @ z - b_ub > -1e-2 * scale
    for _ in range(200):
        out = scipy.optimize.linprog(cost, A_ub=A_ub[active],
                                     b_ub=b_ub[active], A_eq=A_eq,
                                     b_eq=np.array(eq_b), bounds=bounds,
                                     method='highs')
        if out.status != 0:
            return out
        v = A_ub @ out.x - b_ub
        peak = (v > 1e-10) & ~active
        if not np.any(peak):
            assert v.max() <= 2e-7         # linprog's tolerance on its rows
            return out
        active = active | peak
    raise AssertionError('the cutting planes did not converge')


def minimax_rows(data: dict, tf: float, N: int, level: float):
    """
    Rows of the minimax problem with F held at ``level`` (samples).

    For each sampled k: ``|x1 - x2| <= level delta`` at the samples and
    every mode's energy polygon ``|a +- b| <= eps`` (Eqs. 43-47).
    """
    eps = paper.MINIMAX1['energy_tolerance']
    kp = paper.MINIMAX1['pseudo_spring']
    delta = data['constraints'][0]['limit']
    rows, upper = [], []
    for k in np.linspace(K_LOW, K_HIGH, K_SAMPLES):
        A, B = two_mass(k=k)
        A_end, T = condensed_matrices(tf, N, A, B, DEFLECTION)
        rows += [T, -T]
        upper += [np.full(2 * N, level * delta)]
        M, K = np.eye(2), np.array([[k, -k], [-k, k]])
        # a and b are affine in u: their rows from the terminal state map
        a_of = np.array([mode_energy_terms(M, K, A_end[:, i], np.zeros(2),
                                           kp)[0] for i in range(N)]).T
        b_of = np.array([mode_energy_terms(M, K, A_end[:, i], np.zeros(2),
                                           kp)[1] for i in range(N)]).T
        _, b_f = mode_energy_terms(M, K, np.r_[TARGET[:2], 0, 0],
                                   np.zeros(2), kp)
        for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            rows.append(sa * a_of + sb * b_of)
            upper.append(eps + sb * b_f)
    return np.vstack(rows), np.concatenate(upper)


@pytest.fixture(scope='module')
def designs():
    """Each case designed with smoothing (tv) and without (none)."""
    out = {}
    for name in ('nonrobust', 'nonrobust_continuous', 'robust', 'minimax',
                 'chain'):
        data = case_data(name)
        out[name] = (data, design_profile(spec_from_dict(data)),
                     design_profile(spec_from_dict(
                         case_data(name, smoothing='none'))))
    return out


CASES = ['nonrobust', 'nonrobust_continuous', 'robust', 'minimax', 'chain']


@pytest.mark.parametrize('name', CASES)
def test_variation_is_the_least_at_that_time(designs, name):
    data, result, plain = designs[name]
    assert result.ok, result.message
    assert result.final_time == pytest.approx(plain.final_time, rel=1e-12)
    tv = float(np.abs(np.diff(result.profile.values)).sum())
    least = reference_variation(data, result)
    assert tv <= least * (1 + TV_REL)
    # not below it either: in the samples convention the design's profile
    # is feasible for the test's LP (to its finite-difference sensitivity
    # rows); in continuous time the two LPs hold the limits at different
    # points
    continuous = data['design'].get('limits', 'continuous') == 'continuous'
    assert tv >= least * (1 - (TV_REL if continuous else 1e-4))
    # and smoothing did something: less than the LP's chattering answer
    tv_lp = float(np.abs(np.diff(result.raw_profile.values)).sum())
    assert tv < tv_lp


@pytest.mark.parametrize('name', CASES)
def test_smoothed_profile_meets_every_limit(designs, name):
    data, result, _ = designs[name]
    u = result.profile.values
    dt = result.sample_time
    u_max = data['input_limit']
    assert np.abs(u).max() <= u_max * (1 + 1e-9)
    continuous = data['design'].get('limits', 'continuous') == 'continuous'
    if data['design']['method'] == 'minimax':
        level = result.extra['smoothing']['level']
        eps = paper.MINIMAX1['energy_tolerance']
        for k in np.linspace(K_LOW, K_HIGH, K_SAMPLES):
            A, B = two_mass(k=k)
            X = sample_states(A, B, u, dt, np.zeros(4))
            assert np.abs(X @ DEFLECTION).max() <= \
                level * 0.15 * (1 + 1e-6)
            K = np.array([[k, -k], [-k, k]])
            a, b = mode_energy_terms(np.eye(2), K, X[-1], TARGET[:2],
                                     paper.MINIMAX1['pseudo_spring'])
            assert np.sqrt(a ** 2 + b ** 2).max() <= eps * (1 + 1e-6)
        return
    A, B, limits, target = model(data)
    _, X, _ = fine_states(A, B, u, dt, np.zeros(A.shape[0]), DENSE)
    seen = X if continuous else X[::DENSE]
    for row, lo, up in limits:
        y = seen @ row
        bound = max(abs(lo), abs(up))
        assert y.max() <= up + 1e-6 * bound
        assert y.min() >= lo - 1e-6 * bound
    assert np.abs(X[-1] - target).max() <= 1e-6
    if data['design']['method'] == 'robust':
        def a_of(k):
            return two_mass(k=k)[0]
        d = terminal_derivative(a_of, B, u, dt, np.zeros(4), 1.0, 1e-5)
        assert np.abs(d).max() <= 1e-5


@pytest.mark.parametrize('name', CASES)
def test_report_gives_variation_and_switches(designs, name):
    data, result, _ = designs[name]
    report = result.to_dict()
    u_max = data['input_limit']
    for key, p in (('_lp', result.raw_profile), ('', result.profile)):
        du = np.abs(np.diff(p.values))
        assert report['total_variation' + key] == pytest.approx(
            du.sum(), rel=1e-12)
        assert report['switches' + key] == int(np.sum(du > 1e-6 * u_max))
    assert report['smoothing']['method'] == 'tv'
    assert 'least total variation' in report['smoothing']['message']
    assert report['switches'] <= report['switches_lp']


@pytest.mark.parametrize('name', ['nonrobust_continuous', 'minimax'])
def test_slack_gives_no_more_variation(designs, name):
    data, result, _ = designs[name]
    slack = 0.02
    loose = design_profile(spec_from_dict(case_data(
        name, smoothing_slack=slack)))
    assert loose.ok, loose.message
    tv = loose.to_dict()['total_variation']
    assert tv <= result.to_dict()['total_variation'] * (1 + 1e-9)
    if data['design']['method'] == 'minimax':
        assert loose.extra['smoothing']['level'] == pytest.approx(
            loose.objective * (1 + slack), rel=1e-12)
        assert loose.final_time == pytest.approx(result.final_time,
                                                 rel=1e-12)
    else:
        assert loose.final_time == pytest.approx(
            result.final_time * (1 + slack), rel=1e-9)
        A, B, limits, target = model(data)
        u = loose.profile.values
        _, X, _ = fine_states(A, B, u, loose.sample_time, np.zeros(4),
                              DENSE)
        assert np.abs(X @ DEFLECTION).max() <= 0.15 * (1 + 1e-6)
        assert np.abs(X[-1] - target).max() <= 1e-6


def test_profile_failing_the_certificate_is_not_delivered(monkeypatch):
    # the smoothed profile is refused: the LP's (certified) one stays
    def refuse(spec, profile, *args):
        return 'deflection exceeds its limit (injected)'
    monkeypatch.setattr(smoothing, 'certify_limits', refuse)
    result = design_profile(spec_from_dict(case_data(
        'nonrobust_continuous')))
    assert result.ok
    assert result.profile is result.raw_profile
    message = result.extra['smoothing']['message']
    assert message.startswith('not delivered') and 'injected' in message
    assert 'smoothing not delivered' in result.message
    report = result.to_dict()
    assert report['total_variation'] == report['total_variation_lp']


@pytest.mark.parametrize('name, module, check', [
    ('nonrobust_continuous', time_optimal, 'certify_limits'),
    ('robust', time_optimal, 'verify_reach'),
    ('minimax', minimax, 'verify_minimax')])
def test_lp_profile_is_checked_where_it_is_delivered(monkeypatch, name,
                                                     module, check):
    # the LP's own profile fails its check (injected): where the smoothed
    # profile (checked by the smoothing) is delivered, that does not
    # matter; where the LP's profile is delivered, the design is not
    # optimal and delivers nothing
    def refuse(what):
        return lambda *args: {'error': 'injected'} \
            if what == 'verify_reach' else 'injected'
    monkeypatch.setattr(module, check, refuse(check))
    smoothed = design_profile(spec_from_dict(case_data(name)))
    assert smoothed.ok, smoothed.message
    assert smoothed.profile is not smoothed.raw_profile
    plain = design_profile(spec_from_dict(case_data(name, smoothing='none')))
    assert plain.status == 'numerical_error' and plain.profile is None
    assert 'failed verification: injected' in plain.message
    if module is time_optimal:
        # with a slack the smoothed profile is longer: the bracket's
        # feasible end rests on the LP's profile, which is checked
        slack = design_profile(spec_from_dict(case_data(
            name, smoothing_slack=0.01)))
        assert slack.status == 'numerical_error' and slack.profile is None
    own = 'verify_minimax' if name == 'minimax' else 'verify_reach'
    monkeypatch.setattr(smoothing, own, refuse(own))
    refused = design_profile(spec_from_dict(case_data(name)))
    assert refused.status == 'numerical_error' and refused.profile is None


@pytest.mark.parametrize('mode', ['coast', 'none'])
def test_other_modes_keep_their_profiles(mode):
    result = design_profile(spec_from_dict(case_data(
        'nonrobust', smoothing=mode)))
    assert result.ok
    report = result.to_dict()
    assert report['smoothing'] == {'method': mode}
    if mode == 'none':
        assert result.profile is result.raw_profile
        assert 'postprocess' not in report
    else:
        assert result.dechattered is not None and 'postprocess' in report


def test_paper_reproduction_keeps_the_coasting_force():
    # Fig. 5 and Table 1 are the coasting post-processing's
    for method in ('time_optimal', 'robust', 'minimax'):
        extra = {'final_time': 6.60575} if method == 'minimax' else {}
        assert paper.benchmark_spec(method, **extra).design.smoothing == \
            'coast'
    assert spec_from_dict(paper.BENCHMARK).design.smoothing == 'tv'


def test_search_over_n_is_smoothed_in_continuous_time():
    # design.sample_time: the search runs over N; the smoothed profile
    # still holds the limits at every time
    data = paper.benchmark_data('time_optimal', limits='continuous',
                                smoothing='tv', sample_time=0.03)
    del data['design']['intervals']
    result = design_profile(spec_from_dict(data))
    assert result.ok, result.message
    assert result.sample_time == pytest.approx(0.03, rel=1e-12)
    assert 'least total variation' in result.extra['smoothing']['message']
    u = result.profile.values
    A, B = two_mass()
    _, X, _ = fine_states(A, B, u, 0.03, np.zeros(4), DENSE)
    assert np.abs(X @ DEFLECTION).max() <= 0.15 * (1 + 1e-6)
    assert np.abs(X[-1] - TARGET).max() <= 1e-6
    report = result.to_dict()
    assert report['total_variation'] < report['total_variation_lp']


def test_smoothing_starts_without_the_slack_rows(monkeypatch):
    # the reach LP with continuous limits starts without the rows whose
    # slacks were basic in the design's final basis (the result is the
    # least variation: test_variation_is_the_least_at_that_time)
    seen = []
    start = smoothing.smoothing_start

    def spy(spec, tv, points, built, *args):
        out = start(spec, tv, points, built, *args)
        every = tv.lp.shape[0] + sum(
            tv.point_rows(spec, tv.limits[n], f * tv.final_time)[0]
            for n, f in points.groups[built:])
        seen.append((every, out.tv.lp.shape[0] + sum(r[0]
                                                     for r in out.rows)))
        return out
    monkeypatch.setattr(smoothing, 'smoothing_start', spy)
    result = design_profile(spec_from_dict(case_data('chain')))
    assert result.ok and 'least total variation' in \
        result.extra['smoothing']['message']
    (every, held), = seen
    assert held < every


@pytest.mark.parametrize('name', ['nonrobust_continuous', 'chain'])
def test_rows_left_out_come_back_where_needed(monkeypatch, name):
    # every droppable row left out: the lazy loop must add back what the
    # smoothed profile needs, so it still meets every limit in continuous
    # time and has the least variation
    monkeypatch.setattr(smoothing_lp, 'held_rows',
                        lambda status, *args: np.zeros(len(status), bool))
    data = case_data(name)
    result = design_profile(spec_from_dict(data))
    assert result.ok, result.message
    assert result.profile is not result.raw_profile
    assert result.extra['smoothing']['lp_solves'] > 1
    A, B, limits, target = model(data)
    u = result.profile.values
    _, X, _ = fine_states(A, B, u, result.sample_time, np.zeros(A.shape[0]),
                          DENSE)
    for row, lo, up in limits:
        bound = max(abs(lo), abs(up))
        assert (X @ row).max() <= up + 1e-6 * bound
        assert (X @ row).min() >= lo - 1e-6 * bound
    tv = float(np.abs(np.diff(u)).sum())
    least = reference_variation(data, result)
    assert least * (1 - TV_REL) <= tv <= least * (1 + TV_REL)


def test_held_differences_make_levels_with_free_ends():
    # runs of RUN (4) or more equal values and the stretches between them
    # are pieces; inside a piece of three or more every difference but the
    # first and the last is held: by hand, pieces [0..4] (a run), [5..9]
    # (chatter), [10..13] (a run at 0.3) and [14..16] (three values, a
    # stretch: nothing inside to hold)
    w = np.array([1, 1, 1, 1, 1, -1, 1, -1, 1, -1, 0.3, 0.3, 0.3, 0.3,
                  -1, -1, -1], float)
    held = tv_levels.held_differences(w)
    assert held.shape == (16,)
    assert np.flatnonzero(held).tolist() == [1, 2, 6, 7, 11]
    assert not tv_levels.held_differences(np.array([1.0, -1.0])).any()
    assert not tv_levels.held_differences(np.ones(2)).any()


def test_level_drift_tells_levels_from_ramps():
    # chatter between 1 and -0.4 averages to the level 0.3 (drift 0);
    # chatter about a ramp from 0 to 0.5 has a moving mean that ramps: at
    # most the ramp's 0.5 over the largest |w|, 1.5, and at least its
    # middle 60 % (the ends of the stretch and of the window left out); a
    # stretch shorter than 2 WINDOW values does not count
    ones = np.ones(10)
    level = np.r_[ones, np.tile([1.0, -0.4], 40), -ones]
    assert tv_levels.level_drift(level) == pytest.approx(0.0, abs=1e-12)
    ramp = np.r_[ones, np.tile([1.0, -1.0], 40)
                 + np.repeat(np.linspace(0.0, 0.5, 40), 2), -ones]
    drift = tv_levels.level_drift(ramp)
    assert drift > tv_levels.LEVEL_DRIFT
    assert 0.6 * 0.5 / 1.5 <= drift <= 0.5 / 1.5
    short = np.r_[ones, np.linspace(-1.0, 1.0, 2 * tv_levels.WINDOW - 1),
                  -ones]
    assert tv_levels.level_drift(short) == 0.0


def test_first_pass_is_not_tried_on_ramping_arcs(monkeypatch):
    # the chain: its least variation ramps on the arcs, where the
    # design chatters about a moving mean: no first pass (it would fail),
    # the smoothing from the design's vertex as before
    seen = []
    first = smoothing._first_pass

    def spy(session, tv, x):
        out = first(session, tv, x)
        seen.append((tv_levels.level_drift(x[tv.inputs]), out))
        return out
    monkeypatch.setattr(smoothing, '_first_pass', spy)
    result = design_profile(spec_from_dict(case_data('chain')))
    assert result.ok and 'least total variation' in \
        result.extra['smoothing']['message']
    (drift, (basis, sol)), = seen
    assert drift > tv_levels.LEVEL_DRIFT
    assert basis is None and sol is None


@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_first_pass_starts_the_paper_designs(monkeypatch, method):
    # the paper's reach designs at N = 500 with continuous limits (the
    # pass starts at FIRST_PASS_VALUES; the continuous search ends at the
    # top of its tolerance, which leaves the smoothing room): the levels
    # of the first pass meet every constraint (the pass is optimal);
    # without the pass (it gives up at once) the smoothing reaches the
    # same variation from the design's vertex; at N_PAPER (below
    # FIRST_PASS_VALUES) there is no pass
    seen = []
    first = smoothing._first_pass

    def spy(*args):
        out = first(*args)
        seen.append(out[1].status)
        return out
    monkeypatch.setattr(smoothing, '_first_pass', spy)
    assert smoothing.FIRST_PASS_VALUES > N_PAPER

    def data(n):
        return paper.benchmark_data(method, intervals=n, limits='continuous',
                                    smoothing='tv')
    design_profile(spec_from_dict(data(N_PAPER)))
    assert seen == []
    result = design_profile(spec_from_dict(data(500)))
    assert seen == ['optimal']
    monkeypatch.setattr(smoothing, 'FIRST_PASS_PIVOTS', 0.0)
    without = design_profile(spec_from_dict(data(500)))
    assert seen[1:] == ['numerical_error']
    assert result.ok and without.ok
    tv = [smoothing.total_variation(r.profile.values)
          for r in (result, without)]
    assert tv[0] == pytest.approx(tv[1], rel=1e-6)
    assert tv[0] < smoothing.total_variation(result.raw_profile.values)
