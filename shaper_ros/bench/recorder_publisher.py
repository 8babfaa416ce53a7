"""
The publisher process of shaper-bench-recorder.

``python -m shaper_ros.bench.recorder_publisher --rate R --seconds S
[--joints J] [--burst B]`` publishes ``sensor_msgs/msg/JointState`` on
:data:`TOPIC` at R Hz from a :class:`~shaper_ros.nodes.periodic.PeriodicThread`
with the nodes' stream QoS (reliable, volatile, keep_last 1000), once a
subscription (the recorder) has matched.  It tells the benchmark what it
does with JSON lines on stdout (``matched``, ``start``, ``stopped``,
``done`` with the result), which :class:`Events` reads.
"""

from __future__ import annotations

import argparse
import json
import queue
import struct
import sys
import threading
import time
from typing import Callable, IO

from ..cli.output import fail

#: The benchmark topic (the recorder is given it relative: ``bench/joint_states``).
TOPIC = '/bench/joint_states'
TYPE_NAME = 'sensor_msgs/msg/JointState'
#: Seconds between the publisher matching the recorder and publishing (the
#: recorder's idle CPU is measured over them).
SETTLE_SECONDS = 2.0
MATCH_TIMEOUT = 60.0
ACK_TIMEOUT = 10.0
_NS = 1_000_000_000


def joint_state(joints: int):
    """
    Return a JointState with ``joints`` named joints, all values zero.

    Parameters
    ----------
    joints : int
        Number of joints (names, positions, velocities, efforts).

    Returns
    -------
    sensor_msgs.msg.JointState
        The message, stamp zero.

    """
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = [f'joint_{i}' for i in range(joints)]
    msg.position = [0.1 * i for i in range(joints)]
    msg.velocity = [0.0] * joints
    msg.effort = [0.0] * joints
    return msg


def stamp_struct(data: bytes) -> struct.Struct:
    """Return the struct of ``header.stamp`` (sec, nanosec) of CDR data."""
    if len(data) < 12:
        raise ValueError(f'{len(data)} bytes: too short for a CDR JointState')
    # encapsulation header: 0x00 0x01 = CDR little-endian, 0x00 0x00 = big
    return struct.Struct('<iI' if data[1] & 1 else '>iI')


def stamp_ns(data: bytes) -> int:
    """
    Return ``header.stamp`` of a serialized JointState in nanoseconds.

    Parameters
    ----------
    data : bytes
        CDR bytes with their 4-byte encapsulation header; the stamp follows
        it (``int32 sec``, ``uint32 nanosec``).

    Returns
    -------
    int
        ``sec * 10^9 + nanosec``.

    """
    sec, nsec = stamp_struct(data).unpack_from(data, 4)
    return sec * _NS + nsec


def print_event(event: str, **fields) -> None:
    """Print one JSON event line on stdout for the parent process."""
    print(json.dumps({'event': event, **fields}), flush=True)


def publish(rate: float, seconds: float, joints: int, burst: int = 1,
            emit: Callable[..., None] = print_event) -> dict:
    """
    Publish JointState on :data:`TOPIC` at a rate.

    Waits until a subscription has matched, then :data:`SETTLE_SECONDS`,
    publishes for ``seconds`` from a PeriodicThread with the nodes' STREAM
    QoS (``burst`` messages per tick, each with its own stamp), and waits
    until every message is acknowledged.  The events ``matched``, ``start``,
    ``stopped`` and ``done`` (the result) are passed to ``emit`` as they
    happen.

    Parameters
    ----------
    rate : float
        Messages per second.
    seconds : float
        Publishing time (s).
    joints : int
        Joints per message.
    burst : int
        Messages per tick of the thread (which ticks at ``rate / burst``).
    emit : callable
        Called as ``emit(event, **fields)``; by default prints a JSON line.

    Returns
    -------
    dict
        ``published``, ``seconds`` (the window, monotonic), ``cpu_seconds``
        of this process over the window, ``all_acked``, first and last
        stamps (ns).

    Raises
    ------
    TimeoutError
        If no subscription matched within :data:`MATCH_TIMEOUT` seconds.

    """
    import rclpy
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from .. import interface
    from ..nodes.periodic import PeriodicThread

    own = not rclpy.ok()
    if own:
        rclpy.init()
    node = rclpy.create_node('bench_recorder_publisher')
    try:
        pub = node.create_publisher(JointState, TOPIC, interface.STREAM)
        deadline = time.monotonic() + MATCH_TIMEOUT
        while pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise TimeoutError(f'no subscription on {TOPIC} after '
                                   f'{MATCH_TIMEOUT:g} s (is the recorder '
                                   'running in this ROS_DOMAIN_ID?)')
            time.sleep(0.01)
        emit('matched', t=time.monotonic())
        time.sleep(SETTLE_SECONDS)
        msg = joint_state(joints)
        stamp = msg.header.stamp
        state = {'count': 0, 'first': 0, 'last': 0}

        def tick() -> None:
            for _ in range(burst):
                ns = max(time.time_ns(), state['last'] + 1)
                stamp.sec, stamp.nanosec = divmod(ns, _NS)
                pub.publish(msg)
                state['last'] = ns
                if not state['count']:
                    state['first'] = ns
                state['count'] += 1

        thread = PeriodicThread(rate / burst, tick, 'bench_publisher')
        cpu0, t0 = time.process_time(), time.monotonic()
        emit('start', t=t0)
        thread.start()
        time.sleep(max(0.0, t0 + seconds - time.monotonic()))
        thread.stop()
        cpu1, t1 = time.process_time(), time.monotonic()
        emit('stopped', t=t1)
        acked = bool(pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT)))
        result = {'published': state['count'], 'seconds': t1 - t0,
                  'cpu_seconds': cpu1 - cpu0, 'all_acked': acked,
                  'first_stamp_ns': state['first'],
                  'last_stamp_ns': state['last']}
        emit('done', **result)
        return result
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()


class Events:
    """The publisher's JSON event lines, read by a thread of their own."""

    def __init__(self, stream: IO[str]) -> None:
        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(stream,),
                                        name='bench_events', daemon=True)
        self._thread.start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            line = line.strip()
            if not line.startswith('{'):
                continue        # anything else a library prints
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if isinstance(event, dict) and 'event' in event:
                self._queue.put(event)
        self._queue.put(None)

    def wait(self, name: str, timeout: float) -> dict:
        """Return the next event, which must be ``name``."""
        try:
            event = self._queue.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError(f'publisher: no {name!r} event after '
                               f'{timeout:g} s') from None
        if event is None:
            raise RuntimeError(f'publisher exited before its {name!r} event')
        if event['event'] != name:
            raise RuntimeError(f'publisher: expected the {name!r} event, got '
                               f'{event!r}')
        return event


def arguments(rate: float, seconds: float, joints: int,
              burst: int) -> list[str]:
    """Return the command-line arguments of this module for a run."""
    return ['--rate', repr(rate), '--seconds', repr(seconds),
            '--joints', str(joints), '--burst', str(burst)]


def main(argv: list[str] | None = None) -> int:
    """Run the publisher; return 0, or 1 if nothing subscribed."""
    p = argparse.ArgumentParser(
        prog='python -m shaper_ros.bench.recorder_publisher',
        description='Publish JointState for shaper-bench-recorder.')
    p.add_argument('--rate', type=float, required=True, help='Hz')
    p.add_argument('--seconds', type=float, required=True,
                   help='publishing time (s)')
    p.add_argument('--joints', type=int, default=2)
    p.add_argument('--burst', type=int, default=1,
                   help='messages per tick of the publishing thread')
    args = p.parse_args(argv)
    try:
        publish(args.rate, args.seconds, args.joints, args.burst)
    except (TimeoutError, KeyboardInterrupt) as err:
        return fail(f'publisher: {err or "interrupted"}', 1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
