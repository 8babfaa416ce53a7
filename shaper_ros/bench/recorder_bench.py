"""
shaper-bench-recorder: throughput and CPU share of the shaper_recorder node.

For each publishing rate, starts ``shaper_recorder`` as its own process
(recording one topic into a temporary bag) and a publisher process
(:mod:`shaper_ros.bench.recorder_publisher`) that sends
``sensor_msgs/msg/JointState`` on that topic at the rate with the nodes'
stream QoS (reliable, volatile, keep_last 1000), over loopback in a private
domain.  The recorder's CPU share over the publishing window comes from
``/proc/PID/stat`` (100 % = one core).  After publishing, the recorder is
stopped with SIGINT (it finalizes the bag) and the bag is read back:
messages recorded, dropped (published minus recorded), header stamps in
order and distinct, payload bytes and file size, hence messages/s and MB/s
(10^6 bytes) over the window.

The baseline, run in this process: the same number of the same CDR
payloads (only the stamp changes) written straight into a
:class:`~shaper_ros.recording.BagWriter` with no ROS in the loop, which
gives the writer's capacity in messages/s and its CPU per message.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

import numpy as np

from .recorder_publisher import (ACK_TIMEOUT, arguments, Events, joint_state,
                                 MATCH_TIMEOUT, SETTLE_SECONDS, stamp_ns,
                                 stamp_struct, TOPIC, TYPE_NAME)
from ..cli.output import dump_json, fail, guarded, Progress
from ..processes import private_domain, start_module, start_node, stop_process
from ..recording import bag_files, BagWriter, mcap_is_complete, qos_to_dict, read_bag

#: Seconds between the end of publishing and the recorder's SIGINT.
TAIL_SECONDS = 1.5
_NS = 1_000_000_000


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-bench-recorder',
        description='Throughput (messages/s and MB/s without drops) and CPU '
                    'share of shaper_recorder recording JointState, against '
                    'a BagWriter baseline in this process.')
    p.add_argument('--rates', type=float, nargs='+', default=[1000.0],
                   help='publishing rates (Hz); several find where the '
                        'recorder starts dropping (default 1000)')
    p.add_argument('--seconds', type=float, default=60.0,
                   help='publishing time per rate (s, default 60)')
    p.add_argument('--joints', type=int, default=2,
                   help='joints per JointState (default 2, as the plant)')
    p.add_argument('--burst', type=int, default=1,
                   help='messages per publisher tick (default 1); more '
                        'offers rates above what one thread can tick at '
                        '(about 10 kHz), in bursts at rate / burst')
    p.add_argument('--json', action='store_true',
                   help='print one JSON object instead of the table')
    p.add_argument('--quiet', action='store_true',
                   help='no progress lines on stderr')
    return p


# ------------------------------------------------------------------ parent


def cpu_ticks(pid: int) -> int:
    """
    Return utime + stime of a process, in clock ticks, from /proc.

    Parameters
    ----------
    pid : int
        The process (all its threads are counted).

    Returns
    -------
    int
        Ticks; divide by ``os.sysconf('SC_CLK_TCK')`` for seconds.

    Raises
    ------
    RuntimeError
        If the process is gone.

    """
    try:
        text = Path(f'/proc/{pid}/stat').read_text()
    except OSError as err:
        raise RuntimeError(f'process {pid}: cannot read /proc/{pid}/stat '
                           f'({err}); did it exit?') from err
    # fields after "pid (comm) ": state is field 3, utime 14, stime 15
    fields = text[text.rindex(')') + 2:].split()
    return int(fields[11]) + int(fields[12])


def _tail(path: Path, lines: int = 15) -> str:
    """Return the last lines of a log file (or a note that there is none)."""
    try:
        text = path.read_text(errors='replace').splitlines()[-lines:]
    except OSError:
        return f'  ({path.name}: no log)'
    return '\n'.join(f'  {line}' for line in text) or f'  ({path.name}: empty)'


def read_recording(path: Path) -> dict:
    """
    Count the benchmark topic's messages in a bag and check their stamps.

    Parameters
    ----------
    path : Path
        Bag directory.

    Returns
    -------
    dict
        ``recorded``, ``distinct_stamps``, ``stamps_increasing``,
        ``payload_bytes`` (sum of CDR lengths), ``file_bytes`` (the MCAP
        files), ``bag_complete`` (footer present), ``first_stamp_ns``,
        ``last_stamp_ns`` and the DDS latency (log minus publish time)
        ``latency_p50_ms``, ``latency_p99_ms``, ``latency_max_ms``.

    """
    stamps = []
    latency = []
    payload = 0
    for m in read_bag(path, topics=[TOPIC]):
        stamps.append(stamp_ns(m.data))
        latency.append(m.log_time_ns - m.publish_time_ns)
        payload += len(m.data)
    files = bag_files(path)
    s = np.array(stamps, dtype=np.int64)
    lat = np.array(latency, dtype=np.float64) * 1e-6
    return {
        'recorded': int(s.size),
        'distinct_stamps': int(np.unique(s).size),
        'stamps_increasing': bool(np.all(np.diff(s) > 0)),
        'payload_bytes': int(payload),
        'file_bytes': int(sum(f.stat().st_size for f in files)),
        'bag_complete': all(mcap_is_complete(f) for f in files),
        'first_stamp_ns': int(s[0]) if s.size else None,
        'last_stamp_ns': int(s[-1]) if s.size else None,
        'latency_p50_ms': float(np.percentile(lat, 50)) if lat.size else None,
        'latency_p99_ms': float(np.percentile(lat, 99)) if lat.size else None,
        'latency_max_ms': float(lat.max()) if lat.size else None,
    }


def baseline(messages: int, joints: int, directory: Path) -> dict:
    """
    Write ``messages`` JointState payloads straight into a BagWriter.

    The payload is one serialized JointState (``joints`` joints) whose stamp
    bytes are rewritten for each message; the writer has the recorder's
    settings (zstd, 1 MiB chunks, ``max_chunk_seconds`` 1.0, the topic with
    the STREAM QoS).  No ROS is in the loop.

    Parameters
    ----------
    messages : int
        How many to write.
    joints : int
        Joints per message.
    directory : Path
        Bag directory to create (must not exist or be empty).

    Returns
    -------
    dict
        ``baseline_messages``, ``baseline_seconds`` (wall time of the writes),
        ``baseline_cpu_seconds`` (this thread's CPU time of the writes),
        ``baseline_close_seconds``, ``baseline_msgs_per_s`` (capacity),
        ``baseline_cpu_us_per_msg``, ``baseline_file_bytes``.

    """
    from rclpy.serialization import serialize_message

    from .. import interface

    template = serialize_message(joint_state(joints))
    pack = stamp_struct(template).pack_into
    buf = bytearray(template)
    writer = BagWriter(directory, compression='zstd', max_chunk_seconds=1.0,
                       custom_data={'recorder': 'shaper-bench-recorder baseline'})
    try:
        writer.add_topic(TOPIC, TYPE_NAME, [qos_to_dict(interface.STREAM)])
        write = writer.write
        start_ns = time.time_ns()
        cpu0, t0 = time.thread_time(), time.perf_counter()
        for k in range(messages):
            sec, nsec = divmod(start_ns + k * 1000, _NS)
            pack(buf, 4, sec, nsec)
            now = time.time_ns()
            write(TOPIC, buf, now, now)
        cpu1, t1 = time.thread_time(), time.perf_counter()
    finally:
        writer.close()
    t2 = time.perf_counter()
    wall, cpu = t1 - t0, cpu1 - cpu0
    return {
        'baseline_messages': messages,
        'baseline_seconds': wall,
        'baseline_cpu_seconds': cpu,
        'baseline_close_seconds': t2 - t1,
        'baseline_msgs_per_s': messages / wall if wall > 0 else float('nan'),
        'baseline_cpu_us_per_msg': cpu / messages * 1e6 if messages
        else float('nan'),
        'baseline_file_bytes': int(writer.mcap_path.stat().st_size),
    }


def run_rate(rate: float, args: argparse.Namespace, say: Progress) -> dict:
    """
    Measure the recorder at one rate, then the baseline.

    Parameters
    ----------
    rate : float
        Publishing rate (Hz).
    args : argparse.Namespace
        Parsed options (``seconds``, ``joints``, ``burst``).
    say : Progress
        Progress printer.

    Returns
    -------
    dict
        One row of the results (see the keys in :func:`main`'s JSON).

    Raises
    ------
    RuntimeError
        If a child process fails (with the tails of their logs).
    TimeoutError
        If the publisher does not match the recorder or does not finish.

    """
    tck = os.sysconf('SC_CLK_TCK')
    with tempfile.TemporaryDirectory(prefix='shaper_bench_recorder_') as tmp:
        tmp = Path(tmp)
        bag = tmp / f'bag_{rate:g}hz'
        rec_log, pub_log = tmp / 'recorder.log', tmp / 'publisher.log'
        recorder = publisher = None
        try:
            recorder = start_node(
                'shaper_ros.nodes.recorder', rec_log,
                '-p', f"topics:=['{TOPIC[1:]}']", '-p', f'output:={bag}',
                '-p', 'max_chunk_seconds:=1.0', '-p', 'drain_rate:=200.0')
            publisher = start_module(
                'shaper_ros.bench.recorder_publisher',
                arguments(rate, args.seconds, args.joints, args.burst),
                pub_log, capture_stdout=True)
            events = Events(publisher.stdout)
            say(f'{rate:g} Hz: waiting for the publisher to match the recorder')
            events.wait('matched', MATCH_TIMEOUT + 30.0)
            idle0, i0 = cpu_ticks(recorder.pid), time.monotonic()
            events.wait('start', SETTLE_SECONDS + 30.0)
            c0, w0 = cpu_ticks(recorder.pid), time.monotonic()
            say(f'{rate:g} Hz: publishing {args.seconds:g} s of JointState '
                f'({args.joints} joints, {args.burst} per tick)')
            events.wait('stopped', args.seconds + 30.0)
            c1, w1 = cpu_ticks(recorder.pid), time.monotonic()
            done = events.wait('done', ACK_TIMEOUT + 30.0)
            time.sleep(TAIL_SECONDS)
            c2, w2 = cpu_ticks(recorder.pid), time.monotonic()
            if recorder.poll() is not None:     # /proc/PID/stat of a zombie
                raise RuntimeError('the recorder exited during the run '
                                   f'(code {recorder.returncode})')
            say(f'{rate:g} Hz: published {done["published"]}; stopping the '
                'recorder (SIGINT)')
            rec_code = stop_process(recorder, signal.SIGINT, 30.0)
            pub_code = stop_process(publisher, signal.SIGINT, 10.0,
                                    grace=15.0)
        except BaseException as err:
            stop_process(publisher, signal.SIGKILL, 5.0)
            stop_process(recorder, signal.SIGKILL, 5.0)
            if isinstance(err, (RuntimeError, TimeoutError)):
                raise type(err)(
                    f'{rate:g} Hz: {err}\nrecorder log:\n{_tail(rec_log)}\n'
                    f'publisher log:\n{_tail(pub_log)}') from err
            raise
        if pub_code != 0:
            raise RuntimeError(f'{rate:g} Hz: publisher exited with {pub_code}'
                               f'\n{_tail(pub_log)}')
        if not bag.is_dir():
            raise RuntimeError(f'{rate:g} Hz: the recorder wrote no bag '
                               f'(exit {rec_code})\n{_tail(rec_log)}')
        say(f'{rate:g} Hz: reading the bag')
        rec = read_recording(bag)
        say(f'{rate:g} Hz: baseline, {done["published"]} messages into a '
            'BagWriter in this process')
        base = baseline(done['published'], args.joints, tmp / 'baseline')

    window = done['seconds']
    published = done['published']
    recorded = rec['recorded']
    cpu_window = (c1 - c0) / tck
    idle_share = (c0 - idle0) / tck / (w0 - i0)
    row = {
        'rate_hz': rate,
        'joints': args.joints,
        'burst': args.burst,
        'seconds': window,
        'target': int(round(rate * args.seconds)),
        'published': published,
        'publish_rate_hz': published / window,
        'publisher_cpu_percent': 100.0 * done['cpu_seconds'] / window,
        'publisher_all_acked': done['all_acked'],
        'recorded': recorded,
        'dropped': published - recorded,
        'distinct_stamps': rec['distinct_stamps'],
        'stamps_increasing': rec['stamps_increasing'],
        'bag_complete': rec['bag_complete'],
        'recorder_exit_code': rec_code,
        'message_bytes': rec['payload_bytes'] / recorded if recorded else None,
        'payload_bytes': rec['payload_bytes'],
        'file_bytes': rec['file_bytes'],
        'msgs_per_s': recorded / window,
        'payload_mb_per_s': rec['payload_bytes'] / window / 1e6,
        'disk_mb_per_s': rec['file_bytes'] / window / 1e6,
        'recorder_cpu_seconds': cpu_window,
        'recorder_cpu_percent': 100.0 * cpu_window / (w1 - w0),
        'recorder_idle_cpu_percent': 100.0 * idle_share,
        'recorder_tail_cpu_percent': 100.0 * (c2 - c1) / tck / (w2 - w1),
        'recorder_cpu_us_per_msg': cpu_window / recorded * 1e6 if recorded
        else float('nan'),
        # the same without the idle cost (drain and discovery threads)
        'recorder_cpu_us_per_msg_above_idle':
            (cpu_window - idle_share * (w1 - w0)) / recorded * 1e6
            if recorded else float('nan'),
        'latency_p50_ms': rec['latency_p50_ms'],
        'latency_p99_ms': rec['latency_p99_ms'],
        'latency_max_ms': rec['latency_max_ms'],
    }
    row.update(base)
    row['rate_to_capacity'] = row['msgs_per_s'] / row['baseline_msgs_per_s']
    row['cpu_per_msg_ratio'] = (row['recorder_cpu_us_per_msg']
                                / row['baseline_cpu_us_per_msg'])
    row['sustained'] = (row['dropped'] == 0 and rec['stamps_increasing']
                        and rec['distinct_stamps'] == recorded)
    row['verdict'] = _verdict(row)
    return row


def _verdict(row: dict) -> str:
    """Return the one-line verdict of a row."""
    if row['dropped'] > 0:
        text = f"dropped {row['dropped']}"
    elif row['dropped'] < 0:
        text = f"recorded {-row['dropped']} more than published"
    else:
        text = 'sustained'
    notes = []
    if row['distinct_stamps'] != row['recorded']:
        notes.append(f"{row['recorded'] - row['distinct_stamps']} duplicate "
                     'stamps')
    if not row['stamps_increasing']:
        notes.append('stamps out of order')
    if row['published'] < 0.99 * row['target']:
        notes.append(f"the publisher reached {row['publish_rate_hz']:.0f} of "
                     f"{row['rate_hz']:g} Hz")
    if not row['bag_complete']:
        notes.append('bag not finalized')
    return text + (f" ({'; '.join(notes)})" if notes else '')


def _print_table(rows: list[dict]) -> None:
    """Print the results table and the verdicts."""
    print(f"{'rate':>6} {'secs':>5} {'published':>9} {'recorded':>9} "
          f"{'dropped':>7} {'msgs/s':>8} {'MB/s':>6} {'disk':>6} "
          f"{'rec CPU':>7} {'us/msg':>6} {'baseline':>9}")
    print(f"{'Hz':>6} {'s':>5} {'':>9} {'':>9} {'':>7} {'':>8} "
          f"{'data':>6} {'MB/s':>6} {'%':>7} {'CPU':>6} {'msgs/s':>9}")
    for r in rows:
        print(f"{r['rate_hz']:6g} {r['seconds']:5.1f} {r['published']:9d} "
              f"{r['recorded']:9d} {r['dropped']:7d} {r['msgs_per_s']:8.0f} "
              f"{r['payload_mb_per_s']:6.3f} {r['disk_mb_per_s']:6.3f} "
              f"{r['recorder_cpu_percent']:7.1f} "
              f"{r['recorder_cpu_us_per_msg']:6.1f} "
              f"{r['baseline_msgs_per_s']:9.0f}")
    for r in rows:
        print(f"{r['rate_hz']:g} Hz: {r['verdict']}; {r['message_bytes'] or 0:.0f} B "
              f"messages; rate / baseline capacity {r['rate_to_capacity']:.3f}; "
              f"CPU per message {r['recorder_cpu_us_per_msg']:.1f} us recorder vs "
              f"{r['baseline_cpu_us_per_msg']:.1f} us BagWriter alone "
              f"({r['cpu_per_msg_ratio']:.1f}x), above idle "
              f"{r['recorder_cpu_us_per_msg_above_idle']:.1f} us; recorder idle "
              f"{r['recorder_idle_cpu_percent']:.1f} %; publisher "
              f"{r['publisher_cpu_percent']:.0f} % CPU")
    print('rec CPU: utime+stime of the recorder process over the publishing '
          'window (100 % = one core); MB = 10^6 B; disk: the zstd MCAP file; '
          'baseline: the same payloads written by BagWriter in this process.')


@guarded
def main(argv: list[str] | None = None) -> int:
    """
    Run shaper-bench-recorder.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0 on success, 1 if a run failed.

    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if any(not r > 0 for r in args.rates):
        parser.error(f'--rates: expected positive rates, got {args.rates}')
    if not args.seconds > 0:
        parser.error(f'--seconds: expected a positive time, got {args.seconds}')
    if args.joints < 0:
        parser.error(f'--joints: expected 0 or more, got {args.joints}')
    if args.burst < 1:
        parser.error(f'--burst: expected 1 or more, got {args.burst}')
    private_domain()
    if not Path('/proc/self/stat').is_file():
        return fail('needs /proc (Linux) to measure the recorder CPU', 1)
    say = Progress(quiet=args.quiet)
    rows = []
    try:
        for rate in args.rates:
            rows.append(run_rate(rate, args, say))
    except (RuntimeError, TimeoutError) as err:
        return fail(str(err), 1)
    if args.json:
        dump_json({'settings': {'rates': args.rates, 'seconds': args.seconds,
                                'joints': args.joints, 'burst': args.burst,
                                'topic': TOPIC,
                                'cpus': os.cpu_count(),
                                'clock_ticks_per_s': os.sysconf('SC_CLK_TCK'),
                                'domain_id': os.environ['ROS_DOMAIN_ID']},
                   'rows': rows})
        return 0
    _print_table(rows)
    return 0


if __name__ == '__main__':
    sys.exit(main())
