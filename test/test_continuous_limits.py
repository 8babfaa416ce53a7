# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Limits held in continuous time (issue 9, items 1 and 5).

The bound of shaper_ros.design.continuous is compared with an independent
evaluation written here: the exact solution on a dense grid of each
interval (scipy's expm of the augmented matrix, builders.fine_states)
refined around its maximum by golden-section search on the exact state at
any time; for the undamped two-mass deflection, with the closed form of a
sinusoid about its particular value.  The designs are then simulated the
same way: their outputs stay within the limits at every time (to 1e-6 of
the limit), where the paper's sample convention exceeds them between the
samples.  A design whose certificate fails is never ``optimal``.
"""

from builders import (chain_matrices, DEFLECTION, fine_states,
                      sample_states, second_order, two_mass, zoh)
import numpy as np
import pytest
import scipy.linalg

from shaper_ros import paper
from shaper_ros.design import (design_profile, lazy, output_bounds,
                               parameter_samples, spec_from_dict)
from shaper_ros.design import interval_model as interval_model_module
from shaper_ros.design import time_optimal
from shaper_ros.design.checks import certify_limits
from shaper_ros.design.continuous import output_bounds_batch
from shaper_ros.design.cubic import cubic_extrema
from shaper_ros.design.interval_model import interval_model
from shaper_ros.nodes.worker import run_design

REL = 1e-6                 # the certificate's tolerance (of the limit)


def exact_state(A, B, x, u, tau):
    """State tau after x under the held input u (expm, Van Loan)."""
    r = A.shape[0]
    M = np.zeros((r + 1, r + 1))
    M[:r, :r], M[:r, r] = A, B
    E = scipy.linalg.expm(M * tau)
    return E[:r, :r] @ x + E[:r, r] * u


def dense_extremes(A, B, row, u, dt, x0, substeps=400):
    """
    Return the max and min of row . x on every interval.

    A dense grid, then golden section on the exact solution around the
    grid's best point.
    """
    N = u.size
    _, X, _ = fine_states(A, B, u, dt, x0, substeps)
    Y = (X @ row)[:-1].reshape(N, substeps)
    Y = np.concatenate([Y, (X[substeps::substeps] @ row)[:, None]], axis=1)
    Xs = sample_states(A, B, u, dt, x0)
    out = []
    h = dt / substeps
    for sign in (1.0, -1.0):
        best = (sign * Y).max(axis=1)
        for k in np.argsort(-best)[:3]:        # the intervals that matter
            j = int(np.argmax(sign * Y[k]))
            a, b = max(0.0, (j - 1) * h), min(dt, (j + 1) * h)
            f = (lambda t: -sign * row @ exact_state(A, B, Xs[k], u[k], t))
            g = (np.sqrt(5) - 1) / 2
            c, d = b - g * (b - a), a + g * (b - a)
            for _ in range(60):
                if f(c) < f(d):
                    b, d = d, c
                    c = b - g * (b - a)
                else:
                    a, c = c, d
                    d = a + g * (b - a)
            best[k] = max(best[k], -f(0.5 * (a + b)))
        out.append(sign * best)
    return out[0], out[1]


def random_profile(rng, N):
    """Bang-bang pieces, a smooth piece and noise: a ZOH force."""
    t = np.linspace(0, 1, N)
    u = np.sign(np.sin(2 * np.pi * rng.uniform(1, 4) * t + rng.uniform(0, 6)))
    u[N // 3:N // 2] = np.cos(7 * t[N // 3:N // 2])
    return u + 0.3 * rng.standard_normal(N)


@pytest.mark.parametrize('seed', range(6))
@pytest.mark.parametrize('turn', [0.02, 0.3, 3.0, 40.0])
def test_bounds_contain_and_meet_the_exact_extremes(seed, turn):
    # turn: radians the fastest mode turns per interval
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    masses = rng.uniform(0.2, 3.0, n)
    springs = rng.uniform(0.5, 20.0, n - 1)
    dampers = rng.uniform(0.0, 0.3, n - 1) * (seed % 2)
    M, C, K = chain_matrices(masses, springs, dampers)
    A, B = second_order(M, C, K, np.eye(n)[0])
    omega = np.abs(np.linalg.eigvals(A)).max()
    dt = turn / omega
    N = 40
    u = random_profile(rng, N)
    x0 = rng.standard_normal(2 * n) * 0.1
    rows = rng.standard_normal((2, 2 * n))
    X = sample_states(A, B, u, dt, x0)
    scale = np.abs(X @ rows.T).max(axis=0)
    ob = output_bounds(A, B, rows, X, u, dt, 1e-9 * scale)
    for i, row in enumerate(rows):
        top, bottom = dense_extremes(A, B, row, u, dt, x0,
                                     substeps=max(64, int(40 * turn)))
        # bounds, on every interval
        assert np.all(ob.upper[:, i] >= top - 1e-12 * scale[i])
        assert np.all(ob.lower[:, i] <= bottom + 1e-12 * scale[i])
        # and tight at the extremes of the whole trajectory
        assert ob.upper[:, i].max() == pytest.approx(top.max(),
                                                     abs=1e-8 * scale[i])
        assert ob.lower[:, i].min() == pytest.approx(bottom.min(),
                                                     abs=1e-8 * scale[i])


def test_seeds_at_the_ends_of_a_run_get_two_more():
    # unit intervals; points in 2, 4, ..., 10 (one run: every other
    # interval) and in 15 (a run of its own): the intervals less than
    # RUN_ENDS = 4 from a run's first or last get points at 1/4 and 3/4
    # (worked by hand)
    assert (lazy.RUN_ENDS, lazy.RUN_STEP) == (4, 2)
    times = np.array([2.5, 4.5, 6.5, 8.5, 10.5, 15.6])
    out = lazy._run_ends(times, np.arange(21.0))
    ends = [2, 4, 8, 10, 15]
    expected = np.sort(np.r_[times, [k + 0.25 for k in ends],
                             [k + 0.75 for k in ends]])
    assert out == pytest.approx(expected, abs=1e-12)
    assert lazy._run_ends(np.zeros(0), np.arange(21.0)).size == 0


def test_interval_model_is_kept_per_plant_and_outputs(monkeypatch):
    # one model per (A, B, C), whoever holds the arrays; a changed array is
    # another plant; the bounds are those of a model made afresh, to the bit
    A, B = two_mass()
    rows = DEFLECTION[None, :]
    first = interval_model(A, B, rows)
    assert interval_model(A.copy(), B.copy(), rows.copy()) is first
    stiffer = A.copy()
    stiffer[2, 0] *= 2.0
    other = interval_model(stiffer, B, rows)
    assert other is not first and np.array_equal(other.A, stiffer)
    stiffer[2, 0] = 0.0                 # the caller's array, not the model's
    assert other.A[2, 0] != 0.0
    rng = np.random.default_rng(3)
    u = random_profile(rng, 60)
    X = sample_states(A, B, u, 0.1, np.zeros(4))
    kept = output_bounds(A, B, rows, X, u, 0.1, 1e-9)
    monkeypatch.setattr(interval_model_module, 'MODELS_KEPT', 0)
    fresh = output_bounds(A, B, rows, X, u, 0.1, 1e-9)
    for name in ('upper', 'lower', 'at_upper', 'at_lower'):
        assert np.array_equal(getattr(kept, name), getattr(fresh, name))


@pytest.mark.parametrize('seed', range(2))
@pytest.mark.parametrize('turn', [0.3, 3.0])
def test_stacked_bounds_contain_and_meet_each_models_extremes(seed, turn):
    # three chains of one size driven by one force, bounded at once (turn
    # 3.0: intervals split first)
    rng = np.random.default_rng(10 + seed)
    n, N = 3, 40
    models = [second_order(*chain_matrices(rng.uniform(0.2, 3.0, n),
                                           rng.uniform(0.5, 20.0, n - 1),
                                           rng.uniform(0.0, 0.3, n - 1)),
                           np.eye(n)[0]) for _ in range(3)]
    dt = turn / max(np.abs(np.linalg.eigvals(A)).max() for A, _ in models)
    u = random_profile(rng, N)
    x0 = rng.standard_normal(2 * n) * 0.1
    rows = rng.standard_normal((3, 2, 2 * n))
    X = np.stack([sample_states(A, B, u, dt, x0) for A, B in models])
    scale = np.abs(np.einsum('bkr,bpr->bkp', X, rows)).max(axis=1)
    ob = output_bounds_batch(np.stack([A for A, _ in models]),
                             np.stack([B for _, B in models]), rows, X, u,
                             dt, 1e-9 * scale)
    assert ob.upper.shape == (3, N, 2)
    for b, (A, B) in enumerate(models):
        for i, row in enumerate(rows[b]):
            top, bottom = dense_extremes(A, B, row, u, dt, x0,
                                         substeps=max(64, int(40 * turn)))
            tol = scale[b, i]
            assert np.all(ob.upper[b, :, i] >= top - 1e-12 * tol)
            assert np.all(ob.lower[b, :, i] <= bottom + 1e-12 * tol)
            assert ob.upper[b, :, i].max() == pytest.approx(top.max(),
                                                            abs=1e-8 * tol)
            assert ob.lower[b, :, i].min() == pytest.approx(
                bottom.min(), abs=1e-8 * tol)


@pytest.mark.parametrize('case', ['random', 'monotone', 'dip', 'flat'])
def test_cubic_extremes_are_a_dense_grids(case):
    # values y0, y1 and slopes g0, g1 at the ends of [0, 1]; 'dip': both
    # slopes positive, the cubic turns twice inside
    rng = np.random.default_rng(7)
    y0, y1, g0, g1 = rng.standard_normal((4, 400))
    if case == 'monotone':
        g0, g1 = np.abs(g0), np.abs(g1)
        y1 = y0 + 0.5 * (g0 + g1) + np.abs(y1)
    elif case == 'dip':
        g0, g1 = 1.0 + np.abs(g0), 1.0 + np.abs(g1)
        y1 = y0 - np.abs(y1) * 0.2
    elif case == 'flat':
        y1, g0, g1 = y0.copy(), 0.0 * g0, 0.0 * g1
    s = np.linspace(0.0, 1.0, 20001)[:, None]
    p = (y0 * (1 - 3 * s ** 2 + 2 * s ** 3) + y1 * (3 * s ** 2 - 2 * s ** 3)
         + g0 * (s - 2 * s ** 2 + s ** 3) + g1 * (s ** 3 - s ** 2))
    top, s_top, bottom, s_bottom = cubic_extrema(y0, y1, g0, g1)
    # at least every grid value, at most its error: |p''| <= 6 (|y0| +
    # |y1|) + 4 (|g0| + |g1|) by 1/8 of the spacing squared
    slack = (6 * (np.abs(y0) + np.abs(y1)) + 4 * (np.abs(g0) + np.abs(g1))
             ) * (s[1, 0] ** 2) / 8 + 1e-12
    assert np.all(top >= p.max(axis=0) - 1e-12)
    assert np.all(top <= p.max(axis=0) + slack)
    assert np.all(bottom <= p.min(axis=0) + 1e-12)
    assert np.all(bottom >= p.min(axis=0) - slack)
    # taken where reported
    for v, at in ((top, s_top), (bottom, s_bottom)):
        assert np.all((at >= 0) & (at <= 1))
        value = (y0 * (1 - 3 * at ** 2 + 2 * at ** 3)
                 + y1 * (3 * at ** 2 - 2 * at ** 3)
                 + g0 * (at - 2 * at ** 2 + at ** 3) + g1 * (at ** 3 - at ** 2))
        assert value == pytest.approx(v, abs=1e-12)
    if case == 'dip':
        # the interior turns are found (not only the ends)
        assert np.all(top > np.maximum(y0, y1) + 1e-6)


def test_bound_of_a_sinusoid_is_its_closed_form():
    # undamped two masses: y = x1 - x2 obeys y'' = -2 y + u on each
    # interval, so y = yp + R cos(w t - phi), yp = u / 2: the peak is
    # yp + R if w t = phi (mod 2 pi) falls in the interval, else an end
    A, B = two_mass()
    w = np.sqrt(2.0)
    rng = np.random.default_rng(3)
    N, dt = 30, 0.9
    u = rng.uniform(-1, 1, N)
    x0 = np.array([0.05, -0.05, 0.1, 0.0])
    X = sample_states(A, B, u, dt, x0)
    ob = output_bounds(A, B, DEFLECTION[None, :], X, u, dt, 1e-12)
    tops, bottoms = [], []
    for k in range(N):
        yp = u[k] / 2
        y0, y1 = DEFLECTION @ X[k], DEFLECTION @ X[k + 1]
        v0 = DEFLECTION @ (A @ X[k] + B * u[k])
        R = np.hypot(y0 - yp, v0 / w)
        phi = np.arctan2(v0 / w, y0 - yp) % (2 * np.pi)
        tops.append(yp + R if phi <= w * dt else max(y0, y1))
        trough = (phi + np.pi) % (2 * np.pi)
        bottoms.append(yp - R if trough <= w * dt else min(y0, y1))
    assert np.all(ob.upper[:, 0] >= np.array(tops) - 1e-14)
    assert np.all(ob.lower[:, 0] <= np.array(bottoms) + 1e-14)
    assert ob.upper.max() == pytest.approx(max(tops), abs=1e-11)
    assert ob.lower.min() == pytest.approx(min(bottoms), abs=1e-11)


# -- designs: the limits at every time ----------------------------------------
def _benchmark(limits, **changes):
    data = paper.benchmark_data('time_optimal', 'continuous', limits=limits,
                                intervals=300)
    data.update(changes)
    return spec_from_dict(data)


@pytest.fixture(scope='module')
def strong_force():
    """Design the benchmark with input_limit 1e4 in both conventions."""
    return {lim: design_profile(_benchmark(lim, input_limit=1.0e4))
            for lim in ('samples', 'continuous')}


def _peak(profile, row, A=None, B=None, x0=None):
    A, B = (two_mass() if A is None else (A, B))
    x0 = np.zeros(A.shape[0]) if x0 is None else x0
    top, bottom = dense_extremes(A, B, row, profile.values,
                                 profile.sample_time, x0, substeps=64)
    return max(top.max(), -bottom.min())


def test_sample_convention_exceeds_between_samples(strong_force):
    # the paper's convention holds the samples only: with a strong force
    # the deflection swings far past the limit between them
    r = strong_force['samples']
    assert r.status == 'optimal', r.message
    assert _peak(r.raw_profile, DEFLECTION) > 1.3 * paper.BENCHMARK[
        'constraints'][0]['limit']
    assert certify_limits(r.spec, r.raw_profile)      # the check says so


@pytest.mark.parametrize('input_limit', [1.0, 1.0e4])
def test_continuous_design_holds_the_limit_at_every_time(input_limit,
                                                         strong_force):
    r = strong_force['continuous'] if input_limit > 1 else \
        design_profile(_benchmark('continuous'))
    assert r.status == 'optimal', r.message
    delta = 0.15
    for profile in (r.profile, r.raw_profile):
        assert _peak(profile, DEFLECTION) <= delta * (1 + REL)
    # the terminal state is the target
    X = sample_states(*two_mass(), r.profile.values, r.profile.sample_time,
                      np.zeros(4))
    assert np.abs(X[-1] - [1, 1, 0, 0]).max() <= 1e-5
    # the price is visible: the sample-only final time is reported
    assert r.to_dict()['final_time_samples'] <= r.final_time * (1 + 4e-5)


@pytest.mark.parametrize('input_limit', [1.0, 1.0e4])
def test_sample_only_final_time_is_the_samples_designs(input_limit,
                                                       strong_force):
    # the figure reported beside the continuous design is the samples
    # convention's own final time (its design, run alone), to the
    # search's tolerance: where the continuous limits cost less than the
    # tolerance (the benchmark) and where they cost much more (the strong
    # force)
    if input_limit > 1:
        r, alone = strong_force['continuous'], strong_force['samples']
    else:
        r, alone = (design_profile(_benchmark(lim))
                    for lim in ('continuous', 'samples'))
    assert r.ok and alone.ok
    reported = r.to_dict()['final_time_samples']
    assert reported == pytest.approx(alone.final_time,
                                     rel=r.spec.design.time_tolerance)
    if input_limit > 1:
        assert r.final_time > reported * (1 + 10 * r.spec.design.time_tolerance)


def test_three_mass_damped_holds_both_limits(three_mass_data,
                                             three_mass_time_optimal):
    r = three_mass_time_optimal
    assert r.spec.design.limits == 'continuous'
    p = three_mass_data['plant']
    M, C, K = chain_matrices(p['masses'], p['springs'], p['dampers'])
    A, B = second_order(M, C, K, np.eye(3)[0])
    for c in three_mass_data['constraints']:
        peak = _peak(r.profile, np.array(c['output'], float), A, B)
        assert peak <= c['limit'] * (1 + REL), c['name']


def test_four_mass_chain_holds_its_limits():
    data = {
        'name': 'four', 'input_limit': 3.0,
        'plant': {'masses': [1.0, 0.5, 0.8, 0.3],
                  'springs': [6.0, 4.0, 9.0], 'dampers': [0.05, 0.0, 0.1]},
        'move': {'from': [0, 0, 0, 0], 'to': [0.4, 0.4, 0.4, 0.4]},
        'constraints': [
            {'name': 'd1', 'output': [1, -1, 0, 0, 0, 0, 0, 0],
             'limit': 0.03},
            {'name': 'd3', 'output': [0, 0, 1, -1, 0, 0, 0, 0],
             'limit': 0.01}],
        'design': {'intervals': 240}}
    r = design_profile(spec_from_dict(data))
    assert r.status == 'optimal', r.message
    M, C, K = chain_matrices(*[data['plant'][k] for k in
                               ('masses', 'springs', 'dampers')])
    A, B = second_order(M, C, K, np.eye(4)[0])
    for c in data['constraints']:
        row = np.array(c['output'], float)
        assert _peak(r.profile, row, A, B) <= c['limit'] * (1 + REL)


def test_minimax_holds_F_on_every_sampled_plant():
    spec = paper.benchmark_spec('minimax', intervals=200, limits='continuous',
                                final_time=6.6057, **paper.MINIMAX1)
    r = design_profile(spec)
    assert r.status == 'optimal', r.message
    samples = design_profile(spec.with_design(limits='samples'))
    assert samples.objective <= r.objective * (1 + 1e-9)
    for values in parameter_samples(spec):
        A, B = two_mass(k=values['k1'])
        peak = _peak(r.raw_profile, DEFLECTION, A, B)
        assert peak <= r.objective * 0.15 * (1 + REL)
    # the delivered profile reaches at most the F it reports either
    assert r.worst_case_output <= r.objective * 0.15 * (1 + REL)


# -- honest failure -------------------------------------------------------------
def test_uncertified_design_is_never_optimal(monkeypatch):
    # no re-solve allowed: the LP's first answer exceeds between samples
    monkeypatch.setattr(lazy, 'MAX_ROUNDS', 0)
    spec = _benchmark('continuous', input_limit=1.0e4)
    r = design_profile(spec)
    assert r.status == 'numerical_error'
    assert 'continuous-time limits' in r.message
    assert r.profile is None
    out = run_design(spec.to_dict())               # the node's worker
    assert out['ok'] is False and 'profile' not in out
    assert 'continuous-time limits' in out['message']


def test_uncertified_minimax_is_never_optimal(monkeypatch):
    monkeypatch.setattr(lazy, 'MAX_ROUNDS', 0)
    spec = paper.benchmark_spec('minimax', intervals=100,
                                limits='continuous', final_time=6.6057,
                                **paper.MINIMAX1)
    r = design_profile(spec)
    assert r.status == 'numerical_error'
    assert 'continuous-time limits still fail' in r.message
    assert r.profile is None


def test_certificate_names_the_limit_that_fails(strong_force):
    r = strong_force['samples']
    message = certify_limits(r.spec, r.raw_profile)
    assert message.startswith('deflection exceeds its limit by')
    assert 'continuous time' in message


def test_zoh_of_the_builders_is_the_packages():
    # the independent evaluation above uses the builders' expm
    A, B = two_mass()
    G, H = zoh(A, B, 0.3)
    E = scipy.linalg.expm(np.block([[A, B[:, None]], [np.zeros((1, 5))]])
                          * 0.3)
    assert G == pytest.approx(E[:4, :4], abs=1e-15)
    assert H == pytest.approx(E[:4, 4], abs=1e-15)


def test_node_refuses_a_profile_file_that_breaks_the_limit(strong_force,
                                                           tmp_path):
    # the sample-only design exceeds between samples (dense simulation here)
    r = strong_force['samples']
    assert _peak(r.profile, DEFLECTION) > 0.15 * (1 + 1e-3)
    path = tmp_path / 'samples.csv'
    r.profile.to_csv(path)
    served = run_design(r.spec.to_dict(), str(path))
    assert served['ok'] is True                    # samples: the paper's way
    strict = r.spec.with_design(limits='continuous').to_dict()
    out = run_design(strict, str(path))
    assert out['ok'] is False and out['status'] == 'bad_profile'
    assert 'profile' not in out
    assert 'deflection exceeds its limit' in out['message']
    # the certified profile of the same spec is served
    path2 = tmp_path / 'continuous.csv'
    strong_force['continuous'].profile.to_csv(path2)
    assert run_design(strict, str(path2))['ok'] is True


@pytest.mark.parametrize('method', ['time_optimal', 'robust'])
def test_seeded_continuous_search_matches_the_unseeded(method, monkeypatch):
    # the first continuous LP starts with the points where the sample-only
    # answer breaks the limits; the lazy loop from no points is the
    # reference: the same certified final time to the search tolerance
    spec = paper.benchmark_spec(method, intervals=500, limits='continuous',
                                smoothing='coast')
    seeded = design_profile(spec)
    assert seeded.status == 'optimal', seeded.message
    assert 'seeded' in seeded.search[-1].algorithm
    monkeypatch.setattr(time_optimal, 'seed_points', lambda *a: 0)
    plain = design_profile(spec)
    assert plain.status == 'optimal', plain.message
    assert 'seeded' not in plain.search[-1].algorithm
    tol = spec.design.time_tolerance
    assert abs(np.log(seeded.final_time / plain.final_time)) <= tol
    assert _peak(seeded.raw_profile, DEFLECTION) <= 0.15 * (1 + REL)


def test_basis_with_rows_starts_the_larger_lp():
    # max x + y on the unit box, then x + y <= 1.5 inserted before the
    # last row: the old vertex (1, 1) extended by a basic slack is
    # accepted and the warm solve finds the optimum 1.5 (by hand)
    import scipy.sparse as sp
    from shaper_ros.design.lp import LinearProgram, solve_lp, SolverOptions
    from shaper_ros.design.session import basis_with_rows

    def lp(rows, lo, up):
        return LinearProgram(
            cost=np.array([-1.0, -1.0]), matrix=sp.csc_matrix(rows),
            row_lower=np.array(lo, float), row_upper=np.array(up, float),
            col_lower=np.zeros(2), col_upper=np.ones(2), columns={},
            rows={})
    small = lp([[1.0, 0.0], [0.0, 1.0]], [-9, -9], [9, 9])
    first = solve_lp(small, SolverOptions(algorithm='simplex'))
    assert first.ok and first.objective == pytest.approx(-2.0)
    big = lp([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], [-9, -9, -9],
             [9, 1.5, 9])
    warm = solve_lp(big, SolverOptions(algorithm='simplex'),
                    warm_basis=basis_with_rows(first.basis, 1, 1))
    assert warm.ok and warm.algorithm == 'warm', warm.message
    assert warm.objective == pytest.approx(-1.5, abs=1e-9)


def test_basis_with_a_basic_too_many_is_still_a_warm_start():
    # highs_basis passes a basis as one basic variable per row; one that
    # is not (three basic for two rows, by hand) is rejected as such and
    # taken as alien: still a warm start, to the optimum -2 (by hand)
    import highspy
    import scipy.sparse as sp
    from shaper_ros.design import lp as lp_module
    from shaper_ros.design.lp import LinearProgram, solve_lp, SolverOptions
    from shaper_ros.design.session import highs_basis
    S = highspy.HighsBasisStatus
    box = LinearProgram(
        cost=np.array([-1.0, -1.0]), matrix=sp.csc_matrix(np.eye(2)),
        row_lower=np.full(2, -9.0), row_upper=np.full(2, 9.0),
        col_lower=np.zeros(2), col_upper=np.ones(2), columns={}, rows={})
    basis = highs_basis([S.kBasic, S.kLower], [S.kBasic, S.kBasic])
    h = lp_module._highs_for(box, 'simplex', SolverOptions())
    assert h.setBasis(basis) != highspy.HighsStatus.kOk
    warm = solve_lp(box, SolverOptions(algorithm='simplex'),
                    warm_basis=basis)
    assert warm.ok and warm.algorithm == 'warm', warm.message
    assert warm.objective == pytest.approx(-2.0, abs=1e-12)
    assert basis.alien is False


@pytest.mark.parametrize('kind', ['reach', 'minimax'])
def test_lp_rebuilt_from_points_has_the_sessions_rows(kind):
    # the next trial of a search rebuilds its LP from the points the lazy
    # loop added and starts from the session's basis: that basis is only
    # the same vertex if the rebuilt LP has the session's rows, row for
    # row (the point rows come after the terminal rows there); at the
    # same final time the session's optimal basis then needs no pivot
    from shaper_ros.design.formulation import minimax_lp, reach_lp
    from shaper_ros.design.lazy import MARGIN, PointSet, solve_lazy
    from shaper_ros.design.minimax import STRIDE
    from shaper_ros.design.session import LPSession
    if kind == 'reach':
        spec = paper.benchmark_spec(intervals=200, limits='continuous')
        tf, values = 6.0, [{}]

        def build(points):
            return reach_lp(spec, tf, 200, points=points, margin=MARGIN)
    else:
        spec = paper.benchmark_spec('minimax', intervals=200,
                                    limits='continuous', final_time=6.6,
                                    **paper.MINIMAX1)
        tf, values = 6.6, parameter_samples(spec)

        def build(points):
            return minimax_lp(spec, tf, 200, values, points=points,
                              margin=MARGIN, stride=STRIDE)
    dlp = build(())
    options = spec.design.solver_options(crossover=True, prefer='simplex')
    session = LPSession(dlp.lp, options)
    points = PointSet()
    models = [(*spec.plant.state_space(v), spec.move.state('start'))
              for v in values]
    out = solve_lazy(spec, dlp, session, points, models, session.solve())
    assert out.solution.ok and out.added > 0 and out.converged
    rebuilt = build(points.for_lp(tf)).lp
    grown = session.lp
    assert rebuilt.shape == grown.shape
    assert abs(rebuilt.matrix - grown.matrix).max() <= 1e-12
    np.testing.assert_array_equal(rebuilt.row_lower, grown.row_lower)
    np.testing.assert_array_equal(rebuilt.row_upper, grown.row_upper)
    warm = LPSession(rebuilt, options).solve(
        warm_basis=out.solution.basis)
    assert warm.ok and warm.algorithm == 'warm', warm.message
    assert warm.iterations == 0


def test_check_on_groups_finds_the_dense_worst_excess():
    # above N = 1000 the force is held over groups of samples and the lazy
    # check bounds the LP's intervals (a group each): its worst excess over
    # the limit must be the one of the exact trajectory on a dense grid
    # (16 points per sample, builders.fine_states), and its points must be
    # where the dense trajectory exceeds the limit
    from shaper_ros.design.formulation import reach_lp
    from shaper_ros.design.grid import final_steps, Grid
    from shaper_ros.design.lazy import check
    from shaper_ros.design.lp import solve_lp
    spec = paper.benchmark_spec(intervals=2000, limits='continuous')
    N, tf = 2000, 5.9406
    grid = Grid(tf / N, final_steps(N, True))
    assert grid.count < N
    dlp = reach_lp(spec, tf, N, grid=grid)
    sol = solve_lp(dlp.lp, spec.design.solver_options(prefer='simplex'))
    assert sol.ok, sol.message
    A, B = spec.plant.state_space()
    x0 = spec.move.state('start')
    new, excess = check(spec, dlp, sol.x, [(A, B, x0)])
    u = dlp.profile_values(sol.x)
    t, X, _ = fine_states(A, B, u, tf / N, x0, 16)
    y = X @ DEFLECTION
    dense = (np.abs(y).max() - 0.15) / 0.15
    assert dense > 1e-5          # the breakpoints hold it, not the arcs
    assert dense - 1e-8 <= excess <= dense + 1e-5
    times = np.concatenate([ts for _, ts in new])
    worst = t[np.argmax(np.abs(y))]
    assert np.min(np.abs(times - worst)) <= tf / N
    # every point added is where the exact deflection exceeds the limit
    yt = np.interp(times, t, np.abs(y))
    assert (yt > 0.15).all()
