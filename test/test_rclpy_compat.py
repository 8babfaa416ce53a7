# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The rclpy behaviour shaper_ros.nodes.rclpy_compat relies on, pinned.

The nodes take their high-rate messages with the subscription handle's
``take_message`` and keep such subscriptions out of the executor with a
callback group it never runs.  Neither is documented rclpy API, so an rclpy
upgrade that changes them must fail here first.  Real DDS on loopback (the
conftest's ROS_AUTOMATIC_DISCOVERY_RANGE and per-run ROS_DOMAIN_ID), no
mocks.
"""

import threading
import time

import pytest
import rclpy
from rclpy.serialization import deserialize_message
from ros_helpers import wait_for
from shaper_ros.client import spinning
from shaper_ros.interface import STREAM
from shaper_ros.nodes.rclpy_compat import PolledGroup, take_all
from std_msgs.msg import Float64

# CDR little-endian encapsulation (0x0001) and two option bytes
CDR_LE = b'\x00\x01\x00\x00'


def matched(publisher, count: int = 1) -> None:
    """Wait until ``count`` subscriptions match the publisher."""
    wait_for(lambda: publisher.get_subscription_count() >= count, 10,
             what='discovery')


def polled_pair(node, topic: str, raw: bool = False):
    """Return a publisher and a matched polled subscription on ``topic``."""
    pub = node.create_publisher(Float64, topic, STREAM)
    sub = node.create_subscription(Float64, topic, lambda *_: None, STREAM,
                                   raw=raw, callback_group=PolledGroup())
    matched(pub)
    return pub, sub


def take(subscription):
    """Call the handle's take_message as rclpy_compat.take_all does."""
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type,
                                                subscription.raw)


@pytest.mark.ros
def test_take_message_returns_message_and_info(ros):
    node = rclpy.create_node('compat_take')
    try:
        pub, sub = polled_pair(node, '/compat/take')
        assert take(sub) is None                    # nothing waiting
        t0 = time.time_ns()
        pub.publish(Float64(data=1.5))
        pub.publish(Float64(data=-2.0))
        first = wait_for(lambda: take(sub), 10, what='a message')
        msg, info = first
        assert isinstance(msg, Float64) and msg.data == 1.5
        assert isinstance(info, dict)
        # the stamps the simulator and the recorder use, system clock ns
        assert t0 <= info['source_timestamp'] <= info['received_timestamp'] \
            <= time.time_ns()
        second = wait_for(lambda: take(sub), 10, what='the second message')
        assert second[0].data == -2.0
        # the simulator counts lost forces from the sequence numbers
        assert second[1]['publication_sequence_number'] == \
            info['publication_sequence_number'] + 1
        assert take(sub) is None
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_raw_take_gives_cdr_bytes(ros):
    node = rclpy.create_node('compat_raw')
    try:
        pub, sub = polled_pair(node, '/compat/raw', raw=True)
        pub.publish(Float64(data=0.25))
        data, info = wait_for(lambda: take(sub), 10, what='a raw message')
        assert isinstance(data, bytes)
        assert data[:4] == CDR_LE
        assert deserialize_message(data, Float64).data == 0.25
        assert info['received_timestamp'] >= info['source_timestamp'] > 0
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_executor_never_runs_a_polled_group(ros):
    node = rclpy.create_node('compat_polled')
    polled, served = [], []
    lock = threading.Lock()

    def on_polled(msg):
        with lock:
            polled.append(msg.data)

    def on_served(msg):
        with lock:
            served.append(msg.data)
    pub = node.create_publisher(Float64, '/compat/polled', STREAM)
    sub = node.create_subscription(Float64, '/compat/polled', on_polled,
                                   STREAM, callback_group=PolledGroup())
    # the same topic in the default group: the executor is spinning
    node.create_subscription(Float64, '/compat/polled', on_served, STREAM)
    with spinning(node):
        matched(pub, 2)
        for k in range(20):
            pub.publish(Float64(data=float(k)))
        wait_for(lambda: len(served) == 20, 10, what='served messages')
        with lock:
            assert polled == []
        # the executor took nothing: every message waits for the poller
        taken = take_all(sub)
        assert [m.data for m, _ in taken] == [float(k) for k in range(20)]
        assert take_all(sub) == []
        with lock:
            assert polled == []
