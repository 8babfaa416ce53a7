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
import random
import sys
import threading
import time

from .output import dump_json, fail, Progress, start_node, stop_process
from .. import paper

DESIGNS = (
    ('nonrobust', {'design.method': 'time_optimal'}),
    ('robust', {'design.method': 'robust'}),
    ('minimax', {'design.method': 'minimax',
                 'design.energy_tolerance':
                     paper.MINIMAX1['energy_tolerance'],
                 'design.pseudo_spring': paper.MINIMAX1['pseudo_spring']}),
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
    p.add_argument('--rate', type=float, default=500.0,
                   help='publishing rate of force and states (Hz)')
    p.add_argument('--settle', type=float, default=1.0,
                   help='seconds recorded after each maneuver')
    p.add_argument('--json', action='store_true',
                   help='print the analysis as one JSON object')
    p.add_argument('--quiet', action='store_true')
    return p


class _Control:
    """The demo's own node: service calls, parameters, events."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String
        self.node = rclpy.create_node(f'shaper_demo_{os.getpid()}')
        self.events: list[dict] = []
        self.reports: list[dict] = []
        self._lock = threading.Lock()
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, '/shaper/events',
                                      self._on_event, 50)
        self.node.create_subscription(DiagnosticStatus,
                                      '/shaper/design_report',
                                      self._on_report, latched)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin,
                                       daemon=True)
        self.thread.start()
        self._clients: dict = {}

    def _on_event(self, msg) -> None:
        with self._lock:
            self.events.append(json.loads(msg.data))

    def _on_report(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        with self._lock:
            self.reports.append(json.loads(values['report_json']))

    def call(self, name: str, timeout: float = 300.0):
        from std_srvs.srv import Trigger
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(
                Trigger, name)
        if not client.wait_for_service(timeout_sec=60.0):
            raise RuntimeError(f'service {name} did not appear')
        future = client.call_async(Trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise RuntimeError(f'service {name}: no response')
            time.sleep(0.01)
        return future.result()

    def set_params(self, node: str, values: dict) -> None:
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node)
        if not client.wait_for_services(timeout_sec=60.0):
            raise RuntimeError(f'parameters of {node} did not appear')
        future = client.set_parameters([Parameter(k, value=v)
                                        for k, v in values.items()])
        while not future.done():
            time.sleep(0.01)
        for name, result in zip(values, future.result().results):
            if not result.successful:
                raise RuntimeError(f'{node} {name}: {result.reason}')

    def wait_report(self, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if self.reports:
                    return self.reports[-1]
            time.sleep(0.05)
        raise RuntimeError('the shaper published no design')

    def wait_event(self, kind: str, maneuver: int, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                for e in self.events:
                    if e['event'] == kind and e['maneuver'] == maneuver:
                        return e
            time.sleep(0.02)
        raise RuntimeError(f'maneuver {maneuver}: no {kind} event')

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def run_pipeline(out: Path, rate: float, settle: float, say) -> Path:
    """Run the maneuvers with recording; return the bag directory."""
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
    control = None
    try:
        say(f'starting plant_simulator, shaper_node and shaper_recorder on '
            f'ROS domain {os.environ["ROS_DOMAIN_ID"]} (loopback)')
        procs['plant_simulator'] = start_node(
            'shaper_ros.nodes.plant_simulator', logs / 'plant_simulator.log',
            '-p', f'publish_rate:={rate}', '-p', 'command_timeout:=5.0')
        procs['shaper'] = start_node(
            'shaper_ros.nodes.shaper_node', logs / 'shaper.log',
            '-p', f'publish_rate:={rate}')
        procs['recorder'] = start_node(
            'shaper_ros.nodes.recorder', logs / 'recorder.log',
            '-p', f'output:={bag}', '-p', 'max_chunk_seconds:=0.5')
        control = _Control()
        control.wait_report(120.0)              # the start-up design
        time.sleep(1.0)                         # the recorder subscribed
        count = 0
        robust_tf = None
        total = len(DESIGNS) * len(STIFFNESS)
        for name, params in DESIGNS:
            params = dict(params)
            if name == 'minimax':
                params['design.final_time'] = robust_tf
            control.set_params('shaper', params)
            t0 = time.monotonic()
            resp = control.call('/shaper/redesign')
            if not resp.success:
                raise RuntimeError(f'{name} redesign failed: {resp.message}')
            say(f'{name}: {resp.message.split(":")[0]} designed in '
                f'{time.monotonic() - t0:.1f} s')
            with control._lock:
                report = control.reports[-1] if control.reports else {}
            if name == 'robust':
                robust_tf = float(report.get('final_time'))
            for k in STIFFNESS:
                count += 1
                control.set_params('plant_simulator', {'plant.springs': [k]})
                control.call('/plant_simulator/reset')
                resp = control.call('/shaper/start')
                if not resp.success:
                    raise RuntimeError(f'start: {resp.message}')
                maneuver = int(resp.message.split()[1])
                tf = float(resp.message.rsplit(':', 1)[1].split()[0])
                say(f'maneuver {count} of {total}: {name} on k1 = {k:g} '
                    f'({tf:.3f} s)')
                control.wait_event('complete', maneuver, tf + 30.0)
                time.sleep(settle)
        say('stopping the recorder (bag finalized on SIGINT)')
        stop_process(procs.pop('recorder'))
    finally:
        if control is not None:
            control.close()
        for proc in procs.values():
            stop_process(proc)
        rclpy.try_shutdown()
    return bag


def main(argv=None) -> int:
    """Run the demo."""
    args = build_parser().parse_args(argv)
    say = Progress(quiet=args.quiet)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randint(120, 230)))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    try:
        bag = run_pipeline(out, args.rate, args.settle, say)
    except RuntimeError as exc:
        return fail(f'{exc} (logs in {out / "logs"})', 1)
    from ..analysis import analyze, plot, table
    say(f'analyzing {bag}')
    result = analyze(bag)
    files = plot(result, out / 'plots')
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
