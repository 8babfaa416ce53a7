# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Fuzzing the bag readers, the analysis and shaper-analyze with hypothesis.

Inputs: a recorded run (test/bags.py) cut at any byte, with bits flipped anywhere, random
bytes with and without the MCAP magic, valid MCAP files with foreign profiles, schema and
message encodings and schema texts, and messages of the analyzed topics with random
contents (random CDR bytes, and well-formed messages carrying random JSON and numbers).
What must hold: the readers raise nothing but BagReadError; a file cut short yields a
prefix; damage inside a chunk (CRC-protected) yields a subsequence of what was written;
the analysis returns; shaper-analyze exits 0, 1 or 2 with no traceback and, on error, one
line of its own (not an unexpected exception's).  ``SHAPER_FUZZ_EXAMPLES=N`` runs N
random examples per test instead of CI's fixed 60.
"""

import contextlib
import io
import json
import math
import os
import re
import tempfile

from bags import chunks, float_bag, run_messages, T0, unfinished, write_run
from hypothesis import example, given, HealthCheck, settings, strategies as st
from mcap.writer import CompressionType, Writer
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from shaper_ros.analysis import analyze
from shaper_ros.cli.analyze import main as analyze_main
from shaper_ros.design.plain_data import plain
from shaper_ros.recording import bag_metadata, bag_topics, BagReadError, decode_messages
from shaper_ros.recording import read_bag, ReadReport
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

# CI runs a fixed set of examples; SHAPER_FUZZ_EXAMPLES=5000 searches further (random)
DEEP = int(os.environ.get('SHAPER_FUZZ_EXAMPLES', '0'))
FUZZ = settings(max_examples=DEEP or 60, deadline=None, derandomize=not DEEP,
                suppress_health_check=[HealthCheck.too_slow])
UNEXPECTED = re.compile(r'^error: [A-Za-z_.]*(Error|Exception|Interrupt)\b')


@pytest.fixture(scope='module')
def base(tmp_path_factory):
    """Build a closed float bag, its killed version, a recorded run, a scratch folder."""
    root = tmp_path_factory.mktemp('fuzz')
    data, written = float_bag(root / 'floats', count=80, chunk_size=400)
    run = run_messages(rate=20.0, settle=1.0)
    run_data = write_run(root / 'run', run, chunk_size=2000).read_bytes()
    return {'data': data, 'written': written, 'killed': unfinished(data),
            'run': run, 'run_data': run_data, 'root': root}


def scratch(base, data, name='x.mcap'):
    """Write ``data`` to a fresh file; return its path."""
    folder = tempfile.mkdtemp(dir=base['root'])
    path = os.path.join(folder, name)
    with open(path, 'wb') as handle:
        handle.write(data)
    return path


def read_everything(path):
    """Every reader and the analysis; only BagReadError may come out.  Return messages."""
    try:
        got = [tuple(m) for m in read_bag(path, report=ReadReport())]
    except BagReadError:
        got = None
    for reader in (lambda p: list(decode_messages(p, report=ReadReport())),
                   lambda p: bag_topics(p, report=ReadReport()),
                   lambda p: bag_metadata(p, report=ReadReport())):
        try:
            reader(path)
        except BagReadError:
            assert got is None
    try:
        result = analyze(path)
        json.dumps(plain(result.to_dict()))
    except BagReadError:
        assert got is None
    return got


def run_cli(*argv):
    """shaper-analyze in this process: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = analyze_main(list(argv))
    return status, out.getvalue(), err.getvalue()


def check_cli(path):
    """Exit 0/1/2, no traceback, an error line only of the tool's own."""
    for argv in ([path], [path, '--json']):
        status, out, err = run_cli(*argv)
        assert status in (0, 1, 2)
        assert 'Traceback' not in err + out
        for line in err.splitlines():
            assert not UNEXPECTED.match(line), line
        if argv[-1] == '--json' and not err:
            json.loads(out)


def is_subsequence(got, full):
    """Whether ``got`` is ``full`` with some items left out, in order."""
    items = iter(full)
    return all(any(g == f for f in items) for g in got)


@FUZZ
@given(st.data())
def test_cut_anywhere_reads_a_prefix(base, data):
    """A closed or killed bag cut at any byte: a prefix of what was written, no error."""
    source = base[data.draw(st.sampled_from(['data', 'killed']))]
    cut = data.draw(st.integers(0, len(source)))
    path = scratch(base, source[:cut])
    got = read_everything(path)
    assert got == base['written'][:len(got)]


@FUZZ
@given(st.data())
def test_damage_inside_chunks_yields_a_subsequence(base, data):
    """Bits flipped in chunk records: the CRCs keep every message read a written one."""
    source = bytearray(base[data.draw(st.sampled_from(['data', 'killed']))])
    spans = [(o, o + 9 + n) for o, n in chunks(bytes(source))]
    for _ in range(data.draw(st.integers(1, 6))):
        lo, hi = data.draw(st.sampled_from(spans))
        source[data.draw(st.integers(lo + 9, hi - 1))] ^= 1 << data.draw(st.integers(0, 7))
    got = read_everything(scratch(base, bytes(source)))
    assert got is not None and is_subsequence(got, base['written'])


@FUZZ
@given(st.data())
def test_bit_flips_anywhere_never_crash(base, data):
    """Bits flipped anywhere in a recorded run: readers, analysis and CLI stay clean."""
    source = bytearray(base['run_data'])
    for _ in range(data.draw(st.integers(1, 8))):
        source[data.draw(st.integers(0, len(source) - 1))] ^= 1 << data.draw(
            st.integers(0, 7))
    path = scratch(base, bytes(source))
    read_everything(path)
    check_cli(path)


@FUZZ
@given(st.binary(max_size=3000), st.sampled_from([b'', b'\x89MCAP0\r\n']))
@example(b'\x00' * 64, b'\x89MCAP0\r\n')
@example(b'\x01' + (2 ** 64 - 1).to_bytes(8, 'little'), b'\x89MCAP0\r\n')
def test_random_bytes(base, body, head):
    """Random bytes, after the magic or not: BagReadError or notes, never a crash."""
    path = scratch(base, head + body)
    read_everything(path)
    check_cli(path)


text = st.text(max_size=30)
ENCODINGS = ['ros2msg', 'ros2idl', 'jsonschema', 'protobuf', 'flatbuffer', '']
TOPICS = ['/shaper/events', '/shaper/profile', '/shaper/design_report', '/joint_states',
          '/plant_simulator/plant', '/force', '/other']
SCHEMAS = {'/shaper/events': ('std_msgs/msg/String', b'string data\n'),
           '/joint_states': ('sensor_msgs/msg/JointState', None),
           '/force': ('std_msgs/msg/Float64', b'float64 data\n')}


@FUZZ
@given(st.data())
def test_valid_mcap_with_foreign_contents(base, data):
    """Foreign profiles, encodings, schema texts and message bytes in valid MCAP."""
    stream = io.BytesIO()
    writer = Writer(stream, compression=data.draw(st.sampled_from(list(CompressionType))))
    writer.start(profile=data.draw(st.sampled_from(['ros2', '', 'x']) | text),
                 library=data.draw(text))
    channels = []
    for _ in range(data.draw(st.integers(1, 4))):
        topic = data.draw(st.sampled_from(TOPICS) | text)
        name, schema_text = SCHEMAS.get(topic, ('std_msgs/msg/String', b'string data\n'))
        if schema_text is None or data.draw(st.booleans()):
            schema_text = data.draw(st.binary(max_size=200) |
                                    st.text(max_size=200).map(str.encode))
        schema = writer.register_schema(
            data.draw(st.sampled_from([name, 'x/y', '', 'a/b/c/d']) | text),
            data.draw(st.sampled_from(ENCODINGS) | text), schema_text) \
            if data.draw(st.booleans()) else 0
        channels.append(writer.register_channel(
            topic, data.draw(st.sampled_from(['cdr', 'json', '', 'ros1']) | text), schema,
            data.draw(st.dictionaries(text, text, max_size=3))))
    for _ in range(data.draw(st.integers(0, 12))):
        stamp = data.draw(st.integers(0, 2 ** 64 - 1))
        writer.add_message(data.draw(st.sampled_from(channels)), stamp,
                           data.draw(st.binary(max_size=100)), stamp)
    writer.finish()
    path = scratch(base, stream.getvalue())
    assert read_everything(path) is not None
    check_cli(path)


def finite_or_not():
    """Numbers including NaN and infinities."""
    return st.floats(allow_nan=True, allow_infinity=True, width=64)


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | finite_or_not() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) |
    st.dictionaries(st.sampled_from(['event', 'maneuver', 'stamp', 'plant', 'output',
                                     'spec', 'masses', 'springs', 'x']), inner, max_size=5),
    max_leaves=12)


def hostile_message(data):
    """One message of an analyzed topic with random (but well-typed) contents."""
    topic = data.draw(st.sampled_from(TOPICS[:6]))
    stamp = data.draw(st.integers(T0, T0 + 5 * 10 ** 9) | st.integers(0, 2 ** 64 - 1))
    if topic in ('/shaper/events', '/plant_simulator/plant'):
        value = data.draw(json_values)
        return topic, serialize_message(String(data=json.dumps(value))), stamp
    if topic == '/shaper/profile':
        msg = Float64MultiArray(data=data.draw(st.lists(finite_or_not(), max_size=12)))
        msg.layout.dim = [MultiArrayDimension(label='d', size=data.draw(st.integers(
            0, 2 ** 32 - 1)), stride=1) for _ in range(data.draw(st.integers(0, 3)))]
        return topic, serialize_message(msg), stamp
    if topic == '/joint_states':
        msg = JointState(position=data.draw(st.lists(finite_or_not(), max_size=4)),
                         velocity=data.draw(st.lists(finite_or_not(), max_size=4)))
        msg.header.stamp.sec = data.draw(st.integers(0, 2 ** 31 - 1))
        return topic, serialize_message(msg), stamp
    if topic == '/force' or data.draw(st.booleans()):
        return topic, data.draw(st.binary(max_size=64)), stamp      # bytes that may not decode
    return topic, serialize_message(String(data=json.dumps(data.draw(json_values)))), stamp


@FUZZ
@given(st.data())
def test_analysis_of_random_contents_on_its_topics(base, data):
    """A recorded run plus messages with random contents: the analysis returns."""
    extra = [hostile_message(data) for _ in range(data.draw(st.integers(1, 10)))]
    messages = base['run'] + [(t, d, s, s) for t, d, s in extra
                              if len(d) >= 4]       # BagWriter refuses shorter data
    folder = tempfile.mkdtemp(dir=base['root'])
    write_run(os.path.join(folder, 'bag'), messages)
    result = analyze(os.path.join(folder, 'bag'))
    json.dumps(plain(result.to_dict()))
    for m in result.maneuvers:
        assert all(v is None or isinstance(v, (int, float, bool)) for v in m.measured.values())
        assert m.final_time > 0 and math.isfinite(m.final_time)
