# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Fuzzing specs (hypothesis): every input is a spec or one clean SpecError.

Valid specs are broken at a random place with a random hostile value
(huge and non-finite numbers, booleans, strings, bytes, nested junk,
non-string keys), YAML text and raw bytes are thrown at the reader, plants
with numbers anywhere in the accepted range are designed (the design must
come back as a result, whatever its status), and a few mutated files go
through ``shaper-design`` in a subprocess (exit 0, 1 or 2, never a
traceback).  Example counts are kept small so the suite stays fast.
"""

import copy
import math
import subprocess
import sys

from hypothesis import given, HealthCheck, settings, strategies as st

from shaper_ros import paper
from shaper_ros.design import (design_profile, DesignSpec, spec_from_dict,
                               SpecError)
from shaper_ros.design.spec_file import parse_spec_text, read_spec_file
import yaml

FAST = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])
SLOW = settings(max_examples=12, deadline=None,
                suppress_health_check=[HealthCheck.too_slow,
                                       HealthCheck.function_scoped_fixture])


def _bases():
    out = [paper.benchmark_data(m, f'fuzz_{m}', intervals=20,
                                **({'final_time': 6.6} if m == 'minimax'
                                   else {}))
           for m in ('time_optimal', 'robust', 'minimax')]
    matrix = copy.deepcopy(out[0])
    matrix['plant'] = {'M': [[1.0, 0.0], [0.0, 1.0]],
                       'K': [[1.0, -1.0], [-1.0, 1.0]],
                       'C': [[0.1, -0.1], [-0.1, 0.1]], 'D': [1.0, 0.0]}
    matrix['uncertainty'] = {'parameter': 'K', 'low': 0.7, 'high': 1.3}
    return out + [matrix]


BASES = _bases()

SCALARS = st.one_of(
    st.integers(min_value=-10 ** 6, max_value=10 ** 6),
    st.sampled_from([0, -1, 2 ** 63, 10 ** 400, -10 ** 400]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e-308, 5e-324, 1e15, 1e16]),
    st.booleans(), st.none(),
    st.text(max_size=12),
    st.sampled_from(['', '..', '../x', 'a/b', 'x\x00y', '\x1b[2J', 'on',
                     'minimax', 'k1', 'K', 'x' * 1000]),
    st.binary(max_size=8),
)
KEYS = st.one_of(st.text(max_size=8), st.integers(), st.booleans(),
                 st.none(), st.sampled_from(['plant', 'design', 'name',
                                             'masses', 'limit', 'output']))
VALUES = st.recursive(
    SCALARS, lambda inner: st.one_of(
        st.lists(inner, max_size=6), st.tuples(inner, inner),
        st.dictionaries(KEYS, inner, max_size=4)),
    max_leaves=24)


def _paths(data, prefix=()):
    """Every path into a spec: mappings by key, lists by index."""
    yield prefix
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, prefix + (i,))


@st.composite
def broken_specs(draw):
    """Draw a valid spec with one to three places replaced, removed, added."""
    data = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data) if p]
        path = draw(st.sampled_from(paths))
        node = data
        for key in path[:-1]:
            node = node[key]
        action = draw(st.sampled_from(['set', 'set', 'delete', 'add']))
        if action == 'delete':
            del node[path[-1]]
        elif action == 'add' and isinstance(node, dict):
            node[draw(KEYS)] = draw(VALUES)
        else:
            node[path[-1]] = draw(VALUES)
        if not isinstance(data, dict):
            break
    return data


def _clean(exc: SpecError) -> None:
    text = str(exc)
    assert '\n' not in text and len(text) <= 600, text
    assert ': expected ' in text, text


@FAST
@given(broken_specs())
def test_broken_spec_is_a_spec_or_a_spec_error(data):
    try:
        spec = spec_from_dict(data)
    except SpecError as exc:
        _clean(exc)
    else:
        assert isinstance(spec, DesignSpec)
        # what was accepted round-trips through its own plain data
        assert spec_from_dict(spec.to_dict()).name == spec.name


@FAST
@given(st.one_of(
    st.text(max_size=200),
    st.lists(st.sampled_from(['a:', ' b:', '- ', '[', ']', '{', '}', ',',
                              '&x ', '*x', '!!int ', '!!float ', '!!str ',
                              '!!binary ', '!!set ', '!!python/tuple ',
                              '? ', ': ', '<<: ', '"', "'", '\n', '\t',
                              '1', '.nan', '.inf', '1e999', '0x', 'on',
                              '~', '2001-13-45 ', '---\n', '%YAML 1.1\n',
                              '\ufeff', '\x00', '\x85', '#']),
             max_size=40).map(''.join)))
def test_yaml_text_is_data_or_a_spec_error(text):
    try:
        parse_spec_text(text)
    except SpecError as exc:
        _clean(exc)


@FAST
@given(st.binary(max_size=300))
def test_bytes_are_data_or_a_spec_error(tmp_path, raw):
    path = tmp_path / 'fuzz.yaml'
    path.write_bytes(raw)
    try:
        read_spec_file(path)
    except SpecError as exc:
        _clean(exc)


def _log_uniform(low, high):
    return st.floats(math.log10(low), math.log10(high)).map(
        lambda e: 10.0 ** e)


@SLOW
@given(masses=st.lists(_log_uniform(1e-12, 1e12), min_size=2, max_size=3),
       springs=st.lists(_log_uniform(1e-12, 1e12), min_size=2, max_size=2),
       u_max=_log_uniform(1e-12, 1e12), limit=_log_uniform(1e-9, 1e9),
       move=_log_uniform(1e-6, 1e6),
       method=st.sampled_from(['time_optimal', 'robust', 'minimax']))
def test_accepted_numbers_design_to_a_result(masses, springs, u_max, limit,
                                             move, method):
    n = len(masses)
    data = paper.benchmark_data(method, 'edge', intervals=20,
                                **({'final_time': 6.6} if method == 'minimax'
                                   else {}))
    data['plant'] = {'masses': masses, 'springs': springs[:n - 1]}
    data['move'] = {'from': [0.0] * n, 'to': [move] * n}
    data['input_limit'] = u_max
    data['constraints'] = [{'output': [1.0, -1.0] + [0.0] * (2 * n - 2),
                            'limit': limit}]
    try:
        spec = spec_from_dict(data)
    except SpecError as exc:
        _clean(exc)
        return
    result = design_profile(spec)
    assert result.status in ('optimal', 'infeasible', 'numerical_error',
                             'time_limit')
    assert isinstance(result.message, str) and result.message


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.too_slow,
                                 HealthCheck.function_scoped_fixture])
@given(broken_specs())
def test_shaper_design_on_broken_files(tmp_path, data):
    # subprocess-heavy, so few examples: mutated files through the tool
    path = tmp_path / 'fuzz.yaml'
    try:
        path.write_text(yaml.safe_dump(data))
    except (yaml.YAMLError, ValueError, TypeError):   # not plain YAML data
        path.write_text(repr(data))
    proc = subprocess.run(
        [sys.executable, '-m', 'shaper_ros.cli.shaper_design', str(path),
         '--out', str(tmp_path / 'out'), '--quiet'],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1, 2), proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) <= 1 and all(ln.startswith('error: ') for ln in lines)
