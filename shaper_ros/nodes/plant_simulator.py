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

A non-finite force is rejected and counted, never integrated.  With no
force for ``command_timeout`` seconds the force drops to zero (warning).
Service ``~/reset`` (std_srvs/Trigger) returns the plant to rest at
``initial_position``.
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
from .parameters import ParamInfo, plant_data, PLANT_PARAMETERS
from .periodic import run_at
from .rclpy_compat import PolledGroup, take_all
from .runtime import spin
from .. import interface
from ..design.discrete import Propagator
from ..design.errors import SpecError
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
)
PLANT_NAMES = tuple(p.name for p in PLANT_PARAMETERS)


def finite(values: Sequence[float]) -> bool:
    """Return whether all values are finite numbers."""
    return all(isinstance(v, (int, float)) and math.isfinite(v)
               for v in values)


def build_plant(values: dict):
    """Return the Plant of the plant.* parameter values (SpecError if bad)."""
    return plant_from_data(plant_data(values))


class PlantSimulator(Node):
    """Exact simulation of a linear mass-spring-damper plant."""

    def __init__(self, node_name: str = 'plant_simulator', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._lock = threading.RLock()
        self._declaring = True
        parameters.declare(self, PLANT_PARAMETERS + SIM_PARAMETERS)
        self._declaring = False
        self.add_pre_set_parameters_callback(parameters.coerce_numbers(self))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._applied)

        self._plant = build_plant(parameters.values(self, PLANT_NAMES))
        self._propagator = Propagator(*self._plant.state_space())
        self._settings()
        self._row = self._output_row(self._plant, self._param('output'))
        self._x0 = self._initial(self._plant,
                                 self._param('initial_position'))
        self.rejected = 0
        self.received = 0
        self.skipped = 0
        self._last_seq = None
        self._timed_out = False
        self._reset_state()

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

    def _validate(self, params: list):
        if self._declaring:
            return parameters.accept()
        changed = {p.name: parameters.parameter_value(p.value)
                   for p in params}
        current = parameters.values(self, PLANT_NAMES + ('output',
                                                         'initial_position'))
        current.update(changed)
        try:
            plant = build_plant({k: current[k] for k in PLANT_NAMES})
            self._output_row(plant, current['output'])
            self._initial(plant, current['initial_position'])
        except SpecError as exc:
            return parameters.reject(str(exc))
        return parameters.accept()

    def _applied(self, params: list) -> None:
        names = {p.name for p in params}
        if names & set(PLANT_NAMES + ('output', 'initial_position')):
            plant = build_plant(parameters.values(self, PLANT_NAMES))
            with self._lock:
                same = plant.n == self._plant.n
                self._propagate(self._clock_ns())
                self._plant = plant
                self._propagator = Propagator(*plant.state_space())
                self._row = self._output_row(plant, self._param('output'))
                self._x0 = self._initial(plant,
                                         self._param('initial_position'))
                if not same:
                    self._reset_state()
            self.get_logger().info(
                f'plant parameters changed: {plant.values()}'
                + ('' if same else '; state reset (new size)'))
            self._publish_plant()
        if 'publish_rate' in names:
            self._make_timer()
        self._settings()

    def _settings(self) -> None:
        # read per message and per tick: cached, not fetched each time
        self._use_source = bool(
            self.get_parameter('use_source_timestamps').value)
        self._timeout_ns = int(
            float(self.get_parameter('command_timeout').value) * 1e9)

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
            self._tick, 'states')

    # -- integration ------------------------------------------------------------
    def _clock_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _reset_state(self) -> None:
        with self._lock:
            self._x = self._x0.copy()
            self._u = 0.0
            self._t = self._clock_ns()
            self._last_cmd = self._t

    def _propagate(self, t_ns: int) -> None:
        """Advance the state to ``t_ns`` under the force in effect."""
        dt_ns = t_ns - self._t
        if dt_ns <= 0:
            return
        G, H = self._step(dt_ns)
        self._x = G @ self._x + H * self._u
        self._t = t_ns

    def _step(self, dt_ns: int):
        return self._propagator.step(dt_ns * 1e-9)

    def _on_force(self, msg: Float64, info) -> None:
        value = msg.data
        now = self._clock_ns()
        if not math.isfinite(value):
            with self._lock:
                self.rejected += 1
                count = self.rejected
            self.get_logger().warning(
                f'rejected non-finite force {value!r} ({count} so far); '
                'holding the previous force', throttle_duration_sec=1.0)
            return
        stamp = now
        if info is not None and self._use_source:
            src = info.get('source_timestamp') if isinstance(info, dict) \
                else getattr(info, 'source_timestamp', None)
            if src:
                stamp = min(int(src), now)
        seq = info.get('publication_sequence_number') \
            if isinstance(info, dict) else None
        with self._lock:
            self.received += 1
            if seq is not None and self._last_seq is not None and \
                    seq > self._last_seq + 1:
                # with one publisher on the topic this counts lost forces
                self.skipped += seq - self._last_seq - 1
            self._last_seq = seq
            if stamp >= self._t:
                self._propagate(stamp)
            else:
                # the state already went past the send time (a publishing
                # tick ran while the message was in flight): by linearity
                # the force change since then adds Gamma(t - stamp) du
                _, H = self._step(self._t - stamp)
                self._x = self._x + H * (float(value) - self._u)
            self._u = float(value)
            self._last_cmd = now
            if self._timed_out:
                self._timed_out = False
                self.get_logger().info('force commands are back')

    def _tick(self) -> None:
        for msg, info in take_all(self._force_sub):
            self._on_force(msg, info)
        now = self._clock_ns()
        warn = False
        with self._lock:
            deadline = self._last_cmd + self._timeout_ns
            if now > deadline and not self._timed_out:
                self._propagate(deadline)
                self._timed_out = True
                warn = self._u != 0.0
                self._u = 0.0
            self._propagate(now)
            x = self._x.copy()
            u = self._u
            plant = self._plant
            row = self._row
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
            rejected, received = self.rejected, self.received
            skipped = self.skipped
            self.rejected = 0
            self.received = 0
            self.skipped = 0
            self._timed_out = False
            self._reset_state()
        response.success = True
        response.message = (f'at rest at {self._x0[:self._plant.n].tolist()};'
                            f' since the last reset {received} force(s) '
                            f'integrated, {rejected} non-finite force(s) '
                            f'rejected, {skipped} sequence gap(s)')
        return response

    def destroy_node(self) -> None:
        """Stop the state stream too."""
        if self._timer is not None:
            self._timer.stop()
        super().destroy_node()

    def state(self) -> tuple[float, np.ndarray, float]:
        """Return (time s, state, force) now, propagated."""
        with self._lock:
            self._propagate(self._clock_ns())
            return self._t * 1e-9, self._x.copy(), self._u


def main(args=None) -> int:
    """Run the plant simulator (``ros2 run shaper_ros plant_simulator``)."""
    return spin(PlantSimulator, args)


if __name__ == '__main__':
    raise SystemExit(main())
