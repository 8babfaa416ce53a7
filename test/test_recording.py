# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Recording, replay and analysis of a real run.

The simulator, the shaper and two recorders run as separate processes; the
nonrobust benchmark is flown on the nominal plant and on k = 0.7.  Recorder
A is stopped with SIGINT (a finalized bag), recorder B, writing chunks of
at most 0.25 s, is killed with SIGKILL.  Then:

- bag A is read by two independent readers (mcap with mcap_ros2's decoder,
  and rosbags), which agree with each other, with its metadata and with
  what a probe received over DDS; a third, Foxglove's own TypeScript
  libraries run in Node.js (test/foxglove/), reads both bags to the same
  messages (bag B streamed, as Foxglove opens a file without an index);
- its schemas are the installed .msg files with their dependencies, its
  channels carry the offered QoS and the type hashes;
- the analyzer's predicted figures match an independent simulation of the
  profile on the recorded plant; its delivered figures, an independent
  exact simulation of the forces as sent (send stamps); the measured ones
  equal those up to forces in flight (bounded from the stamps);
- the killed bag B has no footer but analyzes to the same figures, and
  holds every force sent more than 2 s before the kill;
- shaper-replay of bag A's force into a fresh simulator sends the recorded
  forces in order with their spacing, and the fresh simulator's response
  is the exact one to them.
"""

import json
import math
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from builders import (DEFLECTION, fine_states, mechanical_energy,
                      stamped_states, TARGET, two_mass)
import numpy as np
import pytest
from ros_helpers import in_flight_bounds, Probe, wait_for
from sensor_msgs.msg import JointState
from shaper_ros.analysis import analyze, RESIDUAL_GUARD
from shaper_ros.client import spinning
from shaper_ros.design import Profile
from shaper_ros.interface import LATCHED
from shaper_ros.processes import start_node, stop_process
from shaper_ros.recording import (bag_metadata, mcap_is_complete,
                                  read_bag)
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger

RATE = 500.0
TOPICS = ['/deflection', '/force', '/joint_states', '/plant_simulator/plant',
          '/shaper/design_report', '/shaper/events', '/shaper/profile',
          '/shaper/state']


def run_maneuver(probe, k: float) -> None:
    """Fly the shaper's profile once on the plant with stiffness k."""
    res = probe.set_params('plant_simulator', {'plant.springs': [k]})
    assert res[0].successful, res[0].reason
    assert probe.call(Trigger, '/plant_simulator/reset').success
    resp = probe.call(Trigger, '/shaper/start')
    assert resp.success, resp.message
    maneuver = int(resp.message.split()[1])

    def done():
        return any(json.loads(m.data)['event'] == 'complete' and
                   json.loads(m.data)['maneuver'] == maneuver
                   for _, m, _ in probe.since('/shaper/events', 0.0))
    wait_for(done, 60, what=f'maneuver {maneuver} to complete')
    # the plant's states for 1.5 s after the move (the analysis' settling
    # window), received
    t_done = time.monotonic()
    wait_for(lambda: probe.since('/joint_states', t_done + 1.5), 30,
             what=f'1.5 s of states after maneuver {maneuver}')


def written_since(bag: Path, t_ns: int) -> bool:
    """Tell whether ``bag`` (being written) holds a state logged after t_ns."""
    try:
        return any(m.log_time_ns > t_ns
                   for m in read_bag(bag, ['/joint_states']))
    except (OSError, ValueError):       # not started, or a record half out
        return False


def recorders_subscribed(probe, count: int) -> bool:
    """Tell whether ``count`` recorders subscribe to every topic of TOPICS."""
    return all(sum(info.node_name == 'shaper_recorder' for info in
                   probe.get_subscriptions_info_by_topic(topic)) >= count
               for topic in TOPICS)


@pytest.fixture(scope='module')
def recorded(ros, tmp_path_factory):
    """Record two maneuvers with two recorders; return the bags."""
    root = tmp_path_factory.mktemp('rec')
    bag_a, bag_b = root / 'bag_a', root / 'bag_b'
    sim = start_node('shaper_ros.nodes.plant_simulator', root / 'sim.log',
                     '-p', f'publish_rate:={RATE}')
    shp = start_node('shaper_ros.nodes.shaper_node', root / 'shaper.log',
                     '-p', f'publish_rate:={RATE}')
    rec_a = start_node('shaper_ros.nodes.recorder', root / 'rec_a.log',
                       '-p', f'output:={bag_a}')
    rec_b = start_node('shaper_ros.nodes.recorder', root / 'rec_b.log',
                       '-p', f'output:={bag_b}', '-p',
                       'max_chunk_seconds:=0.25')
    probe = Probe('probe_recording')
    probe.record(Float64, '/force', 20000, polled=True)
    probe.record(JointState, '/joint_states', 20000, polled=True)
    probe.record(String, '/shaper/events', 100)
    profiles = probe.record(Float64MultiArray, '/shaper/profile', LATCHED)
    try:
        with spinning(probe):
            wait_for(lambda: profiles, 90, what='the shaper profile')
            wait_for(lambda: recorders_subscribed(probe, 2), 30,
                     what='both recorders subscribed to every topic')
            for k in (1.0, 0.7):
                run_maneuver(probe, k)
            forces = list(probe.messages['/force'])
            # what the probe has received, recorder b has written (its
            # chunks close max_chunk_seconds after their first message, but
            # a busy machine can hold its drain back): only later messages
            # go with the kill
            t_seen = time.time_ns()
            wait_for(lambda: written_since(bag_b, t_seen), 60, period=0.5,
                     what='recorder b to write the messages of the maneuvers')
            t_kill = time.time_ns()
            rec_b.send_signal(signal.SIGKILL)
            rec_b.wait(timeout=10)
            assert stop_process(rec_a) == 0, (root / 'rec_a.log').read_text()
    finally:
        probe.destroy_node()
        for proc in (shp, sim, rec_a, rec_b):
            stop_process(proc)
    return {'a': bag_a, 'b': bag_b, 'forces': forces, 'root': root,
            't_kill': t_kill,
            'profile': profiles[-1][1]}


def read_with_mcap(bag):
    """Decode every message with mcap + mcap_ros2 (independent reader 1)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {}
    path = next(Path(bag).glob('*.mcap'))
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in \
                reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(
                (message.log_time, message.publish_time, decoded))
    return out


def read_with_rosbags(bag):
    """Decode every message with rosbags (independent reader 2)."""
    from rosbags.highlevel import AnyReader
    out = {}
    with AnyReader([Path(bag)]) as reader:
        for conn, stamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (stamp, reader.deserialize(raw, conn.msgtype)))
    return out


@pytest.mark.ros
@pytest.mark.slow
def test_two_readers_agree(recorded):
    a = read_with_mcap(recorded['a'])
    b = read_with_rosbags(recorded['a'])
    assert sorted(a) == sorted(b) == TOPICS
    meta = bag_metadata(recorded['a'])
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    for topic in TOPICS:
        assert len(a[topic]) == len(b[topic]) == counts[topic], topic
        # same order, same log times
        assert [m[0] for m in a[topic]] == [m[0] for m in b[topic]]
    for (_, _, x), (_, y) in zip(a['/force'], b['/force']):
        assert x.data == y.data
    for (_, _, x), (_, y) in zip(a['/joint_states'], b['/joint_states']):
        assert list(x.position) == list(y.position)
        assert list(x.name) == list(y.name)
        assert x.header.stamp.nanosec == y.header.stamp.nanosec
    pa = a['/shaper/profile'][-1][2]
    pb = b['/shaper/profile'][-1][1]
    assert list(pa.data) == list(pb.data)
    assert [d.label for d in pa.layout.dim] == \
        [d.label for d in pb.layout.dim]


@pytest.mark.ros
@pytest.mark.slow
def test_recorded_force_is_what_was_sent(recorded):
    """Every force the probe saw within the recording is in the bag."""
    a = read_with_mcap(recorded['a'])
    bag = [(pub, m.data) for _, pub, m in a['/force']]
    seen = [(info['source_timestamp'], m.data)
            for _, m, info in recorded['forces']]
    # over the time both were listening (they joined at different times)
    lo = max(bag[0][0], seen[0][0])
    hi = min(bag[-1][0], seen[-1][0])
    in_bag = [m for m in bag if lo <= m[0] <= hi]
    sent = [m for m in seen if lo <= m[0] <= hi]
    assert len(sent) > 5000
    # publish time is the send stamp, the value is the sent value
    assert in_bag == sent


FOXGLOVE = Path(__file__).resolve().parent / 'foxglove'


@pytest.fixture(scope='module')
def foxglove(tmp_path_factory):
    """Install Foxglove's readers (pinned, test/foxglove) into a tmp dir."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None or npm is None:
        pytest.skip('Node.js and npm are needed for the Foxglove check')
    work = tmp_path_factory.mktemp('foxglove')
    for name in ('package.json', 'package-lock.json', 'read_bag.mjs'):
        shutil.copy(FOXGLOVE / name, work / name)
    proc = subprocess.run([npm, 'ci', '--no-audit', '--no-fund'], cwd=work,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]

    def read(bag):
        path = next(Path(bag).glob('*.mcap'))
        out = subprocess.run([node, str(work / 'read_bag.mjs'), str(path)],
                             capture_output=True, text=True, timeout=300,
                             check=True)
        return json.loads(out.stdout)
    return read


@pytest.mark.ros
@pytest.mark.slow
def test_foxglove_reads_both_bags(recorded, foxglove):
    from mcap.reader import make_reader
    import yaml
    a = read_with_mcap(recorded['a'])
    fox = foxglove(recorded['a'])
    assert fox['profile'] == 'ros2' and fox['indexed']
    assert fox['counts'] == {t: len(msgs) for t, msgs in a.items()}
    assert fox['force'] == [[str(log), str(pub), m.data]
                            for log, pub, m in a['/force']]
    assert fox['positions'] == [list(m.position)
                                for _, _, m in a['/joint_states']]
    layout = recorded['profile'].layout.dim
    assert fox['profile_layout'] == [[d.label, d.size, d.stride]
                                     for d in layout]
    with open(next(Path(recorded['a']).glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    for channel in summary.channels.values():
        seen = fox['channels'][channel.topic]
        schema = summary.schemas[channel.schema_id]
        assert seen['schema'] == schema.name
        assert fox['schemas'][schema.name] == schema.data.decode()
        assert seen['metadata'] == dict(channel.metadata)
    info = yaml.safe_load(
        fox['metadata']['rosbag2']['serialized_metadata'])
    assert info == bag_metadata(recorded['a'])
    # the killed bag: no index, every complete chunk streamed, CRCs valid
    cut = foxglove(recorded['b'])
    assert not cut['indexed'] and not cut['stream_done']
    ours = {}
    for message in read_bag(recorded['b']):
        ours[message.topic] = ours.get(message.topic, 0) + 1
    assert cut['counts'] == ours
    # chunks close at 0.25 s of age: every force sent from B's first one to
    # 2 s before the kill is in (the rest of 2 s: the writer's lag on a busy
    # machine; B may have subscribed a moment after A)
    in_b = {message.publish_time_ns for message in read_bag(recorded['b'])
            if message.topic == '/force'}
    before = {pub for _, pub, _ in a['/force']
              if min(in_b) <= pub < recorded['t_kill'] - 2_000_000_000}
    assert before and before <= in_b


def share_file(type_name: str, suffix: str) -> Path:
    """Return an installed interface file (found without the package)."""
    pkg, _, name = type_name.split('/')
    for root in [Path(sys.prefix) / 'share'] + [
            Path(p) / 'share' for p in
            os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]:
        path = root / pkg / 'msg' / f'{name}{suffix}'
        if path.exists():
            return path
    raise FileNotFoundError(type_name)


def msg_text(type_name: str) -> str:
    """Return an installed .msg file's text."""
    return share_file(type_name, '.msg').read_text()


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize('topic, type_name, deps', [
    ('/joint_states', 'sensor_msgs/msg/JointState',
     ['std_msgs/msg/Header', 'builtin_interfaces/msg/Time']),
    ('/shaper/profile', 'std_msgs/msg/Float64MultiArray',
     ['std_msgs/msg/MultiArrayLayout', 'std_msgs/msg/MultiArrayDimension']),
    ('/shaper/design_report', 'diagnostic_msgs/msg/DiagnosticStatus',
     ['diagnostic_msgs/msg/KeyValue']),
    ('/force', 'std_msgs/msg/Float64', []),
])
def test_schemas_channels_and_qos(recorded, topic, type_name, deps):
    from mcap.reader import make_reader
    import yaml
    path = next(Path(recorded['a']).glob('*.mcap'))
    with open(path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    channel = next(c for c in summary.channels.values() if c.topic == topic)
    schema = summary.schemas[channel.schema_id]
    assert channel.message_encoding == 'cdr'
    assert schema.name == type_name and schema.encoding == 'ros2msg'
    text = schema.data.decode()
    assert text.startswith(msg_text(type_name))
    sep = '=' * 80
    for dep in deps:
        pkg, _, name = dep.split('/')
        block = f'{sep}\nMSG: {pkg}/{name}\n{msg_text(dep)}'
        assert text.count(f'MSG: {pkg}/{name}\n') == 1, dep
        assert block in text, dep
    qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
    durability = 'transient_local' if topic.startswith('/shaper/') and \
        topic != '/shaper/events' else 'volatile'
    assert qos[0]['durability'] == durability
    assert qos[0]['reliability'] == 'reliable'
    info = json.loads(share_file(type_name, '.json').read_text())
    hashes = [t['hash_string'] for t in info['type_hashes']
              if t['type_name'] == type_name]
    assert channel.metadata['topic_type_hash'] == hashes[0]
    assert mcap_is_complete(path)


@pytest.mark.ros
@pytest.mark.slow
def test_analysis_matches_offline_prediction(recorded):
    result = analyze(recorded['a'])
    assert [m.plant_values['k1'] for m in result.maneuvers] == [1.0, 0.7]
    forces = recorded['forces']
    src = np.array([info['source_timestamp'] for _, _, info in forces],
                   dtype=np.int64)
    val = np.array([msg.data for _, msg, _ in forces])
    for m in result.maneuvers:
        n = recorded['profile'].layout.dim[1].size
        data = np.array(recorded['profile'].data).reshape(2, n)
        profile = Profile(float(data[0, 1]), data[1, :-1])
        # the offline prediction, simulated here independently of the
        # package: the hand-written Eq. 53 model of the recorded plant, exact
        # ZOH, 32 points per interval (builders.py)
        plant, move = m.report['spec']['plant'], m.report['spec']['move']
        assert plant['masses'] == [1.0, 1.0] and plant['force_on'] == 1
        assert move['from'] == [0.0, 0.0] and move['to'] == [1.0, 1.0]
        k = m.plant_values['k1']
        A, B = two_mass(k=k)
        K = np.array([[k, -k], [-k, k]])
        _, X, _ = fine_states(A, B, profile.values, profile.sample_time,
                              np.zeros(4), 32)
        peak = float(np.abs(X @ DEFLECTION).max())
        energy = float(mechanical_energy(X[-1], np.eye(2), K, TARGET[:2]))
        assert m.predicted['max_output'] == pytest.approx(peak, rel=1e-6)
        assert m.predicted['residual_energy'] == pytest.approx(
            energy, rel=1e-6, abs=1e-12)
        # what was sent and when (the probe's copy of the force stream,
        # send stamps), simulated here exactly at the recorded states'
        # stamps: the analysis's delivered figures, and what the simulator
        # measured up to forces in flight
        t = m.series['t']
        stamps = m.start_ns + np.rint(t * 1e9).astype(np.int64)
        Xs = stamped_states(A, B, np.zeros(4), m.start_ns, src, val, stamps)
        during = t <= m.final_time
        # the residual energy: from the state RESIDUAL_GUARD after tf (the
        # analysis maps it back to tf; this plant is undamped, so its
        # energy after the last force is that at tf)
        later = np.nonzero(t >= m.final_time + RESIDUAL_GUARD)[0]
        end = later[0] if later.size else np.nonzero(t >= m.final_time)[0][0]
        sent_peak = float(np.abs(Xs[during] @ DEFLECTION).max())
        sent_energy = float(mechanical_energy(Xs[end], np.eye(2), K,
                                              TARGET[:2]))
        assert m.delivered['max_output'] == pytest.approx(sent_peak,
                                                          rel=1e-7)
        assert m.delivered['residual_energy'] == pytest.approx(
            sent_energy, rel=1e-6, abs=1e-12)
        dx, dv = in_flight_bounds(forces, stamps)
        assert m.measured['max_output'] == pytest.approx(
            sent_peak, abs=dx[during].max())
        # sqrt(E) is a seminorm: it moves by at most sqrt(m / 2) dv
        assert math.sqrt(m.measured['residual_energy']) == pytest.approx(
            math.sqrt(sent_energy), abs=math.sqrt(0.5) * dv[end])
        # the recorded design report is the design's own (nominal) figure
        assert m.report['final_time'] == pytest.approx(profile.final_time)
        # start to complete: tf, plus the last tick's lateness (the
        # shaper's own count, in its complete event)
        late = m.measured['delivery']['late_ms_max'] * 1e-3
        assert profile.final_time - 1e-3 <= m.measured['final_time'] <= \
            profile.final_time + late + 0.2


@pytest.mark.ros
@pytest.mark.slow
def test_killed_recording_is_analyzable(recorded):
    path = next(Path(recorded['b']).glob('*.mcap'))
    assert not mcap_is_complete(path)          # no footer: SIGKILL
    assert (Path(recorded['b']) / 'metadata.yaml').exists()
    full = analyze(recorded['a'])
    cut = analyze(recorded['b'])
    assert len(cut.maneuvers) == len(full.maneuvers) == 2
    for m, n in zip(full.maneuvers, cut.maneuvers):
        assert n.index == m.index
        # the same messages: the same figures (what the kill lost came
        # after every maneuver's states had been written)
        assert n.measured['max_output'] == m.measured['max_output']
        assert n.measured['residual_energy'] == \
            m.measured['residual_energy']


@pytest.mark.ros
@pytest.mark.slow
def test_replay_drives_a_fresh_simulator(recorded, tmp_path):
    a = read_with_mcap(recorded['a'])
    first = analyze(recorded['a']).maneuvers[0]
    # at rest at 10 m: its states cannot be mistaken for another simulator's
    # on the same domain (a node of an earlier test that outlived it)
    sim = start_node('shaper_ros.nodes.plant_simulator',
                     tmp_path / 'sim.log', '-p', f'publish_rate:={RATE}',
                     '-p', 'command_timeout:=5.0',
                     '-p', 'initial_position:=[10.0, 10.0]')
    probe = Probe('probe_replay')
    states = probe.record(JointState, '/joint_states', 20000, polled=True)
    replayed_forces = probe.record(Float64, '/force', 20000, polled=True)
    try:
        with spinning(probe):
            wait_for(lambda: any(abs(m.position[0] - 10.0) < 5.0
                                 for _, m, _ in list(states)), 30,
                     what='the fresh simulator')
            probe.call(Trigger, '/plant_simulator/reset')
            t_reset = time.time_ns()
            # the first maneuver's forces, from 0.5 s before its start (or
            # the bag's first message), once the simulator and the probe
            # both hear the replay (forces sent before would miss one)
            # shaper-replay counts --start from the first message it plays
            origin = min(log for log, _, _ in a['/force'])
            t0 = max(first.start_ns - 500_000_000, origin)
            t1 = first.start_ns + int((first.final_time + 1.0) * 1e9)
            proc = subprocess.run(
                [sys.executable, '-m', 'shaper_ros.cli.replay',
                 str(recorded['a']), '--topics', 'force', '--start',
                 str((t0 - origin) * 1e-9), '--duration',
                 str((t1 - t0) * 1e-9), '--subscribers', '2', '--quiet'],
                capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, proc.stderr
            # a state received after the replay ended: the earlier ones
            # (one reliable publisher, in order) are all in
            t_end = time.monotonic()
            wait_for(lambda: probe.since('/joint_states', t_end), 10,
                     what='the states after the replay')
            states = list(states)       # before the reset below
            tally = probe.call(Trigger, '/plant_simulator/reset').message
    finally:
        probe.destroy_node()
        stop_process(sim)
    # replay sends the recorded forces, in order, spaced as they were
    # recorded (log times); the window's idle zeros may differ at its edges
    sent = [(info['source_timestamp'], m.data) for _, m, info in
            replayed_forces if info['source_timestamp'] > t_reset]
    window = [(log, m.data) for log, _, m in a['/force'] if t0 <= log <= t1]
    moving = [(t, v) for t, v in sent if v != 0.0]
    recorded_moving = [(t, v) for t, v in window if v != 0.0]
    # the replayed run is a contiguous block of the recorded one (the
    # window's edges may fall a message apart)
    got = [v for _, v in moving]
    want = [v for _, v in recorded_moving]
    at = next((k for k in range(len(want) - len(got) + 1)
               if want[k:k + len(got)] == got), None)
    assert len(got) > 0.9 * len(want) and at is not None
    spacing = np.diff([t for t, _ in moving]) - \
        np.diff([t for t, _ in recorded_moving[at:at + len(got)]])
    assert np.median(np.abs(spacing)) < 1e6          # ns
    # the fresh simulator's response is the exact one to the forces as
    # replayed (their send stamps), up to forces in flight, provided it
    # integrated those forces and no others (another node of an earlier
    # test publishing on the domain would be counted here)
    integrated = int(re.search(r'(\d+) force\(s\) integrated', tally)[1])
    print(f'simulator: {tally}; the probe saw {len(sent)} replayed forces')
    if integrated != len(sent):
        pytest.skip(f'the simulator integrated {integrated} forces, the '
                    f'probe saw {len(sent)} replayed: another publisher on '
                    'force, or a subscriber that matched late')
    stamps = np.array([m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                       for _, m, _ in states], np.int64)
    pos = np.array([m.position for _, m, _ in states])
    others = np.abs(pos[:, 0] - 10.0) > 5.0
    print(f'{others.sum()} of {len(states)} joint_states from another node')
    keep = (stamps > sent[0][0]) & ~others
    A, B = two_mass(k=first.plant_values['k1'])
    X = stamped_states(A, B, np.r_[10.0, 10.0, 0.0, 0.0], sent[0][0] - 1,
                       [t for t, _ in sent], [v for _, v in sent],
                       stamps[keep])
    fresh = [f for f in replayed_forces if f[2]['source_timestamp'] > t_reset]
    dx, _ = in_flight_bounds(fresh, stamps[keep])
    replayed = np.abs(pos[keep, 0] - pos[keep, 1])
    assert replayed.max() == pytest.approx(
        float(np.abs(X @ DEFLECTION).max()), abs=dx.max())
    assert np.all(np.abs(replayed - np.abs(X @ DEFLECTION)) <= dx + 1e-9)
