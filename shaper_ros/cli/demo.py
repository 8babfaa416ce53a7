"""
shaper-demo: the whole pipeline, the README's main job.

Starts the plant simulator, the shaper and the recorder as separate
processes on a private ROS domain (loopback only), runs the paper's three
designs (nonrobust, robust, minimax 1) one after another against the
nominal plant and the off-nominal one (k = 0.7) through ``~/redesign`` and
``~/start``, records everything to an MCAP bag, analyzes the bag, prints
predicted vs measured figures and writes the plots.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import threading
import time
from typing import Sequence

from .output import (dump_json, fail, guarded, number_in, output_directory,
                     Progress, table)
from .. import interface, paper
from ..client import (call, set_parameters, spinning, wait_for,
                      wait_for_force_link)
from ..interface import (absolute, decode_json, decode_report, DESIGN_REPORT,
                         EVENTS_TOPIC, FORCE, JOINT_STATES, parse_started,
                         PLANT_SIMULATOR, REDESIGN, RESET, SHAPER, START)
from ..processes import private_domain, start_node, stop_process

DESIGNS = (
    ('nonrobust', {'design.method': 'time_optimal'}),
    ('robust', {'design.method': 'robust'}),
    ('minimax', {'design.method': 'minimax',
                 'design.energy_tolerance':
                     paper.MINIMAX1['energy_tolerance'],
                 'design.pseudo_spring': paper.MINIMAX1['pseudo_spring'],
                 # the paper's minimax 1: its polygon and fixed samples
                 'design.rigid_body': paper.MINIMAX1['rigid_body'],
                 'uncertainty.adaptive': False}),
)
STIFFNESS = (1.0, 0.7)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser."""
    p = argparse.ArgumentParser(
        prog='shaper-demo',
        description='Run the paper designs through the ROS 2 pipeline, '
                    'record, analyze.')
    p.add_argument('--out', default='demo_output',
                   help='output directory (bag, plots, logs, analysis)')
    p.add_argument('--rate', type=number_in(float, 1.0, 10000.0),
                   default=500.0,
                   help='publishing rate of force and states (Hz)')
    p.add_argument('--settle', type=number_in(float, 0.0, 3600.0),
                   default=1.0,
                   help='seconds recorded after each maneuver')
    p.add_argument('--json', action='store_true',
                   help='print the analysis as one JSON object')
    p.add_argument('--quiet', action='store_true')
    return p


class _Watch:
    """The shaper's events and design reports, as they arrive."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from std_msgs.msg import String
        self.events: list[dict] = []
        self.reports: list[dict] = []
        self._lock = threading.Lock()
        node.create_subscription(String, absolute(EVENTS_TOPIC),
                                 self._on_event, interface.EVENTS)
        node.create_subscription(DiagnosticStatus, absolute(DESIGN_REPORT),
                                 self._on_report, interface.LATCHED)

    def _on_event(self, msg) -> None:
        with self._lock:
            self.events.append(decode_json(msg))

    def _on_report(self, msg) -> None:
        with self._lock:
            self.reports.append(decode_report(msg))

    def last_report(self) -> dict:
        """Return the last design report received ({} if none)."""
        with self._lock:
            return self.reports[-1] if self.reports else {}

    def event(self, kind: str, maneuver: int) -> dict | None:
        """Return the event ``kind`` of a maneuver, if it arrived."""
        with self._lock:
            return next((e for e in self.events if e['event'] == kind
                         and e['maneuver'] == maneuver), None)


def _set(node, target: str, values: dict) -> None:
    """Set parameters of ``target``; raise RuntimeError if one is refused."""
    for name, result in zip(values, set_parameters(node, target, values)):
        if not result.successful:
            raise RuntimeError(f'{target} {name}: {result.reason}')


def _fly(node, watch: _Watch, settle: float, say) -> None:
    """Redesign and fly each design on each stiffness."""
    count = 0
    robust_tf = None
    total = len(DESIGNS) * len(STIFFNESS)
    for name, params in DESIGNS:
        params = dict(params)
        if name == 'minimax':
            params['design.final_time'] = robust_tf
        _set(node, SHAPER, params)
        t0 = time.monotonic()
        resp = call(node, absolute(REDESIGN))
        if not resp.success:
            raise RuntimeError(f'{name} redesign failed: {resp.message}')
        say(f'{name}: {resp.message.split(":")[0]} designed in '
            f'{time.monotonic() - t0:.1f} s')
        if name == 'robust':
            robust_tf = float(watch.last_report().get('final_time'))
        for k in STIFFNESS:
            count += 1
            _set(node, PLANT_SIMULATOR, {'plant.springs': [k]})
            call(node, absolute(RESET, PLANT_SIMULATOR))
            resp = call(node, absolute(START))
            if not resp.success:
                raise RuntimeError(f'start: {resp.message}')
            maneuver, tf = parse_started(resp.message)
            say(f'maneuver {count} of {total}: {name} on k1 = {k:g} '
                f'({tf:.3f} s)')
            wait_for(lambda: watch.event('complete', maneuver), tf + 30.0,
                     what=f'the complete event of maneuver {maneuver}')
            time.sleep(settle)


def _recording(bag: Path, since_ns: int) -> bool:
    """Tell whether the bag being written holds forces and states since."""
    from ..recording import BagReadError, read_bag, ReadReport
    topics = {absolute(FORCE), absolute(JOINT_STATES)}
    try:
        # quietly: the file has no footer yet
        seen = {m.topic for m in read_bag(bag, topics, report=ReadReport())
                if m.log_time_ns > since_ns}
    except (OSError, BagReadError):     # not started, or a chunk half out
        return False
    return seen == topics


def run_pipeline(out: Path, rate: float, settle: float, say,
                 shaper_args: Sequence[str] = ()) -> Path:
    """
    Run the maneuvers with recording; return the bag directory.

    ``shaper_args`` are more ``--ros-args`` of the shaper (``-p name:=v``).
    """
    import rclpy
    logs = out / 'logs'
    logs.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    if bag.exists():
        for f in bag.iterdir():
            f.unlink()
        bag.rmdir()
    procs = {}
    rclpy.init()
    try:
        say(f'starting plant_simulator, shaper_node and shaper_recorder on '
            f'ROS domain {os.environ["ROS_DOMAIN_ID"]} (loopback)')
        procs['plant_simulator'] = start_node(
            'shaper_ros.nodes.plant_simulator', logs / 'plant_simulator.log',
            '-p', f'publish_rate:={rate}', '-p', 'command_timeout:=5.0')
        procs['shaper'] = start_node(
            'shaper_ros.nodes.shaper_node', logs / 'shaper.log',
            '-p', f'publish_rate:={rate}', *shaper_args)
        procs['recorder'] = start_node(
            'shaper_ros.nodes.recorder', logs / 'recorder.log',
            '-p', f'output:={bag}', '-p', 'max_chunk_seconds:=0.5')
        node = rclpy.create_node(f'shaper_demo_{os.getpid()}')
        watch = _Watch(node)
        with spinning(node):
            wait_for(watch.last_report, 120.0,
                     what='the start-up design')
            # the simulator takes the shaper's stream (else the first
            # maneuver flies without its first forces), and the recorder
            # writes it and the states
            wait_for_force_link(node, absolute(RESET, PLANT_SIMULATOR))
            linked = time.time_ns()
            wait_for(lambda: _recording(bag, linked), 60.0, period=0.5,
                     what='the recorder to write force and joint_states')
            _fly(node, watch, settle, say)
        say('stopping the recorder (bag finalized on SIGINT)')
        stop_process(procs.pop('recorder'))
    finally:
        for proc in procs.values():
            stop_process(proc)
        rclpy.try_shutdown()
    return bag


@guarded
def main(argv=None) -> int:
    """Run the demo."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    private_domain()
    out = output_directory(args.out)
    t0 = time.monotonic()
    try:
        bag = run_pipeline(out, args.rate, args.settle, say)
    except (RuntimeError, TimeoutError) as exc:
        return fail(f'{exc} (logs in {out / "logs"})', 1)
    from ..analysis import analyze
    from ..plots import plot_analysis
    say(f'analyzing {bag}')
    result = analyze(bag)
    files = plot_analysis(result, out / 'plots')
    summary = {**result.to_dict(), 'plots': files,
               'seconds': time.monotonic() - t0}
    (out / 'analysis.json').write_text(json.dumps(
        summary, indent=1, default=str))
    if args.json:
        dump_json(summary)
    else:
        print(table(result))
        for note in result.notes:
            print(f'note: {note}')
        print(f'\nbag: {bag}  (ros2 bag info / Foxglove / shaper-analyze)')
        print(f'plots: {out / "plots"}   analysis: {out / "analysis.json"}')
        print(f'done in {time.monotonic() - t0:.0f} s')
    return 0 if len(result.maneuvers) == len(DESIGNS) * len(STIFFNESS) \
        else 1


if __name__ == '__main__':
    sys.exit(main())
