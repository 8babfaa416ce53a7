# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Bags written by shaper_ros.recording, read back by independent readers.

Messages are serialized with real rclpy (``rclpy.serialization``, no ROS graph).  The bag
is read with ``mcap`` + ``mcap_ros2.decoder.DecoderFactory`` and with ``rosbags``; schema
texts and type hashes are checked against the installed ``.msg`` / ``.json`` files read
here directly.  A subprocess that kills itself with SIGKILL checks the crash tolerance.

Note: ``serialize_message`` sizes its buffer by rmw's estimate, which for a JointState
with *empty* float64 arrays leaves 8 trailing bytes that rosbags rejects ("CDR message
size mismatch"); wire data from a raw subscription has the exact length.  The JointState
messages here fill all arrays.
"""

import json
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import textwrap
import threading

from mcap.exceptions import McapError
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.duration import Duration, Infinite
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from sensor_msgs.msg import JointState

from shaper_ros.recording import bag_metadata, bag_topics, BagWriter, decode_messages
from shaper_ros.recording import dict_to_qos, INFINITE_DURATION, mcap_is_complete
from shaper_ros.recording import MessageTypeError, normalize_qos, qos_from_yaml
from shaper_ros.recording import qos_profile_yaml
from shaper_ros.recording import qos_to_dict, read_bag, ros2msg_schema, type_hash
from shaper_ros.recording.schema import field_types
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String
import yaml

REPO = Path(__file__).resolve().parent.parent
SHARE = Path(sys.prefix) / 'share'
SEPARATOR = '=' * 80
T0 = 1_700_000_000_000_000_000

TYPES = {
    '/shaper/force': 'std_msgs/msg/Float64',
    '/shaper/profile': 'std_msgs/msg/Float64MultiArray',
    '/shaper/state': 'sensor_msgs/msg/JointState',
    '/shaper/status': 'std_msgs/msg/String',
}
TRANSIENT = {'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
             'durability': 'transient_local'}


def msg_text(package, name):
    """Read an installed .msg file exactly."""
    return (SHARE / package / 'msg' / f'{name}.msg').read_bytes().decode('utf-8')


def json_hash(package, name):
    """Read the RIHS01 hash of a type from its installed .json file."""
    data = json.loads((SHARE / package / 'msg' / f'{name}.json').read_text())
    wanted = f'{package}/msg/{name}'
    return next(h['hash_string'] for h in data['type_hashes'] if h['type_name'] == wanted)


def values(msg):
    """Return comparable plain values of a message (rclpy, mcap_ros2 or rosbags object)."""
    if hasattr(msg, 'layout'):
        return ([(d.label, int(d.size), int(d.stride)) for d in msg.layout.dim],
                int(msg.layout.data_offset), [float(x) for x in msg.data])
    if hasattr(msg, 'position'):
        return (int(msg.header.stamp.sec), int(msg.header.stamp.nanosec),
                msg.header.frame_id, list(msg.name), [float(x) for x in msg.position],
                [float(x) for x in msg.velocity], [float(x) for x in msg.effort])
    return (msg.data,)


def sample_messages():
    """Build the messages of the round-trip bag: (topic, rclpy msg, log ns, pub ns)."""
    out = []
    for i in range(40):
        t = T0 + i * 10_000_000
        out.append(('/shaper/force', Float64(data=0.25 * i - 3.0), t + 5, t))
        js = JointState(name=['mass1', 'mass2'], position=[0.01 * i, 0.02 * i],
                        velocity=[0.1, -0.1 * i], effort=[float(i), 0.0])
        js.header.stamp.sec = 1_700_000_000 + i // 10
        js.header.stamp.nanosec = (i % 10) * 100_000_000
        js.header.frame_id = 'chain'
        out.append(('/shaper/state', js, t + 7, t + 1))
        if i % 10 == 0:
            out.append(('/shaper/status', String(data=f'step {i} ünïcode'), t + 9, t + 2))
    profile = Float64MultiArray(data=[0.0, 1.0, -1.0, 0.5, 0.25, 0.0])
    profile.layout.dim = [MultiArrayDimension(label='sample', size=3, stride=6),
                          MultiArrayDimension(label='channel', size=2, stride=2)]
    out.insert(0, ('/shaper/profile', profile, T0 - 1000, T0 - 2000))
    return out


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Write the round-trip bag once: returns (bag dir, written list, qos by topic)."""
    directory = tmp_path_factory.mktemp('bags') / 'roundtrip'
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    qos = {
        '/shaper/force': [{'reliability': 'best_effort', 'durability': 'volatile',
                           'depth': 5}],
        '/shaper/profile': [qos_to_dict(latched)],
        '/shaper/state': [{}],
        '/shaper/status': [TRANSIENT, {'reliability': 'reliable', 'durability': 'volatile',
                                       'deadline': Infinite}],
    }
    written = []
    with BagWriter(directory, max_chunk_seconds=None, chunk_size=2048) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, qos[topic])
        for topic, msg, log_ns, pub_ns in sample_messages():
            data = serialize_message(msg)
            writer.write(topic, data, log_ns, pub_ns)
            written.append((topic, TYPES[topic], data, log_ns, pub_ns, values(msg)))
    return directory, written, qos


def counts_of(written):
    """Messages per topic."""
    counts = dict.fromkeys(TYPES, 0)
    for item in written:
        counts[item[0]] += 1
    return counts


# ------------------------------------------------------------------ schemas


def test_joint_state_schema_is_msg_text_then_each_dependency_once():
    """JointState: its .msg, then std_msgs/Header, then builtin_interfaces/Time."""
    expected = (msg_text('sensor_msgs', 'JointState')
                + f'\n{SEPARATOR}\nMSG: std_msgs/Header\n' + msg_text('std_msgs', 'Header')
                + f'\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n'
                + msg_text('builtin_interfaces', 'Time'))
    schema = ros2msg_schema('sensor_msgs/msg/JointState')
    assert schema == expected
    assert schema.count('MSG: ') == 2
    assert schema.count(SEPARATOR) == 2


def test_multiarray_schema_nests_depth_first():
    """Float64MultiArray -> MultiArrayLayout -> MultiArrayDimension; String has none."""
    expected = (msg_text('std_msgs', 'Float64MultiArray')
                + f'\n{SEPARATOR}\nMSG: std_msgs/MultiArrayLayout\n'
                + msg_text('std_msgs', 'MultiArrayLayout')
                + f'\n{SEPARATOR}\nMSG: std_msgs/MultiArrayDimension\n'
                + msg_text('std_msgs', 'MultiArrayDimension'))
    assert ros2msg_schema('std_msgs/msg/Float64MultiArray') == expected
    assert ros2msg_schema('std_msgs/String') == msg_text('std_msgs', 'String')


def test_field_types_parsing_rules():
    """Comments, constants, defaults, arrays, bounds, Header and bare types."""
    text = textwrap.dedent("""\
        # comment pkg_x/Nope n
        int32 FOO=3
        string BAR = "a#b"
        Header header
        geometry_msgs/Point[] points   # trailing comment
        Other[4] fixed
        Other[<=3] bounded
        string<=10 name "default"
        wstring[<=2] wide
        float64[3] vec [1.0, 2.0, 3.0]
        builtin_interfaces/Time stamp
        """)
    assert field_types(text, 'my_pkg') == [
        'builtin_interfaces/Time', 'geometry_msgs/Point', 'my_pkg/Other', 'std_msgs/Header']


def test_type_hash_equals_installed_json():
    """The RIHS01 hash comes from share/PKG/msg/Type.json."""
    for type_name in TYPES.values():
        package, _, name = type_name.split('/')
        assert type_hash(type_name) == json_hash(package, name)
        assert type_hash(type_name).startswith('RIHS01_')


def test_unknown_type_names_the_type_and_the_places_searched():
    """A missing interface gives a MessageTypeError naming the type."""
    with pytest.raises(MessageTypeError, match=r"type 'foo_msgs/msg/Bar': no \.msg file found "
                                               r'in .*foo_msgs'):
        ros2msg_schema('foo_msgs/msg/Bar')
    with pytest.raises(MessageTypeError, match='expected a message type'):
        type_hash('not a type')


def test_custom_package_found_through_ament_prefix_path(tmp_path, monkeypatch):
    """A workspace package on AMENT_PREFIX_PATH: ament index, bare types, bare Header."""
    share = tmp_path / 'share'
    (share / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (share / 'ament_index' / 'resource_index' / 'packages' / 'shaper_test_msgs').touch()
    (share / 'shaper_test_msgs' / 'msg').mkdir(parents=True)
    thing = 'Header header\nPart[2] parts  # two\nuint8 KIND=1\n'
    part = 'string<=8 label\nbuiltin_interfaces/Time stamp\n'
    (share / 'shaper_test_msgs' / 'msg' / 'Thing.msg').write_text(thing)
    (share / 'shaper_test_msgs' / 'msg' / 'Part.msg').write_text(part)
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join([str(tmp_path), sys.prefix]))
    schema = ros2msg_schema('shaper_test_msgs/msg/Thing')
    assert schema == (thing + f'\n{SEPARATOR}\nMSG: shaper_test_msgs/Part\n' + part
                      + f'\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n'
                      + msg_text('builtin_interfaces', 'Time')
                      + f'\n{SEPARATOR}\nMSG: std_msgs/Header\n' + msg_text('std_msgs', 'Header'))
    with pytest.raises(MessageTypeError, match='no .json file'):
        type_hash('shaper_test_msgs/msg/Thing')


# ------------------------------------------------------------------ QoS


def test_qos_yaml_round_trip_and_rosbag2_representation():
    """Policies as names, durations as {sec, nsec}, keys in rosbag2's order."""
    text = qos_profile_yaml([TRANSIENT])
    assert text.startswith('- history: keep_last\n  depth: 1\n  reliability: reliable\n'
                           '  durability: transient_local\n  deadline:\n    sec: 0\n')
    assert not text.endswith('\n')
    parsed = yaml.safe_load(text)
    assert list(parsed[0]) == ['history', 'depth', 'reliability', 'durability', 'deadline',
                               'lifespan', 'liveliness', 'liveliness_lease_duration',
                               'avoid_ros_namespace_conventions']
    assert qos_from_yaml(text) == parsed
    assert qos_profile_yaml([]) == '[]'
    assert qos_from_yaml('') == []


def test_qos_reads_version_8_integers():
    """Metadata versions <= 8 stored rmw enum integers."""
    old = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n'
           '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
           '  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n'
           '  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
           '  avoid_ros_namespace_conventions: false')
    (profile,) = qos_from_yaml(old)
    assert profile['history'] == 'unknown'
    assert profile['reliability'] == 'reliable'
    assert profile['durability'] == 'transient_local'
    assert profile['liveliness'] == 'automatic'
    assert profile['deadline'] == INFINITE_DURATION


def test_qos_from_and_to_rclpy():
    """Map rclpy enums to names, Infinite to the rmw infinite duration, and back."""
    profile = QoSProfile(depth=3, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Infinite,
                         lifespan=Duration(seconds=1, nanoseconds=5))
    as_dict = qos_to_dict(profile)
    assert as_dict['reliability'] == 'best_effort'
    assert as_dict['durability'] == 'transient_local'
    assert as_dict['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert as_dict['lifespan'] == {'sec': 1, 'nsec': 5}
    back = dict_to_qos(as_dict)
    assert back == profile
    unknown_history = dict_to_qos({**as_dict, 'history': 'unknown', 'depth': 0})
    assert unknown_history.depth == 10


def test_qos_rejects_bad_values():
    """Errors name the policy and the value."""
    with pytest.raises(ValueError, match='durability'):
        qos_profile_yaml([{'durability': 'sticky'}])
    with pytest.raises(ValueError, match='unknown keys'):
        qos_profile_yaml([{'reliable': True}])
    with pytest.raises(ValueError, match='deadline'):
        qos_profile_yaml([{'deadline': {'sec': -1, 'nsec': 0}}])


# ------------------------------------------------------------------ round trip


def test_mcap_reader_with_ros2_decoder_recovers_everything(recorded):
    """Read with mcap's own reader + mcap_ros2: same values, times, order and counts."""
    directory, written, _ = recorded
    with open(directory / 'roundtrip_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        assert header.library.startswith('shaper_ros ')
        got = [(c.topic, s.name, bytes(m.data), m.log_time, m.publish_time, values(d))
               for s, c, m, d in reader.iter_decoded_messages(log_time_order=False)]
        summary = reader.get_summary()
    assert got == written
    by_topic = {c.topic: c.id for c in summary.channels.values()}
    counts = counts_of(written)
    assert {t: summary.statistics.channel_message_counts[i] for t, i in by_topic.items()} \
        == counts
    assert summary.statistics.message_count == len(written)
    assert {s.name: s.encoding for s in summary.schemas.values()} == dict.fromkeys(
        TYPES.values(), 'ros2msg')
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}


def test_rosbags_reads_the_bag_directory(recorded):
    """Read with rosbags (metadata.yaml, its own MCAP reader and CDR decoder)."""
    directory, written, _ = recorded
    with AnyReader([directory]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in conns.items()} == TYPES
        assert {t: c.msgcount for t, c in conns.items()} == counts_of(written)
        for topic, type_name in TYPES.items():
            package, _, name = type_name.split('/')
            assert conns[topic].digest == json_hash(package, name)
        got = [(c.topic, ts, values(reader.deserialize(raw, c.msgtype)))
               for c, ts, raw in reader.messages()]
        qos = conns['/shaper/profile'].ext.offered_qos_profiles
    expected = sorted(((t, log, v) for t, _, _, log, _, v in written), key=lambda x: x[1])
    assert got == expected
    assert len(qos) == 1 and isinstance(qos[0], Qos)
    assert qos[0].durability.name == 'TRANSIENT_LOCAL'
    assert qos[0].reliability.name == 'RELIABLE'


def test_own_readers_return_bytes_and_decoded_messages(recorded):
    """read_bag gives the exact bytes; decode_messages the values; bag_topics the counts."""
    directory, written, qos = recorded
    assert [tuple(m) for m in read_bag(directory)] == [w[:5] for w in written]
    decoded = [(m.topic, m.log_time_ns, m.publish_time_ns, values(m.message))
               for m in decode_messages(directory / 'roundtrip_0.mcap')]
    assert decoded == [(t, log, pub, v) for t, _, _, log, pub, v in written]
    only = list(decode_messages(directory, topics=['/shaper/status']))
    assert len(only) == counts_of(written)['/shaper/status']
    topics = bag_topics(directory)
    assert {t: (i.type_name, i.message_count) for t, i in topics.items()} == {
        t: (TYPES[t], n) for t, n in counts_of(written).items()}
    assert qos_from_yaml(topics['/shaper/status'].offered_qos_profiles) == [
        qos_from_yaml(qos_profile_yaml([p]))[0] for p in qos['/shaper/status']]


def test_channel_metadata_qos_and_type_hash(recorded):
    """offered_qos_profiles parses as YAML with the offered policies; hash from .json."""
    directory, _, _ = recorded
    with open(directory / 'roundtrip_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == set(TYPES)
    expected = {'/shaper/force': [('best_effort', 'volatile')],
                '/shaper/profile': [('reliable', 'transient_local')],
                '/shaper/state': [('reliable', 'volatile')],
                '/shaper/status': [('reliable', 'transient_local'), ('reliable', 'volatile')]}
    for topic, channel in channels.items():
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert [(p['reliability'], p['durability']) for p in profiles] == expected[topic]
        package, _, name = TYPES[topic].split('/')
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert channel.metadata['topic_type_hash'] == json_hash(package, name)
    status = yaml.safe_load(channels['/shaper/status'].metadata['offered_qos_profiles'])
    assert status[1]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}


def check_bag_metadata(meta, written):
    """Check one rosbag2_bagfile_information mapping against what was written."""
    counts = counts_of(written)
    logs = [w[3] for w in written]
    assert meta['version'] == 9
    assert meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == len(written)
    assert meta['starting_time'] == {'nanoseconds_since_epoch': min(logs)}
    assert meta['duration'] == {'nanoseconds': max(logs) - min(logs)}
    assert meta['relative_file_paths'] == ['roundtrip_0.mcap']
    assert meta['files'] == [{'path': 'roundtrip_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': min(logs)},
                              'duration': {'nanoseconds': max(logs) - min(logs)},
                              'message_count': len(written)}]
    assert meta['compression_format'] == '' and meta['compression_mode'] == ''
    assert meta['ros_distro'] == 'jazzy'
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert {n: t['message_count'] for n, t in topics.items()} == counts
    for name, entry in topics.items():
        tm = entry['topic_metadata']
        assert tm['type'] == TYPES[name]
        assert tm['serialization_format'] == 'cdr'
        assert tm['type_description_hash'] == type_hash(TYPES[name])
        assert isinstance(tm['offered_qos_profiles'], list)
    profile_qos = topics['/shaper/profile']['topic_metadata']['offered_qos_profiles']
    assert profile_qos[0]['durability'] == 'transient_local'


def test_metadata_yaml_and_rosbag2_record(recorded):
    """Both copies of the bag metadata parse and count the messages per topic."""
    directory, written, _ = recorded
    data = yaml.safe_load((directory / 'metadata.yaml').read_text())
    assert list(data) == ['rosbag2_bagfile_information']
    check_bag_metadata(data['rosbag2_bagfile_information'], written)
    with open(directory / 'roundtrip_0.mcap', 'rb') as stream:
        records = [m for m in make_reader(stream).iter_metadata() if m.name == 'rosbag2']
    assert len(records) == 1
    check_bag_metadata(yaml.safe_load(records[0].metadata['serialized_metadata']), written)
    check_bag_metadata(bag_metadata(directory / 'roundtrip_0.mcap'), written)
    assert mcap_is_complete(directory / 'roundtrip_0.mcap')


def without_file_names(meta):
    """Bag metadata with the file name and ros_distro blanked (where rosbags differs)."""
    meta = dict(meta, relative_file_paths=['*'], ros_distro='*')
    meta['files'] = [dict(f, path='*') for f in meta['files']]
    return meta


def summary_of(mcap_path):
    """Header, channels by topic, schemas by id and the rosbag2 record of a closed file."""
    with open(mcap_path, 'rb') as stream:
        reader = make_reader(stream)
        header, summary = reader.get_header(), reader.get_summary()
        record = next(m for m in reader.iter_metadata() if m.name == 'rosbag2')
    channels = {c.topic: c for c in summary.channels.values()}
    return header, channels, summary.schemas, record.metadata['serialized_metadata']


def test_same_files_as_rosbags_writer(recorded, tmp_path):
    """The rosbag2 writer of rosbags, fed the same messages, writes the same metadata."""
    directory, written, qos = recorded
    theirs = tmp_path / 'theirs'
    writer = Writer(theirs, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        connections = {topic: writer.add_connection(
            topic, type_name, msgdef=ros2msg_schema(type_name), rihs01=type_hash(type_name),
            offered_qos_profiles=parse_qos([normalize_qos(p) for p in qos[topic]]))
            for topic, type_name in TYPES.items()}
        for topic, _, data, log_ns, _, _ in written:
            writer.write(connections[topic], log_ns, data)
    ours, other = (yaml.safe_load((d / 'metadata.yaml').read_text()) for d in (directory, theirs))
    assert without_file_names(ours['rosbag2_bagfile_information']) == without_file_names(
        other['rosbag2_bagfile_information'])
    our_header, our_channels, our_schemas, our_record = summary_of(
        directory / 'roundtrip_0.mcap')
    header, channels, schemas, record = summary_of(theirs / 'theirs.mcap')
    assert our_header.profile == header.profile == 'ros2'
    assert without_file_names(yaml.safe_load(our_record)) == without_file_names(
        yaml.safe_load(record))
    for topic, channel in our_channels.items():
        their = channels[topic]
        assert channel.message_encoding == their.message_encoding == 'cdr'
        ours_schema, their_schema = our_schemas[channel.schema_id], schemas[their.schema_id]
        assert (ours_schema.name, ours_schema.encoding, ours_schema.data) == (
            their_schema.name, their_schema.encoding, their_schema.data)
        assert yaml.safe_load(channel.metadata['offered_qos_profiles']) == yaml.safe_load(
            their.metadata['offered_qos_profiles'])
        # rosbag2 Jazzy also stores the type hash in the channel; rosbags only in the YAML.
        assert set(their.metadata) <= set(channel.metadata)
        assert channel.metadata['topic_type_hash'] == type_hash(TYPES[topic])


# ------------------------------------------------------------------ writer behaviour


class FakeClock:
    """A monotonic clock the test advances by hand."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_metadata_yaml_exists_from_open_and_chunks_end_by_age(tmp_path):
    """metadata.yaml at open; a chunk older than max_chunk_seconds reaches the disk."""
    clock = FakeClock()
    writer = BagWriter(tmp_path / 'aged', max_chunk_seconds=0.5, clock=clock)
    meta = yaml.safe_load((tmp_path / 'aged' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] == 0
    writer.add_topic('/x', 'std_msgs/msg/Float64', [TRANSIENT])
    meta = bag_metadata(tmp_path / 'aged')
    assert [t['topic_metadata']['name'] for t in meta['topics_with_message_count']] == ['/x']
    for i in range(3):
        writer.write('/x', serialize_message(Float64(data=float(i))), T0 + i)
    assert list(read_bag(writer.mcap_path)) == []          # still in the open chunk
    assert writer.flush_if_due() is False
    clock.now += 0.6
    assert writer.flush_if_due() is True
    assert [m.log_time_ns for m in read_bag(writer.mcap_path)] == [T0, T0 + 1, T0 + 2]
    writer.write('/x', serialize_message(Float64(data=3.0)), T0 + 3)
    clock.now += 0.6
    writer.write('/x', serialize_message(Float64(data=4.0)), T0 + 4)   # due on write
    assert len(list(read_bag(writer.mcap_path))) == 5
    assert not mcap_is_complete(writer.mcap_path)
    writer.close()
    writer.close()
    assert mcap_is_complete(writer.mcap_path)
    assert [m.message.data for m in decode_messages(tmp_path / 'aged')] == [0., 1., 2., 3., 4.]


def test_writer_errors_are_explicit(tmp_path):
    """Unknown topic or type, bad data, closed bag, occupied directory."""
    writer = BagWriter(tmp_path / 'errors')
    writer.add_topic('/x', 'std_msgs/Float64')
    assert writer.add_topic('/x', 'std_msgs/msg/Float64') == 1
    with pytest.raises(ValueError, match='already added'):
        writer.add_topic('/x', 'std_msgs/msg/String')
    with pytest.raises(MessageTypeError, match="type 'foo_msgs/msg/Bar'"):
        writer.add_topic('/y', 'foo_msgs/msg/Bar')
    with pytest.raises(ValueError, match='fully qualified'):
        writer.add_topic('x', 'std_msgs/msg/Float64')
    with pytest.raises(KeyError, match="topic '/z' was not added"):
        writer.write('/z', serialize_message(Float64()), T0)
    with pytest.raises(ValueError, match='encapsulation header'):
        writer.write('/x', b'\x00', T0)
    with pytest.raises(ValueError, match='log_time_ns'):
        writer.write('/x', serialize_message(Float64()), -1)
    writer.close()
    with pytest.raises(RuntimeError, match='closed'):
        writer.write('/x', serialize_message(Float64()), T0)
    with pytest.raises(FileExistsError, match='not empty'):
        BagWriter(tmp_path / 'errors')
    assert bag_topics(tmp_path / 'errors')['/x'].message_count == 0


def test_concurrent_writes_and_flushes(tmp_path):
    """Writer threads and a flush thread: nothing lost, nothing torn."""
    writer = BagWriter(tmp_path / 'threads', max_chunk_seconds=0.0, chunk_size=4096,
                       compression='lz4')
    for k in range(4):
        writer.add_topic(f'/t{k}', 'std_msgs/msg/Float64')
    stop = threading.Event()

    def flusher():
        while not stop.is_set():
            writer.flush_if_due()

    def producer(k):
        for i in range(300):
            writer.write(f'/t{k}', serialize_message(Float64(data=float(i))), T0 + i)

    threads = [threading.Thread(target=producer, args=(k,)) for k in range(4)]
    flush_thread = threading.Thread(target=flusher)
    flush_thread.start()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stop.set()
    flush_thread.join()
    writer.close()
    per_topic = {}
    for m in decode_messages(tmp_path / 'threads'):
        per_topic.setdefault(m.topic, []).append(m.message.data)
    expected = [float(i) for i in range(300)]
    assert per_topic == dict.fromkeys((f'/t{k}' for k in range(4)), expected)
    assert writer.message_count == 1200


def test_readers_stop_cleanly_at_any_truncation(tmp_path):
    """Cut a closed bag at many offsets: the readers give a prefix and never raise."""
    with BagWriter(tmp_path / 'cut', chunk_size=300, max_chunk_seconds=None) as writer:
        writer.add_topic('/f', 'std_msgs/msg/Float64')
        writer.add_topic('/s', 'std_msgs/msg/String')
        for i in range(60):
            writer.write('/f', serialize_message(Float64(data=float(i))), T0 + i)
            if i % 7 == 0:
                writer.write('/s', serialize_message(String(data='x' * i)), T0 + i)
    data = writer.mcap_path.read_bytes()
    full = list(read_bag(writer.mcap_path))
    target = tmp_path / 'piece.mcap'
    lengths = set()
    for cut in list(range(0, len(data), 23)) + [len(data) - 1]:
        target.write_bytes(data[:cut])
        got = list(read_bag(target))
        assert got == full[:len(got)], cut
        assert sum(i.message_count for i in bag_topics(target).values()) == len(got)
        lengths.add(len(got))
    assert min(lengths) == 0 and max(lengths) == len(full)
    assert len(lengths) > 5


# ------------------------------------------------------------------ SIGKILL


KILLED_WRITER = textwrap.dedent("""\
    import os, signal, sys, threading, time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    from shaper_ros.recording import BagWriter

    bag, side = sys.argv[1], sys.argv[2]
    writer = BagWriter(bag, max_chunk_seconds=0.2)
    writer.add_topic('/x', 'std_msgs/msg/Float64')
    fd = os.open(side, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)

    def timer():
        while True:
            time.sleep(0.05)
            writer.flush_if_due()

    threading.Thread(target=timer, daemon=True).start()
    end = time.monotonic() + 1.5
    i = 0
    while time.monotonic() < end or i < 200:
        t = time.time_ns()
        writer.write('/x', serialize_message(Float64(data=float(i))), t, t)
        os.write(fd, f'{i} {t}\\n'.encode())
        i += 1
        time.sleep(0.003)
    os.write(fd, f'kill {time.time_ns()}\\n'.encode())
    os.kill(os.getpid(), signal.SIGKILL)
    """)


def test_sigkill_loses_at_most_the_last_chunk(tmp_path):
    """A recorder killed with SIGKILL keeps every chunk older than max_chunk_seconds."""
    bag = tmp_path / 'killed'
    side = tmp_path / 'side.txt'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    proc = subprocess.run([sys.executable, '-c', KILLED_WRITER, str(bag), str(side)],
                          env=env, capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    lines = side.read_text().splitlines()
    assert lines[-1].startswith('kill ')
    kill_ns = int(lines[-1].split()[1])
    sent = [tuple(int(x) for x in line.split()) for line in lines[:-1]]
    assert len(sent) >= 200
    margin_ns = int((0.2 + 0.15) * 1e9)
    lower_bound = sum(1 for _, t in sent if t <= kill_ns - margin_ns)

    mcap_path = bag / 'killed_0.mcap'
    assert not mcap_is_complete(mcap_path)
    raw = list(read_bag(bag))
    decoded = list(decode_messages(bag))
    assert len(raw) == len(decoded)
    assert lower_bound <= len(decoded) <= len(sent)
    # A prefix, in order, with the times and values the subprocess sent.
    assert [(m.log_time_ns, m.message.data) for m in decoded] == [
        (t, float(i)) for i, t in sent[:len(decoded)]]
    print(f'sent {len(sent)}, recovered {len(decoded)}, lower bound {lower_bound}, '
          f'lost the last {(kill_ns - decoded[-1].log_time_ns) / 1e9:.3f} s')

    # mcap's own non-seeking reader also gets every complete chunk, then stops at the tail.
    with open(mcap_path, 'rb') as stream:
        reader = NonSeekingReader(stream, decoder_factories=[DecoderFactory()])
        stream_values = []
        try:
            for _, _, _, msg in reader.iter_decoded_messages(log_time_order=False):
                stream_values.append(msg.data)
        except (McapError, struct.error):
            pass
    assert stream_values == [m.message.data for m in decoded]

    # metadata.yaml survives (written at open and on flushes), never ahead of the data.
    meta = bag_metadata(bag)
    assert meta['version'] == 9
    assert [t['topic_metadata']['name'] for t in meta['topics_with_message_count']] == ['/x']
    assert meta['message_count'] <= len(decoded)

    # rosbags needs the footer: it must fail cleanly (its own error) or read a prefix.
    try:
        with AnyReader([bag]) as reader:
            count = sum(1 for _ in reader.messages())
    except Exception as err:  # any error: the check is its type
        assert type(err).__module__.startswith('rosbags'), repr(err)
    else:
        assert lower_bound <= count <= len(sent)
