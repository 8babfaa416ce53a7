# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The shaper and plant-simulator nodes, in-process over real DDS (loopback).

Nodes run on a single-threaded executor in this process and talk to a probe
node through Fast DDS; the shaper's designs run in its worker process.  What
they must do: publish the profile and report (latched), validate parameters
in the on-set callback (each bad value rejected with a reason, the node
still publishing), redesign while idle and while a maneuver runs (the new
profile waits for the next start), keep the old profile when a redesign is
infeasible, start and stop, and in the simulator reject non-finite forces
and drop the force after the command timeout.
"""

import math
import re
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from ros_helpers import matched_publisher, Probe, shaper, simulator, wait_designed, wait_for
from sensor_msgs.msg import JointState
from shaper_ros import paper
from shaper_ros.client import spinning
from shaper_ros.design import design_profile, spec_from_dict
from shaper_ros.interface import (decode_json, decode_profile, decode_report,
                                  LATCHED)
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger


@pytest.fixture(scope='module')
def benchmark():
    """Design the node's default spec offline (paper.BENCHMARK as it is)."""
    return design_profile(spec_from_dict(paper.BENCHMARK))


def test_profile_and_report_are_latched(ros, pool, benchmark):
    node = shaper(pool, publish_rate=100.0)
    probe = Probe('probe_latched')
    with spinning(node, probe):
        wait_designed(node)
        # subscribers that join after publication still get both
        profiles = probe.record(Float64MultiArray, '/shaper/profile', LATCHED)
        reports = probe.record(DiagnosticStatus, '/shaper/design_report',
                               LATCHED)
        forces = probe.record(Float64, '/force')
        wait_for(lambda: profiles and reports, 10, what='latched messages')
        msg = profiles[-1][1]
        assert [d.label for d in msg.layout.dim] == ['time_s|force_N',
                                                     'sample']
        got = decode_profile(msg)
        # the node's design equals the offline design of the same spec
        assert got.sample_time == pytest.approx(
            benchmark.profile.sample_time, rel=1e-12)
        assert got.values == pytest.approx(benchmark.profile.values,
                                           abs=1e-12)
        report = decode_report(reports[-1][1])
        assert report['method'] == 'time_optimal'
        assert report['final_time'] == pytest.approx(benchmark.final_time,
                                                     rel=1e-12)
        keys = {kv.key for kv in reports[-1][1].values}
        assert {'final_time', 'sample_time', 'max_output',
                'residual_energy', 'method', 'solve_seconds'} <= keys
        # idle: zeros at the publish rate
        wait_for(lambda: len(forces) >= 20, 5, what='force messages')
        assert all(m.data == 0.0 for _, m, _ in forces)


# (parameter, bad value, pattern of the reason)
BAD_PARAMETERS = [
    ('design.intervals', 0, r'out of range|expected an integer'),
    ('design.method', 'fast', r'design\.method: expected time_optimal'),
    ('design.solver', 'cplex', r'design\.solver: expected auto'),
    ('design.limits', 'exact',
     r'design\.limits: expected continuous \| samples'),
    ('design.sample_time', -0.001, r'out of range'),
    ('plant.masses', [1.0, -1.0], r'plant\.masses\[1\]: expected a positive'),
    ('plant.springs', [math.nan], r'plant\.springs\[0\]: expected a finite'),
    ('plant.force_on', 5, r'plant\.force_on: expected a mass index in 1\.\.2'),
    ('input_limit', -1.0, r'out of range'),
    ('constraints.limits', [-0.1],
     r'constraints\[0\]\.limit: expected a positive number'),
    ('constraints.outputs', [1.0, -1.0, 0.0],
     r'constraints\.outputs: expected 1 row\(s\) of 4 numbers'),
    ('move.to', [1.0, 0.0], r'move\.to: expected a rest position'),
    ('uncertainty.parameter', 'kx',
     r"uncertainty\.parameter: expected one of \['k1'\]"),
    ('uncertainty.low', 1.2, r'uncertainty: expected a range containing'),
    ('publish_rate', 0.0, r'out of range'),
    ('profile_file', '/nonexistent/p.csv',
     r'profile_file /nonexistent/p\.csv: expected a readable CSV'),
]


def test_bad_parameters_are_rejected_and_publishing_goes_on(ros, pool):
    node = shaper(pool, publish_rate=200.0)
    probe = Probe('probe_params')
    forces = probe.record(Float64, '/force')
    with spinning(node, probe):
        wait_designed(node)
        for name, value, pattern in BAD_PARAMETERS:
            before = node.get_parameter(name).value
            # over the ROS parameter service, as `ros2 param set` does
            results = probe.set_params('shaper', {name: value})
            assert len(results) == 1
            assert not results[0].successful, name
            assert re.search(pattern, results[0].reason), \
                (name, results[0].reason)
            after = node.get_parameter(name).value
            assert list(after) == list(before) if isinstance(
                before, (list, tuple)) or hasattr(before, 'tolist') \
                else after == before
        # still publishing at its rate after all of that
        t0 = time.monotonic()
        wait_for(lambda: len([m for m in forces if m[0] > t0]) >= 50, 5,
                 what='force after rejected parameters')
        # integers for double parameters are converted, not rejected
        ok = probe.set_params('shaper', {'input_limit': 2})
        assert ok[0].successful, ok[0].reason
        assert node.get_parameter('input_limit').value == 2.0


def test_inconsistent_spec_is_reported_by_redesign(ros, pool):
    node = shaper(pool, publish_rate=100.0)
    probe = Probe('probe_inconsistent')
    with spinning(node, probe):
        wait_designed(node)
        old = node.profile
        # three masses are fine on their own; the move must follow
        ok = probe.set_params('shaper', {'plant.masses': [1.0, 1.0, 1.0],
                                         'plant.springs': [1.0, 1.0]})
        assert all(r.successful for r in ok)
        resp = probe.call(Trigger, '/shaper/redesign')
        assert not resp.success
        # the first inconsistency found, named by its key
        assert re.search(r'(constraints\.outputs: expected 1 row\(s\) of 6|'
                         r'move\.from: expected a list of 3)', resp.message)
        assert 'previous profile stays in service' in resp.message
        assert node.profile is old
        ok = probe.set_params('shaper', {
            'move.from': [0.0, 0.0, 0.0], 'move.to': [0.5, 0.5, 0.5],
            'constraints.outputs': [1.0, -1.0, 0.0, 0.0, 0.0, 0.0]})
        assert all(r.successful for r in ok), [r.reason for r in ok]
        resp = probe.call(Trigger, '/shaper/redesign')
        assert resp.success, resp.message
        assert node.profile is not old


def test_redesign_idle_then_during_a_maneuver(ros, pool, benchmark):
    node = shaper(pool, publish_rate=200.0)
    probe = Probe('probe_redesign')
    forces = probe.record(Float64, '/force')
    events = probe.record(String, '/shaper/events', 50)
    with spinning(node, probe):
        wait_designed(node)
        nonrobust = node.profile
        # idle: the robust profile is in service right away
        probe.set_params('shaper', {'design.method': 'robust'})
        resp = probe.call(Trigger, '/shaper/redesign')
        assert resp.success, resp.message
        assert 'in service' in resp.message
        robust = node.profile
        # paper: robust tf = 6.5924 s in its (N - 1) Ts convention
        assert robust.final_time * 499 / 500 == pytest.approx(6.5924,
                                                              rel=5e-4)
        # during a maneuver: the new profile waits for the next start
        assert probe.call(Trigger, '/shaper/start').success
        t_start = time.monotonic()
        probe.set_params('shaper', {'design.method': 'time_optimal'})
        resp = probe.call(Trigger, '/shaper/redesign')
        assert resp.success, resp.message
        assert 'takes effect at the next ~/start' in resp.message
        assert node.profile is robust
        # the running maneuver keeps following the robust profile
        wait_for(lambda: not node.running, 15, what='maneuver end')
        # the start event carries the maneuver's start stamp (system clock,
        # as the messages' send stamps)
        start = [decode_json(m) for _, m, _ in events
                 if decode_json(m)['event'] == 'start'][-1]['stamp']
        sent = [m for m in forces if m[0] >= t_start - 0.5]
        elapsed = np.array([info['source_timestamp'] * 1e-9 - start
                            for _, _, info in sent])
        sent = [m for m, e in zip(sent, elapsed) if e >= 0]
        elapsed = elapsed[elapsed >= 0]
        values = np.array([m.data for _, m, _ in sent])
        inside = elapsed < robust.final_time - 0.02
        # each force is the robust profile's sample at (about) its time:
        # compare where the profile is flat over +-10 ms of send jitter
        ok = 0
        for t, v in zip(elapsed[inside], values[inside]):
            window = robust.at(np.clip(t + np.array([-0.01, 0, 0.01]), 0,
                                       None))
            if np.ptp(window) == 0:
                ok += 1
                assert v == pytest.approx(window[0], abs=1e-12)
        assert ok > 300
        kinds = [decode_json(m)['event'] for _, m, _ in events]
        assert 'complete' in kinds
        # the pending nonrobust design took effect when the maneuver ended
        assert node.profile.final_time == pytest.approx(
            nonrobust.final_time, rel=1e-12)


def test_infeasible_redesign_keeps_the_old_profile(ros, pool):
    node = shaper(pool, publish_rate=100.0)
    probe = Probe('probe_infeasible')
    profiles = probe.record(Float64MultiArray, '/shaper/profile', LATCHED)
    with spinning(node, probe):
        wait_designed(node)
        old = node.profile
        wait_for(lambda: profiles, 10, what='profile')
        count = len(profiles)
        # minimax 2 with the printed eps = 0.0005 (paper): infeasible
        probe.set_params('shaper', {
            'design.method': 'minimax', 'design.final_time': 7.9269,
            'design.energy_tolerance': 0.0005})
        resp = probe.call(Trigger, '/shaper/redesign')
        assert not resp.success
        assert resp.message.startswith('infeasible')
        assert 'previous profile stays in service' in resp.message
        assert node.profile is old
        assert probe.call(Trigger, '/shaper/start').success
        assert node.profile is old
        assert probe.call(Trigger, '/shaper/stop').success
        # nothing was published for the infeasible redesign: the next
        # profile on the topic (one reliable publisher, in order) is the
        # next feasible design's, minimax 2 with eps = 0.005
        probe.set_params('shaper', {'design.energy_tolerance': 0.005})
        resp = probe.call(Trigger, '/shaper/redesign')
        assert resp.success, resp.message
        assert node.profile is not old
        wait_for(lambda: len(profiles) > count, 30, what='the next profile')
        assert len(profiles) == count + 1
        assert decode_profile(profiles[-1][1]).values == pytest.approx(
            node.profile.values, abs=1e-12)


def test_start_and_stop(ros, pool):
    node = shaper(pool, publish_rate=200.0)
    probe = Probe('probe_startstop')
    forces = probe.record(Float64, '/force')
    with spinning(node, probe):
        wait_designed(node)
        resp = probe.call(Trigger, '/shaper/start')
        assert resp.success and 'started' in resp.message
        again = probe.call(Trigger, '/shaper/start')
        assert not again.success and 'running' in again.message
        wait_for(lambda: any(m.data != 0.0 for _, m, _ in forces), 5,
                 what='a non-zero force of the maneuver')
        resp = probe.call(Trigger, '/shaper/stop')
        assert resp.success and 'stopped' in resp.message
        t_stop = time.monotonic()

        def after() -> list:
            return [m.data for t, m, _ in forces if t > t_stop + 0.02]
        wait_for(lambda: len(after()) > 20, 5, what='forces after the stop')
        assert all(v == 0.0 for v in after())
        assert not node.running


def test_simulator_rejects_non_finite_forces(ros):
    sim = simulator(publish_rate=200.0)
    probe = Probe('probe_nan')
    states = probe.record(JointState, '/joint_states')
    with spinning(sim, probe):
        pub = matched_publisher(probe, Float64, '/force', 10)
        for bad in (math.nan, math.inf, -math.inf):
            pub.publish(Float64(data=bad))
        wait_for(lambda: sim.rejected == 3, 5, what='rejections')
        t, x, u = sim.state()
        assert u == 0.0 and np.all(x == 0.0)
        pub.publish(Float64(data=0.5))
        wait_for(lambda: sim.state()[2] == 0.5, 5, what='finite force')
        resp = probe.call(Trigger, '/plant_simulator/reset')
        assert '3 force(s) rejected (3 non-finite' in resp.message
        assert '1 force(s) integrated' in resp.message
        assert states


def test_simulator_command_timeout(ros):
    timeout = 0.2
    sim = simulator(publish_rate=200.0, command_timeout=timeout)
    probe = Probe('probe_timeout')
    states = probe.record(JointState, '/joint_states')
    with spinning(sim, probe):
        pub = matched_publisher(probe, Float64, '/force', 10)
        probe.call(Trigger, '/plant_simulator/reset')
        pub.publish(Float64(data=1.0))
        wait_for(lambda: sim.state()[2] == 1.0, 5, what='force applied')
        wait_for(lambda: sim.state()[2] == 0.0, 5,
                 what='the force dropped after the command timeout')
        t_drop = time.monotonic()
        t, x, u = sim.state()
        # momentum: 1 N for exactly the timeout (from the message's send
        # time to send time + timeout, whatever the latency) gives
        # m1 v1 + m2 v2 = 0.2 N s
        assert x[2] + x[3] == pytest.approx(1.0 * timeout, rel=1e-6)
        # a state sent after the drop (200 Hz: several within 50 ms)
        wait_for(lambda: probe.since('/joint_states', t_drop + 0.05), 5,
                 what='states after the drop')
        last = states[-1][1]
        assert list(last.effort) == [0.0, 0.0]
        assert list(last.name) == ['mass1', 'mass2']
