"""rclpy helpers shared by the nodes: parameter declaration, QoS, spinning."""

from __future__ import annotations

import math
import threading
import time
from typing import Callable, Iterable, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange,
                                ParameterDescriptor, SetParametersResult)
import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)

from .parameters import ParamInfo

_TYPES = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'string': Parameter.Type.STRING,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
    'bool_array': Parameter.Type.BOOL_ARRAY,
    'string_array': Parameter.Type.STRING_ARRAY,
}

# The profile and the design report: late joiners get the last one.
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Commands and states: reliable, with a queue of 1000 so that a reader
# stalled for a second at 1 kHz loses nothing (the simulator applies every
# force at its send time, so each one matters; 100 was seen to overflow on
# a loaded 2-core machine).
STREAM = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
# Maneuver events: reliable, none lost in a burst.
EVENTS = QoSProfile(depth=50, history=HistoryPolicy.KEEP_LAST,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)


def declare(node: Node, infos: Iterable[ParamInfo]) -> None:
    """
    Declare typed parameters with descriptors and ranges.

    Empty array defaults cannot carry their type in rclpy, so such a
    parameter is declared by type and then set to its default unless a
    parameters file already gave it a value.

    Parameters
    ----------
    node : Node
        The node.
    infos : iterable of ParamInfo
        What to declare.

    """
    for info in infos:
        desc = ParameterDescriptor(description=info.description)
        if info.kind == 'double' and info.low is not None:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(info.low), to_value=float(info.high),
                step=0.0)]
        if info.kind == 'integer' and info.low is not None:
            desc.integer_range = [IntegerRange(
                from_value=int(info.low), to_value=int(info.high), step=1)]
        ptype = _TYPES[info.kind]
        if isinstance(info.default, list) and not info.default:
            node.declare_parameter(info.name, ptype, desc)
            try:
                node.get_parameter(info.name)
            except ParameterUninitializedException:
                node.set_parameters([Parameter(info.name, ptype, [])])
        else:
            default = float(info.default) if info.kind == 'double' \
                else info.default
            if info.kind == 'double_array':
                default = [float(v) for v in default]
            node.declare_parameter(info.name, default, desc)


def coerce_numbers(node: Node) -> Callable[[list], list]:
    """
    Return a pre-set callback turning integers into declared doubles.

    ``ros2 param set /shaper input_limit 2`` sends an integer; the
    parameter is a double.  Converting here beats rejecting the value.
    """
    def callback(params: list) -> list:
        out = []
        for p in params:
            if node.has_parameter(p.name):
                want = node.get_parameter(p.name).type_
                if want == Parameter.Type.DOUBLE and \
                        p.type_ == Parameter.Type.INTEGER:
                    p = Parameter(p.name, Parameter.Type.DOUBLE,
                                  float(p.value))
                elif want == Parameter.Type.DOUBLE_ARRAY and \
                        p.type_ == Parameter.Type.INTEGER_ARRAY:
                    p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY,
                                  [float(v) for v in p.value])
            out.append(p)
        return out
    return callback


def plain(value):
    """Return a parameter value as plain Python data (arrays as lists)."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return list(value)
    return value


def values(node: Node, names: Iterable[str]) -> dict:
    """Return the current values of parameters as plain Python data."""
    return {name: plain(node.get_parameter(name).value) for name in names}


class PolledGroup(CallbackGroup):
    """
    A callback group the executor never runs: its entities are polled.

    Entities in it are not added to the executor's wait set; their owner
    takes their data itself (see :func:`take_all`).
    """

    def can_execute(self, entity) -> bool:
        """Return False: never run by an executor."""
        return False

    def beginning_execution(self, entity) -> bool:
        """Return False: never run by an executor."""
        return False

    def ending_execution(self, entity) -> None:
        """Do nothing."""


def take_all(subscription) -> list:
    """
    Take every message waiting on a polled subscription.

    Returns
    -------
    list of (message, info)
        In arrival order; ``info`` is the dict of the middleware's message
        info (``source_timestamp``, ``received_timestamp`` ... in ns).

    """
    out = []
    with subscription.handle:
        while True:
            taken = subscription.handle.take_message(subscription.msg_type,
                                                     subscription.raw)
            if taken is None:
                return out
            out.append(taken)


def reject(reason: str) -> SetParametersResult:
    """Return a failed SetParametersResult."""
    return SetParametersResult(successful=False, reason=reason)


def accept() -> SetParametersResult:
    """Return a successful SetParametersResult."""
    return SetParametersResult(successful=True)


def finite(values: Sequence[float]) -> bool:
    """Return whether all values are finite numbers."""
    return all(isinstance(v, (int, float)) and math.isfinite(v)
               for v in values)


class PeriodicThread:
    """
    Call a function at a fixed rate from a thread of its own.

    The nodes publish their streams from here rather than from rclpy
    timers: rclpy's executor costs a few hundred microseconds of Python per
    callback (a 1 kHz timer alone took 60 % of a core here), and a
    single-threaded executor would also hold the stream while it serves a
    request.  Deadlines are absolute (k / rate from the start), so the
    period does not drift; after a stall the missed ticks are dropped, not
    replayed in a burst.

    Parameters
    ----------
    rate : float
        Calls per second.
    function : callable
        Called with no arguments.
    name : str
        Thread name.

    """

    def __init__(self, rate: float, function: Callable[[], None],
                 name: str) -> None:
        self._function = function
        self._period = 1.0 / rate
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name,
                                        daemon=True)

    def start(self) -> None:
        """Start calling."""
        self._thread.start()

    def set_rate(self, rate: float) -> None:
        """Change the rate (takes effect at the next tick)."""
        self._period = 1.0 / rate

    def stop(self) -> None:
        """Stop calling and wait for the thread."""
        self._stop.set()
        if self._thread.is_alive() and \
                self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        next_t = time.monotonic()
        period = self._period
        while not self._stop.is_set():
            if self._period != period:
                period = self._period
                next_t = time.monotonic()
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                if self._stop.wait(delay):
                    break
            elif delay < -period:
                next_t = time.monotonic()
            try:
                self._function()
            except Exception:  # noqa: B902 - a failed tick must not end
                # the stream; rclpy raises once the context shuts down
                if not rclpy.ok():
                    break


def run_at(thread: PeriodicThread | None, rate: float,
           function: Callable[[], None], name: str) -> PeriodicThread:
    """Start a :class:`PeriodicThread` at ``rate``, or retune ``thread``."""
    if thread is None:
        thread = PeriodicThread(rate, function, name)
        thread.start()
    else:
        thread.set_rate(rate)
    return thread


def spin(node_factory: Callable[[], Node], args=None) -> int:
    """
    Run one node on a single-threaded executor until shutdown.

    rclpy's MultiThreadedExecutor starves timers when a process has
    publishers and subscriptions (ros2/rclpy#1223: 600 timer ticks expected
    in 3 s, 15 seen here), so the nodes keep every callback short and use
    one thread.  SIGINT and SIGTERM end the spin cleanly (rclpy's signal
    handlers).
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
