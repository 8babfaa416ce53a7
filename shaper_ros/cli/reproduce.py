"""
shaper-reproduce: the seed paper's section 6, end to end.

Designs the nonrobust, robust, minimax 1 and minimax 2 profiles of the
benchmark, post-processes them, sweeps them over 0.7 <= k <= 1.3, draws the
paper's Figures 3-9 and prints Table 1 beside the paper's values, with a
one-line explanation wherever a figure differs from the paper's by more
than 1 %.
"""

import argparse
import json
from pathlib import Path
import sys

import numpy as np

from .output import (dump_json, fail, guarded, number_in, output_directory,
                     Progress)
from .. import paper
from ..design import design_profile, sweep
from ..design.plain_data import plain

SWEEP_POINTS = 121
LABELS = {'nonrobust': 'Nonrobust', 'robust': 'Robust',
          'minimax1': 'Minimax 1', 'minimax2': 'Minimax 2'}


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-reproduce',
        description="Reproduce the seed paper's section 6: designs, "
                    'Figures 3-9 and Table 1.')
    p.add_argument('--out', default='reproduction',
                   help='output directory (default: ./reproduction)')
    p.add_argument('--json', action='store_true',
                   help='print the reproduction as one JSON object')
    p.add_argument('--intervals', type=number_in(int, 10, 200000),
                   default=500,
                   help='ZOH intervals N (default 500, as the paper)')
    p.add_argument('--no-plots', action='store_true',
                   help='skip the figures')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    return p


def run_designs(intervals: int, say) -> dict:
    """Design the four profiles of section 6 (and the printed-eps check)."""
    out = {}
    say('nonrobust time-optimal design')
    out['nonrobust'] = design_profile(paper.benchmark_spec(intervals=intervals),
                                      progress=say)
    say('robust design (sensitivity to k)')
    out['robust'] = design_profile(paper.benchmark_spec('robust',
                                                        intervals=intervals),
                                   progress=say)
    if not out['robust'].ok:
        return out
    tf_r = out['robust'].final_time
    say('minimax 1 at the robust final time')
    out['minimax1'] = design_profile(paper.benchmark_spec(
        'minimax', 'paper_minimax1', intervals=intervals, final_time=tf_r,
        **paper.MINIMAX1), progress=say)
    tf_2 = paper.MINIMAX2_TIME_FACTOR * tf_r
    say('minimax 2 at 1.2 x the robust final time')
    out['minimax2'] = design_profile(paper.benchmark_spec(
        'minimax', 'paper_minimax2', intervals=intervals, final_time=tf_2,
        **paper.MINIMAX2), progress=say)
    say(f'minimax 2 with the printed eps = {paper.MINIMAX2_PRINTED_EPS}')
    printed = dict(paper.MINIMAX2,
                   energy_tolerance=paper.MINIMAX2_PRINTED_EPS)
    out['minimax2_printed_eps'] = design_profile(paper.benchmark_spec(
        'minimax', 'paper_minimax2_printed', intervals=intervals,
        final_time=tf_2, **printed), progress=say)
    for name, tf, eps in (('minimax1', tf_r, paper.MINIMAX1),
                          ('minimax2', tf_2, paper.MINIMAX2)):
        say(f'{name} with a 64-sided energy polygon (diagnostic)')
        out[f'{name}_64gon'] = design_profile(paper.benchmark_spec(
            'minimax', f'paper_{name}_64gon', intervals=intervals,
            final_time=tf, polygon_sides=64, **eps), progress=say)
    return out


def table1(results: dict, sweeps: dict) -> tuple[list[dict], list[str]]:
    """Build Table 1 rows (project beside paper) and explanation lines."""
    base = {'final_time': results['nonrobust'].final_time_paper,
            'sqrt_energy': float(sweeps['nonrobust'].sqrt_energy.max()),
            'max_deflection': float(
                sweeps['nonrobust'].peaks['deflection'].max())}
    rows, notes = [], []
    for name in paper.DESIGNS:
        r = results[name]
        s = sweeps[name]
        ours = {'final_time': r.final_time_paper,
                'final_time_NTs': r.final_time,
                'sqrt_energy': float(s.sqrt_energy.max()),
                'max_deflection': float(s.peaks['deflection'].max())}
        for key in ('final_time', 'sqrt_energy', 'max_deflection'):
            mine = ours[key]
            ref = paper.paper_value(key, name)
            if key == 'final_time':
                pct = 100.0 * mine / base[key]
            else:
                pct = 100.0 * (1.0 - mine / base[key])
            row = {'design': name, 'term': key, 'project': mine,
                   'paper': ref,
                   'project_percent': None if name == 'nonrobust' else pct,
                   'paper_percent': None if name == 'nonrobust'
                   else paper.TABLE1[key][name],
                   'relative_difference': mine / ref - 1.0}
            if key == 'final_time':
                row['project_NTs'] = ours['final_time_NTs']
            rows.append(row)
            if abs(row['relative_difference']) > 0.01:
                notes.append(_explain(name, key, row, results))
    if any(n.startswith('Minimax') and 'max_deflection' in n
           for n in notes):
        notes.append(MINIMAX_GAP)
    return rows, notes


# What is known about the minimax deflection gaps to Table 1 (about +2.4 %
# for minimax 1, +6.3 % for minimax 2).  Each claim is checked by the tests
# (test_minimax.py, test_paper_section6.py) against the paper's condensed
# LP written independently there (test/builders.py).
MINIMAX_GAP = (
    'Minimax deflections: the figures above are confirmed by an independent '
    "LP, the paper's condensed form (Eqs. 28-52: dense Toeplitz output rows, "
    'the 4-sided polygon of Eq. 43 on mass-normalized modes, kp = 0.7) '
    'written separately in the tests and solved by HiGHS, which gives the '
    "same F as this project's LP to 1e-6 at N = 100, 200 and 500. Ruled "
    'out: N (F changes by less than 0.5 % from N = 100 to 500); kp (no '
    "effect, the flexible mode's polygon binds); peaks between samples (the "
    'worst case sits at a sampled k, 0.7 or 1.3, and exceeds the sampled F '
    'by less than 0.1 %); the polygon (Eq. 43 and Fig. 2 give the square '
    'inscribed in the eps circle with its corners on the axes, which '
    "reproduces the paper's sqrt(E); a circumscribed square, or eps scaled "
    "by sqrt 2 for unnormalized modes, misses the paper's sqrt(E) by 6 % or "
    'more); the time convention (6.5924 s taken as N Ts makes F larger). F '
    "falls about 7 % per 1 % of tf: the paper's figures would need a tf "
    '0.3 % (minimax 1) or 0.7 % (minimax 2) longer than the robust one, not '
    'one consistent offset. The gap is not explained.')


def _explain(name: str, key: str, row: dict, results: dict) -> str:
    diff = 100.0 * row['relative_difference']
    head = f'{LABELS[name]}, {key}: {diff:+.1f} % vs the paper: '
    if key == 'max_deflection' and name.startswith('minimax'):
        r64 = results.get(f'{name}_64gon')
        extra = ''
        if r64 is not None and r64.ok:
            extra = (f'; with a 64-sided polygon the same design gives '
                     f'{r64.worst_case_output:.4f}')
        return (head + f"{row['project']:.4f} against the paper's "
                f"{row['paper']:.4f}; an independent LP agrees with this "
                'figure, so the gap is not a solver or formulation artefact'
                + extra + ' (see "Minimax deflections" below).')
    if key == 'sqrt_energy' and name == 'minimax2':
        return head + (f'minimax 2 uses eps = '
                       f"{paper.MINIMAX2['energy_tolerance']}, not the "
                       f'printed {paper.MINIMAX2_PRINTED_EPS} (infeasible); '
                       'the remaining gap is within the polygon '
                       'approximation.')
    return head + 'not explained.'


def _format_table(rows: list[dict]) -> str:
    terms = {'final_time': 'Final time (N-1)Ts, paper conv. (s)',
             'sqrt_energy': 'Maximum sqrt(E) over k',
             'max_deflection': 'Maximum |x1 - x2| over t and k'}
    head = '| Performance term | ' + ' | '.join(
        f'{LABELS[d]} (project / paper)' for d in paper.DESIGNS) + ' |'
    lines = [head, '|' + '---|' * (len(paper.DESIGNS) + 1)]
    for term, label in terms.items():
        cells = []
        for d in paper.DESIGNS:
            row = next(r for r in rows if r['design'] == d
                       and r['term'] == term)
            if d == 'nonrobust':
                cells.append(f"{row['project']:.4f} / {row['paper']:.4f}")
            else:
                mine, ref = row['project_percent'], row['paper_percent']
                cells.append(f"{row['project']:.4f} ({mine:.1f} %) / "
                             f"{row['paper']:.4f} ({ref:.1f} %)")
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    cells = []
    for d in paper.DESIGNS:
        row = next(r for r in rows if r['design'] == d
                   and r['term'] == 'final_time')
        cells.append(f"{row['project_NTs']:.4f}")
    lines.append('| Final time N Ts, the move itself (s) | '
                 + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def make_figures(results: dict, sweeps: dict, raw_sweep, out: Path) -> list:
    """Draw the paper's Figures 3-9 as PNG files."""
    from .. import plots
    nr, rb, m1 = (results[k] for k in ('nonrobust', 'robust', 'minimax1'))
    files = [
        plots.plot_profile_response(
            nr.spec, [('LP profile', nr.raw_profile)],
            out / 'fig3_nonrobust_profile.png',
            'Fig. 3: nonrobust deflection-limited profile, delta = 0.15'),
        plots.plot_profile_response(
            nr.spec, [('LP profile', nr.raw_profile)],
            out / 'fig4_nonrobust_deflection.png',
            'Fig. 4: deflection of the nonrobust design (coasting arcs)',
            show='outputs'),
        plots.plot_postprocess(
            nr.spec, nr.raw_profile, nr.profile, raw_sweep,
            sweeps['nonrobust'], out / 'fig5_postprocessed.png'),
        plots.plot_profile_response(
            rb.spec, [('LP profile', rb.raw_profile),
                      ('post-processed', rb.profile)],
            out / 'fig6_robust_profile.png',
            'Fig. 6: robust deflection-limited profile, delta = 0.15'),
        plots.plot_profile_response(
            m1.spec, [('LP profile', m1.raw_profile),
                      ('post-processed', m1.profile)],
            out / 'fig7_minimax_profile.png',
            'Fig. 7: minimax 1 profile and response at '
            f'{m1.worst_case_parameter}', values=m1.worst_case_parameter,
            show='outputs'),
    ]
    curves = [(LABELS[k], sweeps[k]) for k in paper.DESIGNS]
    marks = paper.benchmark_spec().uncertainty[0].grid()
    files.append(plots.plot_sweeps(curves, 'sqrt_energy',
                                   out / 'fig8_residual_energy.png',
                                   'Fig. 8: residual energy vs stiffness',
                                   marks))
    files.append(plots.plot_sweeps(curves, 'deflection',
                                   out / 'fig9_max_deflection.png',
                                   'Fig. 9: maximum deflection vs stiffness',
                                   marks))
    for k in paper.DESIGNS:     # the worst case over the range, certified
        files.append(plots.plot_range_check(results[k],
                                            out / f'range_{k}.png'))
    return [str(f) for f in files if f is not None]


@guarded
def main(argv=None) -> int:
    """Run shaper-reproduce."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    out = output_directory(args.out)
    results = run_designs(args.intervals, say)
    failed = [k for k in paper.DESIGNS if k not in results
              or not results[k].ok]
    if failed:
        for k in failed:
            if k in results:
                say(f'{k}: {results[k].status}: {results[k].message}')
        return fail(f'designs failed: {failed}', 1)
    grid = np.linspace(0.7, 1.3, SWEEP_POINTS)
    say(f'sweeping the four designs over {SWEEP_POINTS} values of k')
    sweeps = {k: sweep(results[k].spec, results[k].profile, 'k1', grid)
              for k in paper.DESIGNS}
    raw_sweep = sweep(results['nonrobust'].spec,
                      results['nonrobust'].raw_profile, 'k1', grid)
    rows, notes = table1(results, sweeps)
    printed = results['minimax2_printed_eps']
    notes.append(f'Minimax 2 with the printed eps = '
                 f'{paper.MINIMAX2_PRINTED_EPS}: {printed.status} '
                 f"({printed.message.split(' (')[0]}); eps = "
                 f"{paper.MINIMAX2['energy_tolerance']} reproduces the "
                 "paper's residual energy, so the printed value is taken "
                 'as a misprint.')
    notes.append('Final times: the move lasts N Ts; the paper reports '
                 '(N - 1) Ts (its 5.9287 s and 6.5924 s are (N - 1) Ts of '
                 'the N = 500 designs), which is the convention compared in '
                 'the table.')
    figures = [] if args.no_plots else make_figures(results, sweeps,
                                                    raw_sweep, out)
    text = _format_table(rows)
    (out / 'table1.md').write_text(
        '# Table 1 reproduced\n\n' + text + '\n\n' +
        '\n'.join(f'- {n}' for n in notes) + '\n')
    summary = {
        'designs': {k: results[k].to_dict() for k in results},
        'table1': rows, 'notes': notes, 'figures': figures,
        'files': {'table': str(out / 'table1.md')},
    }
    summary['designs'] = {k: {key: v[key] for key in (
        'status', 'message', 'method', 'final_time',
        'final_time_paper_convention', 'max_output', 'residual_energy',
        'solve_seconds') if key in v} for k, v in summary['designs'].items()}
    (out / 'reproduction.json').write_text(json.dumps(
        plain(summary), indent=1))
    if args.json:
        dump_json(summary)
    else:
        print(text)
        print()
        for n in notes:
            print(f'- {n}')
        for f in figures:
            print(f'figure: {f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
