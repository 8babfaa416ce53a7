"""
Workarounds for rclpy's costs, and why the nodes need them.

rclpy's executor runs about half a millisecond of Python per callback: a
1 kHz rclpy timer alone took 60 % of a core on this project's 2-core
machine, and a single-threaded executor holds a stream while it serves a
request.  Its MultiThreadedExecutor does not help: it starves timers in a
process with publishers and subscriptions (ros2/rclpy#1223: 600 timer
ticks expected in 3 s, 15 seen here).  So the nodes spin one
single-threaded executor for their services and parameters only
(:func:`.runtime.spin`), and their high-rate streams run in threads of
their own (:class:`.periodic.PeriodicThread`): they publish from there,
and they take their subscriptions' messages there, without the executor.

Taking messages without the executor needs two things rclpy has but does
not document, pinned by ``test/test_rclpy_compat.py`` so that an rclpy
upgrade that changes them fails there first:

- the subscription's handle, ``subscription.handle.take_message(msg_type,
  raw)``, which returns ``(message, info)`` with ``info`` a dict of the
  middleware's message info (``source_timestamp``, ``received_timestamp``
  ... in ns), or None when nothing is waiting; with ``raw=True`` the
  message is the CDR bytes with their encapsulation header (what the
  recorder writes);
- a callback group whose ``can_execute`` is False
  (:class:`PolledGroup`): the executor then leaves the subscription out of
  its wait set and never takes from it, so the thread that polls it sees
  every message and the executor does not wake up for each one.
"""

from __future__ import annotations

from rclpy.callback_groups import CallbackGroup


class PolledGroup(CallbackGroup):
    """A callback group the executor never runs: its entities are polled."""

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

    Parameters
    ----------
    subscription : rclpy.subscription.Subscription
        A subscription in a :class:`PolledGroup`.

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
