# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Recording when the disk is full or the output cannot be used.

A full disk is a file size limit (``RLIMIT_FSIZE``) in a child process with SIGXFSZ
ignored, so writes fail with EFBIG exactly where the limit is.  The bag writer alone runs
in a child script; the recorder node runs as its own process fed by a publisher here, over
DDS on loopback.  What must hold: the failure is reported at once, nothing received is
dropped without being counted (recorded + lost = sent), the bag ends after its last
complete chunk and three readers read exactly the messages it says it holds, and the exit
status says it failed.
"""

import json
import os
from pathlib import Path
import re
import resource
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
import pytest
from ros_helpers import wait_for
from rosbags.highlevel import AnyReader
from shaper_ros.processes import stop_process
from shaper_ros.recording import bag_metadata, mcap_is_complete, read_bag, ReadReport

REPO = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(
    [str(REPO)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))


def size_limit(limit):
    """Return a preexec_fn: writes past ``limit`` bytes fail with EFBIG, no SIGXFSZ."""
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


FULL_DISK_WRITER = """
import json, os, sys
from rclpy.serialization import serialize_message
from std_msgs.msg import String
from shaper_ros.recording import BagWriter, BagWriteError

writer = BagWriter(sys.argv[1], max_chunk_seconds=0.0, compression='none')
writer.add_topic('/s', 'std_msgs/msg/String')
sent, errors = [], []
for i in range(300):
    data = serialize_message(String(data=f'{i:04d}' + os.urandom(150).hex()))
    try:
        writer.write('/s', data, 1000 + i)
    except BagWriteError as exc:
        errors.append([i, str(exc)])
    sent.append(data.hex())
try:
    writer.close()
    closed = None
except BagWriteError as exc:
    closed = str(exc)
print(json.dumps({'sent': sent, 'errors': errors, 'closed': closed,
                  'lost': writer.lost_counts, 'kept': writer.topic_counts}))
"""


def readers_agree(bag):
    """Messages (bytes) by our reader, mcap's and (if the file is complete) rosbags'."""
    ours = [m.data for m in read_bag(bag, report=ReadReport())]
    mcap_path = next(Path(bag).glob('*.mcap'))
    if mcap_is_complete(mcap_path):
        with open(mcap_path, 'rb') as stream:
            theirs = [bytes(m.data) for _, _, m in make_reader(stream).iter_messages()]
        assert theirs == ours
        with AnyReader([Path(bag)]) as reader:
            assert [bytes(raw) for _, _, raw in reader.messages()] == ours
    return ours


@pytest.mark.parametrize('limit', [20_000, 20_451, 50_000])
def test_writer_on_a_full_disk_keeps_the_complete_chunks(tmp_path, limit):
    """The first failed write raises, later ones raise and count, close ends the file."""
    bag = tmp_path / 'full'
    proc = subprocess.run([sys.executable, '-c', FULL_DISK_WRITER, str(bag)], env=ENV,
                          capture_output=True, text=True, timeout=120,
                          preexec_fn=size_limit(limit))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    first = out['errors'][0][0]
    assert [i for i, _ in out['errors']] == list(range(first, 300))
    assert 'File too large' in out['errors'][0][1]
    assert out['kept'] == {'/s': first} and out['lost'] == {'/s': 300 - first}
    assert f'the bag holds {first} messages, {300 - first} were lost' in out['closed']
    assert readers_agree(bag) == [bytes.fromhex(h) for h in out['sent'][:first]]
    assert bag_metadata(bag)['message_count'] == first
    assert (bag / 'full_0.mcap').stat().st_size <= limit


def recorder(tmp_path, *params, limit=None):
    """Start the recorder node (its stderr in a log); return (process, log path)."""
    log = tmp_path / 'recorder.log'
    args = [sys.executable, '-m', 'shaper_ros.nodes.recorder', '--ros-args']
    for p in params:
        args += ['-p', p]
    with open(log, 'w') as handle:
        proc = subprocess.Popen(args, stdout=handle, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=ENV,
                                preexec_fn=size_limit(limit) if limit else None)
    return proc, log


def _existing(tmp):
    (tmp / 'taken').mkdir()
    (tmp / 'taken' / 'x').write_text('x')
    return tmp / 'taken'


def _under_a_file(tmp):
    (tmp / 'file').write_text('x')
    return tmp / 'file' / 'bag'


@pytest.mark.ros
@pytest.mark.parametrize('output, extra, code, line', [
    (_existing, [], 2, r"output: expected a new or empty directory, got '.*taken' "
                       r'\(exists and is not empty\)'),
    (_under_a_file, [], 1, r'BagWriteError: bag directory .*file/bag: cannot create it: '
                           r'Not a directory'),
    (lambda tmp: Path('/proc/shaper_bag'), [], 1, 'BagWriteError: bag directory '
                                                  '/proc/shaper_bag: cannot create it'),
    (lambda tmp: tmp / 'fine', ['compression:=brotli'], 2,
     "compression: expected one of zstd, lz4, none, got 'brotli'"),
], ids=['exists', 'under-a-file', 'proc', 'compression'])
def test_recorder_reports_an_unusable_output_and_exits(tmp_path, output, extra, code, line):
    """One error line at start, the exit status, no traceback, no bag."""
    proc, log = recorder(tmp_path, f'output:={output(tmp_path)}', *extra)
    assert proc.wait(timeout=60) == code, log.read_text()
    text = log.read_text()
    assert 'Traceback' not in text, text
    lines = [t for t in text.splitlines() if t.strip()]
    assert len(lines) == 1 and re.match(r'shaper_recorder: error: ' + line, lines[0]), text


@pytest.mark.ros
@pytest.mark.slow
def test_recorder_on_a_full_disk_reports_at_once_and_counts_the_lost(ros, tmp_path):
    """EFBIG while recording: error at once, the rest counted, bag ended, exit 1."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String
    import rclpy

    bag, limit, chunk = tmp_path / 'bag', 40_000, 0.1
    proc, log = recorder(tmp_path, f'output:={bag}', 'topics:=[fill]',
                         f'max_chunk_seconds:={chunk}', 'compression:=none',
                         limit=limit)
    node = rclpy.create_node('fill_publisher')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(String, '/fill', qos)
    sent = []

    def publish(count):
        for _ in range(count):
            msg = String(data=f'{len(sent):05d}' + os.urandom(400).hex())
            pub.publish(msg)
            sent.append(msg.data)
            time.sleep(0.005)
    try:
        wait_for(lambda: pub.get_subscription_count() >= 1 and
                 'recording /fill' in log.read_text(), 60, what='the recorder')
        t0 = time.monotonic()
        while 'writing failed' not in log.read_text():
            assert time.monotonic() - t0 < 30, log.read_text()
            publish(10)
        # reported while recording, not at SIGINT, within a few chunk periods of the
        # limit (an 810 B message every 5 ms or more, 10 at a time between looks)
        assert len(sent) * 810 < limit + 810 * (10 + int(5 * chunk / 0.005)), len(sent)
        publish(100)                            # after the failure: counted as lost
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        assert proc.poll() is None, log.read_text()
        code = stop_process(proc)
    finally:
        node.destroy_node()
        stop_process(proc)
    text = log.read_text()
    assert code == 1, text
    assert 'Traceback' not in text, text
    match = re.search(r'error: bag .*: writing failed at byte (\d+): File too large; the bag '
                      r'holds (\d+) messages, (\d+) were lost', text)
    assert match, text
    kept, lost = int(match.group(2)), int(match.group(3))
    assert kept + lost == len(sent)             # nothing dropped without a count
    assert lost >= 100
    # wire CDR may carry alignment padding that serialize_message leaves out: compare text
    assert [deserialize_message(raw, String).data for raw in readers_agree(bag)] == \
        sent[:kept]
    assert next(bag.glob('*.mcap')).stat().st_size <= limit
