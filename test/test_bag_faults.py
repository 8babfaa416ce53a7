# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Bags that are cut, damaged, foreign or hostile, and what the tools make of them.

The readers, the analysis and the command-line tools are given them.

Where each chunk is and which messages it holds comes from an independent walk over the
records (test/bags.py: struct, and mcap's own chunk parser), so a test knows which
messages a damaged chunk takes with it.  The command-line cases run the real tools in a
subprocess and check one ``error:`` line, the exit status and no traceback.
"""

import json
import os
from pathlib import Path
import re
import struct
import subprocess
import sys

from bags import (CHUNK, chunk_messages, chunks, float_bag, run_messages, T0,
                  unfinished, write_run)
from mcap.writer import Writer
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from shaper_ros.analysis import analyze
from shaper_ros.recording import bag_files, bag_metadata, bag_topics, BagNotFoundError
from shaper_ros.recording import BagReadError, BagWriter, decode_messages, read_bag
from shaper_ros.recording import ReadReport
from shaper_ros.recording.metadata import METADATA_YAML_LIMIT
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String
import yaml

REPO = Path(__file__).resolve().parent.parent


def read_all(path):
    """Read a bag with a report: (messages, report)."""
    report = ReadReport()
    return list(read_bag(path, report=report)), report


def without_chunk(data, written, index):
    """Return the written messages minus those of chunk ``index`` (mcap's own parse)."""
    offset, length = chunks(data)[index]
    lost = {(t, d) for _, t, d in chunk_messages(data, offset, length)}
    return [w for w in written if (w[3], w[2]) not in lost], len(lost)


def has_note(report, *parts):
    """Whether one note holds every part."""
    return any(all(p in line for p in parts) for line in report.lines())


# ------------------------------------------------------------ damage inside the file


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
@pytest.mark.parametrize('closed', [True, False], ids=['closed', 'killed'])
def test_damaged_chunk_is_skipped_counted_and_reading_goes_on(tmp_path, compression, closed):
    """A chunk whose bytes are damaged (CRC or codec) is skipped; the later ones are read."""
    data, written = float_bag(tmp_path / 'b', compression=compression)
    offset, length = chunks(data)[2]
    damaged = bytearray(data)
    damaged[offset + 9 + 2 * length // 3] ^= 0x5A      # inside the chunk's records
    target = tmp_path / 'damaged.mcap'
    target.write_bytes(bytes(damaged) if closed else unfinished(bytes(damaged)))
    expected, lost = without_chunk(data, written, 2)
    got, report = read_all(target)
    assert [tuple(m) for m in got] == expected
    assert 0 < lost < len(written)
    assert has_note(report, f'chunk at byte {offset} damaged', 'skipped')
    assert has_note(report, f'held {lost} messages')


@pytest.mark.parametrize('closed', [True, False], ids=['closed', 'killed'])
def test_broken_record_length_resynchronizes_at_the_next_chunk(tmp_path, closed):
    """A length beyond the file: reading resumes at the next chunk (index or search)."""
    data, written = float_bag(tmp_path / 'b')
    (offset, _), (next_offset, _) = chunks(data)[3:5]
    damaged = bytearray(data if closed else unfinished(data))
    damaged[offset + 1:offset + 9] = struct.pack('<Q', 2 ** 62)
    target = tmp_path / 'length.mcap'
    target.write_bytes(bytes(damaged))
    expected, _ = without_chunk(data, written, 3)
    got, report = read_all(target)
    assert [tuple(m) for m in got] == expected
    assert has_note(report, f'at byte {offset}', f'skipped to byte {next_offset}',
                    'index' if closed else 'found')


def test_zeros_after_the_header_stop_reading_with_a_note(tmp_path):
    """A file whose records turn into zeros (opcode 0): reading stops there, says so."""
    data, written = float_bag(tmp_path / 'b')
    first = chunks(data)[0][0]
    target = tmp_path / 'zeros.mcap'
    target.write_bytes(unfinished(data)[:first] + bytes(100_000))
    got, report = read_all(target)
    assert got == []
    assert has_note(report, f'reading stopped at byte {first} after 0 messages', 'opcode 0')


def test_huge_record_length_is_not_allocated(tmp_path):
    """A record claiming 2**63 bytes: a note, no MemoryError, the messages before it."""
    data, written = float_bag(tmp_path / 'b')
    cut = chunks(data)[2][0]
    target = tmp_path / 'huge.mcap'
    target.write_bytes(data[:cut] + struct.pack('<BQ', CHUNK, 2 ** 63 + 5) +
                       b'\x00' * 64)
    got, report = read_all(target)
    expected = sum(len(chunk_messages(data, o, n)) for o, n in chunks(data)[:2])
    assert len(got) == expected
    assert has_note(report, f'reading stopped at byte {cut} after {expected} messages',
                    f'claims {2 ** 63 + 5} bytes')


@pytest.mark.parametrize('fraction', [0.0, 0.003, 0.3, 0.61, 0.999])
def test_cut_short_file_says_where_reading_stopped(tmp_path, fraction):
    """A file cut anywhere: its complete chunks, a note with the offset and the count."""
    data, written = float_bag(tmp_path / 'b')
    cut = int(fraction * len(data))
    target = tmp_path / 'cut.mcap'
    target.write_bytes(data[:cut])
    got, report = read_all(target)
    assert [tuple(m) for m in got] == written[:len(got)]
    whole = [(o, n) for o, n in chunks(data) if o + 9 + n <= cut]
    assert len(got) == sum(len(chunk_messages(data, o, n)) for o, n in whole)
    assert report.files[0].messages == len(got)
    assert has_note(report, 'reading stopped at byte', f'after {len(got)} messages') or \
        has_note(report, 'data section is complete')


# ------------------------------------------------------------ paths that are not bags


def _text_file(tmp):
    (tmp / 'notes.mcap').write_text('this is not a bag\n' * 20)
    return tmp / 'notes.mcap'


def _random_file(tmp):
    (tmp / 'random.mcap').write_bytes(os.urandom(4096))
    return tmp / 'random.mcap'


def _fifo(tmp):
    os.mkfifo(tmp / 'pipe.mcap')
    return tmp / 'pipe.mcap'


def _empty_dir(tmp):
    (tmp / 'empty').mkdir()
    return tmp / 'empty'


def _dir_of_dirs(tmp):
    (tmp / 'bag' / 'bag_0.mcap').mkdir(parents=True)
    return tmp / 'bag'


@pytest.mark.parametrize('make, error, reason', [
    (_text_file, BagReadError, 'not an MCAP file'),
    (_random_file, BagReadError, 'not an MCAP file'),
    (lambda tmp: Path('/dev/zero'), BagReadError, r'not a regular file \(a device\)'),
    (_fifo, BagReadError, r'not a regular file \(a FIFO\)'),
    (lambda tmp: tmp / 'missing', BagNotFoundError, 'no such file or directory'),
    (_empty_dir, BagNotFoundError, 'no .mcap file in the directory'),
    (_dir_of_dirs, BagNotFoundError, 'no .mcap file in the directory'),
], ids=['text', 'random', 'dev-zero', 'fifo', 'missing', 'empty-dir', 'dir-of-dirs'])
def test_what_is_not_a_bag_raises_one_clear_error(tmp_path, make, error, reason):
    """Foreign files and paths: BagReadError saying what, never mcap's exceptions."""
    path = make(tmp_path)
    for reader in (lambda p: list(read_bag(p)), bag_topics,
                   lambda p: list(decode_messages(p))):
        with pytest.raises(error, match=reason):
            reader(path)


def test_empty_file_is_a_file_cut_at_zero(tmp_path):
    """An empty .mcap (a recorder killed at once) reads as nothing, with a note."""
    (tmp_path / 'empty.mcap').write_bytes(b'')
    got, report = read_all(tmp_path / 'empty.mcap')
    assert got == [] and has_note(report, 'the file is empty')


@pytest.mark.skipif(os.geteuid() == 0, reason='root reads any file')
def test_unreadable_file(tmp_path):
    """Read permission denied: BagReadError naming it."""
    data, _ = float_bag(tmp_path / 'b')
    target = tmp_path / 'locked.mcap'
    target.write_bytes(data)
    target.chmod(0)
    with pytest.raises(BagReadError, match='cannot open: Permission denied'):
        list(read_bag(target))


# ------------------------------------------------------------ metadata.yaml attacks


@pytest.fixture
def two_bags(tmp_path):
    """Write a bag directory 'inside' and a bag 'outside' beside it (other messages)."""
    float_bag(tmp_path / 'inside', count=10)
    _, outside = float_bag(tmp_path / 'outside', count=25)
    return tmp_path / 'inside', tmp_path / 'outside' / 'outside_0.mcap'


def _set_files(bag, files):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    meta['rosbag2_bagfile_information']['relative_file_paths'] = files
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))


@pytest.mark.parametrize('listed', [
    ['../outside/outside_0.mcap'], 'absolute', ['link.mcap'], ['inside_0.mcap', '..'],
    ['/dev/zero'], [7, None, ['x']]])
def test_metadata_yaml_cannot_lead_out_of_the_bag(two_bags, listed):
    """Listed files outside the directory (../, absolute, symlinks) are not read."""
    inside, outside = two_bags
    os.symlink(outside, inside / 'link.mcap')
    _set_files(inside, [str(outside)] if listed == 'absolute' else listed)
    got, report = read_all(inside)
    assert len(got) == 10                           # the inside bag's own messages
    assert bag_files(inside, ReadReport()) == [(inside / 'inside_0.mcap').resolve()]
    assert report.notes


@pytest.mark.parametrize('text, why', [
    ('rosbag2_bagfile_information: [unclosed', 'not valid YAML'),
    ('just a string', 'no rosbag2_bagfile_information mapping'),
    ('[' * 5000 + ']' * 5000, 'nested too deeply|no rosbag2'),
    (b'\xff\xfe\x00garbage', 'not UTF-8'),
    ('!!python/object/apply:os.system ["echo owned"]', 'not valid YAML'),
])
def test_bad_metadata_yaml_is_noted_and_the_mcap_read(two_bags, text, why):
    """A metadata.yaml that does not parse does not stop the bag from being read."""
    inside, _ = two_bags
    target = inside / 'metadata.yaml'
    target.write_bytes(text if isinstance(text, bytes) else text.encode())
    got, report = read_all(inside)
    assert len(got) == 10
    assert any(re.search(why, n) for n in report.notes), report.notes
    assert bag_metadata(inside, report=ReadReport())['message_count'] == 10   # the record


def test_huge_or_special_metadata_yaml_is_not_read(two_bags):
    """A metadata.yaml over the limit (sparse) or a FIFO: ignored, never read or waited on."""
    inside, _ = two_bags
    target = inside / 'metadata.yaml'
    with open(target, 'wb') as handle:
        handle.truncate(METADATA_YAML_LIMIT + 1)
    got, report = read_all(inside)
    assert len(got) == 10 and has_note(report, 'over the limit')
    target.unlink()
    os.mkfifo(target)
    got, report = read_all(inside)
    assert len(got) == 10 and has_note(report, 'not a regular file')


def test_two_mcap_files(two_bags):
    """Listed files only; an unlisted one noted.  Without metadata.yaml: both, by name."""
    inside, outside = two_bags
    (inside / 'zz_1.mcap').write_bytes(outside.read_bytes())
    got, report = read_all(inside)
    assert len(got) == 10 and has_note(report, 'zz_1.mcap: not listed in metadata.yaml')
    (inside / 'metadata.yaml').unlink()
    got, report = read_all(inside)
    assert len(got) == 10 + 25


# ------------------------------------------------------------ foreign contents


def foreign_mcap(path):
    """Write a valid MCAP: foreign profile, json, protobuf, broken ros2msg, junk CDR."""
    with open(path, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='x-foreign', library='test')
        json_schema = writer.register_schema('Point', 'jsonschema', b'{"type": "object"}')
        proto = writer.register_schema('pkg.Msg', 'protobuf', b'\x00\x01garbage')
        broken = writer.register_schema('std_msgs/msg/Float64', 'ros2msg',
                                        b'float64 data\n' + b'=' * 80 + b'\nMSG: a/B\n%%%')
        good = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data\n')
        channels = {
            '/json': writer.register_channel('/json', 'json', json_schema),
            '/proto': writer.register_channel('/proto', 'protobuf', proto),
            '/broken': writer.register_channel('/broken', 'cdr', broken),
            '/noschema': writer.register_channel('/noschema', 'cdr', 0),
            '/good': writer.register_channel('/good', 'cdr', good),
        }
        for i in range(5):
            for topic, channel in channels.items():
                data = serialize_message(Float64(data=float(i))) if topic == '/good' \
                    else b'{"x": 1}'
                writer.add_message(channel, T0 + i, data, T0 + i)
        for data in (b'', b'\x00\x01', b'\x00\x01\x00\x00\x01'):    # do not decode
            writer.add_message(channels['/good'], T0 + 9, data, T0 + 9)
        writer.finish()


def test_foreign_schemas_and_undecodable_messages_are_skipped_with_notes(tmp_path):
    """Only ros2msg + cdr decodes; the rest is skipped per topic, saying why."""
    foreign_mcap(tmp_path / 'foreign.mcap')
    report = ReadReport()
    got = list(decode_messages(tmp_path / 'foreign.mcap', report=report))
    assert [(m.topic, m.message.data) for m in got] == [('/good', float(i)) for i in range(5)]
    lines = report.lines()
    assert has_note(report, "profile 'x-foreign', not ros2")
    for topic, why in [('/json', "encoding 'json'"), ('/proto', "encoding 'protobuf'"),
                       ('/noschema', 'no schema'), ('/broken', 'does not parse'),
                       ('/good', '0 bytes do not decode'),
                       ('/good', '2 bytes do not decode'), ('/good', '5 bytes do not decode')]:
        assert any(line.startswith(f'topic {topic}:') and why in line for line in lines), \
            (topic, why, lines)
    assert [(m.topic, len(m.data)) for m in read_bag(tmp_path / 'foreign.mcap')
            if m.topic == '/good'][-3:] == [('/good', 0), ('/good', 2), ('/good', 5)]


def test_unexpected_type_is_skipped_before_decoding(tmp_path):
    """decode_messages(types=...) skips a topic recorded under another type."""
    with BagWriter(tmp_path / 'b', max_chunk_seconds=None) as writer:
        writer.add_topic('/joint_states', 'std_msgs/msg/String')
        writer.write('/joint_states', serialize_message(String(data='x')), T0)
    report = ReadReport()
    got = list(decode_messages(tmp_path / 'b', types={
        '/joint_states': 'sensor_msgs/msg/JointState'}, report=report))
    assert got == []
    assert report.lines() == ['topic /joint_states: 1 message skipped: recorded as '
                              'std_msgs/msg/String, not sensor_msgs/msg/JointState']


# ------------------------------------------------------------ the analysis


def junk(topic, data, ns):
    """One injected message."""
    return (topic, data, ns, ns)


def js_as_string(ns):
    """Return a String in place of a JointState."""
    return serialize_message(String(data='not a joint state'))


@pytest.fixture(scope='module')
def run():
    """Build the messages of one clean maneuver."""
    return run_messages()


def test_analysis_skips_what_makes_no_sense_and_keeps_the_rest(tmp_path, run):
    """Events without event, non-object JSON, bad profiles, NaNs, stamps out of order."""
    clean = analyze(write_run(tmp_path / 'clean', run).parent)
    assert len(clean.maneuvers) == 1 and clean.notes == []
    empty = Float64MultiArray(data=[1.0, 2.0])
    wrong_size = Float64MultiArray(data=[0.0, 1.0, 2.0])
    wrong_size.layout.dim = [MultiArrayDimension(label='a', size=2, stride=4),
                             MultiArrayDimension(label='b', size=2, stride=2)]
    event = '/shaper/events'
    late = T0 + 900_000_000
    nan_state = JointState(name=['mass1', 'mass2'], position=[0.0, float('nan')],
                           velocity=[0.0, 0.0], effort=[0.0, 0.0])
    nan_state.header.stamp.sec, nan_state.header.stamp.nanosec = divmod(
        T0 + 1_500_000_000, 10 ** 9)        # inside the maneuver
    injected = [
        junk(event, serialize_message(String(data=json.dumps({'maneuver': 1}))), late),
        junk(event, serialize_message(String(data='[1, 2, 3]')), late),
        junk(event, serialize_message(String(data='{not json')), late),
        junk(event, serialize_message(String(data='[' * 100_000)), late),
        junk(event, serialize_message(String(data=json.dumps(
            {'event': 'start', 'maneuver': 'one', 'stamp': 1.0}))), late),
        junk(event, serialize_message(String(data=json.dumps(
            {'event': 'stop', 'maneuver': 3, 'stamp': 1e300}))), late),
        junk(event, serialize_message(String(data='{"event": "start", "maneuver": 2, '
                                                  '"stamp": NaN}')), late),
        junk('/force', serialize_message(Float64(data=float('nan'))), late),
        junk('/joint_states', serialize_message(nan_state), late),
    ]
    # stamps out of order: the clean messages written backwards in the file
    hostile = list(reversed(run[4:])) + run[:4] + injected
    result = analyze(write_run(tmp_path / 'hostile', hostile).parent)
    assert [m.summary() for m in result.maneuvers] == [m.summary() for m in clean.maneuvers]
    notes = '\n'.join(result.notes)
    for why in ["event JSON without an 'event' text", 'JSON list, not an object',
                'JSON does not parse', "start event without an integer 'maneuver'",
                'stop event stamp 1e+300 s out of range', 'start event stamp is nan',
                'force is nan', 'state [']:
        assert why in notes, (why, notes)
    # a profile with an empty layout or the wrong size: the maneuver is noted, not crashed
    bad = [m for m in run if m[0] != '/shaper/profile'] + [
        ('/shaper/profile', serialize_message(empty), T0, T0)]
    result = analyze(write_run(tmp_path / 'badprofile', bad).parent)
    assert result.maneuvers == []
    assert any('topic /shaper/profile: 1 message skipped: profile layout with 0 dimensions'
               in n for n in result.notes), result.notes
    assert any('maneuver 1: not analyzed: its profile or design report was not readable'
               in n for n in result.notes), result.notes
    bad[-1] = ('/shaper/profile', serialize_message(wrong_size), T0, T0)
    result = analyze(write_run(tmp_path / 'wrongsize', bad).parent)
    assert any('profile of 3 values, not 2 x 2' in n for n in result.notes), result.notes


def test_analysis_skips_stamps_beyond_int64(tmp_path, run):
    """A force or state logged at 2**64 - 1 ns (year 2554) is skipped, not an overflow."""
    far = 2 ** 64 - 1
    extra = [('/force', serialize_message(Float64(data=1.0)), far, far),
             ('/shaper/events', serialize_message(String(data=json.dumps(
                 {'event': 'start', 'maneuver': 2, 'stamp': 1.0}))), far, far)]
    result = analyze(write_run(tmp_path / 'far', run + extra).parent)
    assert [m.index for m in result.maneuvers] == [1]
    assert any(f'topic /force: 1 message skipped: stamp {far} ns is after 2262' in n
               for n in result.notes), result.notes


def test_analysis_of_topics_recorded_under_other_types(tmp_path, run):
    """Skip joint_states recorded as String, naming both types."""
    swapped = [(t, js_as_string(n) if t == '/joint_states' else d, n, p)
               for t, d, n, p in run]
    result = analyze(write_run(tmp_path / 'swapped', swapped, types={
        '/joint_states': 'std_msgs/msg/String'}).parent)
    assert result.maneuvers == []
    assert any('topic /joint_states:' in n and 'recorded as std_msgs/msg/String, not '
               'sensor_msgs/msg/JointState' in n for n in result.notes), result.notes
    assert any('maneuver 1: not analyzed: no joint_states' in n for n in result.notes)


def test_analysis_of_a_plant_that_does_not_fit_the_states(tmp_path, run):
    """A simulator plant of three masses beside two-joint states: noted, not crashed."""
    plant = {'plant': {'masses': [1.0, 1.0, 1.0], 'springs': [1.0, 1.0]},
             'output': [1.0, -1.0, 0.0, 0.0]}
    changed = [(t, serialize_message(String(data=json.dumps(plant))) if
                t == '/plant_simulator/plant' else d, n, p) for t, d, n, p in run]
    result = analyze(write_run(tmp_path / 'misfit', changed).parent)
    assert result.maneuvers == []
    assert any('maneuver 1: not analyzed: the simulator output row has 4 entries, its '
               'plant 3 masses' in n for n in result.notes), result.notes


# ------------------------------------------------------------ the command-line tools


def tool(module, *args, timeout=60):
    """Run a tool: (exit status, stdout, stderr)."""
    proc = subprocess.run([sys.executable, '-m', module, *map(str, args)],
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    return proc.returncode, proc.stdout, proc.stderr


def _damaged_bag(tmp):
    data, _ = float_bag(tmp / 'b')
    offset, length = chunks(data)[1]
    damaged = bytearray(data)
    damaged[offset + 9 + 2 * length // 3] ^= 0x5A
    (tmp / 'b' / 'b_0.mcap').write_bytes(bytes(damaged))
    return tmp / 'b'


@pytest.mark.parametrize('make, code, line', [
    (lambda tmp: tmp / 'missing', 2, 'no such file or directory'),
    (_empty_dir, 2, 'no .mcap file in the directory'),
    (_text_file, 1, 'not an MCAP file'),
    (lambda tmp: Path('/dev/zero'), 1, 'not a regular file'),
    (_fifo, 1, 'not a regular file (a FIFO)'),
], ids=['missing', 'empty-dir', 'text', 'dev-zero', 'fifo'])
def test_analyze_and_replay_say_one_line_without_traceback(tmp_path, make, code, line):
    """shaper-analyze and shaper-replay on what is not a bag: one error line, status."""
    path = make(tmp_path)
    for module in ('shaper_ros.cli.analyze', 'shaper_ros.cli.replay'):
        status, out, err = tool(module, path)
        assert status == code, (module, err)
        assert err.strip().splitlines()[-1].startswith('error: ') and line in err, err
        assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err, err


def test_analyze_damaged_bag_reports_notes_in_text_and_json(tmp_path):
    """A damaged bag analyzes with notes (text and --json), exit 1 (no maneuver)."""
    bag = _damaged_bag(tmp_path)
    status, out, err = tool('shaper_ros.cli.analyze', bag)
    assert status == 1 and 'Traceback' not in err
    assert 'note: b_0.mcap: chunk at byte' in out
    status, out, err = tool('shaper_ros.cli.analyze', bag, '--json')
    data = json.loads(out)
    assert status == 1 and any('damaged' in n for n in data['notes'])
    assert data['reading']['messages'] < 60 and data['reading']['complete'] is True


@pytest.mark.parametrize('args, line', [
    (['--rate', 'nan'], '--rate: expected a positive factor, got nan'),
    (['--rate', '0'], '--rate: expected a positive factor, got 0.0'),
    (['--start', '-1'], '--start: expected seconds in 0..1e9, got -1.0'),
    (['--duration', 'inf'], '--duration: expected seconds in 0..1e9, got inf'),
    (['--wait', '1e300'], '--wait: expected seconds in 0..1e9, got 1e+300'),
    (['--subscribers', '-1'], '--subscribers: expected 0..1000, got -1'),
    (['--topics', 'nothere'], "--topics: not in the bag: ['/nothere'] (it has ['/f'])"),
])
def test_replay_bad_usage_is_exit_2(tmp_path, args, line):
    """Bad options: exit status 2 and a line naming the option."""
    data, _ = float_bag(tmp_path / 'b')
    status, out, err = tool('shaper_ros.cli.replay', tmp_path / 'b', *args)
    assert status == 2 and err == f'error: {line}\n', err


def test_replay_skips_types_that_are_not_installed(tmp_path):
    """A hostile type name is not imported: the topic is left out, with a note."""
    with open(tmp_path / 'odd.mcap', 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('antigravity/msg/Fly', 'ros2msg', b'int8 x\n')
        channel = writer.register_channel('/odd', 'cdr', schema)
        writer.add_message(channel, T0, b'\x00\x01\x00\x00\x05', T0)
        writer.finish()
    status, out, err = tool('shaper_ros.cli.replay', tmp_path / 'odd.mcap', '--wait', '0')
    assert status == 1 and 'Traceback' not in err
    assert "topic /odd: type 'antigravity/msg/Fly' is not installed here" in err
    assert err.strip().splitlines()[-1] == f'error: {tmp_path / "odd.mcap"}: no messages ' \
        'to play'
