# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Hostile spec files and command lines: a clear line and exit 2, never more.

Regression tests of issue 11 (a): each case used to end in a traceback, a
silent loss or gigabytes of memory.  Spec-level cases run in-process
(``load_spec`` / ``spec_from_dict`` must raise SpecError naming the key,
with peak Python memory measured by tracemalloc where the old failure was
memory); the command-line cases run ``python -m shaper_ros.cli...`` in a
subprocess and check the exit status and that stderr is one ``error:``
line without a traceback.
"""

import dataclasses
import os
from pathlib import Path
import re
import subprocess
import sys
import tracemalloc

from builders import sample_states, set_path, TARGET, two_mass
import numpy as np
import pytest

from shaper_ros import paper
from shaper_ros.cli import output
from shaper_ros.design import (budget, design_profile, load_spec, minimax_lp,
                               parameter_samples, spec_from_dict, SpecError)
from shaper_ros.design.formulation import reach_lp
import yaml

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config'
MB = 1 << 20


def _base():
    return paper.benchmark_data('time_optimal', 'hostile', intervals=100)


def _write(tmp_path, text, name='spec.yaml'):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def _raises(call, key, expected, peak_mb=None):
    """Call; expect SpecError ``key: expected ...``; bound its memory."""
    tracemalloc.start()
    try:
        with pytest.raises(SpecError) as info:
            call()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    text = str(info.value)
    assert re.match(re.escape(f'{key}: expected {expected}'), text), text
    assert '\n' not in text and len(text) <= 600, text
    if peak_mb is not None:
        assert peak < peak_mb * MB, f'{peak / MB:.0f} MB for {text}'
    return text


# Billion laughs: nine aliases of nine aliases ... 9^9 strings when expanded.
LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' \
    + ''.join(f'{chr(98 + i)}: &{chr(98 + i)} ['
              + ','.join([f'*{chr(97 + i)}'] * 9) + ']\n' for i in range(8))


# (id, file text, key, expected): files refused while reading
FILE_CASES = [
    ('mixed key types', 'plant: 1\n1: foo\n', 'file',
     'valid YAML'),
    ('yaml 1.1 boolean key', 'on: 1\nfoo: 2\n', 'file', 'valid YAML'),
    ('duplicate key', 'input_limit: 1\ninput_limit: 2\n', 'file',
     'valid YAML'),
    ('python tag', '!!python/object/apply:os.system ["true"]\n', 'file',
     'valid YAML'),
    ('deep nesting', 'a: ' + '[' * 5000 + ']' * 5000 + '\n', 'file', 'valid'),
    ('deep block nesting', ''.join(' ' * i + 'a:\n' for i in range(60)),
     'file', 'YAML nested at most 32 levels deep'),
    ('alias expansion', LAUGHS, 'file', 'YAML of at most 200,000 values'),
    ('recursive alias', 'a: &a [*a]\n', 'file',
     'YAML of at most 200,000 values'),
    ('5000-digit integer', 'input_limit: ' + '9' * 5000 + '\n', 'file',
     'valid YAML'),
    ('impossible date', 'name: 2001-13-45\n', 'file', 'valid YAML'),
    ('tab indentation', 'a:\n\tb: 1\n', 'file', 'valid YAML'),
    ('two documents', 'a: 1\n---\nb: 2\n', 'file', 'valid YAML'),
    ('empty file', '', 'plant', 'a value (required key)'),
    ('only a comment', '# nothing\n', 'plant', 'a value (required key)'),
    ('a string', 'hello\n', 'spec', 'a mapping'),
    ('huge file', 'name: "' + 'x' * (2 * MB) + '"\n', 'file',
     'a spec file of at most 1,048,576 bytes'),
]


@pytest.mark.parametrize('case_id, text, key, expected', FILE_CASES,
                         ids=[c[0] for c in FILE_CASES])
def test_hostile_file_is_refused(tmp_path, case_id, text, key, expected):
    path = _write(tmp_path, text)
    _raises(lambda: load_spec(path), key, expected, peak_mb=40)


def test_alias_expansion_message_is_short(tmp_path):
    # used to take 5.9 GB and print the whole expanded value
    text = _raises(lambda: load_spec(_write(tmp_path, LAUGHS)), 'file',
                   'YAML of at most', peak_mb=10)
    assert 'lol' not in text


def test_key_errors_name_the_key_and_line(tmp_path):
    text = _raises(lambda: load_spec(_write(tmp_path, 'a: 1\n7: x\n')),
                   'file', 'valid YAML')
    assert 'got 7 at line 2' in text
    text = _raises(lambda: load_spec(_write(tmp_path, 'x: 1\non: 2\n')),
                   'file', 'valid YAML')
    assert 'boolean: quote it' in text and 'line 2' in text


@pytest.mark.parametrize('prefix', [b'', b'name: caf', b'a: 1\n# ' * 40])
def test_not_utf8_names_the_byte(tmp_path, prefix):
    # the first byte that cannot start or continue a UTF-8 sequence
    path = _write(tmp_path, prefix + b'\xe9\xff rest\n')
    _raises(lambda: load_spec(path), 'file', 'UTF-8 text')
    with pytest.raises(SpecError, match=f'not UTF-8 text at byte '
                       f'{len(prefix)}\\)'):
        load_spec(path)


@pytest.mark.parametrize('path', ['/dev/zero', '.'],
                         ids=['endless device', 'a directory'])
def test_special_files(path):
    expected = 'a spec file of at most' if path == '/dev/zero' \
        else 'a readable YAML file'
    _raises(lambda: load_spec(path), 'file', expected, peak_mb=10)


def test_utf8_bom_and_crlf_are_fine(tmp_path):
    text = '\ufeff' + yaml.safe_dump(_base()).replace('\n', '\r\n')
    assert load_spec(_write(tmp_path, text)).design.intervals == 100


def test_yaml_merge_keys_still_work(tmp_path):
    text = yaml.safe_dump(_base()) + 'evaluation: {<<: {sweep_points: 5}}\n'
    assert load_spec(_write(tmp_path, text)).sweep_points == 5


# (id, path, value, key, expected): plain data refused by validation
DATA_CASES = [
    ('name with ..', ('name',), '../x', 'name', 'a file name stem'),
    ('name with /', ('name',), 'a/b', 'name', 'a file name stem'),
    ('name with NUL', ('name',), 'a\x00b', 'name', 'printable characters'),
    ('hidden name', ('name',), '.x', 'name', 'a file name stem'),
    ('long name', ('name',), 'x' * 65, 'name', 'a string of at most 64'),
    ('int too large for a float', ('plant', 'masses'), [10 ** 400, 1],
     'plant.masses[0]', 'a finite number'),
    ('huge integer N', ('design', 'intervals'), 10 ** 400, 'design.intervals',
     'an integer in 10..200000'),
    ('bool for a number', ('input_limit',), True, 'input_limit', 'a number'),
    ('nan', ('input_limit',), float('nan'), 'input_limit', 'a finite number'),
    ('inf mass', ('plant', 'masses'), [1.0, float('inf')], 'plant.masses[1]',
     'a finite number'),
    ('negative zero mass', ('plant', 'masses'), [1.0, -0.0],
     'plant.masses[1]', 'a positive number'),
    ('1e308 masses', ('plant', 'masses'), [1e308, 1e308], 'plant.masses[0]',
     'a number of magnitude at most 1e+15'),
    ('mass ratio', ('plant', 'masses'), [1e-7, 1e7], 'plant.masses',
     'masses in 1e-12..1e+12 kg with a ratio of at most 1e+12'),
    ('1e-308 spring', ('plant', 'springs'), [1e-308],
     'plant.springs (k1)', '0 or a spring value in 1e-12..1e+12'),
    ('stiff spring', ('plant', 'springs'), [1e12], 'plant',
     'natural frequencies in 1e-06..1e+06 rad/s'),
    ('tiny input limit', ('input_limit',), 1e-300, 'input_limit',
     'a number in 1e-12..1e+12'),
    ('huge interval', ('uncertainty', 'high'), 1e14, 'uncertainty.high',
     'at most 1e+12 times the nominal k1'),
    ('list of 10^6 masses', ('plant', 'masses'), [1.0] * 10 ** 6,
     'plant.masses', 'at most 200,000 values'),
    ('long chain', ('plant', 'masses'), [1.0] * 101, 'plant.masses',
     'at most 100 numbers'),
    ('many springs', ('plant', 'springs'),
     [{'stiffness': 1.0, 'between': [1, 2], 'name': f'k{i}'}
      for i in range(501)], 'plant', 'at most 500 springs and dampers'),
    ('spring name a list', ('plant', 'springs'),
     [{'stiffness': 1.0, 'name': [1, 2]}], 'plant.springs[0].name',
     'a non-empty string'),
    ('many constraints', ('constraints',),
     [{'output': [1, -1, 0, 0], 'limit': 1.0, 'name': f'c{i}'}
      for i in range(65)], 'constraints', 'at most 64 output limits'),
    ('constraint name with a newline', ('constraints', 0, 'name'), 'a\nb',
     'constraints[0].name', 'printable characters'),
    ('row of zeros', ('constraints', 0, 'output'), [0, 0, 0, 0],
     'constraints[0].output', 'a nonzero row'),
    ('row too short', ('constraints', 0, 'output'), [1, -1],
     'constraints[0].output', 'a list of 4 numbers'),
    ('limits reversed', ('constraints', 0, 'limit'), [0.15, -0.15],
     'constraints[0].limit', 'lower < upper'),
    ('samples beyond the maximum', ('uncertainty', 'samples'), 10001,
     'uncertainty.samples', 'an integer in 1..10000'),
    ('sweep points', ('evaluation',), {'sweep_points': 10 ** 9},
     'evaluation.sweep_points', 'an integer in 2..1001'),
    ('non-string key', ('design', 3), 'x', 'design', 'string keys'),
    ('non-string key in a spring', ('plant', 'springs'),
     [{'stiffness': 1.0, None: 2}], 'plant.springs[0]', 'string keys'),
]

MATRIX = {'M': [[1.0, 0.0], [0.0, 1.0]], 'K': [[1.0, -1.0], [-1.0, 1.0]]}
MATRIX_CASES = [
    ('non-square', {'M': [[1.0, 0.0]], 'K': [[1.0]]}, 'plant.M',
     'a square matrix'),
    ('ragged', {**MATRIX, 'M': [[1.0, 0.0], [1.0]]}, 'plant.M',
     'a square matrix'),
    ('asymmetric M', {**MATRIX, 'M': [[1.0, 0.5], [0.0, 1.0]]}, 'plant.M',
     'a symmetric matrix'),
    ('indefinite M', {**MATRIX, 'M': [[1.0, 2.0], [2.0, 1.0]]}, 'plant.M',
     'a positive definite matrix'),
    ('indefinite K', {**MATRIX, 'K': [[1.0, 2.0], [2.0, 1.0]]}, 'plant.K',
     'a positive semidefinite matrix'),
    ('D of zeros', {**MATRIX, 'D': [0.0, 0.0]}, 'plant.D',
     'a mass index in 1..2 or a nonzero vector'),
    ('strings in M', {**MATRIX, 'M': [['1', '0'], ['0', '1']]},
     'plant.M[0][0]', 'a number'),
    ('strings in D', {**MATRIX, 'D': ['1', '0']}, 'plant.D[0]', 'a number'),
    ('1e-308 stiffness', {**MATRIX, 'K': [[1e-308, -1e-308],
                                          [-1e-308, 1e-308]]},
     'plant.K', '0 or a scale value'),
    ('101 x 101', {'M': [[1.0] * 101] * 101, 'K': [[0.0] * 101] * 101},
     'plant.M', 'a matrix of at most 100 rows'),
]


@pytest.mark.parametrize('case_id, path, value, key, expected', DATA_CASES,
                         ids=[c[0] for c in DATA_CASES])
def test_hostile_value_is_refused(case_id, path, value, key, expected):
    data = set_path(_base(), path, value)
    _raises(lambda: spec_from_dict(data), key, expected, peak_mb=60)


@pytest.mark.parametrize('case_id, plant, key, expected', MATRIX_CASES,
                         ids=[c[0] for c in MATRIX_CASES])
def test_hostile_matrix_is_refused(case_id, plant, key, expected):
    data = set_path(_base(), ('plant',), plant)
    data['uncertainty'] = None
    _raises(lambda: spec_from_dict(data), key, expected, peak_mb=20)


def test_shared_and_self_containing_data():
    # one list referenced 100 000 times counts 100 000 times (as YAML
    # aliases do), and is measured once
    row = [1.0] * 100
    data = set_path(_base(), ('plant', 'springs'), [row] * 5000)
    _raises(lambda: spec_from_dict(data), 'plant.springs',
            'at most 200,000 values', peak_mb=20)
    loop = []
    loop.append(loop)
    data = set_path(_base(), ('evaluation',), {'sweep_points': loop})
    _raises(lambda: spec_from_dict(data), 'evaluation.sweep_points',
            'nesting at most 32 levels deep')


def test_documented_sample_maximum_is_refused_before_memory():
    # samples: 10000 at N = 500 used to take 7 GB while building the LP
    data = paper.benchmark_data('minimax', 'hostile', intervals=500,
                                final_time=6.6)
    data['uncertainty']['samples'] = 10000
    text = _raises(lambda: spec_from_dict(data), 'design',
                   'at most 1e+07 LP nonzeros', peak_mb=20)
    assert 'lower design.intervals' in text


@pytest.mark.parametrize('method', ['time_optimal', 'robust', 'minimax'])
def test_paper_designs_at_n_20000_pass_the_budget(method):
    design = {'final_time': 6.6} if method == 'minimax' else {}
    spec = paper.benchmark_spec(method, 'big', intervals=20000, **design)
    assert spec.design.intervals == 20000


@pytest.mark.parametrize('config', sorted(CONFIG.glob('paper_*.yaml'))
                         + [CONFIG / 'three_mass_damped.yaml'],
                         ids=lambda p: p.stem)
def test_shipped_configs_pass_at_n_20000(config):
    spec = load_spec(config)
    assert spec.with_design(intervals=20000).design.intervals == 20000


@pytest.mark.parametrize('config, method', [
    ('paper_nonrobust', 'time_optimal'), ('paper_robust', 'robust'),
    ('paper_minimax1', 'minimax'), ('three_mass_damped', 'time_optimal'),
    ('three_mass_damped', 'robust'), ('three_mass_damped', 'minimax')])
def test_estimate_bounds_the_lp_built(config, method):
    # the estimate is an upper bound of the real LP, and not a loose one
    spec = load_spec(CONFIG / f'{config}.yaml').with_design(intervals=200)
    if method == 'minimax':
        lp = minimax_lp(spec, 6.6, 200, parameter_samples(spec)).lp
    else:
        sens = [u.parameter for u in spec.uncertainty] \
            if method == 'robust' else []
        lp = reach_lp(spec, 6.6, 200, sens).lp
    damped = config.startswith('three')
    est = budget.estimate(
        masses=spec.plant.n, method=method, intervals=200,
        oversample=1, constraints=len(spec.constraints),
        sensitivities=len(spec.uncertainty),
        samples=budget.sample_count([u.samples for u in spec.uncertainty]),
        damped=damped, polygon_sides=spec.design.polygon_sides)
    assert lp.matrix.nnz <= est.nonzeros <= 3 * lp.matrix.nnz
    assert lp.matrix.shape[1] <= est.variables <= 1.01 * lp.matrix.shape[1]
    assert lp.matrix.shape[0] <= est.rows <= 1.2 * lp.matrix.shape[0]


def test_estimate_uses_the_lp_segment_length():
    from shaper_ros.design import blocks
    assert budget.LP_SPAN == blocks.SPAN


@pytest.mark.parametrize('mass', [np.zeros((2, 2)),
                                  np.diag([1.0, np.nan])],
                         ids=['singular', 'nan'])
def test_numerical_failure_inside_the_design_is_a_result(mass):
    # validation refuses such a plant; forced past it (a spec built by
    # hand), the linear algebra inside fails (LinAlgError, ValueError) and
    # the design must report it as a result, not raise
    spec = paper.benchmark_spec('time_optimal', 'edge', intervals=100)
    plant = dataclasses.replace(spec.plant, mass=mass)
    result = design_profile(dataclasses.replace(spec, plant=plant))
    assert result.status == 'numerical_error'
    assert result.message.startswith('numerical failure in the design: ')
    assert '\n' not in result.message and len(result.message) <= 300


def test_move_beyond_floating_point_is_a_result():
    # input_limit 1e-300 (refused by validation) stretches the move to
    # 1e150 s: an SVD that did not converge, now a numerical_error result
    spec = paper.benchmark_spec('time_optimal', 'edge', intervals=100)
    result = design_profile(dataclasses.replace(spec, input_limit=1e-300))
    assert result.status == 'numerical_error'
    assert result.message and '\n' not in result.message


@pytest.mark.parametrize('method', ['robust', 'minimax'])
def test_no_output_limits_with_continuous_limits_designs(method):
    # an empty constraints list (valid: only the force is limited) with the
    # default continuous-time convention: the lazy limit check has nothing
    # to check and must say so, not index an empty table (IndexError once)
    extra = {'final_time': 7.0, **paper.MINIMAX1} if method == 'minimax' \
        else {}
    data = paper.benchmark_data(method, 'free', intervals=100,
                                limits='continuous', smoothing='tv', **extra)
    data['constraints'] = []
    result = design_profile(spec_from_dict(data))
    assert result.status == 'optimal', result.message
    assert result.extra['limits'] == 'continuous'
    prof = result.profile
    assert np.abs(prof.values).max() <= 1.0 + 1e-9        # u_max = 1 N
    if method == 'robust':
        # at rest on the target, by the test's own ZOH of the benchmark
        A, B = two_mass()
        X = sample_states(A, B, prof.values, prof.sample_time, np.zeros(4))
        assert np.abs(X[-1] - TARGET).max() <= 1e-6


# -- the command-line tools --------------------------------------------------
def _run(*args, cwd=None, env=None):
    return subprocess.run(
        [sys.executable, '-m', *args], capture_output=True, text=True,
        cwd=cwd, timeout=120, env={**os.environ, **(env or {})})


def _one_error_line(proc, code):
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert 'Traceback' not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: '), proc.stderr
    assert len(lines[0]) <= 400
    return lines[0]


CLI_FILES = [
    ('laughs', LAUGHS),
    ('mixed keys', yaml.safe_dump(_base()) + '1: foo\n'),
    ('big integer', 'input_limit: ' + '9' * 5000 + '\n'),
    ('not utf8', b'\xff\xfe\x00garbage'),
    ('samples 10000', yaml.safe_dump(set_path(
        paper.benchmark_data('minimax', 'm', intervals=500, final_time=6.6),
        ('uncertainty', 'samples'), 10000))),
    ('name outside --out', yaml.safe_dump(set_path(_base(), ('name',),
                                                   '../escaped'))),
]


@pytest.mark.parametrize('case_id, text', CLI_FILES,
                         ids=[c[0] for c in CLI_FILES])
def test_shaper_design_refuses_in_one_line(tmp_path, case_id, text):
    spec = _write(tmp_path, text)
    out = tmp_path / 'out'
    proc = _run('shaper_ros.cli.shaper_design', str(spec), '--out', str(out),
                '--quiet')
    _one_error_line(proc, 2)
    assert not (tmp_path / 'escaped_report.yaml').exists()
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize('target', ['file', 'under a file', 'csv is a dir',
                                    'csv is a link'])
def test_bad_out_is_refused_before_the_design(tmp_path, target):
    spec = _write(tmp_path, yaml.safe_dump(set_path(_base(), ('name',), 'x')))
    (tmp_path / 'plain').write_text('keep')
    out = {'file': tmp_path / 'plain', 'under a file': tmp_path / 'plain/d',
           'csv is a dir': tmp_path / 'o', 'csv is a link': tmp_path / 'o'
           }[target]
    if target == 'csv is a dir':
        (out / 'x.csv').mkdir(parents=True)
    if target == 'csv is a link':       # would overwrite the file it names
        out.mkdir()
        (out / 'x_report.yaml').symlink_to(tmp_path / 'plain')
    proc = _run('shaper_ros.cli.shaper_design', str(spec), '--out', str(out))
    line = _one_error_line(proc, 2)
    assert line.startswith('error: --out: ')
    assert 'design, N =' not in proc.stdout + proc.stderr  # never started
    assert (tmp_path / 'plain').read_text() == 'keep'


@pytest.mark.skipif(os.geteuid() == 0, reason='root writes anywhere')
def test_unwritable_out_is_refused(tmp_path):
    spec = _write(tmp_path, yaml.safe_dump(_base()))
    locked = tmp_path / 'locked'
    locked.mkdir(mode=0o500)
    proc = _run('shaper_ros.cli.shaper_design', str(spec), '--out',
                str(locked))
    assert 'writable directory' in _one_error_line(proc, 2)


@pytest.mark.parametrize('args', [
    ('shaper_ros.cli.reproduce', '--intervals', '5'),
    ('shaper_ros.bench.design_bench', '--sizes', '-1'),
    ('shaper_ros.bench.design_bench', '--repeat', '0'),
    ('shaper_ros.bench.timer_bench', '--rates', 'nan'),
    ('shaper_ros.cli.demo', '--rate', 'inf'),
], ids=lambda a: ' '.join(a[1:]))
def test_bad_arguments_exit_2(args):
    proc = _run(*args)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    assert 'expected' in proc.stderr.splitlines()[-1]


def test_closed_stdout_is_quiet(tmp_path):
    spec = _write(tmp_path, yaml.safe_dump(_base()))
    read, write = os.pipe()
    os.close(read)              # nobody will read the JSON
    try:
        proc = subprocess.run(
            [sys.executable, '-m', 'shaper_ros.cli.shaper_design', str(spec),
             '--out', str(tmp_path), '--json', '--quiet'],
            stdout=write, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write)
    assert proc.returncode == output.EXIT_BROKEN_PIPE
    assert proc.stderr == ''


# -- the guard itself ----------------------------------------------------------
def _raising(exc):
    def main(argv=None):
        raise exc
    return main


@pytest.mark.parametrize('exc, code, line', [
    (SpecError('design.intervals', 'an integer', 'x'), 2,
     "error: design.intervals: expected an integer, got 'x'"),
    (output.UsageError('--out: bad'), 2, 'error: --out: bad'),
    (PermissionError(13, 'Permission denied', 'out/x.csv'), 1,
     'error: out/x.csv: Permission denied'),
    (RuntimeError('boom\nsecond line'), 1,
     'error: RuntimeError: boom second line'),
    (KeyboardInterrupt(), 130, 'interrupted'),
])
def test_guard_maps_failures(capsys, monkeypatch, exc, code, line):
    monkeypatch.delenv(output.DEBUG_VARIABLE, raising=False)
    assert output.run_main(_raising(exc)) == code
    assert capsys.readouterr().err.strip() == line


def test_guard_cuts_long_messages_and_debug_shows_traceback(capsys,
                                                            monkeypatch):
    monkeypatch.delenv(output.DEBUG_VARIABLE, raising=False)
    assert output.run_main(_raising(ValueError('v' * 10000))) == 1
    err = capsys.readouterr().err.strip()
    assert len(err) <= len('error: ') + output.MESSAGE_LIMIT
    assert err.endswith('...') and 'Traceback' not in err
    monkeypatch.setenv(output.DEBUG_VARIABLE, '1')
    assert output.run_main(_raising(ValueError('shown'))) == 1
    assert 'Traceback' in capsys.readouterr().err


def test_every_console_script_is_guarded():
    import importlib
    text = (ROOT / 'setup.py').read_text()
    scripts = re.findall(r"'([\w-]+) = (shaper_ros\.[\w.]+):main'", text)
    tools = [(n, m) for n, m in scripts if '.nodes.' not in m]
    assert len(tools) >= 8
    for name, module in tools:
        main = importlib.import_module(module).main
        assert getattr(main, '__wrapped__', None) is not None, name
