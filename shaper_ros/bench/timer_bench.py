"""
shaper-bench-timer: timer accuracy of the shaper node's force topic.

Starts ``shaper_node`` as its own process at each publishing rate, records
the ``force`` messages in this process over DDS (loopback, a private
domain), and prints the period error (period minus the nominal one) at the
median, 99th percentile and maximum, from receive stamps and from send
stamps: first with the node idle (the baseline), then while it redesigns
the paper's minimax profile again and again in its worker process (at the
robust design's final time, designed here first).
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile
import threading
import time

import numpy as np

from .. import paper
from ..cli.output import dump_json, guarded, number_in, Progress
from ..design import design_profile
from ..processes import private_domain, start_node, stop_process


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-bench-timer',
        description="Period error of the shaper node's force topic, idle "
                    'and during minimax redesigns.')
    p.add_argument('--rates', type=number_in(float, 1.0, 10000.0),
                   nargs='+', default=[100.0, 1000.0],
                   help='publishing rates (Hz)')
    p.add_argument('--seconds', type=number_in(float, 0.1, 86400.0),
                   default=10.0,
                   help='recording time per case (s)')
    p.add_argument('--intervals', type=number_in(int, 10, 200000),
                   default=1000,
                   help='N of the minimax redesigns (default 1000: about a '
                        'second of solver work each)')
    p.add_argument('--json', action='store_true')
    p.add_argument('--quiet', action='store_true')
    return p


def _stats(stamps_ns: np.ndarray, rate: float) -> dict:
    periods = np.diff(np.sort(stamps_ns)) * 1e-9
    err = np.abs(periods - 1.0 / rate) * 1e3
    return {'messages': int(stamps_ns.size),
            'period_p50_ms': float(np.median(periods) * 1e3),
            'error_p50_ms': float(np.percentile(err, 50)),
            'error_p99_ms': float(np.percentile(err, 99)),
            'error_max_ms': float(err.max())}


def robust_final_time() -> float:
    """Return N Ts of the paper's robust design (N = 500), designed now."""
    result = design_profile(paper.benchmark_spec('robust'))
    if not result.ok:
        raise RuntimeError(f'the robust design failed: {result.message}')
    return result.final_time


def run_rate(rate: float, args, say, final_time: float) -> list[dict]:
    """Measure one rate: idle, then during minimax redesigns at final_time."""
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from ..client import call, set_parameters, spinning
    from ..interface import absolute, FORCE, REDESIGN, SHAPER

    log = tempfile.NamedTemporaryFile('w', suffix='.log', delete=False)
    log.close()
    proc = start_node('shaper_ros.nodes.shaper_node', Path(log.name),
                      '-p', f'publish_rate:={rate}')
    node = Node(f'bench_timer_{int(rate)}')
    lock = threading.Lock()
    received: list[tuple[int, int]] = []

    def on_force(msg, info):
        with lock:
            received.append((info['received_timestamp'],
                             info['source_timestamp']))
    node.create_subscription(Float64, absolute(FORCE), on_force, 1000)

    def count() -> int:
        with lock:
            return len(received)

    def redesign():
        return call(node, absolute(REDESIGN))

    rows = []
    try:
        with spinning(node):
            say(f'{rate:g} Hz: waiting for the shaper node')
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and count() <= 20:
                time.sleep(0.1)
            time.sleep(1.0)
            for case in ('idle', 'minimax redesigns'):
                if case != 'idle':
                    set_parameters(node, SHAPER, {
                        'design.method': 'minimax',
                        'design.final_time': final_time,
                        'design.intervals': args.intervals})
                rows.append(_measure(rate, case, args.seconds, say, lock,
                                     received, redesign))
    finally:
        stop_process(proc)
        os.unlink(log.name)
    return rows


def _measure(rate: float, case: str, seconds: float, say, lock,
             received: list, redesign) -> dict:
    """
    Record ``seconds`` of force messages and return their period errors.

    ``received`` is filled by the subscription under ``lock``; unless the
    case is ``idle``, ``redesign()`` is called back to back meanwhile.
    """
    with lock:
        received.clear()
    t_end = time.monotonic() + seconds
    designs = []
    say(f'{rate:g} Hz: recording {seconds:g} s, {case}')
    while time.monotonic() < t_end:
        if case == 'idle':
            time.sleep(0.05)
            continue
        t0 = time.monotonic()
        resp = redesign()
        designs.append((time.monotonic() - t0, resp.success))
    with lock:
        data = np.array(received, dtype=np.int64)
    row = {'rate_hz': rate, 'case': case}
    recv = _stats(data[:, 0], rate)
    sent = _stats(data[:, 1], rate)
    row.update(recv)
    row['send_error_p99_ms'] = sent['error_p99_ms']
    row['send_error_max_ms'] = sent['error_max_ms']
    if designs:
        row['redesigns'] = len(designs)
        row['redesign_seconds'] = float(np.mean([d for d, _ in designs]))
        row['redesigns_ok'] = all(ok for _, ok in designs)
    return row


@guarded
def main(argv=None) -> int:
    """Run shaper-bench-timer."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    private_domain()
    say('designing the robust profile: its final time is the minimax one')
    final_time = robust_final_time()
    import rclpy
    rclpy.init()
    rows = []
    try:
        for rate in args.rates:
            rows += run_rate(rate, args, say, final_time)
    finally:
        rclpy.try_shutdown()
    if args.json:
        dump_json({'rows': rows})
        return 0
    print(f"{'rate':>6} {'case':<18} {'msgs':>6} {'period p50':>10} "
          f"{'err p50':>8} {'err p99':>8} {'err max':>8} {'send p99':>8} "
          f"{'p99 ratio':>9}")
    base = {}
    for r in rows:
        if r['case'] == 'idle':
            base[r['rate_hz']] = r['error_p99_ms']
        ratio = r['error_p99_ms'] / max(base.get(r['rate_hz'], 1e-9), 1e-9)
        print(f"{r['rate_hz']:6.0f} {r['case']:<18} {r['messages']:6d} "
              f"{r['period_p50_ms']:8.3f}ms {r['error_p50_ms']:6.3f}ms "
              f"{r['error_p99_ms']:6.3f}ms {r['error_max_ms']:6.3f}ms "
              f"{r['send_error_p99_ms']:6.3f}ms {ratio:9.2f}")
    for r in rows:
        if 'redesigns' in r:
            print(f"{r['rate_hz']:g} Hz: {r['redesigns']} minimax redesigns "
                  f"of {r['redesign_seconds']:.2f} s each during the "
                  f"recording (all succeeded: {r['redesigns_ok']})")
    print('period error = |period - 1/rate| from receive stamps (send: '
          'source stamps); ratio: p99 against the idle run.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
