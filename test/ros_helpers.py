# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Shared helpers for tests that run ROS 2 nodes over real DDS (loopback).

conftest.py sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a per-run
ROS_DOMAIN_ID before rclpy is imported, so parallel runs do not see each
other; nodes started as processes (shaper_ros.processes) inherit them.
Spinning, service calls and parameter sets are shaper_ros.client's.
"""

import threading
import time

import numpy as np
from rclpy.node import Node
from shaper_ros import client


def wait_for(predicate, timeout: float = 30.0, period: float = 0.02,
             what: str = 'condition'):
    """Wait until ``predicate()`` is true; fail the test on timeout."""
    try:
        return client.wait_for(predicate, timeout, period, what)
    except TimeoutError as exc:
        raise AssertionError(str(exc)) from None


def shaper(pool=None, **params):
    """Create a shaper node with parameter overrides (its own worker if no pool)."""
    from rclpy.parameter import Parameter
    from shaper_ros.nodes.shaper_node import ShaperNode
    return ShaperNode(pool=pool, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])


def wait_designed(node, timeout: float = 60.0) -> None:
    """
    Wait until the node has a profile and no design running.

    The profile is installed before the design's slot is freed, so a
    redesign asked for the moment the profile appears can still be refused.
    """
    wait_for(lambda: node.profile is not None and not node.designing,
             timeout, what='initial design')


def simulator(**params):
    """Create a plant simulator with parameter overrides."""
    from rclpy.parameter import Parameter
    from shaper_ros.nodes.plant_simulator import PlantSimulator
    return PlantSimulator(parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])


def matched_publisher(node, msg_type, topic: str, depth: int = 100,
                      subscribers: int = 1):
    """Create a publisher and wait until ``subscribers`` have matched it."""
    pub = node.create_publisher(msg_type, topic, depth)
    wait_for(lambda: pub.get_subscription_count() >= subscribers, 10,
             what=f'a subscriber of {topic}')
    return pub


class Probe(Node):
    """A test node: records topics (with message info) and calls services."""

    def __init__(self, name: str = 'probe') -> None:
        super().__init__(name)
        self.messages: dict[str, list] = {}
        self._lock = threading.Lock()
        self._drains: list = []

    def record(self, msg_type, topic: str, qos=10,
               polled: bool = False) -> list:
        """
        Subscribe and keep (monotonic time, message, info) tuples.

        ``polled``: taken by a thread of its own, past the executor (a
        stream of 1 kHz that must arrive whole: on a loaded machine the
        executor of this process fell behind two such streams by more
        than their queues and lost a quarter of the forces); the time is
        that of the take, within 20 ms of the arrival.
        """
        store = self.messages.setdefault(topic, [])
        if polled:
            from shaper_ros.nodes.periodic import PeriodicThread
            from shaper_ros.nodes.rclpy_compat import PolledGroup, take_all
            sub = self.create_subscription(msg_type, topic, lambda *_: None,
                                           qos, callback_group=PolledGroup())

            def drain():
                taken = take_all(sub)
                now = time.monotonic()
                with self._lock:
                    store.extend((now, msg, info) for msg, info in taken)
            thread = PeriodicThread(50.0, drain, f'probe {topic}')
            thread.start()
            self._drains.append(thread)
            return store

        def callback(msg, info):
            with self._lock:
                store.append((time.monotonic(), msg, info))
        self.create_subscription(msg_type, topic, callback, qos)
        return store

    def destroy_node(self) -> None:
        """Stop the polling threads, then destroy the node."""
        for thread in self._drains:
            thread.stop()
        super().destroy_node()

    def count(self, topic: str) -> int:
        """Return the number of messages recorded on ``topic``."""
        with self._lock:
            return len(self.messages.get(topic, []))

    def since(self, topic: str, t0: float) -> list:
        """Return the messages on ``topic`` received after ``t0``."""
        with self._lock:
            return [m for m in self.messages.get(topic, []) if m[0] >= t0]

    def call(self, srv_type, name: str, timeout: float = 120.0):
        """Call a service and return its response."""
        return client.call(self, name, srv_type, timeout=timeout, wait=30.0)

    def set_params(self, node_name: str, values: dict,
                   timeout: float = 30.0) -> list:
        """Set parameters of another node over the parameter services."""
        return client.set_parameters(self, node_name, values, timeout,
                                     wait=30.0)


def in_flight_bounds(forces, eval_ns, mass=1.0):
    """
    How far each published state may be from the exact response, from stamps.

    A state the simulator publishes while a force change is still in
    flight (sent, not yet received) lacks it until the next state (the
    simulator then applies it at its send stamp, by superposition).  A
    change du sent tau before the state moves a velocity by du tau / m and
    a position by du tau^2 / (2 m) at most.  In flight means sent less than
    three times the largest delay the probe saw on the topic, plus 1 ms,
    before the state (the simulator's own reception is not recorded).

    Parameters
    ----------
    forces : list of (t, msg, info)
        The probe's force messages (``source_timestamp`` and
        ``received_timestamp`` in ns).
    eval_ns : ndarray of int
        Stamps of the states (ns).
    mass : float
        Smallest mass (kg).

    Returns
    -------
    (ndarray, ndarray)
        Per state: position (m) and velocity (m/s) bounds.

    """
    src = np.array([i['source_timestamp'] for _, _, i in forces], np.int64)
    rcv = np.array([i['received_timestamp'] for _, _, i in forces], np.int64)
    val = np.array([m.data for _, m, _ in forces], float)
    order = np.argsort(src, kind='stable')
    src, val = src[order], val[order]
    window = 3 * int((rcv - src).max()) + 10 ** 6
    du = np.abs(np.diff(np.r_[0.0, val]))
    pos, vel = [], []
    for te in np.asarray(eval_ns, np.int64):
        lo, hi = np.searchsorted(src, [te - window, te], side='right')
        tau = (te - src[lo:hi]) * 1e-9
        vel.append(float((du[lo:hi] * tau).sum()) / mass)
        pos.append(float((du[lo:hi] * tau ** 2).sum()) / (2 * mass))
    return np.array(pos) + 1e-9, np.array(vel) + 1e-9
