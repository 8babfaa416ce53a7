"""The offline command line: shaper-design, shaper-reproduce, shaper-bench."""

import json
from pathlib import Path
import re
import subprocess
import sys

from builders import condensed_minimax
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
    assert (tmp_path / 'paper_nonrobust_range.png').stat().st_size > 10_000
    assert 'final-time search' in proc.stderr     # progress on stderr


def test_design_minimax_json_keys(tmp_path):
    proc = run('shaper_ros.cli.shaper_design', str(CONFIG / 'paper_minimax1.yaml'),
               '--out', str(tmp_path), '--json', '--quiet')
    report = json.loads(proc.stdout)
    assert report['status'] == 'optimal'
    assert report['worst_case_parameter'] == {'k1': 0.7}   # paper: at k=0.7
    # the paper's condensed minimax LP (builders.py) at the config's tf:
    # its F up to the peaks between samples (Table 1's 0.1802 is 2.3 %
    # lower, see test_paper_section6.py)
    data = yaml.safe_load((CONFIG / 'paper_minimax1.yaml').read_text())
    ref = condensed_minimax(data['design']['final_time'], 500,
                            np.linspace(0.7, 1.3, 5), 0.03, 0.7)  # sec. 6
    assert ref.status == 0, ref.message
    assert report['worst_case_output'] == pytest.approx(ref.fun, rel=2e-3)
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
    # off by more than 1 %: only the minimax worst deflections (the known
    # gaps of test_paper_section6.py, about +2.3 % and +6.3 %)
    off = {k for k, r in rows.items() if abs(r['relative_difference']) > 0.01}
    assert off == {('minimax1', 'max_deflection'),
                   ('minimax2', 'max_deflection')}
    notes = out['notes']
    ks = np.linspace(0.7, 1.3, 5)
    for name, label, design in (('minimax1', 'Minimax 1', paper.MINIMAX1),
                                ('minimax2', 'Minimax 2', paper.MINIMAX2)):
        row = rows[name, 'max_deflection']
        # the printed figure is the paper's condensed minimax LP (written
        # independently in builders.py) at the same tf, up to the peaks
        # between samples
        ref = condensed_minimax(out['designs'][name]['final_time'], 500, ks,
                                design['energy_tolerance'],
                                design['pseudo_spring'])
        assert ref.status == 0, ref.message
        assert row['project'] == pytest.approx(ref.fun, rel=2e-3)
        # its note names both figures and says what the independent LP
        # showed
        (note,) = [n for n in notes
                   if n.startswith(f'{label}, max_deflection')]
        assert f"{row['project']:.4f} against the paper's " \
               f"{row['paper']:.4f}" in note, note
        assert 'an independent LP agrees with this figure' in note, note
        assert 'not a solver or formulation artefact' in note, note
    # one note says what was ruled out (each claim: test_minimax.py)
    (gap,) = [n for n in notes if n.startswith('Minimax deflections')]
    for cause in ('confirmed by an independent LP', 'Ruled out: N (',
                  'kp (no effect', 'peaks between samples (',
                  'the polygon (', 'the time convention (',
                  'not explained'):
        assert cause in gap, (cause, gap)
    (printed,) = [n for n in notes if 'printed eps' in n]
    assert printed.startswith('Minimax 2 with the printed eps = 0.0005: '
                              'infeasible'), printed
    assert 'eps = 0.005 reproduces' in printed, printed
    (times,) = [n for n in notes if n.startswith('Final times')]
    assert 'the move lasts N Ts; the paper reports (N - 1) Ts' in times
    # no citation of files outside the repository
    text = (tmp_path / 'table1.md').read_text()
    assert 'REFERENCE' not in text and not any('REFERENCE' in n
                                               for n in notes)
    names = sorted(Path(f).name for f in out['figures'])
    assert [n[:4] for n in names] == ['fig3', 'fig4', 'fig5', 'fig6', 'fig7',
                                      'fig8', 'fig9'] + ['rang'] * 4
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
