# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
What a late joiner learns from the shaper: its state and the planned motion.

Both are latched (transient local), so a subscriber that joins after a
start, or after the design, still gets the last one: ``~/state`` says
whether a maneuver is running (and which), ``~/planned_motion`` holds the
nominal plant's motion under the profile in service, which here is checked
against a simulation written in the test (test/builders.py).
"""

from builders import sample_states, two_mass
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import Probe, shaper, simulator, wait_designed, wait_for
from sensor_msgs.msg import JointState
from shaper_ros.client import spinning
from shaper_ros.interface import (decode_planned_motion, decode_state,
                                  LATCHED, parse_started)
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

STATE = '/shaper/state'
PLANNED = '/shaper/planned_motion'
# an early subscriber keeps every change, even a burst of them
EVERY_STATE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def states(store: list) -> list[dict]:
    """Return the decoded state messages of a recorded topic."""
    return [decode_state(m) for _, m, _ in list(store)]


@pytest.mark.ros
def test_a_late_subscriber_learns_the_maneuver_state(ros, pool):
    probe = Probe('probe_state')
    # an early subscriber sees every change, from the initial design on
    early = probe.record(String, STATE, EVERY_STATE)
    # late joiners: nodes of their own, subscribing later
    late_probe, later_probe = Probe('probe_late'), Probe('probe_later')
    node = shaper(pool, publish_rate=200.0)
    with spinning(node, probe, late_probe, later_probe):
        wait_for(lambda: any(s['profile'] == 1 and not s['designing']
                             for s in states(early)), 60,
                 what='the state after the initial design')
        seen = [(s['state'], s['profile'], s['designing'])
                for s in states(early)]
        # designing, no profile; the profile installed; the design done
        # (the first ones may be gone before the subscriber matched: the
        # topic keeps the last only)
        expected = [('idle', 0, True), ('idle', 1, True), ('idle', 1, False)]
        assert seen == expected[-len(seen):]
        assert states(early)[-1]['final_time'] == pytest.approx(
            node.profile.final_time, rel=1e-12)
        resp = probe.call(Trigger, '/shaper/start')
        assert resp.success, resp.message
        maneuver, final_time = parse_started(resp.message)
        # joins after the start: gets "running", with this maneuver
        late = late_probe.record(String, STATE, LATCHED)
        wait_for(lambda: late, 10, what='the latched state')
        first = states(late)[0]
        assert first['state'] == 'running'
        assert first['maneuver'] == maneuver
        assert first['profile'] == 1
        assert first['final_time'] == pytest.approx(final_time, rel=1e-5)
        assert first['designing'] is False
        # the maneuver completes: "idle", same maneuver
        wait_for(lambda: states(late)[-1]['state'] == 'idle',
                 final_time + 30, what='the idle state after completion')
        assert states(late)[-1]['maneuver'] == maneuver
        assert not node.running
        # and one joining now gets "idle" at once
        later = later_probe.record(String, STATE, LATCHED)
        wait_for(lambda: later, 10, what='the latched state')
        assert [(s['state'], s['maneuver']) for s in states(later)] == \
            [('idle', maneuver)]
        # a redesign, seen by the (now matched) early subscriber
        count = len(early)
        resp = probe.call(Trigger, '/shaper/redesign')
        assert resp.success, resp.message
        wait_for(lambda: len(early) >= count + 3, 10,
                 what='the states of the redesign')
        assert [(s['state'], s['profile'], s['designing'])
                for s in states(early)[count:]] == [
            ('idle', 1, True), ('idle', 2, True), ('idle', 2, False)]
        # the stamps of the changes go forward
        stamps = [s['stamp'] for s in states(early)]
        assert stamps == sorted(stamps)


@pytest.mark.ros
def test_the_planned_motion_is_the_plants_exact_response(ros, pool):
    node = shaper(pool, publish_rate=100.0)
    sim = simulator(publish_rate=100.0)
    probe = Probe('probe_planned')
    joints = probe.record(JointState, '/joint_states')
    with spinning(node, sim, probe):
        wait_designed(node)
        # joins after the design: still gets the plan of the profile
        planned = probe.record(JointTrajectory, PLANNED, LATCHED)
        wait_for(lambda: planned and joints, 10,
                 what='the planned motion and a joint state')
        msg = planned[-1][1]
        profile = node.profile
        times, pos, vel, names = decode_planned_motion(msg)
        # named as the simulator names its joints
        assert names == list(joints[-1][1].name)
        assert all(not p.accelerations and not p.effort
                   for p in msg.points)
        # one point per sample boundary, at k Ts
        n_points = profile.intervals + 1
        assert times == pytest.approx(
            np.arange(n_points) * profile.sample_time, abs=1e-9)
        assert pos.shape == vel.shape == (n_points, 2)
        # the node's default move (paper benchmark): rest at 0 to rest at 1
        assert pos[0] == pytest.approx([0.0, 0.0], abs=1e-12)
        assert vel[0] == pytest.approx([0.0, 0.0], abs=1e-12)
        assert pos[-1] == pytest.approx([1.0, 1.0], abs=1e-6)
        assert vel[-1] == pytest.approx([0.0, 0.0], abs=1e-6)
        # an independent exact ZOH simulation of the benchmark plant
        A, B = two_mass()
        X = sample_states(A, B, profile.values, profile.sample_time,
                          np.zeros(4))
        assert np.abs(pos - X[:, :2]).max() < 1e-9
        assert np.abs(vel - X[:, 2:]).max() < 1e-9
