# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Bags for the fault and fuzz tests, and an independent walk over MCAP records.

:func:`records` frames an MCAP file's top-level records with struct alone (not the
project's scanner), :func:`chunk_messages` opens one chunk with mcap's own
``breakup_chunk``, so that the tests know, independently of the code under test, where
each chunk is and which messages it holds.  :func:`run_messages` builds the messages of a
small recorded run (a designed profile, its report, the plant, states simulated by the
test builders, events), serialized with real rclpy.
"""

import io
import json
import struct

from builders import fine_states, two_mass
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from mcap.data_stream import ReadDataStream
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from shaper_ros import paper
from shaper_ros.design import design_profile
from shaper_ros.recording import BagWriter
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

T0 = 1_700_000_000_000_000_000
MAGIC = b'\x89MCAP0\r\n'
CHUNK, MESSAGE_INDEX, DATA_END, FOOTER = 0x06, 0x07, 0x0F, 0x02

TYPES = {
    '/shaper/events': 'std_msgs/msg/String',
    '/shaper/profile': 'std_msgs/msg/Float64MultiArray',
    '/shaper/design_report': 'diagnostic_msgs/msg/DiagnosticStatus',
    '/plant_simulator/plant': 'std_msgs/msg/String',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/force': 'std_msgs/msg/Float64',
}


def records(data):
    """Return (opcode, offset, length) of the top-level records, to the footer."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if pos + 9 + length > len(data):
            break
        out.append((opcode, pos, length))
        pos += 9 + length
        if opcode == FOOTER:
            break
    return out


def chunks(data):
    """Return (offset, length) of every chunk record."""
    return [(pos, length) for op, pos, length in records(data) if op == CHUNK]


def chunk_messages(data, offset, length):
    """Return the (channel id, log time, data) of the messages in one chunk (mcap's own)."""
    chunk = Chunk.read(ReadDataStream(io.BytesIO(data[offset + 9:offset + 9 + length])))
    return [(r.channel_id, r.log_time, bytes(r.data)) for r in breakup_chunk(chunk)
            if hasattr(r, 'log_time')]


def float_bag(path, count=60, chunk_size=300, compression='zstd'):
    """Write a closed bag of ``count`` Float64 messages; return (file bytes, written)."""
    written = []
    with BagWriter(path, chunk_size=chunk_size, max_chunk_seconds=None,
                   compression=compression) as writer:
        writer.add_topic('/f', 'std_msgs/msg/Float64')
        for i in range(count):
            data = serialize_message(Float64(data=float(i)))
            writer.write('/f', data, T0 + i, T0 + i)
            written.append(('/f', 'std_msgs/msg/Float64', data, T0 + i, T0 + i))
    return writer.mcap_path.read_bytes(), written


def unfinished(data):
    """Cut a closed file just before its data end record (a killed writer's file)."""
    end = next(pos for op, pos, _ in records(data) if op == DATA_END)
    return data[:end]


def _string(data):
    return serialize_message(String(data=json.dumps(data)))


def run_messages(rate=50.0, settle=2.0):
    """
    Return the messages of one recorded maneuver: [(topic, cdr bytes, log ns, pub ns)].

    The nonrobust benchmark at N = 50, flown on the nominal plant: states at ``rate`` Hz
    from the test builders' exact simulation, ``settle`` s past the end of the move.
    """
    result = design_profile(paper.benchmark_spec('time_optimal', intervals=50))
    assert result.status == 'optimal', result.message
    profile = result.profile
    spec = paper.benchmark_spec('time_optimal', intervals=50)
    report = result.to_dict()
    report.pop('search', None)
    report['spec'] = spec.to_dict()
    n = profile.intervals + 1
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='time_s,force_N', size=2, stride=2 * n),
                      MultiArrayDimension(label='sample', size=n, stride=n)]
    msg.data = [k * profile.sample_time for k in range(n)] + \
        [float(v) for v in profile.values] + [0.0]
    status = DiagnosticStatus(name='shaper: design', values=[
        KeyValue(key='method', value='time_optimal'),
        KeyValue(key='report_json', value=json.dumps(report, default=str))])
    plant = {'plant': spec.to_dict()['plant'], 'values': {'k1': 1.0},
             'output': [1.0, -1.0, 0.0, 0.0]}
    start = T0 + 1_000_000_000
    out = [('/shaper/profile', serialize_message(msg), T0, T0),
           ('/shaper/design_report', serialize_message(status), T0 + 1, T0 + 1),
           ('/plant_simulator/plant', _string(plant), T0 + 2, T0 + 2),
           ('/shaper/events', _string({'event': 'start', 'maneuver': 1, 'profile': 1,
                                       'stamp': start * 1e-9}), start, start)]
    A, B = two_mass()
    substeps = 4
    t, X, U = fine_states(A, B, profile.values, profile.sample_time, np.zeros(4), substeps)
    tail = np.arange(1, int(settle * rate)) / rate
    step = max(1, int(round(1.0 / (rate * t[1]))))
    for k in range(0, t.size, step):
        ns = start + int(round(t[k] * 1e9))
        js = JointState(name=['mass1', 'mass2'], position=list(X[k, :2]),
                        velocity=list(X[k, 2:]), effort=[float(U[k]), 0.0])
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 10 ** 9)
        out.append(('/joint_states', serialize_message(js), ns, ns))
        out.append(('/force', serialize_message(Float64(data=float(U[k]))), ns, ns))
    end = start + int(round(profile.final_time * 1e9))
    out.append(('/shaper/events', _string({'event': 'complete', 'maneuver': 1,
                                           'profile': 1, 'stamp': end * 1e-9}), end, end))
    # at rest after the move: the target position, no velocity
    target = X[-1, :2]
    for dt in tail:
        ns = end + int(dt * 1e9)
        js = JointState(name=['mass1', 'mass2'], position=list(target),
                        velocity=[0.0, 0.0], effort=[0.0, 0.0])
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 10 ** 9)
        out.append(('/joint_states', serialize_message(js), ns, ns))
    return out


def write_run(path, messages, types=None, **options):
    """Write ``messages`` (from :func:`run_messages`, maybe with more) to a bag."""
    types = {**TYPES, **(types or {})}
    with BagWriter(path, max_chunk_seconds=None, **options) as writer:
        for topic in dict.fromkeys(m[0] for m in messages):
            writer.add_topic(topic, types[topic])
        for topic, data, log_ns, pub_ns in messages:
            writer.write(topic, data, log_ns, pub_ns)
    return writer.mcap_path
