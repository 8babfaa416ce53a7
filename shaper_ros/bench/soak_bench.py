"""
shaper-bench-soak: the shaper, the simulator and the recorder left running.

Starts ``plant_simulator``, ``shaper_node`` (both at ``--rate``) and
``shaper_recorder`` (its default topics, into a temporary bag) as processes
of their own on a private domain (loopback), then for ``--duration``
seconds redesigns every ``--redesign-period`` seconds (alternately robust
and time-optimal) and starts a maneuver after each redesign, while a probe
in this process takes every ``force`` message (polled, past rclpy's
executor) and every ``--sample-period`` seconds reads the resident memory
(VmRSS) of each process and of the shaper's design worker.

It prints the RSS samples per process, their slope (least squares, MB per
hour, after a warm-up) and the ratio of the last sample to the first one
after the warm-up (the run's own baseline); forces sent (the shaper's
publication sequence numbers), taken by the probe, integrated by the
simulator (its ``~/reset`` count over the same window) and recorded (the
bag's ``force`` messages sent in that window), the drops between them and
the simulator's sequence gaps; the period error of ``force`` at p50, p99
and max from send and receive stamps; the redesigns (done, failed, their
durations); the bag's size.  The drops are exact (sequence numbers for the
probe and the simulator, send stamps for the recorder); the integrated
count runs from one ``~/reset`` to the other: it lies between the forces
sent in the window and those sent from the first reset's call to the last
one's answer (service calls take long on a busy machine), up to the few
messages in flight at the resets.
"""

from __future__ import annotations

import argparse
from array import array
import os
from pathlib import Path
import re
import shutil
import signal
import sys
import tempfile
import threading
import time

import numpy as np

from ..cli.output import dump_json, fail, guarded, number_in, Progress
from ..processes import (child_pids, private_domain, rss_mb, start_node,
                         stop_process)

SHAPER_MODULE = 'shaper_ros.nodes.shaper_node'
SIMULATOR_MODULE = 'shaper_ros.nodes.plant_simulator'
RECORDER_MODULE = 'shaper_ros.nodes.recorder'
_NS = 1_000_000_000


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-bench-soak',
        description='Soak: shaper, simulator and recorder at a rate for a '
                    'while with periodic redesigns; RSS over time (slope), '
                    'drops, period p99, bag size.')
    p.add_argument('--duration', type=number_in(float, 5.0, 86400.0),
                   default=600.0, help='seconds of soak (default 600)')
    p.add_argument('--rate', type=number_in(float, 1.0, 10000.0),
                   default=1000.0,
                   help='publishing rate of force and the states (Hz, '
                        'default 1000)')
    p.add_argument('--redesign-period', type=number_in(float, 1.0, 3600.0),
                   default=10.0, help='seconds between redesigns (default 10)')
    p.add_argument('--sample-period', type=number_in(float, 0.5, 3600.0),
                   default=None,
                   help='seconds between RSS samples (default: duration / 60, '
                        'at least 1)')
    p.add_argument('--warmup', type=number_in(float, 0.0, 86400.0),
                   default=None,
                   help='seconds left out of the RSS slope (default: the '
                        'first sixth of the run, at most 60)')
    p.add_argument('--keep', metavar='DIR', default=None,
                   help='keep the bag and the logs in DIR')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object instead of the tables')
    p.add_argument('--quiet', action='store_true',
                   help='no progress lines on stderr')
    return p


def slope_mb_per_hour(samples: list[tuple[float, float]]) -> float | None:
    """Least-squares slope of (seconds, MB) samples, in MB per hour."""
    pts = [(t, m) for t, m in samples if m is not None]
    if len(pts) < 3:
        return None
    t, m = np.array(pts).T
    if np.ptp(t) <= 0:
        return None
    return float(np.polyfit(t, m, 1)[0] * 3600.0)


def period_errors(stamps_ns: np.ndarray, rate: float) -> dict:
    """Return p50, p99 and max of |period - 1 / rate| (ms)."""
    if stamps_ns.size < 3:
        return {'p50_ms': None, 'p99_ms': None, 'max_ms': None}
    err = np.abs(np.diff(np.sort(stamps_ns)) * 1e-9 - 1.0 / rate) * 1e3
    return {'p50_ms': float(np.percentile(err, 50)),
            'p99_ms': float(np.percentile(err, 99)),
            'max_ms': float(err.max())}


# -------------------------------------------------------------- the probe

class ForceProbe:
    """Take every ``force`` message in a thread of its own (polled)."""

    def __init__(self, node, rate: float) -> None:
        from std_msgs.msg import Float64

        from ..interface import absolute, FORCE, STREAM
        from ..nodes.periodic import PeriodicThread
        from ..nodes.rclpy_compat import PolledGroup
        self._sub = node.create_subscription(
            Float64, absolute(FORCE), lambda *_: None, STREAM,
            callback_group=PolledGroup())
        self._lock = threading.Lock()
        # compact (8 bytes a message): the bench's own RSS stays flat-ish
        self.sent = array('q')          # source stamps (ns)
        self.received = array('q')
        self.sequence = array('q')
        self._thread = PeriodicThread(min(rate / 5.0, 200.0), self.drain,
                                      'probe')
        self._thread.start()

    def drain(self) -> None:
        """Take what is waiting."""
        from ..nodes.rclpy_compat import take_all
        taken = take_all(self._sub)
        with self._lock:
            for _, info in taken:
                self.sent.append(info['source_timestamp'])
                self.received.append(info['received_timestamp'])
                self.sequence.append(info['publication_sequence_number'])

    def count(self) -> int:
        """Return how many were taken."""
        with self._lock:
            return len(self.sent)

    def window(self, t0: int, t1: int) -> dict:
        """Return the messages sent in [t0, t1) (system clock ns)."""
        with self._lock:
            sent = np.frombuffer(self.sent, dtype=np.int64).copy()
            received = np.frombuffer(self.received, dtype=np.int64).copy()
            seq = np.frombuffer(self.sequence, dtype=np.int64).copy()
        inside = (sent >= t0) & (sent < t1)
        return {'sent_stamps': sent[inside],
                'received_stamps': received[inside],
                'sequence': seq[inside]}

    def stop(self) -> None:
        """Stop taking."""
        self._thread.stop()


class Services:
    """The nodes' services and the shaper's parameters, clients made once."""

    def __init__(self, node) -> None:
        from rclpy.parameter_client import AsyncParameterClient
        from std_srvs.srv import Trigger

        from ..interface import (absolute, PLANT_SIMULATOR, REDESIGN, RESET,
                                 SHAPER, START)
        self._trigger = Trigger
        self._clients = {
            'redesign': node.create_client(Trigger, absolute(REDESIGN)),
            'start': node.create_client(Trigger, absolute(START)),
            'reset': node.create_client(Trigger,
                                        absolute(RESET, PLANT_SIMULATOR))}
        self._params = AsyncParameterClient(node, SHAPER)

    def call(self, name: str, timeout: float = 30.0):
        """Call a Trigger service; return its response."""
        from ..client import wait_for
        client = self._clients[name]
        if not client.wait_for_service(timeout_sec=60.0):
            raise TimeoutError(f'service {client.srv_name} did not appear')
        future = client.call_async(self._trigger.Request())
        wait_for(future.done, timeout, period=0.005, what=f'{name} answer')
        return future.result()

    def method(self, method: str) -> None:
        """Set the shaper's design.method."""
        from rclpy.parameter import Parameter

        from ..client import wait_for
        if not self._params.wait_for_services(timeout_sec=60.0):
            raise TimeoutError('the shaper parameter services did not '
                               'appear')
        future = self._params.set_parameters([
            Parameter('design.method', value=method)])
        wait_for(future.done, 30.0, what='design.method set')


# -------------------------------------------------------------- the run

def _tail(path: Path, lines: int = 12) -> str:
    try:
        return '\n'.join(path.read_text(errors='replace')
                         .splitlines()[-lines:])
    except OSError:
        return '(no log)'


def _reset_count(message: str) -> dict:
    """Parse the simulator's ~/reset report."""
    def grab(pattern: str) -> int | None:
        m = re.search(pattern, message)
        return int(m.group(1)) if m else None
    return {'integrated': grab(r'(\d+) force\(s\) integrated'),
            'rejected': grab(r'(\d+) force\(s\) rejected'),
            'gaps': grab(r'(\d+) sequence gap\(s\)')}


def run(args, say, folder: Path) -> dict:
    """Run the soak; return the figures (see the module)."""
    from rclpy.node import Node

    from ..client import spinning, wait_for
    from ..recording import bag_files, read_bag

    rate = args.rate
    bag = folder / 'soak_bag'
    logs = {name: folder / f'{name}.log'
            for name in ('simulator', 'shaper', 'recorder')}
    procs: dict = {}
    node = Node('bench_soak')
    try:
        procs['simulator'] = start_node(
            SIMULATOR_MODULE, logs['simulator'], '-p',
            f'publish_rate:={rate}')
        procs['recorder'] = start_node(
            RECORDER_MODULE, logs['recorder'], '-p', f'output:={bag}')
        procs['shaper'] = start_node(
            SHAPER_MODULE, logs['shaper'], '-p', f'publish_rate:={rate}')
        with spinning(node):
            probe = ForceProbe(node, rate)
            # clients made once: new endpoints for every call would grow
            # every participant's discovery data, which is not the nodes'
            services = Services(node)
            say(f'waiting for the nodes ({rate:g} Hz)')
            wait_for(lambda: probe.count() > rate, 120,
                     what='force messages from the shaper')
            # the schedule starts after the start-up design: a redesign
            # asked for while it runs is refused, which is not a failure
            wait_for(_designed(node), 300, what='the start-up design')
            r0_ns = time.time_ns()
            services.call('reset')
            t0_ns, t0 = time.time_ns(), time.monotonic()
            samples: dict[str, list] = {k: [] for k in
                                        ('shaper', 'worker', 'simulator',
                                         'recorder', 'bench')}
            redesigns, failures, durations = 0, [], []
            next_sample = next_redesign = 0.0
            method = 'robust'
            say(f'soaking for {args.duration:g} s: redesign every '
                f'{args.redesign_period:g} s, RSS every '
                f'{args.sample_period:g} s')
            while True:
                elapsed = time.monotonic() - t0
                if elapsed >= args.duration:
                    break
                for name, proc in procs.items():
                    if proc.poll() is not None:
                        raise RuntimeError(
                            f'{name} exited during the soak (status '
                            f'{proc.returncode}):\n{_tail(logs[name])}')
                if elapsed >= next_sample:
                    workers = child_pids(procs['shaper'].pid)
                    pids = {'shaper': procs['shaper'].pid,
                            'worker': workers[0] if workers else None,
                            'simulator': procs['simulator'].pid,
                            'recorder': procs['recorder'].pid,
                            'bench': os.getpid()}
                    for name, pid in pids.items():
                        samples[name].append((round(elapsed, 2),
                                              rss_mb(pid)))
                    next_sample += args.sample_period
                if elapsed >= next_redesign:
                    services.method(method)
                    r0 = time.monotonic()
                    answer = services.call('redesign', 120.0)
                    durations.append(time.monotonic() - r0)
                    redesigns += 1
                    if not answer.success:
                        failures.append(answer.message)
                    services.call('start')
                    method = 'time_optimal' if method == 'robust' \
                        else 'robust'
                    next_redesign += args.redesign_period
                    say(f'{elapsed:6.0f} s: redesign {redesigns} '
                        f'({durations[-1]:.2f} s), '
                        f'{probe.count()} forces taken')
                time.sleep(0.05)
            t1_ns = time.time_ns()
            sim = _reset_count(services.call('reset').message)
            r1_ns = time.time_ns()
            time.sleep(1.0)                 # the last forces reach the probe
            probe.drain()
            probe.stop()
            window = probe.window(t0_ns, t1_ns)
            around = probe.window(r0_ns, r1_ns)['sequence']
        say('stopping the nodes (SIGINT); the recorder finalizes the bag')
        codes = {name: stop_process(procs[name], signal.SIGINT, 30.0)
                 for name in ('shaper', 'simulator', 'recorder')}
    finally:
        for proc in procs.values():
            stop_process(proc, signal.SIGKILL, 5.0)
        node.destroy_node()
    say('reading the bag')
    recorded = sum(1 for m in read_bag(bag, topics=['/force'])
                   if t0_ns <= m.publish_time_ns < t1_ns)
    bag_bytes = sum(f.stat().st_size for f in bag_files(bag))
    seq = window['sequence']
    sent = int(seq.max() - seq.min() + 1) if seq.size else 0
    taken = int(seq.size)
    hours = (t1_ns - t0_ns) / _NS / 3600.0
    warm = args.warmup
    memory = {}
    for name, rows in samples.items():
        steady = [(t, m) for t, m in rows if t >= warm]
        values = [m for _, m in steady if m is not None]
        memory[name] = {
            'samples': rows,
            'slope_mb_per_hour': slope_mb_per_hour(steady),
            'first_mb': values[0] if values else None,
            'last_mb': values[-1] if values else None,
            'last_over_first': values[-1] / values[0]
            if len(values) >= 2 and values[0] else None}
    return {
        'settings': {'duration_s': args.duration, 'rate_hz': rate,
                     'redesign_period_s': args.redesign_period,
                     'sample_period_s': args.sample_period,
                     'warmup_s': warm, 'cpus': os.cpu_count(),
                     'domain_id': os.environ.get('ROS_DOMAIN_ID')},
        'memory': memory,
        'forces': {'window_s': (t1_ns - t0_ns) / _NS,
                   'sent': sent, 'taken_by_probe': taken,
                   'integrated': sim['integrated'], 'recorded': recorded,
                   # sent from the first reset's call to the last's answer:
                   # the integrated count lies between 'sent' and this, up
                   # to the messages in flight at the resets
                   'sent_around_resets': int(around.size),
                   'rejected': sim['rejected'],
                   'simulator_sequence_gaps': sim['gaps'],
                   # exact: sequence numbers (probe, simulator) and send
                   # stamps (recorder); the simulator's integrated count
                   # runs from reset to reset, a few messages off the window
                   'dropped_probe': sent - taken,
                   'dropped_simulator': sim['gaps'],
                   'dropped_recorder': sent - recorded},
        'period_error': {
            'send': period_errors(window['sent_stamps'], rate),
            'receive': period_errors(window['received_stamps'], rate)},
        'redesigns': {'done': redesigns, 'failed': len(failures),
                      'failures': failures[:5],
                      'seconds': [round(d, 3) for d in durations[:1000]],
                      'seconds_p50': float(np.median(durations))
                      if durations else None,
                      'seconds_max': float(max(durations))
                      if durations else None},
        'bag': {'bytes': bag_bytes, 'mb': bag_bytes / 1e6,
                'mb_per_hour': bag_bytes / 1e6 / hours if hours else None},
        'exit_codes': codes,
    }


def _figure(value, spec: str = '.3g') -> str:
    return '-' if value is None else format(value, spec)


def _designed(node) -> 'callable':
    """Return a predicate: the shaper's latched design report has come."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from .. import interface
    seen: list = []
    node.create_subscription(
        DiagnosticStatus, interface.absolute(interface.DESIGN_REPORT),
        seen.append, interface.LATCHED)
    return lambda: bool(seen)


def print_report(out: dict) -> None:
    """Print the tables."""
    s = out['settings']
    print(f"soak: {s['duration_s']:g} s at {s['rate_hz']:g} Hz, redesign "
          f"every {s['redesign_period_s']:g} s, RSS every "
          f"{s['sample_period_s']:g} s (slope after {s['warmup_s']:g} s)")
    print('\nRSS (MB) over time')
    names = list(out['memory'])
    rows = {n: dict(out['memory'][n]['samples']) for n in names}
    times = sorted({t for n in names for t in rows[n]})
    print(f"{'t (s)':>8} " + ' '.join(f'{n:>10}' for n in names))
    for t in times:
        print(f'{t:8.1f} ' + ' '.join(f'{_figure(rows[n].get(t), ".1f"):>10}'
                                      for n in names))
    print(f"{'MB/hour':>8} " + ' '.join(
        f"{_figure(out['memory'][n]['slope_mb_per_hour'], '+.2f'):>10}"
        for n in names))
    print(f"{'last/1st':>8} " + ' '.join(
        f"{_figure(out['memory'][n]['last_over_first'], '.3f'):>10}"
        for n in names))
    f = out['forces']
    print(f"\nforces: sent {f['sent']}, taken by the probe "
          f"{f['taken_by_probe']}, integrated {_figure(f['integrated'], 'd')}"
          f", recorded {f['recorded']}; dropped: probe {f['dropped_probe']}, "
          f"simulator {_figure(f['dropped_simulator'], 'd')} (its sequence "
          f"gaps), recorder {f['dropped_recorder']}; rejected "
          f"{_figure(f['rejected'], 'd')}")
    for side in ('send', 'receive'):
        e = out['period_error'][side]
        print(f"period error ({side} stamps): p50 {_figure(e['p50_ms'])} ms, "
              f"p99 {_figure(e['p99_ms'])} ms, max {_figure(e['max_ms'])} ms")
    r = out['redesigns']
    print(f"redesigns: {r['done']} done, {r['failed']} failed, "
          f"{_figure(r['seconds_p50'], '.2f')} s median, "
          f"{_figure(r['seconds_max'], '.2f')} s max")
    for message in r['failures']:
        print(f'  failed: {message}')
    b = out['bag']
    print(f"bag: {b['mb']:.2f} MB ({_figure(b['mb_per_hour'], '.1f')} "
          f"MB/hour); exit codes {out['exit_codes']}")


@guarded
def main(argv: list[str] | None = None) -> int:
    """
    Run shaper-bench-soak.

    Returns
    -------
    int
        0 on success, 1 if a node failed during the soak.

    """
    args = build_parser().parse_args(argv)
    if args.sample_period is None:
        args.sample_period = max(args.duration / 60.0, 1.0)
    if args.warmup is None:
        args.warmup = min(args.duration / 6.0, 60.0)
    private_domain()
    if not Path('/proc/self/status').is_file():
        return fail('needs /proc (Linux) to read the RSS', 1)
    import rclpy
    say = Progress(quiet=args.quiet)
    folder = Path(tempfile.mkdtemp(prefix='shaper_bench_soak_'))
    own = not rclpy.ok()                # else: called where rclpy runs
    if own:
        rclpy.init()
    try:
        out = run(args, say, folder)
    except (RuntimeError, TimeoutError) as err:
        return fail(str(err), 1)
    finally:
        if own:
            rclpy.try_shutdown()
        if args.keep:
            shutil.copytree(folder, args.keep, dirs_exist_ok=True)
        shutil.rmtree(folder, ignore_errors=True)
    if args.json:
        dump_json(out)
    else:
        print_report(out)
    return 0


if __name__ == '__main__':
    sys.exit(main())
