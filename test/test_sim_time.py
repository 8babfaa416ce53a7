# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Both nodes refuse ``use_sim_time: true``, at start-up and on a set.

The force stream runs on the system clock and the simulator applies each
force at its send stamp, so a /clock would not be followed: the nodes say
so instead of accepting the parameter and ignoring it.
"""

import subprocess
import sys

import pytest
from ros_helpers import Probe, shaper, simulator
from shaper_ros.client import spinning

# the reason, as the issue asks for it (written out, not imported)
REASON = ('use_sim_time is not supported: the force stream runs on the '
          'system clock and the simulator applies each force at its send '
          'stamp; run without /clock')


@pytest.mark.ros
@pytest.mark.parametrize('module, program', [
    ('shaper_ros.nodes.shaper_node', 'shaper_node'),
    ('shaper_ros.nodes.plant_simulator', 'plant_simulator'),
])
def test_start_up_with_sim_time_is_refused(module, program):
    proc = subprocess.run(
        [sys.executable, '-m', module, '--ros-args', '-p',
         'use_sim_time:=true'], stdin=subprocess.DEVNULL,
        capture_output=True, text=True, timeout=120)
    out = (proc.stdout + proc.stderr).strip()
    assert proc.returncode == 2, out
    assert 'Traceback' not in out
    assert out.splitlines() == [f'{program}: error: {REASON}']


@pytest.mark.ros
def test_setting_sim_time_is_refused_and_it_stays_false(ros, pool):
    nodes = {'shaper': shaper(pool, publish_rate=100.0),
             'plant_simulator': simulator(publish_rate=100.0)}
    probe = Probe('probe_sim_time')
    with spinning(*nodes.values(), probe):
        for name, node in nodes.items():
            # over the parameter service, as `ros2 param set` does
            results = probe.set_params(name, {'use_sim_time': True})
            assert [(r.successful, r.reason) for r in results] == \
                [(False, REASON)], name
            assert node.get_parameter('use_sim_time').value is False
            # rclpy's own callback never ran: the clock is still the system's
            assert not node.get_clock().ros_time_is_active, name
            # false is what they run with, and stays settable
            results = probe.set_params(name, {'use_sim_time': False})
            assert [r.successful for r in results] == [True], name
