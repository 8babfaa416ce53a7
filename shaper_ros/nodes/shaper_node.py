"""
The shaper node: publishes a designed force profile, redesigns on request.

Topics (node name ``shaper`` by default):

- ``force`` (std_msgs/Float64): the profile's force, sent on the
  profile's own clock: at every sample boundary (where the force changes)
  and on the ``publish_rate`` grid from ``~/start``, absolute deadlines
  (see :mod:`.force_stream`); zero at ``publish_rate`` when idle.  With
  ``command_topic`` set, the same force also goes there at the same
  ticks as std_msgs/Float64MultiArray (one element: what ros2_control's
  forward command and effort controllers take).
- ``~/profile`` (std_msgs/Float64MultiArray, latched): the profile in
  service, a 2 x (N + 1) array, row ``time`` (s) then row ``force`` (N),
  the force held from each time to the next (last force 0 at N Ts).
- ``~/design_report`` (diagnostic_msgs/DiagnosticStatus, latched): method,
  final time, sample time, predicted max output and residual energy, solve
  time, and the whole report as JSON (key ``report_json``).
- ``~/events`` (std_msgs/String, JSON): ``start``, ``complete``, ``stop``
  and ``profile`` events with the maneuver and profile numbers.
- ``~/state`` (std_msgs/String, JSON, latched, at every change): idle or
  running, maneuver and profile numbers, final time, designing, stamp.
- ``~/planned_motion`` (trajectory_msgs/JointTrajectory, latched): the
  nominal plant's exact motion under the profile in service at each k Ts.

Services (std_srvs/Trigger): ``~/redesign`` designs from the current
parameters in a worker process (the old profile stays in service if that
fails; a new one takes effect at the next start), ``~/start``, ``~/stop``.

The worker process is supervised (:class:`.worker.DesignWorker`): replaced
at once when it dies (the design that was running fails with a clear
message), ended with the node, never outliving it.  Start-up parameters
pass the same checks as later sets: a bad one ends the program with one
line and exit status 2 (see :mod:`.runtime`).
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from . import parameters
from .force_stream import clock_offset, DeliveryStats, ForceStream
from .parameters import parameter_for_key, ParamInfo, spec_data, SPEC_PARAMETERS
from .runtime import spin
from .value_checks import check_value
from .worker import (check_profile, end_pool, make_pool, outcome,
                     run_design, summary)
from .. import interface
from ..design.errors import cut, SpecError
from ..design.force_profile import Profile
from ..design.spec import spec_from_dict

NODE_PARAMETERS = (
    ParamInfo('profile_file', '', 'string',
              'CSV written by shaper-design to serve instead of designing'),
    ParamInfo('publish_rate', 500.0, 'double', 'force publishing rate (Hz)',
              1.0, 10000.0),
    ParamInfo('autostart', False, 'bool',
              'start a maneuver as soon as the first profile is ready'),
    ParamInfo('command_topic', '', 'string',
              'also publish the force there as Float64MultiArray [force] '
              '(e.g. /effort_controller/commands); empty: off',
              read_only=True),
    ParamInfo('stream_priority', 0, 'integer',
              'SCHED_FIFO priority of the force stream thread (1-99, where '
              'the system permits it); 0: normal scheduling', 0, 99,
              read_only=True),
)
SPEC_NAMES = tuple(p.name for p in SPEC_PARAMETERS)


class ShaperNode(Node):
    """Serve a designed force profile and redesign it on request."""

    def __init__(self, node_name: str = 'shaper', pool=None,
                 **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._lock = threading.RLock()
        self._destroyed = False
        self._declaring = True
        parameters.declare(self, SPEC_PARAMETERS + NODE_PARAMETERS)
        self._declaring = False
        try:
            self._check_startup()
        except BaseException:
            super().destroy_node()
            raise
        self.add_pre_set_parameters_callback(parameters.coerce_numbers(self))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._applied)

        self._force_pub = self.create_publisher(Float64, interface.FORCE,
                                                interface.STREAM)
        self._profile_pub = self.create_publisher(
            Float64MultiArray, interface.PROFILE, interface.LATCHED)
        self._report_pub = self.create_publisher(
            DiagnosticStatus, interface.DESIGN_REPORT, interface.LATCHED)
        self._event_pub = self.create_publisher(
            String, interface.EVENTS_TOPIC, interface.EVENTS)
        self._state_pub = self.create_publisher(
            String, interface.STATE, interface.LATCHED)
        self._planned_pub = self.create_publisher(
            JointTrajectory, interface.PLANNED_MOTION, interface.LATCHED)

        # profile in service, profile waiting for the next start
        self._profile: Profile | None = None
        self._values: list[float] = []
        self._pending: tuple[Profile, dict] | None = None
        self._profile_id = 0
        self._maneuver = 0
        self._running = False
        self._designing = False

        self._own_pool = pool is None
        self._pool = pool or make_pool()
        self._command_pub = None
        command_topic = str(self.get_parameter('command_topic').value)
        if command_topic:
            self._command_pub = self.create_publisher(
                Float64MultiArray, command_topic, interface.STREAM)
        self._stream = ForceStream(
            float(self.get_parameter('publish_rate').value),
            self._send_force, self._completed, alive=self.context.ok,
            on_error=lambda exc: self.get_logger().error(cut(
                f'force tick failed: {type(exc).__name__}: {exc}', 300)),
            priority=int(self.get_parameter('stream_priority').value))
        self._stream.start()
        if self._stream.priority_note:
            self.get_logger().info(
                f'force stream: {self._stream.priority_note}')
        # The force stream has a thread of its own (see rclpy_compat).  The
        # redesign is a coroutine that waits for the worker process, in a
        # callback group of its own (a pending coroutine holds its group),
        # and a guard condition wakes the executor when the design is done.
        self._wake = self.create_guard_condition(lambda: None)
        self.create_service(Trigger, interface.REDESIGN, self._on_redesign,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_service(Trigger, interface.START, self._on_start)
        self.create_service(Trigger, interface.STOP, self._on_stop)
        self._designing = True          # the initial design
        self._publish_state()
        self._initial = threading.Thread(target=self._run_initial,
                                         name='initial-design', daemon=True)
        self._initial.start()

    # -- parameters -----------------------------------------------------
    def spec_parameters(self) -> dict:
        """Return the spec parameters' current values."""
        return parameters.values(self, SPEC_NAMES)

    def _check_startup(self) -> None:
        """Check the start-up values as a set would (SpecError: exit 2)."""
        values = self.spec_parameters()
        for name, value in values.items():
            check_value(name, value)
        check_value('use_sim_time', self.get_parameter('use_sim_time').value)
        profile_file = str(self.get_parameter('profile_file').value)
        if profile_file:
            check_profile(profile_file)
        spec_from_dict(spec_data(values, self.get_name()))

    def _validate(self, params: list) -> object:
        if self._declaring:
            return parameters.accept()
        try:
            return self._check_set(
                {p.name: parameters.parameter_value(p.value) for p in params})
        except SpecError as exc:
            return parameters.reject(str(exc))
        except Exception as exc:  # noqa: B902 - a set must never crash us
            return parameters.reject(f'{type(exc).__name__}: {exc}')

    def _check_set(self, changed: dict) -> object:
        # each value on its own first: type, enum, range, length
        for name, value in changed.items():
            check_value(name, value)
            if name == 'profile_file' and value:
                check_profile(value)
        candidate = self.spec_parameters()
        candidate.update({k: v for k, v in changed.items()
                          if k in SPEC_NAMES})
        try:
            spec_from_dict(spec_data(candidate, self.get_name()))
        except SpecError as exc:
            key = parameter_for_key(exc.key)
            if any(n == key or n.startswith(key + '.') or key.startswith(n)
                   for n in changed):
                raise
            # the value itself is fine; another parameter has to follow
            # (e.g. move.from after a change of plant.masses)
            self.get_logger().warning(cut(
                f'accepted {sorted(changed)}, but the spec is not '
                f'consistent yet: {exc}; set the related parameters before '
                '~/redesign', 400))
        return parameters.accept()

    def _applied(self, params: list) -> None:
        for p in params:
            if p.name == 'publish_rate':
                self._stream.set_rate(float(p.value))

    # -- publishing -------------------------------------------------------
    def _send_force(self, value: float) -> None:
        """Publish one force (from the stream, under its lock)."""
        self._force_pub.publish(Float64(data=value))
        if self._command_pub is not None:
            self._command_pub.publish(Float64MultiArray(data=[value]))

    def _completed(self, maneuver: int, stats: DeliveryStats) -> None:
        """Take the end of a maneuver's profile (from the stream)."""
        with self._lock:
            if maneuver != self._maneuver or not self._running:
                return                  # stopped meanwhile
            self._running = False
            self._event('complete', delivery=stats.to_dict())
            self._install_pending()
        self.get_logger().info(f'maneuver {maneuver} complete: {stats}')

    def _event(self, kind: str, **extra) -> None:
        data = {'event': kind, 'maneuver': self._maneuver,
                'profile': self._profile_id,
                'stamp': self.get_clock().now().nanoseconds * 1e-9, **extra}
        self._event_pub.publish(interface.encode_json(data))
        self._publish_state()

    def _publish_state(self) -> None:
        """Publish the latched ``~/state`` (at every change of it)."""
        with self._lock:
            tf = None if self._profile is None else self._profile.final_time
            self._state_pub.publish(interface.encode_state(
                self._running, self._maneuver, self._profile_id, tf,
                self._designing, self.get_clock().now().nanoseconds * 1e-9))

    def _install(self, profile: Profile, report: dict, planned) -> None:
        """Put a profile in service and publish it (lock held)."""
        self._profile = profile
        self._values = [float(v) for v in profile.values]
        self._profile_id += 1
        self._profile_pub.publish(interface.encode_profile(profile))
        self._planned_pub.publish(planned)
        self._report_pub.publish(interface.encode_report(
            report, self.get_name(), self._profile_id))
        self._event('profile', final_time=profile.final_time,
                    method=report.get('method'))

    def _install_pending(self) -> None:
        if self._pending is not None:
            self._install(*self._pending)
            self._pending = None

    # -- design -----------------------------------------------------------------
    def _submit(self):
        """
        Submit a design of the current parameters to the worker process.

        Returns
        -------
        concurrent.futures.Future or dict
            The pending design, or a failure (bad spec, no worker).

        """
        try:
            data = spec_data(self.spec_parameters(), self.get_name())
            spec_from_dict(data)
        except SpecError as exc:
            return {'ok': False, 'status': 'bad_spec', 'message': str(exc)}
        profile_file = str(self.get_parameter('profile_file').value)
        for attempt in (1, 2):
            try:
                return self._pool.submit(run_design, data, profile_file)
            except (BrokenProcessPool, RuntimeError) as exc:
                # a broken or shut-down executor handed to us: use our own
                if self._destroyed or attempt == 2:
                    return {'ok': False, 'status': 'error',
                            'message': f'no design worker ({exc})'}
                self._replace_pool()

    def _replace_pool(self) -> None:
        old, self._pool = self._pool, make_pool()
        if self._own_pool:
            end_pool(old)
        self._own_pool = True

    def _accept_result(self, out: dict) -> str:
        """Install or queue a successful design; return the news."""
        p = out['profile']
        profile = Profile(p['sample_time'], p['values'])
        report = out['report']
        # built here, not under the lock: the force stream may wait for it
        planned = interface.planned_motion_message(profile, report['spec'])
        with self._lock:
            if self._destroyed:
                return 'designed; the node is shutting down'
            if self._running:
                self._pending = (profile, report, planned)
                return ('designed; takes effect at the next ~/start (a '
                        'maneuver is running)')
            self._pending = None
            self._install(profile, report, planned)
        return 'designed; in service'

    def _finish(self, out: dict) -> tuple[bool, str]:
        """Take a design outcome: (success, message)."""
        if out.get('ok'):
            try:
                news = self._accept_result(out)
                return True, f'{summary(out["report"])}: {news}'
            except (SpecError, KeyError, TypeError, ValueError) as exc:
                out = {'status': 'error',
                       'message': f'bad design result: {exc}'}
        return False, cut(f'{out.get("status")}: {out.get("message")}; the '
                          'previous profile stays in service', 400)

    def _initial_design(self) -> None:
        # runs in its own thread: waiting here blocks nothing
        try:
            pending = self._submit()
            out = pending if isinstance(pending, dict) else \
                outcome(pending)
            if self._destroyed:
                return                  # shut down while designing
            ok, message = self._finish(out)
        finally:
            with self._lock:
                self._designing = False
                self._publish_state()
        if not ok:
            self.get_logger().error(cut(
                f'initial design failed: {message}; no profile in service '
                'until a ~/redesign succeeds', 400))
            return
        self.get_logger().info(f'initial design: {message}')
        if self.get_parameter('autostart').value:
            ok, message = self.start()
            self.get_logger().info(message)

    def _run_initial(self) -> None:
        try:
            self._initial_design()
        except Exception as exc:  # noqa: B902 - one line, never a traceback
            if not self._destroyed and self.context.ok():
                self.get_logger().error(cut(
                    f'initial design: {type(exc).__name__}: {exc}', 300))

    async def _on_redesign(self, request, response):
        # A coroutine: the executor keeps running the timer and the other
        # services while the worker process designs.
        with self._lock:
            if self._designing or self._destroyed:
                response.success = False
                response.message = ('a design is already running (the '
                                    'initial design or another redesign)'
                                    if not self._destroyed
                                    else 'shutting down')
                return response
            self._designing = True
            self._publish_state()
        t0 = time.perf_counter()
        try:
            pending = self._submit()
            if isinstance(pending, dict):
                out = pending
            else:
                done = Future()

                def finished(cf) -> None:
                    done.set_result(cf)
                    self._wake.trigger()
                pending.add_done_callback(finished)
                out = outcome(await done)
            response.success, response.message = self._finish(out)
        except Exception as exc:  # noqa: B902 - answered, never raised
            response.success = False
            response.message = cut(f'error: {type(exc).__name__}: {exc}; '
                                   'the previous profile stays in service',
                                   400)
        finally:
            with self._lock:
                self._designing = False
                self._publish_state()
        if response.success:
            response.message += f' ({time.perf_counter() - t0:.2f} s)'
            self.get_logger().info(f'redesign: {response.message}')
        else:
            self.get_logger().warning(f'redesign failed: {response.message}')
        return response

    # -- maneuvers ------------------------------------------------------------
    def start(self) -> tuple[bool, str]:
        """Start a maneuver with the profile in service."""
        with self._lock:
            if self._running:
                return False, ('a maneuver is running; call ~/stop first or '
                               'wait for it to complete')
            self._install_pending()
            if self._profile is None:
                return False, ('no profile in service (the design failed or '
                               'is still running)')
            self._maneuver += 1
            self._running = True
            tf = self._profile.final_time
            # stamped with the maneuver's start (its first force's
            # deadline, a moment ahead), on the node's clock: the clocks
            # are read before the stream thread wakes to send that force
            offset = clock_offset(
                lambda: self.get_clock().now().nanoseconds * 1e-9)
            start = self._stream.begin(self._values,
                                       self._profile.sample_time,
                                       self._maneuver)
            self._event('start', final_time=tf, stamp=start + offset)
        return True, interface.started(self._maneuver, tf)

    def stop(self) -> tuple[bool, str]:
        """Abort the maneuver: the force goes to zero now."""
        with self._lock:
            was = self._running
            self._running = False
            elapsed = self._stream.abort()      # zero, sent now
            if was:
                self._event('stop', elapsed=elapsed or 0.0)
        return True, (f'maneuver {self._maneuver} stopped' if was
                      else 'idle; force is zero')

    def _on_start(self, request, response):
        response.success, response.message = self.start()
        return response

    def _on_stop(self, request, response):
        response.success, response.message = self.stop()
        return response

    @property
    def running(self) -> bool:
        """Return whether a maneuver is running."""
        with self._lock:
            return self._running

    @property
    def designing(self) -> bool:
        """Return whether a design (the initial one or a redesign) is running."""
        with self._lock:
            return self._designing

    @property
    def worker(self):
        """Return the design executor (a DesignWorker unless one was given)."""
        return self._pool

    @property
    def profile(self) -> Profile | None:
        """Return the profile in service."""
        with self._lock:
            return self._profile

    def destroy_node(self) -> None:
        """Stop the force stream and the worker process too (no waiting)."""
        with self._lock:
            if self._destroyed:
                return
            self._destroyed = True
        self._stream.stop()
        if self._own_pool:
            end_pool(self._pool)
        super().destroy_node()


def main(args=None) -> int:
    """Run the shaper node (``ros2 run shaper_ros shaper_node``)."""
    return spin(ShaperNode, args, 'shaper_node')


if __name__ == '__main__':
    raise SystemExit(main())
