"""
shaper-bench: time the paper's designs against the paper's method.

For each N it runs, in this process, the project's design (sparse LP,
gamma search on a resolution ladder with warm starts) and the baseline
(condensed LP of Eqs. 9/12, bisection on tf; see
``shaper_ros.bench.paper_method``), and prints wall times, their ratio, and the
accuracy of the final time: against a converged search (tolerance 1e-9, a
certified bracket) and against the baseline's bracket.
"""

import argparse
import statistics
import sys
import time

from . import paper_method
from .. import paper
from ..cli.output import dump_json, Progress
from ..design import design_profile, parameter_samples
from ..design.lp import SolverOptions


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-bench',
        description="Benchmark the paper's designs against the condensed "
                    "LP with bisection (the paper's method).")
    p.add_argument('--sizes', type=int, nargs='+',
                   default=[250, 500, 1000, 2000], help='values of N')
    p.add_argument('--designs', nargs='+',
                   default=['nonrobust', 'robust', 'minimax'],
                   choices=['nonrobust', 'robust', 'minimax'])
    p.add_argument('--repeat', type=int, default=3,
                   help='runs of the project design per case (median)')
    p.add_argument('--baseline-max', type=int, default=1000,
                   help='largest N for the baseline (dense rows grow as '
                        'N^2; default 1000)')
    p.add_argument('--json', action='store_true',
                   help='print the figures as one JSON object')
    p.add_argument('--quiet', action='store_true')
    return p


def _spec(name: str, N: int, tf_robust: float | None):
    if name == 'nonrobust':
        return paper.benchmark_spec(intervals=N)
    if name == 'robust':
        return paper.benchmark_spec('robust', intervals=N)
    return paper.benchmark_spec('minimax', intervals=N,
                                final_time=tf_robust, **paper.MINIMAX1)


def run_case(name: str, N: int, args, say, tf_robust: float) -> dict:
    """Time one design at one N (project, converged, baseline)."""
    spec = _spec(name, N, tf_robust)
    times, result = [], None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        result = design_profile(spec)
        times.append(time.perf_counter() - t0)
    row = {'design': name, 'N': N, 'status': result.status,
           'project_seconds': statistics.median(times),
           'project_lp_solves': result.lp_solves}
    if name == 'minimax':
        row['objective'] = result.objective
    else:
        row['final_time'] = result.final_time
        tight = design_profile(spec.with_design(time_tolerance=1e-9))
        row['converged_bracket'] = list(tight.bracket)
        row['tf_rel_error'] = result.final_time / tight.final_time - 1.0
    if N <= args.baseline_max:
        say(f'{name} N = {N}: baseline')
        sens = ['k1'] if name == 'robust' else []
        if name == 'minimax':
            b = paper_method.minimax(spec, parameter_samples(spec),
                                     SolverOptions(algorithm='simplex'))
            row['baseline_objective'] = b.objective
            if result.objective and b.objective == b.objective:
                row['objective_rel_diff'] = result.objective / \
                    b.objective - 1.0
        else:
            b = paper_method.time_optimal(spec, sens)
            row['baseline_final_time'] = b.final_time
            row['baseline_bracket'] = list(b.bracket)
            row['baseline_lp_solves'] = b.lp_solves
        row['baseline_status'] = b.status
        row['baseline_seconds'] = b.seconds
        row['speedup'] = b.seconds / row['project_seconds']
    return row


def _format(rows: list[dict]) -> str:
    lines = [f"{'design':<10} {'N':>5} {'project s':>10} {'LPs':>4} "
             f"{'baseline s':>11} {'LPs':>4} {'speedup':>8} "
             f"{'tf or F':>10} {'tf err':>9} {'cost/N ratio':>12}"]
    prev: dict = {}
    for r in rows:
        base = (f"{r['baseline_seconds']:11.3f} "
                f"{r.get('baseline_lp_solves', 1):4d} "
                f"{r['speedup']:8.1f}") if 'baseline_seconds' in r else \
            f"{'skipped':>11} {'':>4} {'':>8}"
        value = r.get('final_time', r.get('objective'))
        err = f"{r['tf_rel_error']:9.1e}" if 'tf_rel_error' in r else \
            f"{'':>9}"
        growth = ''
        p = prev.get(r['design'])
        if p is not None:
            ratio = (r['project_seconds'] / p['project_seconds']) / (
                r['N'] / p['N'])
            growth = f'{ratio:12.2f}'
        prev[r['design']] = r
        lines.append(f"{r['design']:<10} {r['N']:5d} "
                     f"{r['project_seconds']:10.3f} "
                     f"{r['project_lp_solves']:4d} {base} {value:10.6f} "
                     f'{err} {growth:>12}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Run shaper-bench."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    rows = []
    tf_robust = None
    if 'minimax' in args.designs:
        say('robust design at N = 500 for the minimax final time')
        tf_robust = design_profile(paper.benchmark_spec('robust')).final_time
    for name in args.designs:
        for N in args.sizes:
            say(f'{name} N = {N}: project')
            rows.append(run_case(name, N, args, say, tf_robust))
    if args.json:
        dump_json({'rows': rows})
    else:
        print(_format(rows))
        print('\ntf err: (project tf) / (converged tf, tolerance 1e-9) - 1;'
              ' cost/N ratio: (t_N / t_prev) / (N / N_prev), 1 = linear.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
