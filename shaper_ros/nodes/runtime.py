"""Running a node as a program (the nodes' ``main``)."""

from __future__ import annotations

from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def spin(node_factory: Callable[[], Node], args=None) -> int:
    """
    Run one node on a single-threaded executor until shutdown.

    One thread serves the node's services and parameters; its streams have
    threads of their own (see :mod:`.rclpy_compat`).  SIGINT and SIGTERM
    end the spin cleanly (rclpy's signal handlers).

    Parameters
    ----------
    node_factory : callable
        Returns the node (called after ``rclpy.init``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init`` (``--ros-args ...``).

    Returns
    -------
    int
        The exit code, 0.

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
