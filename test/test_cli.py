"""The offline command line: shaper-design, shaper-reproduce, shaper-bench."""

import json
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest
from shaper_ros import paper
from shaper_ros.bench import design_bench as bench
from shaper_ros.cli import shaper_design as design_cli
from shaper_ros.design import Profile
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


def run(module: str, *args: str, check: bool = True):
    """Run a CLI module in a fresh interpreter, as a user would."""
    proc = subprocess.run([sys.executable, '-m', module, *args],
                          capture_output=True, text=True, timeout=600)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_design_json_and_files(tmp_path):
    proc = run('shaper_ros.cli.shaper_design', str(CONFIG / 'paper_nonrobust.yaml'),
               '--out', str(tmp_path), '--json', '--plot')
    report = json.loads(proc.stdout)           # stdout is one JSON object
    for key in ('status', 'method', 'final_time', 'sample_time', 'intervals',
                'max_output', 'residual_energy', 'solve_seconds'):
        assert key in report
    assert report['status'] == 'optimal'
    assert report['method'] == 'time_optimal'
    assert report['intervals'] == 500
    assert report['sample_time'] * 500 == pytest.approx(report['final_time'])
    # paper section 6: tf = 5.9287 s in its (N - 1) Ts convention
    assert report['final_time_paper_convention'] == pytest.approx(5.9287,
                                                                  rel=5e-4)
    # post-processing keeps the deflection at the limit (0.15) within 0.1 %
    assert report['max_output'] == pytest.approx(0.15, rel=1e-3)
    profile = Profile.from_csv(tmp_path / 'paper_nonrobust.csv')
    assert profile.final_time == pytest.approx(report['final_time'])
    assert np.abs(profile.values).max() <= 1.0 + 1e-9
    saved = yaml.safe_load((tmp_path / 'paper_nonrobust_report.yaml')
                           .read_text())
    assert saved['result']['final_time'] == pytest.approx(
        report['final_time'])
    assert (tmp_path / 'paper_nonrobust.png').stat().st_size > 10_000
    assert 'final-time search' in proc.stderr     # progress on stderr


def test_design_minimax_json_keys(tmp_path):
    proc = run('shaper_ros.cli.shaper_design', str(CONFIG / 'paper_minimax1.yaml'),
               '--out', str(tmp_path), '--json', '--quiet')
    report = json.loads(proc.stdout)
    assert report['status'] == 'optimal'
    assert report['worst_case_parameter'] == {'k1': 0.7}   # paper: at k=0.7
    assert report['worst_case_output'] == pytest.approx(0.18, rel=0.05)
    assert proc.stderr == ''


@pytest.mark.parametrize('text, code, match', [
    ('plant: {masses: [1, -1]}\nmove: {from: [0, 0], to: [1, 1]}\n'
     'input_limit: 1\n', 2, r'plant\.masses\[1\]: expected a positive'),
    ('plant: [\n', 2, r'file: expected valid YAML'),
])
def test_design_bad_spec_exit_code(tmp_path, text, code, match):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(text)
    proc = run('shaper_ros.cli.shaper_design', str(spec), check=False)
    assert proc.returncode == code
    assert proc.stdout == ''
    assert re.search(match, proc.stderr), proc.stderr


def test_design_infeasible_is_reported(tmp_path):
    data = paper.benchmark_data('minimax', 'tight', final_time=7.9269,
                                energy_tolerance=0.0005)
    spec = tmp_path / 'tight.yaml'
    spec.write_text(yaml.safe_dump(data))
    rc = design_cli.main([str(spec), '--out', str(tmp_path), '--quiet'])
    assert rc == 1
    saved = yaml.safe_load((tmp_path / 'tight_report.yaml').read_text())
    assert saved['result']['status'] == 'infeasible'
    assert 'eps = 0.0005' in saved['result']['message']
    assert not (tmp_path / 'tight.csv').exists()


@pytest.mark.slow
def test_reproduce_table_and_figures(tmp_path):
    proc = run('shaper_ros.cli.reproduce', '--out', str(tmp_path), '--json',
               '--quiet')
    out = json.loads(proc.stdout)
    rows = {(r['design'], r['term']): r for r in out['table1']}
    assert len(rows) == 12
    # Table 1 (paper): nonrobust sqrt(E) 0.1485, max deflection 0.3809
    assert rows['nonrobust', 'sqrt_energy']['project'] == pytest.approx(
        0.1485, rel=0.01)
    assert rows['nonrobust', 'max_deflection']['project'] == pytest.approx(
        0.3809, rel=0.01)
    # every row off by more than 1 % has an explanation line
    off = [k for k, r in rows.items() if abs(r['relative_difference']) > 0.01]
    for design, term in off:
        label = {'minimax1': 'Minimax 1', 'minimax2': 'Minimax 2',
                 'robust': 'Robust', 'nonrobust': 'Nonrobust'}[design]
        assert any(n.startswith(f'{label}, {term}') for n in out['notes'])
    assert any('printed eps = 0.0005: infeasible' in n for n in out['notes'])
    names = sorted(Path(f).name for f in out['figures'])
    assert [n[:4] for n in names] == ['fig3', 'fig4', 'fig5', 'fig6', 'fig7',
                                      'fig8', 'fig9']
    assert (tmp_path / 'table1.md').read_text().count('|') > 20


def test_bench_small_run():
    rows = []
    args = bench.build_parser().parse_args(
        ['--sizes', '60', '--repeat', '1', '--designs', 'nonrobust',
         '--quiet'])
    rows.append(bench.run_case('nonrobust', 60, args, lambda m: None, None))
    row = rows[0]
    assert row['status'] == 'optimal'
    assert row['baseline_status'] == 'optimal'
    # the certified brackets of the two methods overlap
    lo, hi = row['baseline_bracket']
    clo, chi = row['converged_bracket']
    assert max(lo, clo) <= min(hi, chi) * (1 + 1e-12)
    assert abs(row['tf_rel_error']) <= 2e-5
