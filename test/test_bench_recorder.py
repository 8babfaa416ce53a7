# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Smoke test of shaper-bench-recorder: a short run at 500 Hz, no drops.

The bags the benchmark writes (the recorder's and the baseline's) are read
back here by an independent reader (mcap with mcap_ros2's decoder) while
they exist, and their messages are compared with what the publisher
process reported sending and with the size of a JointState computed from
the CDR layout rules.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from shaper_ros.bench import recorder_bench as bench_recorder


def cdr_joint_state_bytes(names: list[str]) -> int:
    """
    Size of a serialized JointState (empty frame_id), from the CDR rules.

    XCDR1 (the ROS 2 default): a 4-byte encapsulation header, then each
    primitive aligned to its own size counted from the end of that header;
    a string is a uint32 length (with the NUL) and its bytes and the NUL; a
    sequence a uint32 count and its elements.  For an empty sequence of
    doubles implementations differ (Fast DDS still aligns to 8), so this
    serves for at least one joint.
    """
    assert names, 'at least one joint'

    def align(pos: int, size: int) -> int:
        return -(-pos // size) * size
    pos = 4 + 4                           # header.stamp: int32 sec, uint32 ns
    pos += 4 + 1                          # header.frame_id: '' (length 1)
    pos = align(pos, 4) + 4               # name: count
    for name in names:
        pos = align(pos, 4) + 4 + len(name.encode()) + 1
    for _ in ('position', 'velocity', 'effort'):
        pos = align(pos, 4) + 4           # count
        pos = align(pos, 8) + 8 * len(names)
    return 4 + pos


def read_independently(bag: Path) -> dict:
    """Return topic -> [(CDR size, stamp ns, names)] of a bag's messages."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {}
    for path in sorted(Path(bag).glob('*.mcap')):
        with open(path, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in \
                    reader.iter_decoded_messages():
                stamp = decoded.header.stamp
                out.setdefault(channel.topic, []).append(
                    (len(message.data), stamp.sec * 10**9 + stamp.nanosec,
                     tuple(decoded.name)))
    return out


def test_cdr_size_rule_matches_serializers():
    # the rule above against two serializers: rclpy's (the one ROS uses)
    # and rosbags' (pure Python)
    from rclpy.serialization import serialize_message
    from rosbags.typesys import get_typestore, Stores
    from sensor_msgs.msg import JointState
    types = get_typestore(Stores.ROS2_JAZZY)
    for joints in (1, 2, 3, 11):
        names = [f'joint_{i}' for i in range(joints)]
        zeros = np.zeros(joints)
        msg = JointState(name=names, position=zeros.tolist(),
                         velocity=zeros.tolist(), effort=zeros.tolist())
        header = types.types['std_msgs/msg/Header'](
            stamp=types.types['builtin_interfaces/msg/Time'](sec=0,
                                                             nanosec=0),
            frame_id='')
        other = types.types['sensor_msgs/msg/JointState'](
            header=header, name=names, position=zeros, velocity=zeros,
            effort=zeros)
        size = cdr_joint_state_bytes(names)
        assert len(serialize_message(msg)) == size, joints
        assert len(types.serialize_cdr(
            other, 'sensor_msgs/msg/JointState')) == size, joints


def test_stamp_of_serialized_joint_state():
    from rclpy.serialization import serialize_message
    msg = bench_recorder.joint_state(3)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    assert bench_recorder.stamp_ns(serialize_message(msg)) == 12 * 10**9 + 345


def test_bad_options_are_usage_errors(capsys):
    for argv in (['--rates', '0'], ['--seconds', '-1'], ['--joints', '-2'],
                 ['--burst', '0']):
        with pytest.raises(SystemExit) as exc:
            bench_recorder.main(argv)
        assert exc.value.code == 2
        assert 'expected' in capsys.readouterr().err


@pytest.fixture
def bags_read_back(monkeypatch):
    """Read the benchmark's bags independently while they still exist."""
    seen = {}
    read_recording, baseline = (bench_recorder.read_recording,
                                bench_recorder.baseline)

    def read_recording_too(path, *args, **kwargs):
        seen['recorder'] = read_independently(path)
        return read_recording(path, *args, **kwargs)

    def baseline_too(messages, joints, directory, *args, **kwargs):
        out = baseline(messages, joints, directory, *args, **kwargs)
        seen['baseline'] = read_independently(directory)
        return out
    monkeypatch.setattr(bench_recorder, 'read_recording', read_recording_too)
    monkeypatch.setattr(bench_recorder, 'baseline', baseline_too)
    return seen


@pytest.mark.ros
@pytest.mark.slow
def test_short_run_records_everything(capsys, bags_read_back):
    assert bench_recorder.main(['--rates', '500', '--seconds', '3', '--json',
                                '--quiet']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['settings']['seconds'] == 3
    (row,) = report['rows']
    for key in ('rate_hz', 'seconds', 'published', 'recorded', 'dropped',
                'msgs_per_s', 'payload_mb_per_s', 'disk_mb_per_s',
                'recorder_cpu_percent', 'recorder_cpu_us_per_msg',
                'baseline_msgs_per_s', 'baseline_cpu_us_per_msg',
                'rate_to_capacity', 'cpu_per_msg_ratio', 'sustained',
                'verdict'):
        assert key in row, key
    assert row['published'] > 1000
    assert row['dropped'] == 0, row
    assert row['distinct_stamps'] == row['recorded']
    assert row['stamps_increasing'] and row['bag_complete']
    assert row['sustained'] and row['verdict'].startswith('sustained')
    assert row['recorder_exit_code'] == 0
    assert 0 < row['recorder_cpu_percent'] < 200
    # Read back independently: one topic, every message the publisher
    # process reported sending ('published' comes from its 'done' event),
    # each a 2-joint JointState (the default) of the size the CDR rules
    # give for its names, with distinct stamps in the order sent.
    for name in ('recorder', 'baseline'):
        (messages,) = bags_read_back[name].values()
        assert len(messages) == row['published'], name
        for size, _, names in messages:
            assert len(names) == 2
            assert size == cdr_joint_state_bytes(list(names)), name
        stamps = [t for _, t, _ in messages]
        assert all(b > a for a, b in zip(stamps, stamps[1:])), name
    # and the benchmark's own figures agree with that reading
    (recorded,) = bags_read_back['recorder'].values()
    assert row['recorded'] == len(recorded)
    assert row['payload_bytes'] == sum(size for size, _, _ in recorded)
    assert row['message_bytes'] == recorded[0][0]
    assert row['baseline_msgs_per_s'] > 0
    assert row['baseline_file_bytes'] > 0
