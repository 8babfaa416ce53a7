"""
The recorder node: records topics to a rosbag2-layout MCAP bag.

``shaper_recorder`` subscribes, raw (CDR bytes as they travel), to the topics
in its ``topics`` parameter as soon as they appear in the graph, with their
types and QoS taken from the graph (so a new topic needs no code), and writes
``OUTPUT/OUTPUT_0.mcap`` plus ``OUTPUT/metadata.yaml`` the way rosbag2's
MCAP storage does (see :mod:`shaper_ros.recording`).  Log time is the
receive stamp, publish time the send stamp.  A chunk is written out at the
latest ``max_chunk_seconds`` after its first message, so a recorder killed
with SIGKILL loses at most that much; SIGINT and SIGTERM finalize the file.
Messages are taken by a drain thread, not by the executor (see
:mod:`.rclpy_compat`).

Failures: an output path that cannot be used is one error line at start
(see :func:`.runtime.spin`) and exit status 2 (it exists and is not
empty, or ``compression`` is not known) or 1 (not writable, no space).  A
write that fails while recording (a full disk, a file size limit) is
logged as an error at once, the file is cut back to its last complete
chunk and nothing more is written; the messages that keep coming are
counted per topic, and at SIGINT/SIGTERM the bag is ended after its last
complete chunk, the counts are printed and the exit status is 1.
"""

from __future__ import annotations

from datetime import datetime
import signal
import sys
import threading

import rclpy
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)

from .force_input import SequenceGaps
from .parameters import declare, ParamInfo
from .periodic import PeriodicThread
from .rclpy_compat import PolledGroup, take_all
from .runtime import spin
from ..design.errors import cut, SpecError
from ..interface import message_class, TOPICS
from ..recording import BagWriteError, BagWriter, MessageTypeError, qos_to_dict

#: The package's topics (relative: they resolve in the recorder's namespace).
DEFAULT_TOPICS = [t.lstrip('/') for t in TOPICS]

RECORDER_PARAMETERS = (
    ParamInfo('topics', DEFAULT_TOPICS, 'string_array',
              'topics to record (relative names resolve in the node namespace); '
              'empty: every topic'),
    ParamInfo('output', '', 'string',
              "bag directory; '': ./shaper_bag_YYYYmmdd_HHMMSS"),
    ParamInfo('max_chunk_seconds', 1.0, 'double',
              'longest time a message waits in memory before it is on disk '
              '(s): a SIGKILL loses at most this much', 0.0, 3600.0),
    ParamInfo('compression', 'zstd', 'string', 'zstd | lz4 | none'),
    ParamInfo('discovery_period', 0.5, 'double',
              'how often the graph is scanned for the topics (s)', 0.01,
              3600.0),
    ParamInfo('drain_rate', 200.0, 'double',
              'how often waiting messages are taken and written (Hz)', 1.0,
              10000.0),
)

# queue of a recording subscription: what may arrive between two drains
_DEPTH = 5000


def _subscription_qos(offered: list) -> QoSProfile:
    """
    Return a QoS that receives from every publisher (rosbag2's rule).

    Reliable only if every publisher is; transient local (latched) only if
    every publisher is.
    """
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE
                   for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
        else DurabilityPolicy.VOLATILE)


class Recorder(Node):
    """Record topics to an MCAP bag directory."""

    def __init__(self, node_name: str = 'shaper_recorder', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        declare(self, RECORDER_PARAMETERS)
        names = list(self.get_parameter('topics').value)
        try:
            self._wanted = {self._absolute(t) for t in names}
        except Exception as exc:  # noqa: B902 - rclpy's name exceptions
            raise SpecError('topics', 'valid ROS topic names', names,
                            detail=str(exc).splitlines()[0]) from exc
        self._everything = not names
        output = str(self.get_parameter('output').value) or \
            datetime.now().strftime('shaper_bag_%Y%m%d_%H%M%S')
        compression = str(self.get_parameter('compression').value)
        if compression.lower() not in ('zstd', 'lz4', 'none', ''):
            raise SpecError('compression', 'one of zstd, lz4, none',
                            compression)
        try:
            self.writer = BagWriter(
                output, compression=compression,
                max_chunk_seconds=float(
                    self.get_parameter('max_chunk_seconds').value),
                custom_data={'recorder': 'shaper_recorder'},
                on_error=self.get_logger().error)
        except FileExistsError as exc:          # a usage error: exit 2
            raise SpecError('output', 'a new or empty directory', output,
                            detail=str(exc).rsplit(': ', 1)[-1]) from exc
        # other OSErrors (not writable, no space) are run-time failures
        self._lock = threading.Lock()
        self._subs: dict[str, object] = {}
        self._skipped: set[str] = set()
        self._group = PolledGroup()
        self._closed = False
        self._write_failed = False
        self._rejected: dict[str, int] = {}
        # messages lost before they reached us (publisher sequence gaps)
        self._gaps: dict[str, SequenceGaps] = {}
        self._lost: dict[str, int] = {}
        self.get_logger().info(
            f'recording {sorted(self._wanted) if not self._everything else "every topic"} '
            f'to {self.writer.path}')
        self._discover()
        period = float(self.get_parameter('discovery_period').value)
        self._scan = PeriodicThread(1.0 / period, self._discover,
                                    'discovery', alive=self.context.ok,
                                    on_error=self._thread_failed('discovery'))
        self._scan.start()
        self._drain_thread = PeriodicThread(
            float(self.get_parameter('drain_rate').value), self.drain,
            'drain', alive=self.context.ok,
            on_error=self._thread_failed('drain'))
        self._drain_thread.start()

    def _thread_failed(self, what: str):
        def report(exc: Exception) -> None:
            self.get_logger().error(cut(
                f'{what} failed: {type(exc).__name__}: {exc}', 300))
        return report

    def _absolute(self, topic: str) -> str:
        # relative names follow the node's namespace, as a ROS user expects
        # of a recorder launched beside the nodes it records
        return self.resolve_topic_name(topic)

    @property
    def topics(self) -> list[str]:
        """Return the topics being recorded."""
        with self._lock:
            return sorted(self._subs)

    @property
    def failed(self) -> bool:
        """Tell whether a write went wrong; the bag then holds less than came."""
        return self.writer.failure is not None

    def _discover(self) -> None:
        """Subscribe to wanted topics that have appeared in the graph."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped:
                continue
            if not self._everything and topic not in self._wanted:
                continue
            if len(types) != 1:
                self._skipped.add(topic)
                self.get_logger().warning(
                    f'{topic}: skipped, published with several types '
                    f'{types}')
                continue
            try:
                cls = message_class(types[0])
            except (ImportError, AttributeError, ValueError) as exc:
                self._skipped.add(topic)
                self.get_logger().warning(f'{topic}: skipped, type '
                                          f'{types[0]} not importable: {exc}')
                continue
            offered = [i.qos_profile for i in
                       self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            with self._lock:
                if self._closed:
                    return
                try:
                    self.writer.add_topic(topic, types[0],
                                          [qos_to_dict(q) for q in offered])
                except (MessageTypeError, ValueError) as exc:
                    self._skipped.add(topic)
                    self.get_logger().warning(f'{topic}: skipped: {exc}')
                    continue
                self._subs[topic] = self.create_subscription(
                    cls, topic, lambda *_: None,
                    _subscription_qos(offered), raw=True,
                    callback_group=self._group)
            self.get_logger().info(f'recording {topic} ({types[0]})')

    def drain(self) -> int:
        """Write every waiting message; return how many were taken."""
        count = 0
        with self._lock:
            if self._closed:
                return 0
            for topic, sub in self._subs.items():
                for data, info in take_all(sub):
                    count += 1
                    self._count_gap(topic, info)
                    try:
                        self.writer.write(topic, data,
                                          info['received_timestamp'],
                                          info['source_timestamp'])
                    except BagWriteError as exc:    # counted by the writer
                        self._report_failure(exc)
                    except ValueError as exc:       # short data, bad stamps
                        self._reject(topic, exc)
            try:
                self.writer.flush_if_due()
            except BagWriteError as exc:
                self._report_failure(exc)
        return count

    def _count_gap(self, topic: str, info: dict) -> None:
        """Count messages lost in transport; warn at the first loss."""
        gaps = self._gaps.setdefault(topic, SequenceGaps())
        lost = gaps.add(info.get('publication_sequence_number'))
        if lost > 0:
            if topic not in self._lost:
                self.get_logger().warning(
                    f'{topic}: {lost} message(s) lost before the recorder '
                    'took them (publisher sequence gap); counted')
            self._lost[topic] = self._lost.get(topic, 0) + lost

    def _report_failure(self, exc: BagWriteError) -> None:
        """Log the first failed write at once (the writer counts the rest)."""
        if not self._write_failed:
            self._write_failed = True
            self.get_logger().error(
                f'{exc}; recording stopped: the bag ends at its last complete '
                'chunk, messages from now on are counted as lost (SIGINT ends '
                'the bag)')

    def _reject(self, topic: str, exc: ValueError) -> None:
        """Count a message the writer refused; warn once per topic."""
        if topic not in self._rejected:
            self.get_logger().warning(f'{topic}: message not recorded: {exc}')
        self._rejected[topic] = self._rejected.get(topic, 0) + 1

    def close(self) -> None:
        """Write what is waiting and finalize the bag."""
        self._scan.stop()
        self._drain_thread.stop()
        try:
            self.drain()
        except Exception:  # noqa: B902 - the context may already be down
            pass
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self.writer.close()
                failure = None
            except BagWriteError as exc:
                failure = str(exc)
        counts = self.writer.topic_counts
        text = failure or (f'bag {self.writer.path} closed: '
                           f'{sum(counts.values())} messages '
                           f'{dict(sorted(counts.items()))}')
        if self._rejected:
            text += (f'; {sum(self._rejected.values())} messages not recorded '
                     f'(refused by the writer) {dict(sorted(self._rejected.items()))}')
        if self._lost:
            text += (f'; {sum(self._lost.values())} messages lost in '
                     f'transport {dict(sorted(self._lost.items()))}')
        if rclpy.ok(context=self.context):
            log = self.get_logger()
            (log.error if failure else log.info)(text)
        else:                   # after SIGINT/SIGTERM rosout is gone
            print(f'shaper_recorder: {"error: " if failure else ""}{text}',
                  file=sys.stderr, flush=True)

    def destroy_node(self) -> None:
        """Finalize the bag, then destroy the node."""
        self.close()
        super().destroy_node()


def main(args=None) -> int:
    """
    Run the recorder (``ros2 run shaper_ros shaper_recorder``).

    Returns
    -------
    int
        0; 1 if a write failed (or the output is not writable); 2 if the
        output exists or a parameter is bad.

    """
    if hasattr(signal, 'SIGXFSZ'):
        # a file size limit (ulimit -f) fails the write (EFBIG), reported,
        # instead of killing the process before the bag is ended
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    nodes: list[Recorder] = []

    def shaper_recorder(**kwargs) -> Recorder:     # spin names errors so
        nodes.append(Recorder(**kwargs))
        return nodes[-1]
    code = spin(shaper_recorder, args)
    return 1 if code == 0 and nodes and nodes[-1].failed else code


if __name__ == '__main__':
    raise SystemExit(main())
