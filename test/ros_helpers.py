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
from shaper_ros.design import evaluate, Profile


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

    def record(self, msg_type, topic: str, qos=10) -> list:
        """Subscribe and keep (monotonic time, message, info) tuples."""
        store = self.messages.setdefault(topic, [])

        def callback(msg, info):
            with self._lock:
                store.append((time.monotonic(), msg, info))
        self.create_subscription(msg_type, topic, callback, qos)
        return store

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


def emulated_bounds(spec, profile, values, periods, realizations=12):
    """
    Largest peak / energy deviation of tick-sampled forces (offline).

    The shaper publishes the profile's sample at each tick; the ticks come
    at the publishing periods measured in this run (``periods``, s).  Each
    realization shuffles those periods (same jitter, other timing) and
    simulates the force held from tick to tick exactly.
    """
    ideal = evaluate(spec, profile, values)
    rng = np.random.default_rng(7)
    worst_peak, worst_energy = 0.0, 0.0
    for _ in range(realizations):
        gaps = rng.permutation(periods)
        ticks = np.r_[0.0, np.cumsum(gaps)]
        while ticks[-1] < profile.final_time + 0.01:
            ticks = np.r_[ticks, ticks[-1] + np.cumsum(rng.permutation(
                periods))]
        held = profile.at(ticks)
        dt = np.median(periods) / 8
        grid = np.arange(0.0, ticks[-1], dt)
        u = held[np.searchsorted(ticks, grid, side='right') - 1]
        ev = evaluate(spec, Profile(dt, u), values, substeps=2)
        worst_peak = max(worst_peak, abs(ev.peaks['deflection'] -
                                         ideal.peaks['deflection']))
        worst_energy = max(worst_energy, abs(ev.residual_energy -
                                             ideal.residual_energy))
    return ideal, worst_peak, worst_energy
