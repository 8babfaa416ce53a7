# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The final-time search numerics on synthetic gamma(tf), without HiGHS.

gamma(tf) = (tf / t*)^p has its root at t* and a log gamma linear in
log tf; the other synthetic gammas are smooth and monotone but not power
laws.  The ladder levels are worked out by hand from the rule in
resolution_levels' docstring; the prediction recovers tf* from roots
that converge like tf*(N) = tf* + c N^-1.3.
"""

import math

import pytest
from shaper_ros.design.search import (Bracket, bracket, next_trial,
                                      PREDICT_REACH, predict_root,
                                      resolution_levels, secant_root,
                                      TrialPoint)


def power_gamma(t_star, p, calls=None):
    """Return gamma(tf) = (tf / t_star)^p as a search callable."""
    def gamma(tf):
        if calls is not None:
            calls.append(tf)
        value = (tf / t_star) ** p
        return value, True, ('payload', tf)
    return gamma


def saturating_gamma(t_star):
    """Return a smooth gamma that is not a power law: tanh-shaped in tf."""
    scale = math.tanh(1.0)

    def gamma(tf):
        return math.tanh(tf / t_star) / scale, True, None
    return gamma


def assert_certified(result: Bracket, gamma, tol: float):
    """Check the certified-bracket property of a bracket result."""
    assert result.failure is None
    lo, hi = result.lo, result.hi
    assert lo is not None and hi is not None
    assert gamma(math.exp(lo.s))[0] < 1.0
    assert gamma(math.exp(hi.s))[0] >= 1.0
    assert lo.gamma < 1.0 <= hi.gamma
    assert 0.0 < hi.s - lo.s <= tol
    assert lo.g == pytest.approx(math.log(lo.gamma), abs=1e-12)


@pytest.mark.parametrize('t_star', [0.05, 1.0, 5.94, 300.0])
@pytest.mark.parametrize('p', [0.5, 2.0, 5.0])
@pytest.mark.parametrize('start_factor', [0.3, 1.5, 40.0])
@pytest.mark.parametrize('tol', [2e-5, 1e-3])
def test_bracket_on_power_law(t_star, p, start_factor, tol):
    calls = []
    gamma = power_gamma(t_star, p, calls)
    result = bracket(gamma, math.log(start_factor * t_star), 2.0, tol)
    evaluations = len(calls)
    assert_certified(result, gamma, tol)
    # the root lies inside the bracket (up to rounding of exp(log t*))
    s_star = math.log(t_star)
    assert result.lo.s - 1e-12 <= s_star <= result.hi.s + 1e-12
    # a safeguarded secant on a linear log gamma needs few evaluations once
    # both ends are known; from one end it steps along the given slope 2
    # once, then along the secant of its last two trials (exact here), so
    # a flatter or steeper gamma (p = 0.5, 5) costs no more
    assert evaluations <= 8


@pytest.mark.parametrize('t_star', [0.7, 6.6])
@pytest.mark.parametrize('start_factor', [0.5, 2.0])
def test_bracket_on_non_power_law(t_star, start_factor):
    tol = 2e-5
    gamma = saturating_gamma(t_star)
    result = bracket(gamma, math.log(start_factor * t_star), 2.0, tol)
    assert_certified(result, gamma, tol)
    assert result.lo.s - 1e-12 <= math.log(t_star) <= result.hi.s + 1e-12


def test_bracket_payload_is_kept():
    gamma = power_gamma(2.0, 2.0)
    result = bracket(gamma, math.log(3.0), 2.0, 1e-4)
    assert result.hi.payload == ('payload', math.exp(result.hi.s))
    assert result.lo.payload == ('payload', math.exp(result.lo.s))


@pytest.mark.parametrize('offset_in_tol', [-0.3, 0.0, 0.25, 2.0, 5.0, 40.0])
def test_straddle(offset_in_tol):
    # a prediction within tol/3 of the root: trials at s0 + tol/3 and
    # s0 - tol/3 lie on either side of it, width 2 tol / 3.  One well
    # above: the first trial is feasible and its g with the slope puts the
    # root below s0 - tol/3, so the second goes past the root (infeasible)
    tol = 2e-5
    t_star = 6.6
    calls = []
    gamma = power_gamma(t_star, 2.0, calls)
    s0 = math.log(t_star) + offset_in_tol * tol
    result = bracket(gamma, s0, 2.0, tol, straddle=True)
    if offset_in_tol <= 1 / 3:
        assert len(calls) == 2
        assert result.hi.s - result.lo.s == pytest.approx(2 * tol / 3,
                                                          rel=1e-9)
    else:
        assert calls[1] < t_star
        assert len(calls) <= 3
    assert_certified(result, gamma, tol)


@pytest.mark.parametrize('p', [1.0, 2.0, 3.5])
def test_predict_stops_at_a_point_near_the_root(p):
    # only the root is wanted: both ends, and a point within PREDICT_REACH
    # of the root by its g and the slope; the estimate through the points
    # nearest the root predicts it (exactly for these power laws, linear
    # in log tf), with no more evaluations than pinning it
    tol = 2e-4
    t_star = 5.94
    calls, plain = [], []
    start = math.log(1.5 * 0.7 * t_star)
    result = bracket(power_gamma(t_star, p, calls), start, 2.0, tol,
                     predict=True)
    plain_result = bracket(power_gamma(t_star, p, plain), start, 2.0, tol)
    assert result.lo is not None and result.hi is not None
    assert result.lo.gamma < 1.0 <= result.hi.gamma
    # (a trial lands exactly tol/3 past the root: equal up to rounding)
    assert min(abs(result.lo.g), abs(result.hi.g)) <= \
        result.slope * max(tol / 3, PREDICT_REACH) * (1 + 1e-9)
    assert abs(result.root - math.log(t_star)) <= 1e-9
    assert len(calls) <= len(plain)
    assert plain_result.root is None


def test_predict_is_as_close_as_a_pinned_root_off_a_power_law():
    # log gamma curved in log tf: the estimate from a point PREDICT_REACH
    # away is still within tol/3 of the root, as pinning the bracket to
    # tol/3 would give
    tol = 2e-4
    t_star = 5.94
    result = bracket(saturating_gamma(t_star), math.log(0.6 * t_star), 2.0,
                     tol, predict=True)
    assert result.lo.gamma < 1.0 <= result.hi.gamma
    assert abs(result.root - math.log(t_star)) <= tol / 3
    plain = bracket(saturating_gamma(t_star), math.log(0.6 * t_star), 2.0,
                    tol)
    assert plain.root is None and plain.hi.s - plain.lo.s <= tol


@pytest.mark.parametrize('gamma_of', [
    lambda t: power_gamma(t, 2.0), lambda t: power_gamma(t, 0.7),
    saturating_gamma])
@pytest.mark.parametrize('offset_in_tol', [-2.0, 0.0, 5.0, 40.0])
def test_low_end_stops_below_the_root(gamma_of, offset_in_tol):
    # only lo is wanted (the continuous-time search follows, its feasible
    # trials feasible here too): lo within tol of the root, which the
    # estimate puts at most tol/2 above lo (within tol/3 of the root);
    # no more evaluations than the pinned bracket from the same start
    tol = 2e-5
    t_star = 6.6
    calls, plain = [], []
    gamma = gamma_of(t_star)

    def counted(into):
        return lambda tf: (into.append(tf), gamma(tf))[1]
    s0 = math.log(t_star) + offset_in_tol * tol
    result = bracket(counted(calls), s0, 2.0, tol, straddle=True,
                     low_end=True)
    pinned = bracket(counted(plain), s0, 2.0, tol, straddle=True)
    assert_certified(pinned, gamma, tol)
    lo = result.lo
    assert lo is not None and result.hi is not None
    assert gamma(math.exp(lo.s))[0] < 1.0 <= gamma(math.exp(result.hi.s))[0]
    assert 0.0 < math.log(t_star) - lo.s <= tol
    if result.hi.s - lo.s > tol:
        assert result.root <= lo.s + tol / 2
        assert abs(result.root - math.log(t_star)) <= tol / 3
    assert len(calls) <= len(plain)
    if offset_in_tol >= 5:
        # the prediction well above the root: the trial that would pin the
        # feasible end is saved
        assert len(calls) < len(plain)


@pytest.mark.parametrize('p', [0.7, 2.0])
def test_bracket_goes_on_from_known_points(p):
    # ends evaluated already (the top level stopped at its lo): the search
    # closes from them, trying none of them again; on a power law the
    # estimate is exact and one trial just above the root closes it
    tol = 2e-5
    t_star = 6.6
    calls = []
    gamma = power_gamma(t_star, p, calls)

    def known(s):
        value = gamma(math.exp(s))[0]
        return TrialPoint(s, math.log(value), value, None)
    s_star = math.log(t_star)
    ends = [known(s_star - 0.3 * tol), known(s_star + 20 * tol)]
    calls.clear()
    result = bracket(gamma, s_star + 100.0, 2.0, tol, known=ends)
    assert len(calls) == 1 and calls[0] > t_star
    assert_certified(result, gamma, tol)
    assert result.lo.s == ends[0].s


def test_bracket_reports_failure():
    def gamma(tf):
        return float('nan'), tf < 2.0, 'solver trouble'
    result = bracket(gamma, math.log(1.0), 2.0, 1e-4)
    assert result.failure == 'solver trouble'


@pytest.mark.parametrize('value, missing', [(0.5, 'hi'), (2.0, 'lo')])
def test_bracket_without_crossing(value, missing):
    # gamma never crosses 1: one end stays None, within max_evals
    calls = []

    def gamma(tf):
        calls.append(tf)
        return value, True, None
    result = bracket(gamma, 0.0, 2.0, 1e-4)
    assert result.failure is None
    assert getattr(result, missing) is None
    assert len(calls) <= 60


def point(s, g):
    """Return a trial point with gamma = e^g."""
    return TrialPoint(s, g, math.exp(g), None)


def test_secant_root_of_a_line():
    # g = 3 (s - 0.2): the secant through any two points crosses at 0.2
    lo, hi = point(0.1, 3 * (0.1 - 0.2)), point(0.5, 3 * (0.5 - 0.2))
    assert secant_root(lo, hi) == pytest.approx(0.2, abs=1e-15)


def test_next_trial_bisects_when_stalled():
    lo, hi = point(0.0, -1.0), point(1.0, 0.5)
    assert next_trial(lo, hi, 2.0, 1e-3, stalled=True) == 0.5
    assert next_trial(lo, point(1.0, -1.0), 2.0, 1e-3, False) == 0.5


def test_next_trial_stays_inside_the_bracket():
    # secant root at 0.999, 0.1 % of the width from hi: tried there (a
    # root that close to one end is where the next point pins it)
    lo, hi = point(0.0, -0.999), point(1.0, 0.001)
    assert next_trial(lo, hi, 1.0, 1e-4, False) == pytest.approx(0.999)
    # a root within tol/3 of hi: tol/3 below it, so that one more
    # evaluation closes the bracket
    lo, hi = point(0.0, -(1 - 1e-5)), point(1.0, 1e-5)
    assert next_trial(lo, hi, 1.0, 1e-4, False) == pytest.approx(
        1 - 1e-5 - 1e-4 / 3, abs=1e-12)
    # never closer to an end than min(5 % of the width, tol/3)
    lo, hi = point(0.0, -1.0), point(1e-4, 1e-12)
    s = next_trial(lo, hi, 1.0, 1e-3, False)
    assert 0.05e-4 - 1e-15 <= s <= 0.95e-4 + 1e-15


def test_next_trial_uses_the_points_nearest_the_root():
    # s(g) = 0.3 + g/2 - g^2/8 near the root (at s = 0.3), a far point on
    # another branch: through the three points nearest the root the
    # inverse quadratic is exact, the ends' secant and the nearest two's
    # are not (tried there: more than tol from either end)
    tol = 1e-3

    def near_root(g):
        return point(0.3 + g / 2 - g * g / 8, g)
    lo, hi = near_root(-0.04), near_root(0.02)
    near = [point(-1.0, -0.5), near_root(0.1), lo, hi]
    s = next_trial(lo, hi, 2.0, tol, False, near)
    assert s == pytest.approx(0.3, abs=1e-12)
    assert abs(secant_root(lo, hi) - 0.3) > 1e-5
    assert abs(next_trial(lo, hi, 2.0, tol, False) - 0.3) > 1e-5


@pytest.mark.parametrize('end', ['lo', 'hi'])
def test_next_trial_from_one_end(end):
    tol = 1e-3
    # g = 2 (s - 0.3) with the right slope: aim tol/3 past the root
    if end == 'lo':
        s = next_trial(point(0.1, 2 * (0.1 - 0.3)), None, 2.0, tol, False)
        assert s == pytest.approx(0.3 + tol / 3, abs=1e-15)
    else:
        s = next_trial(None, point(0.5, 2 * (0.5 - 0.3)), 2.0, tol, False)
        assert s == pytest.approx(0.3 - tol / 3, abs=1e-15)
    # steps are at most 1 in log tf
    assert next_trial(point(0.0, -50.0), None, 2.0, tol, False) == 1.0
    assert next_trial(None, point(0.0, 50.0), 2.0, tol, False) == -1.0


# floor = max(24, ceil(1.5 omega guess)); with N >= 1000 and N // 3 >=
# floor the level below N is N // 3; then // 6 while >= floor.
@pytest.mark.parametrize('intervals, omega, guess, expected', [
    # floor 24; 500 // 6 = 83; 83 // 6 = 13 < 24
    (500, 2.0, 3.0, [83, 500]),
    # floor 24; N / 3 = 400; 400 // 6 = 66; 66 // 6 = 11 < 24
    (1200, 1.0, 4.0, [66, 400, 1200]),
    # floor ceil(75) = 75; 2000 // 3 = 666; 666 // 6 = 111; 111 // 6 = 18
    (2000, 10.0, 5.0, [111, 666, 2000]),
    # floor 750: 1000 // 3 = 333 and 1000 // 6 = 166 are both below it
    (1000, 100.0, 5.0, [1000]),
    # floor 24: 999 is below the N / 3 rule; 999 // 6 = 166; 166 // 6 = 27;
    # 27 // 6 = 4
    (999, 1.0, 1.0, [27, 166, 999]),
    # 144 // 6 = 24 reaches the floor 24 exactly; 24 // 6 = 4
    (144, 1.0, 1.0, [24, 144]),
    # floor ceil(1.5 * 2 * 10.1) = ceil(30.3) = 31: 186 // 6 = 31 is kept,
    # 185 // 6 = 30 is not
    (186, 2.0, 10.1, [31, 186]),
    (185, 2.0, 10.1, [185]),
    # N below the floor is still the (only) level
    (10, 1.0, 1.0, [10]),
])
def test_resolution_levels(intervals, omega, guess, expected):
    assert resolution_levels(intervals, omega, guess) == expected


def converging_roots(r_inf, c, ns):
    """Return (N, r(N)) with r(N) = r_inf + c N^-1.3."""
    return [(n, r_inf + c * n ** -1.3) for n in ns]


@pytest.mark.parametrize('r_inf', [math.log(5.94), math.log(6.61), 0.0])
@pytest.mark.parametrize('c', [0.2, -0.2])
@pytest.mark.parametrize('ns', [(66, 400), (200, 1200), (83, 500)])
def test_predict_root_recovers_the_limit(r_inf, c, ns):
    roots = converging_roots(r_inf, c, ns)
    assert abs(roots[0][1] - roots[1][1]) <= 1e-3   # asymptotic regime
    for n in (3 * ns[1], 10 * ns[1]):
        assert predict_root(roots, n, 99.0) == pytest.approx(
            r_inf + c * n ** -1.3, abs=1e-12)
    # N -> infinity: the extrapolation gives r_inf itself
    assert predict_root(roots, 10 ** 12, 99.0) == pytest.approx(r_inf,
                                                                abs=1e-12)


def test_predict_root_uses_the_last_two_roots():
    roots = [(10, 5.0)] + converging_roots(1.0, 0.5, (200, 1200))
    assert predict_root(roots, 3600, 99.0) == pytest.approx(
        1.0 + 0.5 * 3600 ** -1.3, abs=1e-12)


@pytest.mark.parametrize('roots, expected', [
    ([], 7.5),                              # no root yet: the fallback
    ([(100, 1.25)], 1.25),                  # one root: itself
    ([(50, 1.0), (300, 1.01)], 1.01),       # not asymptotic: the last root
])
def test_predict_root_without_extrapolation(roots, expected):
    assert predict_root(roots, 1000, 7.5) == expected
