"""
shaper-bench-delivery: the ROS run against the design it delivers.

Runs the demo's pipeline (plant simulator, shaper, recorder as separate
processes; the paper's three designs on the nominal and the k = 0.7 plant)
at each publish rate, on an idle machine and with CPU-bound processes
beside it, and compares every recorded maneuver with the design module's
prediction for the plant the simulator ran: the measured peak output
against the predicted one (relative), and the measured residual sqrt(E)
against the predicted one (absolute).  The baseline is the prediction,
computed in the same process from the recorded profile.

Targets: peak within 0.3 % and sqrt(E) within 1e-3 of the prediction.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from ..cli.output import dump_json, guarded, Progress
from ..processes import private_domain

PEAK_TARGET = 3e-3
ENERGY_TARGET = 1e-3
BURNER = 'while True: pass'


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-bench-delivery',
        description='Fly the paper designs over ROS at several rates, idle '
                    'and loaded, against the offline prediction.')
    p.add_argument('--rates', type=float, nargs='+',
                   default=[100.0, 500.0, 1000.0],
                   help='publish rates of force and states (Hz)')
    p.add_argument('--loads', type=int, nargs='+', default=[0, 1],
                   help='CPU-bound processes beside the pipeline')
    p.add_argument('--priority', type=int, nargs='+', default=[0],
                   help="the shaper's stream_priority (0: normal, 1-99: "
                        'SCHED_FIFO); each one is a run')
    p.add_argument('--settle', type=float, default=1.0,
                   help='seconds recorded after each maneuver')
    p.add_argument('--out', default='',
                   help='keep the runs here (default: a temporary folder)')
    p.add_argument('--json', action='store_true')
    p.add_argument('--quiet', action='store_true')
    return p


def _burners(count: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, '-c', BURNER])
            for _ in range(count)]


def run_case(rate: float, load: int, out: Path, settle: float,
             say, priority: int = 0) -> list[dict]:
    """Fly the demo's maneuvers once; return a row per maneuver."""
    from ..analysis import analyze
    from ..cli.demo import run_pipeline
    burners = _burners(load)
    try:
        bag = run_pipeline(out, rate, settle, say,
                           ('-p', f'stream_priority:={priority}'))
    finally:
        for proc in burners:
            proc.kill()
            proc.wait()
    rows = []
    for m in analyze(bag).maneuvers:
        peak, peak_pred = m.measured['max_output'], m.predicted['max_output']
        e, e_pred = (m.measured['residual_energy'],
                     m.predicted['residual_energy'])
        rows.append({
            'rate': rate, 'load': load, 'priority': priority,
            'maneuver': m.index,
            'method': m.method, 'plant': m.plant_values,
            'peak': peak, 'peak_predicted': peak_pred,
            'peak_error': peak / peak_pred - 1.0,
            'peak_delivered': m.delivered.get('max_output'),
            'late_ms_p99': (m.measured.get('delivery') or {}).get(
                'late_ms_p99'),
            'late_ms_max': (m.measured.get('delivery') or {}).get(
                'late_ms_max'),
            'sqrt_energy': math.sqrt(max(e, 0.0)),
            'sqrt_energy_predicted': math.sqrt(max(e_pred, 0.0)),
            'sqrt_energy_error': math.sqrt(max(e, 0.0))
            - math.sqrt(max(e_pred, 0.0)),
        })
    return rows


def _ms(value) -> str:
    return '-' if value is None else f'{value:.2f}'


def _format(rows: list[dict]) -> str:
    lines = [f"{'rate':>6} {'load':>4} {'prio':>4} {'#':>2} {'method':<12} "
             f"{'plant':<9} {'peak pred':>10} {'measured':>10} "
             f"{'rel err':>9} {'sqrtE pred':>10} {'measured':>10} "
             f"{'diff':>9} {'late p99':>8} {'max':>6}  ok"]
    for r in rows:
        plant = ','.join(f'{k}={v:g}' for k, v in r['plant'].items())
        ok = (abs(r['peak_error']) <= PEAK_TARGET
              and abs(r['sqrt_energy_error']) <= ENERGY_TARGET)
        lines.append(
            f"{r['rate']:6.0f} {r['load']:4d} {r['priority']:4d} "
            f"{r['maneuver']:2d} "
            f"{r['method']:<12} {plant:<9} {r['peak_predicted']:10.5f} "
            f"{r['peak']:10.5f} {r['peak_error']:+9.2%} "
            f"{r['sqrt_energy_predicted']:10.2e} {r['sqrt_energy']:10.2e} "
            f"{r['sqrt_energy_error']:+9.1e} {_ms(r['late_ms_p99']):>8} "
            f"{_ms(r['late_ms_max']):>6}  {'yes' if ok else 'NO'}")
    worst_peak = max((abs(r['peak_error']) for r in rows), default=0.0)
    worst_e = max((abs(r['sqrt_energy_error']) for r in rows), default=0.0)
    lines.append(f'worst peak error {worst_peak:.3%} (target '
                 f'{PEAK_TARGET:.1%}); worst sqrt(E) difference '
                 f'{worst_e:.1e} (target {ENERGY_TARGET:g})')
    return '\n'.join(lines)


@guarded
def main(argv=None) -> int:
    """Run the benchmark."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    private_domain()
    with tempfile.TemporaryDirectory(prefix='shaper_delivery_') as tmp:
        root = Path(args.out or tmp)
        rows: list[dict] = []
        t0 = time.monotonic()
        for prio in args.priority:
            for load in args.loads:
                for rate in args.rates:
                    say(f'{rate:g} Hz with {load} CPU-bound process(es) '
                        f'beside, stream priority {prio}')
                    rows += run_case(
                        rate, load, root / f'r{rate:g}_l{load}_p{prio}',
                        args.settle, say, prio)
        if args.json:
            dump_json({'rows': rows, 'peak_target': PEAK_TARGET,
                       'energy_target': ENERGY_TARGET,
                       'seconds': time.monotonic() - t0})
        else:
            print(_format(rows))
    ok = all(abs(r['peak_error']) <= PEAK_TARGET
             and abs(r['sqrt_energy_error']) <= ENERGY_TARGET for r in rows)
    return 0 if ok and rows else 1


if __name__ == '__main__':
    sys.exit(main())
