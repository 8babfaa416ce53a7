"""
The plant simulator node: integrates the oscillator under the force.

Subscribes ``force`` (std_msgs/Float64) and integrates the linear plant
exactly: between force events the state is propagated with the matrix
exponential of the plant under the force in effect, so the result does not
depend on a physics step.  A force takes effect at its source timestamp (the
publisher's send time, from the middleware), so transport latency does not
shift the response; a message that arrives after the state was propagated
past its send time is applied exactly by superposition.

Publishes at ``publish_rate``: ``joint_states`` (sensor_msgs/JointState,
one joint per mass: position (m), velocity (m/s), effort = force on that
mass (N)) and ``deflection`` (std_msgs/Float64, the output ``output . x``),
and ``~/plant`` (std_msgs/String, latched): the simulated plant as JSON
(parameters, values, output row), so recordings know which plant ran.

A force that is not finite or beyond ``max_force`` is rejected and
counted, never integrated; a force never acts before the last reset nor
more than ``command_timeout`` before it arrived (see :mod:`.force_input`);
the state is checked after every update and reset (error) should it ever
leave the finite range.  A force acts for ``command_timeout`` seconds from
its (send) time unless a later one comes; then the force drops to zero
(warning).  Service ``~/reset`` (std_srvs/Trigger)
returns the plant to rest at ``initial_position`` and reports the forces
integrated, rejected and lost since the last reset.
"""

from __future__ import annotations

import math
import threading
from typing import Sequence

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from . import parameters
from .force_input import (APPLIED, CLAMPED, ForceIntegrator, MAX_STATE,
                          NON_FINITE, SequenceGaps)
from .parameters import ParamInfo, plant_data, PLANT_PARAMETERS
from .periodic import run_at
from .rclpy_compat import PolledGroup, take_all
from .runtime import spin
from .value_checks import check_value
from .. import interface
from ..design.discrete import Propagator
from ..design.errors import cut, SpecError
from ..design.spec import plant_from_data

SIM_PARAMETERS = (
    ParamInfo('output', [], 'double_array',
              'published deflection row over [positions, velocities]; '
              'empty: x1 - x2'),
    ParamInfo('initial_position', [], 'double_array',
              'rest position at start and after ~/reset (m); empty: 0'),
    ParamInfo('publish_rate', 500.0, 'double', 'state publishing rate (Hz)',
              1.0, 10000.0),
    ParamInfo('command_timeout', 0.5, 'double',
              'seconds without force before it drops to zero', 1e-3, 1e6),
    ParamInfo('use_source_timestamps', True, 'bool',
              'apply a force at its send time (else at reception)'),
    ParamInfo('max_force', 1e6, 'double',
              'largest |force| integrated (N); beyond it a force is rejected',
              1e-9, 1e12),
)
PLANT_NAMES = tuple(p.name for p in PLANT_PARAMETERS)
MODEL_NAMES = PLANT_NAMES + ('output', 'initial_position')
CHECKED_NAMES = MODEL_NAMES + ('max_force', 'use_sim_time')


def finite(values: Sequence[float]) -> bool:
    """Return whether all values are finite numbers."""
    return all(isinstance(v, (int, float)) and math.isfinite(v)
               for v in values)


def build_plant(values: dict):
    """
    Return the Plant of the plant.* parameter values.

    Raises
    ------
    SpecError
        If the values are bad, or the plant's exact steps are not finite.

    """
    plant = plant_from_data(plant_data(values))
    propagator = Propagator(*plant.state_space())
    for dt in (1e-4, 1.0):
        G, H = propagator.step(dt)
        if not (np.all(np.isfinite(G)) and np.all(np.isfinite(H))):
            raise SpecError('plant', 'a plant whose exact steps are finite',
                            plant.values())
    return plant


class PlantSimulator(Node):
    """
    Exact simulation of a linear mass-spring-damper plant.

    Attributes
    ----------
    received : int
        Forces integrated since the last reset.
    rejected : int
        Forces rejected since the last reset (non-finite or beyond
        ``max_force``).
    skipped : int
        Sequence gaps (lost forces), counted per publisher.

    """

    def __init__(self, node_name: str = 'plant_simulator', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._lock = threading.RLock()
        self._declaring = True
        parameters.declare(self, PLANT_PARAMETERS + SIM_PARAMETERS)
        self._declaring = False
        # the start-up values (overrides, params file) pass the same checks
        # as a later set; a SpecError here makes the program exit 2
        try:
            current = parameters.values(self, CHECKED_NAMES)
            for name, value in current.items():
                check_value(name, value)
            plant, self._row, self._x0 = self._model(current)
        except BaseException:
            super().destroy_node()
            raise
        self.add_pre_set_parameters_callback(parameters.coerce_numbers(self))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._applied)

        self._plant = plant
        self._settings()
        self.received = self.rejected = self.skipped = 0
        self._non_finite = self._too_large = self._clamped = 0
        self._resets_seen = 0
        self._gaps = SequenceGaps()
        self._sim = ForceIntegrator(Propagator(*plant.state_space()),
                                    self._x0, self._clock_ns(),
                                    self._max_force, self._timeout_ns)
        self._last_cmd = self._sim.t
        self._timed_out = False

        self._joint_pub = self.create_publisher(
            JointState, interface.JOINT_STATES, interface.STREAM)
        self._defl_pub = self.create_publisher(
            Float64, interface.DEFLECTION, interface.STREAM)
        self._plant_pub = self.create_publisher(String, interface.PLANT,
                                                interface.LATCHED)
        self._publish_plant()
        # forces are taken by the state thread (see rclpy_compat); each is
        # applied at its send stamp, so taking it at the next tick changes
        # nothing in the integration
        self._force_sub = self.create_subscription(
            Float64, interface.FORCE, self._on_force, interface.STREAM,
            callback_group=PolledGroup())
        self.create_service(Trigger, interface.RESET, self._on_reset)
        self._timer = None
        self._make_timer()

    # -- parameters -----------------------------------------------------------
    def _param(self, name: str):
        return parameters.parameter_value(self.get_parameter(name).value)

    @staticmethod
    def _output_row(plant, row) -> np.ndarray:
        r = plant.state_dim
        if not row:
            out = np.zeros(r)
            if plant.n >= 2:
                out[0], out[1] = 1.0, -1.0
            else:
                out[0] = 1.0
            return out
        if len(row) != r or not finite(row):
            raise SpecError('output', f'{r} finite numbers (positions then '
                            'velocities) or empty', row)
        return np.array(row, float)

    @staticmethod
    def _initial(plant, position) -> np.ndarray:
        n = plant.n
        if not position:
            return np.zeros(2 * n)
        if len(position) != n or not finite(position):
            raise SpecError('initial_position', f'{n} finite numbers or '
                            'empty', position)
        if not plant.is_rest(np.array(position, float)):
            raise SpecError('initial_position', 'a rest position (springs '
                            'unstretched)', position)
        return np.concatenate([np.array(position, float), np.zeros(n)])

    def _model(self, values: dict):
        """Return (plant, output row, rest state) of parameter values."""
        plant = build_plant({k: values[k] for k in PLANT_NAMES})
        return (plant, self._output_row(plant, values['output']),
                self._initial(plant, values['initial_position']))

    def _validate(self, params: list):
        if self._declaring:
            return parameters.accept()
        try:
            changed = {p.name: parameters.parameter_value(p.value)
                       for p in params}
            for name, value in changed.items():
                check_value(name, value)
            if set(changed) & set(MODEL_NAMES):
                current = parameters.values(self, MODEL_NAMES)
                current.update(changed)
                self._model(current)
        except SpecError as exc:
            return parameters.reject(str(exc))
        except Exception as exc:  # noqa: B902 - a set must never crash us
            return parameters.reject(f'{type(exc).__name__}: {exc}')
        return parameters.accept()

    def _applied(self, params: list) -> None:
        try:
            self._apply({p.name for p in params})
        except Exception as exc:  # noqa: B902 - a set must never crash us
            self.get_logger().error(cut(
                f'applying {sorted(p.name for p in params)} failed: '
                f'{type(exc).__name__}: {exc}', 300))

    def _apply(self, names: set) -> None:
        self._settings()
        if names & set(MODEL_NAMES):
            plant, row, x0 = self._model(parameters.values(self,
                                                           MODEL_NAMES))
            with self._lock:
                same = plant.n == self._plant.n
                now = self._clock_ns()
                self._plant, self._row, self._x0 = plant, row, x0
                self._sim.set_model(Propagator(*plant.state_space()), x0,
                                    now)
                if not same:
                    self._sim.reset(x0, now)
            self.get_logger().info(cut(
                f'plant parameters changed: {plant.values()}'
                + ('' if same else '; state reset (new size)'), 300))
            self._publish_plant()
        with self._lock:
            self._sim.max_force = self._max_force
            self._sim.horizon_ns = self._timeout_ns
        if 'publish_rate' in names:
            self._make_timer()

    def _settings(self) -> None:
        # read per message and per tick: cached, not fetched each time
        self._use_source = bool(
            self.get_parameter('use_source_timestamps').value)
        self._timeout_ns = int(
            float(self.get_parameter('command_timeout').value) * 1e9)
        self._max_force = float(self.get_parameter('max_force').value)

    def _publish_plant(self) -> None:
        """Publish the simulated plant (latched), so a recording knows it."""
        with self._lock:
            data = {'plant': plant_data(parameters.values(self,
                                                          PLANT_NAMES)),
                    'values': self._plant.values(),
                    'output': self._row.tolist(),
                    'initial_position': self._x0[:self._plant.n].tolist()}
        self._plant_pub.publish(interface.encode_json(data))

    def _make_timer(self) -> None:
        self._timer = run_at(
            self._timer, float(self.get_parameter('publish_rate').value),
            self._tick, 'states', alive=self.context.ok,
            on_error=lambda exc: self.get_logger().error(cut(
                f'state tick failed: {type(exc).__name__}: {exc}', 300)))

    # -- integration ------------------------------------------------------------
    def _clock_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_force(self, msg: Float64, info) -> None:
        value = msg.data
        now = self._clock_ns()
        if not isinstance(info, dict):
            info = {}
        stamp = now
        src = info.get('source_timestamp')
        if self._use_source and isinstance(src, int) and src > 0:
            stamp = src
        with self._lock:
            self.skipped += self._gaps.add(
                info.get('publication_sequence_number'))
            outcome, ok = self._sim.apply(value, stamp, now)
            if outcome in (APPLIED, CLAMPED):
                self.received += 1
                # the timeout counts from the time the force acts from:
                # it acts for command_timeout whatever the latency, also
                # when it was sent before a drop it arrived after
                applied = self._sim.applied_stamp
                if self._timed_out and self._sim.dropped_at is not None \
                        and self._last_cmd < applied < self._sim.dropped_at:
                    ok = self._sim.undo_drop() and ok
                self._last_cmd = max(self._last_cmd, applied)
                back = self._timed_out
                self._timed_out = False
                if outcome == CLAMPED:
                    self._clamped += 1
            else:
                self.rejected += 1
                if outcome == NON_FINITE:
                    self._non_finite += 1
                else:
                    self._too_large += 1
            count, limit = self.rejected, self._sim.max_force
        log = self.get_logger()
        if outcome == NON_FINITE:
            log.warning(f'rejected non-finite force {value!r} ({count} '
                        'rejected so far); holding the previous force',
                        throttle_duration_sec=1.0)
        elif outcome not in (APPLIED, CLAMPED):
            log.warning(f'rejected force {value:g} N beyond max_force '
                        f'{limit:g} N ({count} rejected so far); holding '
                        'the previous force', throttle_duration_sec=1.0)
        else:
            if outcome == CLAMPED:
                log.warning(f'force stamped {(now - stamp) * 1e-9:.3g} s '
                            'before it arrived: applied no earlier than '
                            'the last reset or command_timeout back',
                            throttle_duration_sec=5.0)
            if back:
                log.info('force commands are back')
        if not ok:
            self._state_reset_error()

    def _state_reset_error(self) -> None:
        self.get_logger().error(
            f'the simulated state left the finite range (|x| > '
            f'{MAX_STATE:g}): reset to rest ({self._sim.state_resets} '
            'time(s) so far)', throttle_duration_sec=1.0)

    def _tick(self) -> None:
        for msg, info in take_all(self._force_sub):
            self._on_force(msg, info)
        now = self._clock_ns()
        warn = False
        with self._lock:
            resets = self._sim.state_resets
            deadline = self._last_cmd + self._timeout_ns
            if now > deadline and not self._timed_out:
                self._timed_out = True
                warn = self._sim.u != 0.0
                self._sim.drop(deadline)
            self._sim.propagate(now)
            x, u = self._sim.x.copy(), self._sim.u
            reset = self._sim.state_resets != resets
            plant, row = self._plant, self._row
        if reset:
            self._state_reset_error()
        if warn:
            self.get_logger().warning(
                f'no force for {self._timeout_ns * 1e-9:g} s: force set to '
                'zero')
        n = plant.n
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(now, 10 ** 9)
        js.name = list(plant.mass_names)
        js.position = x[:n].tolist()
        js.velocity = x[n:].tolist()
        js.effort = (plant.forcing * u).tolist()
        self._joint_pub.publish(js)
        self._defl_pub.publish(Float64(data=float(row @ x)))

    def _on_reset(self, request, response):
        with self._lock:
            counts = (self.received, self.rejected, self._non_finite,
                      self._too_large, self._clamped, self.skipped,
                      self._sim.state_resets)
            self.received = self.rejected = self.skipped = 0
            self._non_finite = self._too_large = self._clamped = 0
            self._sim.state_resets = 0
            self._timed_out = False
            now = self._clock_ns()
            self._sim.reset(self._x0, now)
            self._last_cmd = now
            limit = self._sim.max_force
            rest = self._x0[:self._plant.n].tolist()
        received, rejected, non_finite, too_large, clamped, skipped, \
            resets = counts
        response.success = True
        response.message = cut(interface.reset_done(
            rest, received, rejected, non_finite, too_large, limit, skipped,
            clamped, resets), 600)
        return response

    @property
    def state_resets(self) -> int:
        """Return how often the state was reset since the last ~/reset."""
        with self._lock:
            return self._sim.state_resets

    def destroy_node(self) -> None:
        """Stop the state stream too (once)."""
        timer, self._timer = self._timer, None
        if timer is not None:
            timer.stop()
        super().destroy_node()

    def state(self) -> tuple[float, np.ndarray, float]:
        """Return (time s, state, force) now, propagated."""
        with self._lock:
            self._sim.propagate(self._clock_ns())
            return self._sim.t * 1e-9, self._sim.x.copy(), self._sim.u


def main(args=None) -> int:
    """Run the plant simulator (``ros2 run shaper_ros plant_simulator``)."""
    return spin(PlantSimulator, args, 'plant_simulator')


if __name__ == '__main__':
    raise SystemExit(main())
