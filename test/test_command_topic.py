# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The force as ros2_control takes it, and the stream's start-up parameters.

With ``command_topic`` set, every force the shaper sends on ``force``
(std_msgs/Float64) also goes to that topic as std_msgs/Float64MultiArray
``[force]`` at the same tick: the two streams, matched by their send order,
carry the same values, and a maneuver's profile is in them.  The stream's
start-up parameters (``command_topic``, ``stream_priority``) are read-only:
``ros2 param set`` is refused and the value stays.
"""

import numpy as np
import pytest
from ros_helpers import Probe, shaper, wait_designed, wait_for
from shaper_ros.client import spinning
from std_msgs.msg import Float64, Float64MultiArray

COMMANDS = '/effort_controller/commands'


@pytest.mark.ros
def test_commands_carry_every_force(ros, pool):
    probe = Probe('probe_commands')
    forces = probe.record(Float64, '/force', 20000)
    commands = probe.record(Float64MultiArray, COMMANDS, 20000)
    node = shaper(pool, publish_rate=200.0, command_topic=COMMANDS,
                  **{'design.intervals': 60})
    with spinning(node, probe):
        wait_designed(node)
        wait_for(lambda: len(commands) > 20 and len(forces) > 20, 10,
                 what='both streams')
        ok, message = node.start()
        assert ok, message
        wait_for(lambda: not node.running, node.profile.final_time + 20,
                 what='the maneuver to complete')
        n = node.get_parameter('publish_rate').value      # a few more ticks
        wait_for(lambda: len(forces) > len(commands) - n, 5, what='ticks')
        profile = node.profile
    assert all(len(m.data) == 1 for _, m, _ in commands)
    # the same tick sends both, one right after the other, from one thread:
    # a command's force is the latest one sent before it
    ft = np.array([i['source_timestamp'] for _, _, i in forces], np.int64)
    fv = np.array([m.data for _, m, _ in forces])
    c = [(i['source_timestamp'], m.data[0]) for _, m, i in commands]
    ct = np.array([t for t, _ in c], np.int64)
    inside = (ct > ft[0]) & (ct < ft[-1])
    j = np.clip(np.searchsorted(ft, ct[inside], side='right') - 1, 0,
                ft.size - 1)
    assert np.all(ct[inside] >= ft[j])
    assert np.all(fv[j] == np.array([v for _, v in c])[inside])
    assert inside.sum() > 0.9 * len(c)
    # every force sent while commands were heard went out as a command too
    # (not every profile value: a stall drops ticks, and the shaper counts
    # them; the force tests check the profile against the forces)
    sent = {v for _, v in c}
    heard = (ft > ct[0]) & (ft < ct[-1])
    assert set(np.unique(fv[heard])) <= sent
    assert len(set(np.unique(fv[heard])) & set(profile.values)) > 1


@pytest.mark.ros
@pytest.mark.parametrize('name, value', [
    ('command_topic', '/other/commands'),
    ('stream_priority', 10),
])
def test_stream_parameters_are_read_only(ros, pool, name, value):
    probe = Probe('probe_read_only')
    node = shaper(pool, publish_rate=100.0)
    with spinning(node, probe):
        before = node.get_parameter(name).value
        results = probe.set_params('shaper', {name: value})
        assert len(results) == 1 and not results[0].successful
        assert 'read-only' in results[0].reason
        assert node.get_parameter(name).value == before
