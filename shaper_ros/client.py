"""
A small rclpy client of the nodes: spinning, service calls, parameters.

Used by the demo, the benchmarks and the tests.  The calls block the
calling thread while the node's executor spins in another one (see
:func:`spinning`), so they must not be made from a callback of that node.
"""

from __future__ import annotations

from contextlib import contextmanager
import threading
import time
from typing import Any, Callable, Iterator, Mapping

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future

from .interface import parse_reset_integrated


@contextmanager
def spinning(*nodes: Node) -> Iterator[SingleThreadedExecutor]:
    """
    Spin nodes on a single-threaded executor in a background thread.

    On exit the executor is shut down and the nodes are destroyed.

    Parameters
    ----------
    *nodes : Node
        The nodes to spin.

    Yields
    ------
    SingleThreadedExecutor
        The executor.

    """
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    # the spin ends when ``stop`` completes, before the executor is shut
    # down: rclpy's shutdown destroys its guard condition without waiting
    # for a spin in another thread, which then fails on it
    stop = Future()
    thread = threading.Thread(target=executor.spin_until_future_complete,
                              args=(stop,), daemon=True)
    thread.start()
    try:
        yield executor
    finally:
        stop.set_result(True)
        thread.join(timeout=5.0)
        executor.shutdown(timeout_sec=5.0)
        for node in nodes:
            node.destroy_node()


def wait_for(predicate: Callable[[], Any], timeout: float = 30.0,
             period: float = 0.02, what: str = 'condition') -> Any:
    """
    Wait until ``predicate()`` is true and return its value.

    Raises
    ------
    TimeoutError
        If it is not true within ``timeout`` seconds.

    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise TimeoutError(f'timed out after {timeout:g} s waiting for {what}')


def call(node: Node, name: str, srv_type: Any = None,
         timeout: float = 300.0, wait: float = 60.0) -> Any:
    """
    Call a service with an empty request and return its response.

    Parameters
    ----------
    node : Node
        A spinning node to call from.
    name : str
        Service name, e.g. ``/shaper/redesign``.
    srv_type : type, optional
        Service type (default ``std_srvs/srv/Trigger``).
    timeout : float
        Seconds to wait for the response.
    wait : float
        Seconds to wait for the service to appear.

    Returns
    -------
    object
        The response (``success``, ``message`` for a Trigger).

    Raises
    ------
    TimeoutError
        If the service does not appear or does not respond in time.

    """
    if srv_type is None:
        from std_srvs.srv import Trigger
        srv_type = Trigger
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=wait):
            raise TimeoutError(f'service {name} did not appear within '
                               f'{wait:g} s')
        response = client.call(srv_type.Request(), timeout_sec=timeout)
        if response is None:
            raise TimeoutError(f'service {name}: no response within '
                               f'{timeout:g} s')
        return response
    finally:
        node.destroy_client(client)


def set_parameters(node: Node, target: str, values: Mapping[str, Any],
                   timeout: float = 60.0, wait: float = 60.0) -> list:
    """
    Set parameters of another node over its parameter services.

    Parameters
    ----------
    node : Node
        A spinning node to call from.
    target : str
        Name of the node whose parameters are set.
    values : mapping
        Parameter name to value.
    timeout : float
        Seconds to wait for the result.
    wait : float
        Seconds to wait for the parameter services to appear.

    Returns
    -------
    list of rcl_interfaces.msg.SetParametersResult
        One per value, in order (``successful``, ``reason``).

    Raises
    ------
    TimeoutError
        If the services do not appear or do not respond in time.

    """
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(timeout_sec=wait):
        raise TimeoutError(f'parameter services of {target} did not appear '
                           f'within {wait:g} s')
    future = client.set_parameters([Parameter(k, value=v)
                                    for k, v in values.items()])
    wait_for(future.done, timeout, what=f'set_parameters of {target}')
    return future.result().results


def wait_for_force_link(node: Node, reset: str = '/plant_simulator/reset',
                        timeout: float = 60.0) -> int:
    """
    Wait until the simulator integrates the forces the shaper streams.

    The shaper sends its force at every tick, zero when idle.  A simulator
    whose subscription has not matched the shaper's publisher yet (the
    discovery of two processes just started takes seconds on a busy
    machine) misses every force sent meanwhile, and a maneuver flown then
    is simulated without its first forces.  The simulator's reset service
    (``reset``) reports how many forces it integrated since the last reset:
    this resets the simulator until that count is positive.

    Returns
    -------
    int
        The forces counted over the last wait (positive).

    Raises
    ------
    TimeoutError
        If no force arrives within ``timeout`` seconds.

    """
    call(node, reset)
    seen = []

    def integrated() -> bool:
        seen.append(parse_reset_integrated(call(node, reset).message))
        return seen[-1] > 0
    wait_for(integrated, timeout, period=0.2,
             what=f'the simulator ({reset}) to integrate forces')
    return seen[-1]
