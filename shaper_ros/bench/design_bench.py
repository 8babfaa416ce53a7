"""
shaper-bench: time the paper's designs, check their accuracy, compare.

For each design (nonrobust, robust, minimax with five samples) and each N
it runs in this process:

- the project's design as a user gets it (continuous-time limits,
  certified, smoothed to the least total variation), median wall and CPU
  time of ``--repeat`` runs, with the smoothing stage's own time and the
  same design without it (``design.smoothing: none``): what it adds;
- the converged optimum it must be close to: the same design on the full
  grid (one force value per sample) at ``--reference-n`` samples with a
  search tolerance of 1e-9 (the discrete optimum converges like N^-1.3, so
  the optimum at N = 2000 is the continuous-time one to about 1e-5), and,
  where N <= ``--reference-max``, the same at N itself (what holding the
  force over groups of samples above N = 1000 costs);
- where N <= ``--baseline-max``, the paper's method (condensed LP of Eqs.
  9/12 with bisection; ``shaper_ros.bench.paper_method``) beside the
  project's design in the paper's sample convention, whose converged
  bracket must overlap the baseline's.

It prints the figures, the cost per N against the previous size (1 =
linear), the peak memory of the largest case, and the figures measured on
this machine before issue 9 (from the README) as a reference.
"""

import argparse
import resource
import statistics
import sys
import time
import tracemalloc

from . import paper_method
from .. import paper
from ..cli.output import dump_json, guarded, number_in, Progress
from ..design import design_profile, grid, parameter_samples
from ..design.lp import SolverOptions

# Measured before issue 9 (README, "Benchmarks", and the issue's own
# timings of the same code): seconds, samples convention; None: failed.
PRE_ISSUE = {
    ('nonrobust', 500): 0.12, ('robust', 500): 0.17, ('minimax', 500): 0.26,
    ('nonrobust', 6000): 2.7, ('robust', 6000): None,
    ('minimax', 6000): 17.5,
}
PRE_ISSUE_NOTE = ('before issue 9, samples convention: N = 500 0.12 / 0.17 '
                  '/ 0.26 s (README: 0.17 / 0.30 / 0.45 s on a busier '
                  'run); N = 6000 nonrobust 2.7 s, minimax 17.5 s, robust '
                  'failed (interior point time limit, 120 s)')
# Targets of issue 9 on a 2-core machine (s).
TARGETS = {('nonrobust', 500): 0.06, ('robust', 500): 0.1,
           ('minimax', 500): 0.15, ('nonrobust', 6000): 0.5,
           ('robust', 6000): 1.5, ('minimax', 6000): 2.0}


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-bench',
        description="Benchmark the paper's designs: time, accuracy against "
                    "the converged optimum, and the paper's method.")
    p.add_argument('--sizes', type=number_in(int, 10, 200000), nargs='+',
                   default=[500, 2000, 6000, 20000], help='values of N')
    p.add_argument('--designs', nargs='+',
                   default=['nonrobust', 'robust', 'minimax'],
                   choices=['nonrobust', 'robust', 'minimax'])
    p.add_argument('--repeat', type=number_in(int, 1, 1000), default=3,
                   help='runs of the project design per case (median)')
    p.add_argument('--baseline-max', type=number_in(int, 0, 200000),
                   default=1000,
                   help='largest N for the baseline (dense rows grow as '
                        'N^2; default 1000)')
    p.add_argument('--reference-n', type=number_in(int, 10, 200000),
                   default=2000,
                   help='N of the converged optimum (full grid, tolerance '
                        '1e-9; default 2000)')
    p.add_argument('--reference-max', type=number_in(int, 0, 200000),
                   default=2000,
                   help='largest N also compared with its own full grid '
                        '(default 2000)')
    p.add_argument('--no-memory', action='store_true',
                   help='skip the peak-memory run of the largest N')
    p.add_argument('--json', action='store_true',
                   help='print the figures as one JSON object')
    p.add_argument('--quiet', action='store_true')
    return p


def _spec(name: str, N: int, tf_robust: float | None, limits: str,
          **design):
    if name == 'nonrobust':
        return paper.benchmark_spec(intervals=N, limits=limits, **design)
    if name == 'robust':
        return paper.benchmark_spec('robust', intervals=N, limits=limits,
                                    **design)
    return paper.benchmark_spec('minimax', intervals=N, limits=limits,
                                final_time=tf_robust or 6.60575,
                                **paper.MINIMAX1, **design)


def _run(spec) -> tuple:
    """Design ``spec`` once: result, wall and CPU seconds."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = design_profile(spec)
    return result, time.perf_counter() - t0, time.process_time() - c0


def _timed(spec, repeat: int):
    runs = [_run(spec) for _ in range(repeat)]
    return (runs[-1][0], statistics.median(r[1] for r in runs),
            statistics.median(r[2] for r in runs))


def _timed_pair(spec, plain, repeat: int):
    """Time ``spec`` and ``plain`` alternately: result, wall, cpu, wall."""
    runs, plain_walls = [], []
    for _ in range(repeat):
        runs.append(_run(spec))
        plain_walls.append(_run(plain)[1])
    return (runs[-1][0], statistics.median(r[1] for r in runs),
            statistics.median(r[2] for r in runs),
            statistics.median(plain_walls))


def _value(result, name: str) -> float:
    return result.objective if name == 'minimax' else result.final_time


def converged(name: str, N: int, tf_robust: float | None) -> float:
    """Return the design's optimum on the full grid of N, to 1e-9."""
    spec = _spec(name, N, tf_robust, 'continuous', smoothing='none')
    tight = spec if name == 'minimax' else \
        spec.with_design(time_tolerance=1e-9)
    level = grid.EXACT_LEVEL
    grid.EXACT_LEVEL = 10 ** 9        # one force value per sample
    try:
        ref = design_profile(tight)
    finally:
        grid.EXACT_LEVEL = level
    return _value(ref, name)


def run_case(name: str, N: int, args, say, tf_robust: float | None,
             reference: float | None = None) -> dict:
    """Time one design at one N; its references and the baseline."""
    say(f'{name} N = {N}: project')
    spec = _spec(name, N, tf_robust, 'continuous', smoothing='tv')
    # the same design without the smoothing stage: what smoothing adds;
    # the two run alternately, so a load that changes meanwhile falls on
    # both (run one after the other, the ratio swung from -58 % to +160 %
    # on a shared machine)
    result, wall, cpu, plain_wall = _timed_pair(
        spec, _spec(name, N, tf_robust, 'continuous', smoothing='none'),
        args.repeat)
    smoothing = result.extra.get('smoothing', {})
    row = {'design': name, 'N': N, 'status': result.status,
           'project_seconds': wall, 'project_cpu_seconds': cpu,
           'unsmoothed_seconds': plain_wall,
           'smoothing_seconds': smoothing.get('seconds'),
           'smoothing_added': wall / plain_wall - 1.0,
           'total_variation_lp': result.to_dict().get('total_variation_lp'),
           'total_variation': result.to_dict().get('total_variation'),
           'project_lp_solves': result.lp_solves,
           'force_values': result.extra.get('force_values'),
           'value': _value(result, name)}
    if name == 'minimax':
        row['objective'] = result.objective
        row['objective_samples'] = result.extra.get('objective_samples')
    else:
        row['final_time'] = result.final_time
        row['final_time_samples'] = result.extra.get('final_time_samples')
    if reference is not None:
        row['converged'] = reference
        row['rel_error'] = row['value'] / reference - 1.0
    if N <= args.reference_max:
        say(f'{name} N = {N}: its own full grid, to 1e-9')
        row['full_grid'] = converged(name, N, tf_robust)
        row['full_grid_rel_error'] = row['value'] / row['full_grid'] - 1.0
        if name != 'minimax':
            row['tf_rel_error'] = row['full_grid_rel_error']
    if N <= args.baseline_max:
        _baseline(row, name, N, args, say, tf_robust)
    return row


def _baseline(row: dict, name: str, N: int, args, say,
              tf_robust: float | None) -> None:
    """Run the paper's method beside the project's sample convention."""
    say(f'{name} N = {N}: sample convention and baseline')
    spec = _spec(name, N, tf_robust, 'samples')
    result, wall, _ = _timed(spec, args.repeat)
    row['samples_seconds'] = wall
    if name == 'minimax':
        row['objective_samples'] = result.objective
        b = paper_method.minimax(spec, parameter_samples(spec),
                                 SolverOptions(algorithm='simplex'))
        row['baseline_objective'] = b.objective
        if result.objective and b.objective == b.objective:
            row['objective_rel_diff'] = result.objective / b.objective - 1.0
    else:
        tight = design_profile(spec.with_design(time_tolerance=1e-9))
        row['converged_bracket'] = list(tight.bracket)
        b = paper_method.time_optimal(
            spec, ['k1'] if name == 'robust' else [])
        row['baseline_final_time'] = b.final_time
        row['baseline_bracket'] = list(b.bracket)
        row['baseline_lp_solves'] = b.lp_solves
    row['baseline_status'] = b.status
    row['baseline_seconds'] = b.seconds
    row['speedup'] = b.seconds / row['samples_seconds']


def peak_memory(name: str, N: int, tf_robust: float | None) -> dict:
    """Peak Python memory (tracemalloc, MB) of one design, and the RSS."""
    spec = _spec(name, N, tf_robust, 'continuous', smoothing='tv')
    tracemalloc.start()
    try:
        design_profile(spec)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {'design': name, 'N': N, 'python_peak_mb': peak / 2 ** 20,
            'process_peak_rss_mb': rss}


def _cell(value, width: int, spec: str) -> str:
    return f'{value:{width}{spec}}' if value is not None else ' ' * width


def _format(rows: list[dict]) -> str:
    lines = [f"{'design':<10} {'N':>6} {'wall s':>8} {'cpu s':>7} "
             f"{'unsmooth s':>10} "
             f"{'target':>7} {'before':>7} {'LPs':>4} {'value':>11} "
             f"{'vs conv':>9} {'vs full':>9} {'samples':>11} {'base s':>8} "
             f"{'speedup':>8} {'cost/N':>7} {'smooth s':>8} {'+smooth':>7}"]
    prev: dict = {}
    for r in rows:
        key = (r['design'], r['N'])
        target = _cell(TARGETS.get(key), 7, '.2f')
        before = _cell(PRE_ISSUE.get(key), 7, '.2f') if key not in \
            PRE_ISSUE or PRE_ISSUE[key] is not None else f"{'failed':>7}"
        err = _cell(r.get('rel_error'), 9, '.1e') + ' ' + \
            _cell(r.get('full_grid_rel_error'), 9, '.1e')
        samples = _cell(r.get('final_time_samples',
                              r.get('objective_samples')), 11, '.7f')
        base = _cell(r.get('baseline_seconds'), 8, '.3f') + ' ' + \
            _cell(r.get('speedup'), 8, '.1f')
        growth = None
        p = prev.get(r['design'])
        if p is not None:
            growth = (r['project_cpu_seconds'] / p['project_cpu_seconds']) \
                / (r['N'] / p['N'])
        prev[r['design']] = r
        lines.append(f"{r['design']:<10} {r['N']:6d} "
                     f"{r['project_seconds']:8.3f} "
                     f"{r['project_cpu_seconds']:7.3f} "
                     f"{_cell(r.get('unsmoothed_seconds'), 10, '.3f')} "
                     f'{target} {before} '
                     f"{r['project_lp_solves']:4d} {r['value']:11.7f} {err} "
                     f"{samples} {base} {_cell(growth, 7, '.2f')} "
                     f"{_cell(r.get('smoothing_seconds'), 8, '.3f')} "
                     f"{_cell(r.get('smoothing_added'), 7, '.0%')}")
    return '\n'.join(lines)


@guarded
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
        say(f'{name}: converged optimum at N = {args.reference_n}')
        reference = converged(name, args.reference_n, tf_robust)
        for N in args.sizes:
            rows.append(run_case(name, N, args, say, tf_robust, reference))
    memory = []
    if not args.no_memory:
        for name in args.designs:
            say(f'{name} N = {max(args.sizes)}: peak memory')
            memory.append(peak_memory(name, max(args.sizes), tf_robust))
    if args.json:
        dump_json({'rows': rows, 'memory': memory,
                   'pre_issue': PRE_ISSUE_NOTE})
        return 0
    print(_format(rows))
    print('\nwall/cpu s: median of the project design as a user gets it '
          '(continuous-time limits, certified, smoothed, with the worst case '
          'over the uncertainty range); unsmooth s: the same with '
          'design.smoothing: none, the design of issue 9 (which came before '
          'the smoothing stage); target: issue 9 on 2 cores, for the '
          'unsmoothed design and (issue 13) for wall s; before: '
          f'{PRE_ISSUE_NOTE}.')
    print('value: tf (s) or minimax F; vs conv: against the converged '
          f'optimum (full grid of N = {args.reference_n}, search to 1e-9); '
          'vs full: against the full grid of the same N (what grouping the '
          "samples costs); samples: the same in the paper's sample "
          "convention; base s: the paper's method (condensed "
          'LP, bisection), speedup against the project in the sample '
          'convention; cost/N: (cpu_N / cpu_prev) / (N / N_prev), 1 = '
          'linear; smooth s: the smoothing stage (least total variation, '
          'design.smoothing: tv) as the design reports it; +smooth: the '
          "design's wall time over the same design with design.smoothing: "
          'none, run here (issue 13: at most +50 %).')
    for m in memory:
        print(f"peak memory {m['design']} N = {m['N']}: "
              f"{m['python_peak_mb']:.0f} MB of Python objects (tracemalloc)"
              f", process peak RSS {m['process_peak_rss_mb']:.0f} MB")
    return 0


if __name__ == '__main__':
    sys.exit(main())
