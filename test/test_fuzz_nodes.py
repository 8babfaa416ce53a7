# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Fuzzing the shaper and simulator nodes with hypothesis.

Inputs: parameter sets of every declared parameter with values of the right
and the wrong type, arrays of wrong length, 1e308, -0.0, subnormals, NaN in
arrays, huge arrays, empty strings, sent over the parameter services while
a redesign runs; force streams with such values and with stamps in the
future, far past and out of order.  What must hold: the nodes keep running
and publishing, a rejected value leaves the parameter and the profile in
service as they were, every answer comes back, the simulator's state stays
finite and its counts add up.  ``SHAPER_FUZZ_EXAMPLES=N`` runs N random
examples per test instead of CI's fixed set.
"""

import math
import os
import time

from builders import two_mass
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from ros_helpers import matched_publisher, Probe, shaper, simulator, wait_designed, wait_for
from shaper_ros.client import spinning
from shaper_ros.design.discrete import Propagator
from shaper_ros.nodes.force_input import APPLIED, ForceIntegrator, MAX_STATE
from shaper_ros.nodes.parameters import SPEC_PARAMETERS
from shaper_ros.nodes.plant_simulator import SIM_PARAMETERS
from shaper_ros.nodes.shaper_node import NODE_PARAMETERS
from shaper_ros.nodes.worker import make_pool
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

DEEP = int(os.environ.get('SHAPER_FUZZ_EXAMPLES', '0'))


def fuzz(examples: int) -> settings:
    """Return hypothesis settings: fixed examples in CI, more on request."""
    return settings(max_examples=DEEP or examples, deadline=None,
                    derandomize=not DEEP, database=None,
                    suppress_health_check=list(HealthCheck))


EDGES = [1e308, -1e308, -0.0, 0.0, 5e-324, -5e-324, 2.2250738585072014e-308,
         math.nan, math.inf, -math.inf, 1e15, 1e-12, 1.0, -1.0]
numbers = st.one_of(st.sampled_from(EDGES), st.floats(), st.floats(-10, 10))
integers = st.one_of(st.sampled_from([0, -1, 1, 2, 3, 2 ** 31, -2 ** 63,
                                      2 ** 63 - 1, 10 ** 6]),
                     st.integers(-10 ** 6, 10 ** 6))
strings = st.one_of(st.sampled_from(['', ' ', 'k1', 'banana', 'minimax',
                                     'robust', 'auto', '\n', 'x' * 5000,
                                     '/dev/zero', '/nonexistent.csv',
                                     '../../etc/passwd']),
                    st.text(st.characters(blacklist_categories=('Cs',),
                                          blacklist_characters='\x00'),
                            max_size=30))


def arrays(elements, huge=20000):
    """Arrays of any length, including empty and huge ones."""
    return st.one_of(st.lists(elements, max_size=8),
                     st.builds(lambda v, n: [v] * n, elements,
                               st.sampled_from([0, 1, 3, 101, huge])))


#: A value of each ROS parameter type (right or wrong for any parameter).
VALUES = {
    'double': numbers, 'integer': integers, 'bool': st.booleans(),
    'string': strings, 'double_array': arrays(numbers),
    'integer_array': arrays(integers), 'bool_array': arrays(st.booleans()),
    'string_array': arrays(strings, huge=2000),
}


def parameter_sets(infos):
    """(name, value) pairs: a declared name, a value of its type or not."""
    kinds = {p.name: p.kind for p in infos}

    @st.composite
    def build(draw):
        name = draw(st.sampled_from(sorted(kinds)))
        right = draw(st.booleans())
        kind = kinds[name] if right else draw(st.sampled_from(sorted(
            VALUES)))
        return name, draw(VALUES[kind])
    return build()


def as_list(value):
    """Return a parameter value comparable with ==."""
    if hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [as_list(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return 'nan'
    return value


TYPES = {'double': Parameter.Type.DOUBLE, 'integer': Parameter.Type.INTEGER,
         'bool': Parameter.Type.BOOL, 'string': Parameter.Type.STRING,
         'double_array': Parameter.Type.DOUBLE_ARRAY,
         'bool_array': Parameter.Type.BOOL_ARRAY,
         'string_array': Parameter.Type.STRING_ARRAY}


def restore_defaults(probe, node_name: str, infos) -> None:
    """Set every parameter back to its default, in one atomic set."""
    client = AsyncParameterClient(probe, node_name)
    assert client.wait_for_services(timeout_sec=30)
    future = client.set_parameters_atomically([
        Parameter(p.name, TYPES[p.kind],
                  float(p.default) if p.kind == 'double' else p.default)
        for p in infos])
    wait_for(future.done, 30, what='the defaults set')
    result = future.result().result
    assert result.successful, result.reason


def set_one(probe, node_name: str, name: str, value):
    """Set one parameter over the service; return its result."""
    results = probe.set_params(node_name, {name: value}, timeout=60.0)
    assert len(results) == 1
    return results[0]


def publishing(probe, topic: str, what: str) -> None:
    """Wait for new messages on ``topic`` (the node still publishes)."""
    count = probe.count(topic)
    wait_for(lambda: probe.count(topic) > count + 3, 20, what=what)


def test_fuzz_parameters_of_the_shaper(ros):
    pool = make_pool()
    node = shaper(pool, publish_rate=200.0)
    probe = Probe('probe_fuzz_shaper')
    probe.record(Float64, '/force')
    # start-up-only parameters (read-only) are refused on every set, so
    # hypothesis would only learn that; test_command_topic covers them
    infos = SPEC_PARAMETERS + tuple(p for p in NODE_PARAMETERS
                                    if not p.read_only)
    try:
        with spinning(node, probe):
            wait_designed(node)
            old = node.profile
            # a redesign runs while the parameters are fuzzed
            client = probe.create_client(Trigger, '/shaper/redesign')
            wait_for(client.service_is_ready, 30, what='redesign service')
            redesign = client.call_async(Trigger.Request())

            @fuzz(80)
            @given(parameter_sets(infos))
            def run(pair):
                name, value = pair
                before = as_list(node.get_parameter(name).value)
                result = set_one(probe, 'shaper', name, value)
                if not result.successful:
                    assert result.reason, (name, value)
                    assert len(result.reason) <= 400
                    assert as_list(node.get_parameter(name).value) == before
                    # rejected values leave the profile in service: a new
                    # one comes only from the redesign (installed a moment
                    # before its answer reaches the probe)
                    if node.profile is not old:
                        wait_for(redesign.done, 30, what='the redesign answer')
            run()
            response = wait_for(lambda: redesign.done() and
                                redesign.result(), 120,
                                what='the redesign answer')
            assert response.message
            if not response.success:
                assert node.profile is old
            publishing(probe, '/force', 'forces after the fuzzing')
            # every default is valid on its own, whatever came before; back
            # at the defaults a redesign works
            restore_defaults(probe, 'shaper', infos)
            answer = probe.call(Trigger, '/shaper/redesign', timeout=180)
            assert answer.success, answer.message
    finally:
        pool.terminate()


def test_fuzz_parameters_of_the_simulator(ros):
    sim = simulator(publish_rate=200.0)
    probe = Probe('probe_fuzz_sim')
    probe.record(Float64, '/deflection')
    infos = SPEC_PARAMETERS[:8] + SIM_PARAMETERS
    with spinning(sim, probe):
        pub = matched_publisher(probe, Float64, '/force', 100)

        @fuzz(60)
        @given(parameter_sets(infos), numbers)
        def run(pair, force):
            name, value = pair
            before = as_list(sim.get_parameter(name).value)
            result = set_one(probe, 'plant_simulator', name, value)
            if not result.successful:
                assert result.reason and len(result.reason) <= 400
                assert as_list(sim.get_parameter(name).value) == before
            pub.publish(Float64(data=force))
            _, x, u = sim.state()
            assert np.all(np.isfinite(x)) and math.isfinite(u)
        run()
        publishing(probe, '/deflection', 'states after the fuzzing')
        _, x, _ = sim.state()
        assert np.all(np.abs(x) <= MAX_STATE)


def test_fuzz_force_stream_over_dds(ros):
    sim = simulator(publish_rate=500.0)
    probe = Probe('probe_fuzz_forces')
    with spinning(sim, probe):
        pub = matched_publisher(probe, Float64, '/force', 1000)
        limit = sim.get_parameter('max_force').value

        @fuzz(40)
        @given(st.lists(numbers, min_size=1, max_size=30))
        def run(values):
            probe.call(Trigger, '/plant_simulator/reset')
            for v in values:
                pub.publish(Float64(data=v))
            bad = sum(not math.isfinite(v) or abs(v) > limit
                      for v in values)
            wait_for(lambda: sim.received + sim.rejected == len(values),
                     10, period=0.005, what='every force taken')
            assert sim.rejected == bad
            _, x, u = sim.state()
            assert np.all(np.isfinite(x)) and abs(u) <= limit
        run()


A, B = two_mass()
T0 = 10 ** 15
stamps = st.one_of(st.integers(-10 ** 10, 10 ** 10).map(lambda d: T0 + d),
                   st.sampled_from([0, 1, 2 ** 63 - 1, -2 ** 63]),
                   st.integers(0, 2 ** 63 - 1))


@fuzz(300)
@given(st.lists(st.tuples(numbers, stamps, st.integers(0, 10 ** 9),
                          st.booleans()), max_size=40),
       st.sampled_from([1e-9, 1.0, 1e6, 1e12]),
       st.sampled_from([10 ** 6, 5 * 10 ** 8, 10 ** 15]))
def test_fuzz_force_stream_integrator(stream, max_force, horizon):
    sim = ForceIntegrator(Propagator(A, B), np.zeros(4), T0, max_force,
                          horizon)
    now, rejected = T0, 0
    for value, stamp, gap, tick in stream:
        now += gap
        if tick:
            sim.propagate(now)
        outcome, ok = sim.apply(value, stamp, now)
        if not math.isfinite(value) or abs(value) > max_force:
            assert outcome != APPLIED
            rejected += 1
        else:
            assert outcome in ('applied', 'clamped')
        assert np.all(np.isfinite(sim.x)), (value, stamp)
        assert np.all(np.abs(sim.x) <= MAX_STATE)
        assert abs(sim.u) <= max_force and sim.t <= max(now, T0)
    sim.propagate(now + 10 ** 9)
    assert np.all(np.isfinite(sim.x))
    assert rejected == sum(not math.isfinite(v) or abs(v) > max_force
                           for v, *_ in stream)


def test_redesign_and_start_stop_spam(ros):
    pool = make_pool()
    node = shaper(pool, publish_rate=200.0)
    probe = Probe('probe_spam')
    probe.record(Float64, '/force')
    try:
        with spinning(node, probe):
            # services called before the first design answer at once
            start = probe.call(Trigger, '/shaper/start')
            assert start.success or 'no profile' in start.message
            wait_designed(node)
            client = probe.create_client(Trigger, '/shaper/redesign')
            wait_for(client.service_is_ready, 30, what='redesign service')
            futures = [client.call_async(Trigger.Request())
                       for _ in range(8)]
            for _ in range(10):
                probe.call(Trigger, '/shaper/start')
                probe.call(Trigger, '/shaper/stop')
            answers = wait_for(lambda: all(f.done() for f in futures) and
                               [f.result() for f in futures], 120,
                               what='every redesign answered')
            ran = [a for a in answers if 'already running' not in a.message]
            assert len(ran) >= 1 and all(a.success for a in ran), \
                [a.message for a in answers]
            publishing(probe, '/force', 'forces after the spam')
            t0 = time.monotonic()
            assert probe.call(Trigger, '/shaper/stop').success
            assert time.monotonic() - t0 < 5
    finally:
        pool.terminate()
