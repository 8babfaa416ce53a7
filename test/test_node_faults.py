# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Faults of the shaper and simulator nodes (issue 11), as regression tests.

Node programs run as real processes (their own session, so a SIGINT can go
to the whole process group as a terminal's Ctrl-C does) for the start-up
errors, the signals and the worker's lifetime; the rest runs in-process
over real DDS on loopback.  Expected values come from the issue's
statement of what must hold and from physics (an independent matrix
exponential), not from the code's output.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from builders import two_mass, zoh
import numpy as np
import pytest
from ros_helpers import matched_publisher, Probe, shaper, simulator, wait_designed, wait_for
from shaper_ros.client import spinning
from shaper_ros.design.discrete import Propagator
from shaper_ros.design.errors import SpecError
from shaper_ros.nodes import plant_simulator
from shaper_ros.nodes.force_input import (ForceIntegrator, MAX_STATE,
                                          SequenceGaps)
from shaper_ros.nodes.worker import make_pool, run_design, WorkerDied
from shaper_ros.processes import child_pids
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

SHAPER = 'shaper_ros.nodes.shaper_node'
# a design of a few seconds (time-optimal at N = 20000: about 5 s here)
SLOW_DESIGN = {'design.method': 'time_optimal', 'design.intervals': 20000}
SIMULATOR = 'shaper_ros.nodes.plant_simulator'
# two masses, unit spring: the paper's benchmark plant (by hand)
A, B = two_mass()


# --------------------------------------------------------------- processes

def launch(module: str, *ros_args: str) -> subprocess.Popen:
    """Start a node program in a session of its own, output captured."""
    args = [sys.executable, '-m', module]
    if ros_args:
        args += ['--ros-args', *ros_args]
    return subprocess.Popen(args, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)


def alive(pid: int) -> bool:
    """Return whether ``pid`` is a process that has not exited."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1]
    except OSError:
        return False
    return state.split()[0] != 'Z'


def cpu_ticks(pid: int) -> int:
    """Return utime + stime of a process (clock ticks), 0 if gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1]
    except OSError:
        return 0
    return int(fields.split()[11]) + int(fields.split()[12])


def finish(proc: subprocess.Popen, timeout: float = 20.0) -> str:
    """Wait for a process (kill it after ``timeout``); return its output."""
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def worker_of(proc: subprocess.Popen, timeout: float = 30.0) -> int:
    """Return the pid of a shaper node's design worker process."""
    return wait_for(lambda: next(iter(child_pids(proc.pid)), None), timeout,
                    what='the design worker process')


# (module, ROS arguments or params file contents, pattern of the one line)
BAD_STARTS = [
    (SIMULATOR, {'file': 'bad: [yaml\n'},
     r"plant_simulator: error: .*Couldn't parse params file"),
    (SHAPER, {'file': '/**:\n  ros__parameters:\n    plant.masses: '
                      '[1.0, -1.0]\n'},
     r'shaper_node: error: plant\.masses\[1\]: expected a positive number'),
    (SHAPER, ['-p', 'publish_rate:=0.0'],
     r'shaper_node: error: .*publish_rate out of range'),
    (SHAPER, ['-p', 'design.method:=banana'],
     r'shaper_node: error: design\.method: expected time_optimal'),
    (SIMULATOR, ['-p', 'max_force:=strong'],
     r"plant_simulator: error: .*max_force.*expecting type 'DOUBLE'"),
    (SIMULATOR, ['--bogus'],
     r"plant_simulator: error: unknown ROS arguments \['--bogus'\]"),
]


@pytest.mark.ros
@pytest.mark.parametrize('module, args, pattern', BAD_STARTS)
def test_bad_start_is_one_line_and_exit_2(tmp_path, module, args, pattern):
    if isinstance(args, dict):
        params = tmp_path / 'params.yaml'
        params.write_text(args['file'])
        args = ['--params-file', str(params)]
    proc = launch(module, *args)
    out = finish(proc)
    assert proc.returncode == 2, out
    assert 'Traceback' not in out
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    assert re.match(pattern, lines[0]), lines[0]
    assert len(lines[0]) <= 320


@pytest.mark.ros
def test_main_in_a_process_that_uses_rclpy_returns_2(ros, capfd):
    # main() called where the default context is in use (this session)
    code = plant_simulator.main(['--ros-args', '-p', 'max_force:=-1.0'])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and 'max_force out of range' in err[0], err


def _sigint_when_importing(proc, probe):
    # numpy is loading: the node's modules are importing, before its main
    wait_for(lambda: 'numpy' in Path(f'/proc/{proc.pid}/maps').read_text(),
             30, period=0.002, what='imports under way')
    return None


def _sigint_when_designing(proc, probe):
    worker = worker_of(proc)
    wait_for(lambda: cpu_ticks(worker) > 0, 30, what='worker working')
    return worker


def _sigint_when_serving(proc, probe):
    worker = worker_of(proc)
    wait_for(lambda: probe.count('/force') > 5, 60, what='force messages')
    return worker


def _sigint_when_redesigning(proc, probe):
    worker = _sigint_when_serving(proc, probe)
    probe.set_params('shaper', SLOW_DESIGN)
    client = probe.create_client(Trigger, '/shaper/redesign')
    client.call_async(Trigger.Request())
    busy = cpu_ticks(worker)
    wait_for(lambda: cpu_ticks(worker) > busy + 5, 30,
             what='the worker designing')
    return worker


@pytest.mark.ros
@pytest.mark.parametrize('phase', [_sigint_when_importing,
                                   _sigint_when_designing,
                                   _sigint_when_serving,
                                   _sigint_when_redesigning],
                         ids=['importing', 'initial design', 'serving',
                              'redesigning'])
def test_ctrl_c_ends_the_shaper_within_2_s_without_traceback(ros, phase):
    probe = Probe(f'probe_sigint_{phase.__name__}')
    probe.record(Float64, '/force')
    with spinning(probe):
        proc = launch(SHAPER, '-p', 'publish_rate:=100.0')
        try:
            worker = phase(proc, probe)
            t0 = time.monotonic()
            os.killpg(proc.pid, signal.SIGINT)      # a terminal's Ctrl-C
            proc.wait(timeout=10)
            took = time.monotonic() - t0
        finally:
            out = finish(proc)
    assert proc.returncode == 0, out
    assert took < 2.0, (took, out)
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out
    if worker is not None:
        wait_for(lambda: not alive(worker), 5, what='the worker gone')


@pytest.mark.ros
@pytest.mark.parametrize('sig, group', [(signal.SIGINT, True),
                                        (signal.SIGTERM, False)])
@pytest.mark.parametrize('when', ['importing', 'serving'])
def test_the_simulator_stops_cleanly_at_a_signal(ros, sig, group, when):
    probe = Probe(f'probe_sim_{sig.name}_{when}')
    probe.record(Float64, '/deflection')
    with spinning(probe):
        proc = launch(SIMULATOR, '-p', 'publish_rate:=100.0')
        try:
            if when == 'importing':
                _sigint_when_importing(proc, probe)
            else:
                wait_for(lambda: probe.count('/deflection') > 5, 60,
                         what='states')
            t0 = time.monotonic()
            if group:
                os.killpg(proc.pid, sig)
            else:
                proc.send_signal(sig)
            proc.wait(timeout=10)
            took = time.monotonic() - t0
        finally:
            out = finish(proc)
    assert proc.returncode == 0, out
    assert took < 2.0 and 'Traceback' not in out, (took, out)


@pytest.mark.ros
@pytest.mark.parametrize('factory, name, value, pattern', [
    (simulator, 'plant.masses', [1.0, -1.0],
     r'plant\.masses\[1\]: expected a positive number'),
    (simulator, 'output', [1.0, 0.0], r'output: expected 4 finite'),
    (shaper, 'design.solver', 'cplex', r'design\.solver: expected'),
])
def test_a_bad_start_up_value_raises_spec_error(ros, factory, name, value,
                                                pattern):
    # in-process, the constructor raises (the program exits 2 on it)
    with pytest.raises(SpecError, match=pattern):
        factory(**{name: value})


@pytest.mark.ros
def test_integer_overrides_of_doubles_are_converted(ros):
    # -p publish_rate:=100 and -p plant.masses:=[1,2] parse as integers
    sim = simulator(publish_rate=100, **{'plant.masses': [1, 2]})
    try:
        assert sim.get_parameter('publish_rate').value == 100.0
        assert list(sim.get_parameter('plant.masses').value) == [1.0, 2.0]
    finally:
        sim.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGTERM])
def test_the_worker_never_outlives_the_shaper(sig):
    proc = launch(SHAPER)
    try:
        worker = worker_of(proc)
        assert alive(worker)
        proc.send_signal(sig)
        proc.wait(timeout=10)
    finally:
        out = finish(proc)
    wait_for(lambda: not alive(worker), 5,
             what=f'the worker gone after {sig.name} of the node')
    assert 'Traceback' not in out


# ------------------------------------------------------ the design worker

def benchmark_data() -> dict:
    """Return spec plain data of the paper's benchmark (the defaults)."""
    from shaper_ros.nodes.parameters import spec_data, SPEC_PARAMETERS
    return spec_data({p.name: p.default for p in SPEC_PARAMETERS})


def test_a_dead_worker_is_replaced_at_once():
    pool = make_pool()
    try:
        assert pool.wait_ready(30)
        first = pool.pid
        running = pool.submit(time.sleep, 60)          # a job that runs on
        wait_for(running.running, 10, what='the job running')
        os.kill(first, signal.SIGKILL)
        with pytest.raises(WorkerDied, match=r'died \(killed by SIGKILL\)'):
            running.result(timeout=30)
        # a new process at once, and the next design works
        second = wait_for(lambda: pool.pid not in (None, first) and pool.pid,
                          10, what='a new worker')
        assert pool.restarts == 1
        out = pool.submit(run_design, benchmark_data()).result(timeout=120)
        assert out['ok'], out['message']
        assert pool.pid == second
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    assert not alive(second)


def test_shutdown_does_not_wait_for_a_running_job():
    pool = make_pool()
    assert pool.wait_ready(30)
    pid = pool.pid
    running = pool.submit(time.sleep, 60)
    queued = pool.submit(time.sleep, 60)
    wait_for(running.running, 10, what='the job running')
    t0 = time.monotonic()
    pool.terminate()
    assert time.monotonic() - t0 < 2.0
    assert not alive(pid)
    assert queued.cancelled()
    with pytest.raises(WorkerDied):
        running.result(timeout=1)


@pytest.mark.ros
def test_redesign_after_the_worker_died_mid_design(ros):
    node = shaper(publish_rate=100.0)
    probe = Probe('probe_worker_death')
    with spinning(node, probe):
        wait_designed(node)
        old = node.profile
        probe.set_params('shaper', SLOW_DESIGN)
        client = probe.create_client(Trigger, '/shaper/redesign')
        pid = node.worker.pid
        idle = cpu_ticks(pid)
        future = client.call_async(Trigger.Request())
        wait_for(lambda: cpu_ticks(pid) > idle + 10, 30,
                 what='the worker designing')
        os.kill(pid, signal.SIGKILL)
        response = wait_for(lambda: future.done() and future.result(), 30,
                            what='the redesign response')
        assert not response.success
        assert re.search(r'design worker \(pid \d+\) died \(killed by '
                         r'SIGKILL\)', response.message), response.message
        assert 'previous profile stays in service' in response.message
        assert node.profile is old
        # the next redesign runs in the new worker
        probe.set_params('shaper', {'design.method': 'time_optimal',
                                    'design.intervals': 500})
        again = probe.call(Trigger, '/shaper/redesign')
        assert again.success, again.message
        assert node.profile is not old
        assert node.worker.pid not in (None, pid)


# --------------------------------------------------------------- parameters

@pytest.fixture(scope='module')
def pool():
    """One design worker for the in-process shaper nodes here."""
    p = make_pool()
    yield p
    p.terminate()


@pytest.mark.ros
def test_a_value_is_checked_on_its_own_while_the_spec_is_inconsistent(
        ros, pool):
    node = shaper(pool, publish_rate=100.0)
    probe = Probe('probe_own_check')
    with spinning(node, probe):
        wait_designed(node)
        old = node.profile
        # fine alone, inconsistent with uncertainty.high: accepted
        ok = probe.set_params('shaper', {'uncertainty.low': 5.0})
        assert ok[0].successful, ok[0].reason
        for name, value, pattern in [
                ('design.method', 'banana',
                 r'design\.method: expected time_optimal \| robust'),
                ('design.solver', '', r'design\.solver: expected auto'),
                ('plant.masses', [1.0, -1.0],
                 r'plant\.masses\[1\]: expected a positive number'),
                ('constraints.limits', [float('nan')],
                 r'constraints\[0\]\.limit: expected a finite number'),
                ('move.to', [1e308, 1.0],
                 r'move\.to\[0\]: expected a number of magnitude'),
                ('constraints.names', ['a', 'a'], r'unique names'),
                ('plant.masses', [1.0] * 5000, r'at most 100 numbers')]:
            before = node.get_parameter(name).value
            result = probe.set_params('shaper', {name: value})[0]
            assert not result.successful, name
            assert re.search(pattern, result.reason), (name, result.reason)
            assert len(result.reason) <= 400
            after = node.get_parameter(name).value
            assert list(after) == list(before) if isinstance(
                before, (list, tuple)) or hasattr(before, 'tolist') \
                else after == before
        response = probe.call(Trigger, '/shaper/redesign')
        assert not response.success
        assert 'uncertainty' in response.message
        assert node.profile is old


# ------------------------------------------------------------ the simulator

@pytest.mark.ros
def test_forces_beyond_max_force_are_rejected_and_the_state_stays_finite(
        ros):
    sim = simulator(publish_rate=200.0)
    probe = Probe('probe_max_force')
    with spinning(sim, probe):
        pub = matched_publisher(probe, Float64, '/force', 10)
        probe.call(Trigger, '/plant_simulator/reset')
        limit = sim.get_parameter('max_force').value
        assert limit == 1e6                  # the documented default
        bad = [1e308, -1e308, np.nextafter(limit, np.inf), float('nan')]
        good = [limit, -0.0, 5e-324, 0.5]
        for value in bad + good:
            pub.publish(Float64(data=float(value)))
        wait_for(lambda: sim.received + sim.rejected == len(bad + good), 10,
                 what='every force taken')
        assert sim.rejected == len(bad)
        t, x, u = sim.state()
        assert u == 0.5 and np.all(np.isfinite(x))
        response = probe.call(Trigger, '/plant_simulator/reset')
        assert (f'{len(good)} force(s) integrated, {len(bad)} force(s) '
                'rejected (1 non-finite, 3 beyond max_force') \
            in response.message, response.message


@pytest.mark.ros
def test_two_publishers_on_force_are_not_sequence_gaps(ros):
    sim = simulator(publish_rate=200.0)
    probe = Probe('probe_two_publishers')
    with spinning(sim, probe):
        first = matched_publisher(probe, Float64, '/force')
        second = matched_publisher(probe, Float64, '/force')
        probe.call(Trigger, '/plant_simulator/reset')
        for k in range(50):
            first.publish(Float64(data=0.1))
            if k % 3:
                second.publish(Float64(data=0.2))
        wait_for(lambda: sim.received == 50 + 33, 10, what='all forces')
        response = probe.call(Trigger, '/plant_simulator/reset')
        assert '0 sequence gap(s)' in response.message, response.message


def test_sequence_gaps_are_counted_per_publisher():
    gaps = SequenceGaps()
    # publisher a sends 1..10 and loses 4 and 7; b sends 1..6, loses 3
    a = [1, 2, 3, 5, 6, 8, 9, 10]
    b = [1, 2, 4, 5, 6]
    merged = [a[0], b[0], a[1], b[1], a[2], a[3], b[2], a[4], b[3], a[5],
              b[4], a[6], a[7]]
    assert sum(gaps.add(n) for n in merged) == 3
    assert gaps.publishers == 2
    assert gaps.add(None) == 0


def reference(changes, t0, horizon, end):
    """
    State at ``end`` under forces (value, stamp, arrival), independently.

    The force by stamp order (a stamp held within [max(t0, arrival -
    horizon), arrival]), each hold integrated with the builders' ZOH.
    """
    held = []
    for k, (value, stamp, arrival) in enumerate(changes):
        held.append((min(max(stamp, t0, arrival - horizon), arrival), k,
                     value))
    x, t, u = np.zeros(4), t0, 0.0
    for stamp, _, value in sorted(held) + [(end, 0, 0.0)]:
        G, H = zoh(A, B, (stamp - t) * 1e-9)
        x, t = G @ x + H * u, stamp
        u = value
    return x


def test_out_of_order_and_far_stamps_are_exact_and_bounded():
    t0, horizon = 10 ** 12, 500_000_000
    rng = np.random.default_rng(11)
    changes, now = [], t0
    sim = ForceIntegrator(Propagator(A, B), np.zeros(4), t0, 1e6, horizon)
    for k in range(60):
        now += int(rng.integers(1, 20_000_000))
        stamp = now - int(rng.integers(0, 40_000_000))      # out of order
        if k in (10, 30):
            stamp = 0                                       # far past
        if k == 20:
            stamp = now + 10 ** 15                          # future
        value = float(rng.normal())
        if rng.random() < 0.3:
            sim.propagate(now)          # a publishing tick in between
        sim.apply(value, stamp, now)
        changes.append((value, stamp, now))
    end = now + 1000
    sim.propagate(end)
    expected = reference(changes, t0, horizon, end)
    assert np.abs(sim.x - expected).max() < 1e-12 * (1 + np.abs(
        expected).max())


def test_a_force_sent_before_a_timeout_drop_keeps_its_own_timeout():
    # 1 N from t0; no command for 0.2 s: dropped at t0 + 0.2 s.  A force
    # of 1 N sent at t0 + 0.15 s arrives at t0 + 0.3 s: the drop is taken
    # back and the force drops 0.2 s after its own stamp (what the
    # simulator does): 1 N over [t0, t0 + 0.35 s] in all
    t0, ms = 10 ** 12, 1_000_000
    sim = ForceIntegrator(Propagator(A, B), np.zeros(4), t0, 1e6, 500 * ms)
    sim.apply(1.0, t0, t0)
    sim.propagate(t0 + 210 * ms)
    sim.drop(t0 + 200 * ms)
    sim.propagate(t0 + 300 * ms)
    sim.apply(1.0, t0 + 150 * ms, t0 + 300 * ms)
    assert sim.dropped_at == t0 + 200 * ms
    assert sim.undo_drop() and sim.dropped_at is None and sim.u == 1.0
    x = sim.x.copy()
    assert sim.undo_drop() and np.all(sim.x == x)   # nothing to take back
    sim.propagate(t0 + 360 * ms)
    sim.drop(t0 + 350 * ms)
    sim.propagate(t0 + 500 * ms)
    expected = reference([(1.0, t0, t0), (0.0, t0 + 350 * ms, t0 + 350 * ms)],
                         t0, 500 * ms, t0 + 500 * ms)
    assert np.abs(sim.x - expected).max() < 1e-12
    assert sim.x[2] + sim.x[3] == pytest.approx(0.35, rel=1e-9)  # N s


def test_a_state_that_leaves_the_finite_range_is_reset():
    class Exploding:
        """A propagator whose steps overflow (what must never leak)."""

        def step(self, dt):
            return np.eye(4) * 1e300, np.full(4, 1e300)
    sim = ForceIntegrator(Exploding(), np.zeros(4), 0, 1e6, 10 ** 9)
    sim.apply(1.0, 10, 10)
    assert sim.propagate(10 ** 6) is False
    assert sim.state_resets == 1
    assert np.all(sim.x == 0) and sim.u == 0.0
    assert MAX_STATE < 1e300
