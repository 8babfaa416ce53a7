# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
End to end over DDS: shaper_node -> plant_simulator, as separate processes.

The paper's nonrobust benchmark is designed by the shaper node, published on
``force`` at 1 kHz and integrated by the simulator; the response is compared
with the design module's offline prediction for the same plant, nominal and
off-nominal (k = 0.7).

Expectations come from what was sent and when, never from a model of the
timing.  (1) The simulator integrates exactly what it received: replaying
the recorded force messages at their send stamps through the test's own
exact ZOH model (builders.py) reproduces the published states, and the
measured peak and residual energy are those of that replay up to forces
in flight (sent, not yet received; bounded from the stamps).  (2) The
force is sent on the profile's clock: no message carries a sample before
that sample's time, the samples come in order, and none is lost unless
the shaper reports a dropped tick.  (3) The design (simulated here
independently) holds the paper's figures; how close the run comes to it
on an idle or busy machine is measured by ``shaper-bench-delivery``.
"""

import time

from builders import (DEFLECTION, fine_states, stamped_states, two_mass,
                      zoh)
import numpy as np
import pytest
from ros_helpers import in_flight_bounds, Probe, wait_for
from sensor_msgs.msg import JointState
from shaper_ros import paper
from shaper_ros.client import spinning, wait_for_force_link
from shaper_ros.interface import (decode_json, decode_profile, LATCHED,
                                  parse_started)
from shaper_ros.processes import start_node, stop_process
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger

RATE = 1000.0


def stamp_ns(msg) -> int:
    """Return a header stamp in integer ns (float seconds: 0.24 us steps)."""
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


def energies(spec, values, pos, vel):
    """Mechanical energy about the target of each state (J)."""
    M, _, K = spec.plant.matrices(values)
    dq = pos - spec.move.end
    return 0.5 * np.einsum('ki,ij,kj->k', vel, M, vel) + \
        0.5 * np.einsum('ki,ij,kj->k', dq, K, dq)


def measured(spec, states, t_start_ns, final_time, values):
    """Peak deflection over the move and residual energy after it."""
    stamps = np.array([stamp_ns(m) for _, m, _ in states], dtype=np.int64)
    pos = np.array([m.position for _, m, _ in states])
    vel = np.array([m.velocity for _, m, _ in states])
    rel = (stamps - t_start_ns) * 1e-9
    move = (rel >= 0) & (rel <= final_time + 0.05)
    peak = np.abs(pos[move, 0] - pos[move, 1]).max()
    after = rel > final_time + 0.2
    energy = energies(spec, values, pos[after], vel[after])
    return peak, float(np.median(energy)), stamps, pos, vel


def replay_errors(A, B, forces, stamps, pos, vel, t_reset_ns):
    """
    Compare each published state with an exact replay of the forces.

    The error is |published state - replay of the received forces|.

    Returns
    -------
    ndarray, shape (K, 2)
        Seconds after the reset and the error (m or m/s).  A state published
        while a force change was still in flight (sent, not yet received)
        cannot know it; the simulator applies it exactly on arrival, so such
        transients vanish from the next state on.

    """
    src = np.array([info['source_timestamp'] for _, _, info in forces],
                   dtype=np.int64)
    val = np.array([m.data for _, m, _ in forces])
    keep = src > t_reset_ns
    src, val = src[keep], val[keep]
    x = np.zeros(4)
    t, u, i = t_reset_ns, 0.0, 0
    out = []
    for ts, p, v in zip(stamps, pos, vel):
        if ts <= t_reset_ns + 10 ** 7:
            continue
        while i < src.size and src[i] <= ts:
            G, H = zoh(A, B, (src[i] - t) * 1e-9)
            x = G @ x + H * u
            t, u = src[i], val[i]
            i += 1
        G, H = zoh(A, B, (ts - t) * 1e-9)
        y = G @ x + H * u
        out.append(((ts - t_reset_ns) * 1e-9,
                    float(np.abs(y - np.r_[p, v]).max())))
    return np.array(out)


@pytest.fixture(scope='module')
def system(ros, tmp_path_factory):
    """Shaper and simulator processes, and a probe in this process."""
    logs = tmp_path_factory.mktemp('e2e')
    sim = start_node('shaper_ros.nodes.plant_simulator',
                     logs / 'sim.log', '-p', f'publish_rate:={RATE}',
                     '-p', 'command_timeout:=5.0')
    shp = start_node('shaper_ros.nodes.shaper_node', logs / 'shaper.log',
                     '-p', f'publish_rate:={RATE}')
    probe = Probe('probe_e2e')
    profiles = probe.record(Float64MultiArray, '/shaper/profile', LATCHED)
    probe.record(Float64, '/force', 20000, polled=True)
    probe.record(JointState, '/joint_states', 20000, polled=True)
    probe.record(String, '/shaper/events', 100)
    try:
        with spinning(probe):
            wait_for(lambda: profiles, 90, what='the shaper profile')
            # the simulator integrates the shaper's stream before the first
            # maneuver (discovery takes seconds on a busy machine)
            assert wait_for_force_link(probe) > 0
            yield probe, profiles, logs
    finally:
        probe.destroy_node()
        codes = [stop_process(p) for p in (shp, sim)]
        assert codes == [0, 0], [(p.log_path.read_text()[-2000:])
                                 for p in (shp, sim)]


def maneuver(probe, spec, profile, values):
    """Reset the plant, run one maneuver, return the figures."""
    reset = probe.call(Trigger, '/plant_simulator/reset')
    assert reset.success
    t_reset = time.time_ns()
    time.sleep(0.2)
    t_call = time.time_ns()
    resp = probe.call(Trigger, '/shaper/start')
    assert resp.success, resp.message
    number = parse_started(resp.message)[0]

    def complete() -> bool:
        return any(e['event'] == 'complete' and e['maneuver'] == number
                   for e in (decode_json(m) for _, m, _ in
                             probe.since('/shaper/events', 0.0)))
    wait_for(complete, profile.final_time + 30.0,
             what=f'maneuver {number} to complete')
    # and 1 s of the plant's states after it, received
    t_done = time.monotonic()
    wait_for(lambda: probe.since('/joint_states', t_done + 1.0), 30.0,
             what='1 s of states after the maneuver')
    # the maneuver's start stamp, from the shaper's start event
    starts = [decode_json(m)['stamp'] for _, m, _ in
              probe.since('/shaper/events', 0.0)
              if decode_json(m)['event'] == 'start']
    t_start = int(starts[-1] * 1e9)
    assert t_start > t_call
    states = probe.since('/joint_states', 0.0)
    forces = probe.since('/force', 0.0)
    t_end = time.time_ns()
    tally = probe.call(Trigger, '/plant_simulator/reset').message
    got = sum(1 for _, _, info in forces
              if t_reset < info['received_timestamp'] < t_end)
    print(f'probe received {got} forces; simulator: {tally}')
    # the simulator got every force of the maneuver (one publisher on the
    # topic, so sequence numbers have no gaps)
    assert ' 0 sequence gap(s)' in tally, tally
    peak, energy, stamps, pos, vel = measured(spec, states, t_start,
                                              profile.final_time, values)
    sent = np.array([info['source_timestamp'] for _, _, info in forces],
                    dtype=np.int64)
    seq = np.array([info['publication_sequence_number']
                    for _, _, info in forces])[sent > t_reset]
    # the probe saw every force the shaper sent (else no replay)
    assert np.all(np.diff(seq) == 1), 'force messages lost by the probe'
    # the start stamp is the first force's: before it, only the idle
    # stream's zeros (a stamp read late, under load, once put the first
    # force 1.4 ms before it)
    early = [m.data for m, src in zip((f[1] for f in forces), sent)
             if t_reset < src < t_start]
    assert not any(early), f'forces sent before the start stamp: {early}'
    A, B = two_mass(k=values['k1'])
    replay = replay_errors(A, B, forces, stamps, pos, vel, t_reset)
    events = [decode_json(m) for _, m, _ in probe.since('/shaper/events',
                                                        0.0)]
    done = next(e for e in events if e['event'] == 'complete' and
                e['maneuver'] == number)
    return {'peak': peak, 'energy': energy, 'replay': replay,
            'forces': [f for f in forces
                       if f[2]['source_timestamp'] > t_reset],
            'stamps': stamps, 't_start': t_start, 'complete': done}


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('k', [1.0, 0.7])
def test_simulated_response_matches_offline_prediction(system, k):
    probe, profiles, logs = system
    profile = decode_profile(profiles[-1][1])
    spec = paper.benchmark_spec()
    values = {'k1': k}
    if k != 1.0:
        res = probe.set_params('plant_simulator', {'plant.springs': [k]})
        assert res[0].successful, res[0].reason
    run = maneuver(probe, spec, profile, values)
    replay, forces = run['replay'], run['forces']
    # (1) The simulator integrates exactly what it was sent (matrix
    # exponential between events): the replay agrees to rounding and the
    # 1 ns stamps (1 ns x 1 N on a unit mass: 1e-9 m/s) at most states, and
    # everywhere once no force is in flight (the last 0.5 s, after the move)
    assert np.median(replay[:, 1]) < 1e-9
    settled = replay[:, 0] > replay[-1, 0] - 0.5
    assert replay[settled, 1].max() < 1e-9
    A, B = two_mass(k=k)
    src = np.array([i['source_timestamp'] for _, _, i in forces], np.int64)
    val = np.array([m.data for _, m, _ in forces])
    stamps, t0, tf = run['stamps'], run['t_start'], profile.final_time
    stamps = stamps[stamps >= t0]
    X = stamped_states(A, B, np.zeros(4), t0, src, val, stamps)
    rel = (stamps - t0) * 1e-9
    move, after = rel <= tf + 0.05, rel > tf + 0.2
    dx, dv = in_flight_bounds(forces, stamps)
    sent_peak = float(np.abs(X[move] @ DEFLECTION).max())
    assert run['peak'] == pytest.approx(sent_peak, abs=dx[move].max())
    M = np.eye(2)
    Kmat = np.array([[k, -k], [-k, k]])
    dq = X[after, :2] - 1.0
    e_sent = 0.5 * np.einsum('ki,ij,kj->k', X[after, 2:], M, X[after, 2:]) \
        + 0.5 * np.einsum('ki,ij,kj->k', dq, Kmat, dq)
    # after the move no force changes: the median state is not in flight
    assert run['energy'] == pytest.approx(float(np.median(e_sent)),
                                          rel=1e-6, abs=1e-12)
    # (2) on the profile's clock: each message carries the sample of a
    # tick at or before its send stamp (the start event is stamped with
    # the first tick's deadline), in order, out to the profile's end (the
    # zero of sample N, then idle zeros); none lost unless dropped
    ts = profile.sample_time
    samples = [float(v) for v in profile.values] + [0.0]   # N: zero
    at, sent, end = 0, [], None
    for stamp, v in zip(src[src >= t0], val[src >= t0]):
        if v != samples[at]:
            # the next sample with this value (greedy: the earliest it can
            # be, so the time check below is the weakest one that must hold)
            at = next((j for j in range(at + 1, len(samples))
                      if samples[j] == v), None)
            assert at is not None, f"force {v} is not the profile's next"
        # never before its sample's time (0.1 ms: the wall clock read for
        # the start stamp against the send stamp)
        assert at * ts <= (stamp - t0) * 1e-9 + 1e-4, (at, stamp - t0)
        sent.append(v)
        if at == len(samples) - 1:
            end = (stamp - t0) * 1e-9
            break
    assert end is not None, (f'the profile stopped at sample {at} of '
                             f'{len(samples) - 1}', run['complete'])
    if run['complete']['delivery']['dropped'] == 0:
        changes = [b for a, b in zip(sent, sent[1:]) if b != a]
        want = [b for a, b in zip(samples, samples[1:]) if b != a]
        assert changes == want
    # (3) the design itself, simulated here: paper section 6 and Table 1
    _, Xp, _ = fine_states(A, B, profile.values, ts, np.zeros(4), 32)
    predicted = float(np.abs(Xp @ DEFLECTION).max())
    print(f'k = {k}: peak {run["peak"]:.6f} measured, {sent_peak:.6f} as '
          f'sent, {predicted:.6f} designed; delivery '
          f'{run["complete"]["delivery"]}; the zero at tf sent '
          f'{(end - tf) * 1e3:.3f} ms after its deadline')
    if k == 1.0:
        # the deflection held at 0.15 (post-processed)
        assert predicted == pytest.approx(0.15, rel=1e-3)
    else:
        # max deflection 0.3809 and sqrt(E) 0.1485 at k = 0.7
        assert predicted == pytest.approx(0.3809, rel=2e-3)
