# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""Smoke test of shaper-bench-recorder: a short run at 500 Hz, no drops."""

import json

import pytest
from shaper_ros.bench import recorder_bench as bench_recorder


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


@pytest.mark.ros
@pytest.mark.slow
def test_short_run_records_everything(capsys):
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
    assert row['payload_bytes'] == row['recorded'] * row['message_bytes']
    # the baseline wrote as many messages as were published, and timed them
    assert row['baseline_messages'] == row['published']
    assert row['baseline_msgs_per_s'] > 0
    assert row['baseline_file_bytes'] > 0
