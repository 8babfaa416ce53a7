# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
End to end over DDS: shaper_node -> plant_simulator, as separate processes.

The paper's nonrobust benchmark is designed by the shaper node, published on
``force`` at 1 kHz and integrated by the simulator; the response is compared
with the design module's offline prediction for the same plant, nominal and
off-nominal (k = 0.7).

Tolerance.  The shaper publishes the profile's sample at each timer tick,
so every switch of the profile reaches the plant at the first tick after
it: a period (1 ms) late or more when the timer lags.  The test measures
the publishing periods of the run, emulates offline what ticks with that
jitter do to the response (the profile resampled at shuffled copies of the
measured periods) and allows twice the largest deviation seen there,
plus 5e-4 of the figure.  Independently, the simulator
must integrate exactly what it received: replaying the recorded force
messages (at their send stamps) through the exact ZOH model reproduces
the published states.
"""

import time

import numpy as np
import pytest
from ros_helpers import emulated_bounds, Probe, wait_for
from sensor_msgs.msg import JointState
from shaper_ros import paper
from shaper_ros.client import spinning
from shaper_ros.design.discrete import zoh
from shaper_ros.interface import (decode_json, decode_profile, LATCHED,
                                  parse_started)
from shaper_ros.processes import start_node, stop_process
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger

RATE = 1000.0


def stamp_ns(msg) -> int:
    """Return a header stamp in integer ns (float seconds: 0.24 us steps)."""
    return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec


def measured(spec, states, t_start_ns, final_time, values):
    """Peak deflection over the move and residual energy after it."""
    M, _, K = spec.plant.matrices(values)
    stamps = np.array([stamp_ns(m) for _, m, _ in states], dtype=np.int64)
    pos = np.array([m.position for _, m, _ in states])
    vel = np.array([m.velocity for _, m, _ in states])
    rel = (stamps - t_start_ns) * 1e-9
    move = (rel >= 0) & (rel <= final_time + 0.05)
    peak = np.abs(pos[move, 0] - pos[move, 1]).max()
    after = rel > final_time + 0.2
    dq = pos[after] - spec.move.end
    energy = 0.5 * np.einsum('ki,ij,kj->k', vel[after], M, vel[after]) + \
        0.5 * np.einsum('ki,ij,kj->k', dq, K, dq)
    return peak, float(np.median(energy)), stamps, pos, vel


def replay_errors(spec, values, forces, stamps, pos, vel, t_reset_ns):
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
    A, B = spec.plant.state_space(values)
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
    probe.record(Float64, '/force', 5000)
    probe.record(JointState, '/joint_states', 5000)
    probe.record(String, '/shaper/events', 100)
    try:
        with spinning(probe):
            wait_for(lambda: profiles, 90, what='the shaper profile')
            yield probe, profiles, logs
    finally:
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
    replay = replay_errors(spec, values, forces, stamps, pos, vel, t_reset)
    during = sent[(sent >= t_start) &
                  (sent <= t_start + int(profile.final_time * 1e9))]
    return peak, energy, replay, np.diff(during) * 1e-9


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
    peak, energy, replay, periods = maneuver(probe, spec, profile, values)
    ideal, dpeak, denergy = emulated_bounds(spec, profile, values, periods)
    print(f'k = {k}: publishing period p50 {np.median(periods) * 1e3:.3f} '
          f'ms, p99 {np.percentile(periods, 99) * 1e3:.3f} ms; peak '
          f'{peak:.6f} vs {ideal.peaks["deflection"]:.6f} (allowed '
          f'{2 * dpeak:.2e}); energy {energy:.3e} vs '
          f'{ideal.residual_energy:.3e} J (allowed {2 * denergy:.2e})')
    # The simulator integrates exactly what it was sent (matrix exponential
    # between events): the replay agrees to rounding and the 1 ns stamps
    # (1 ns x 1 N on a unit mass: 1e-9 m/s) at most states, and everywhere
    # once no force is in flight (the last 0.5 s, after the move).
    assert np.median(replay[:, 1]) < 1e-9
    settled = replay[:, 0] > replay[-1, 0] - 0.5
    assert replay[settled, 1].max() < 1e-9
    expected_peak = ideal.peaks['deflection']
    assert peak == pytest.approx(expected_peak,
                                 abs=2 * dpeak + 5e-4 * expected_peak)
    assert energy == pytest.approx(ideal.residual_energy,
                                   abs=2 * denergy +
                                   5e-4 * ideal.residual_energy)
    if k == 1.0:
        # paper section 6: the deflection held at 0.15 (post-processed)
        assert peak == pytest.approx(0.15, rel=0.02)
    else:
        # paper Table 1: max deflection 0.3809 and sqrt(E) 0.1485 at k = 0.7
        assert peak == pytest.approx(0.3809, rel=0.02)
        assert np.sqrt(energy) == pytest.approx(0.1485, rel=0.02)
