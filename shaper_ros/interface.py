"""
The ROS interface of shaper_ros: names, QoS profiles and message codecs.

Every topic and service name the nodes offer, the QoS they offer them
with, and the encoding and decoding of the messages that carry more than
a number (the profile, the design report, the JSON strings) live here, so
that the nodes, the command-line tools, the analysis and the tests agree
on them by construction.

rclpy and the message packages are imported inside the functions that need
them, and the QoS profiles are built on first use (module ``__getattr__``),
so that the analysis of a bag, which decodes with mcap_ros2 and has no
rclpy, can use the decoders: these only read ``data``, ``layout.dim``,
``values`` (``key``/``value``) of whatever message object they are given.
"""

from __future__ import annotations

import array
import importlib
import json
import math
from typing import Any, Mapping, Sequence

import numpy as np

from .design.evaluate import planned_motion
from .design.force_profile import Profile
from .design.spec import spec_from_dict

#: Default node names (``-r __node:=...`` renames them).
SHAPER = 'shaper'
PLANT_SIMULATOR = 'plant_simulator'

# Topics.  ``~/`` names are private to the node that offers them.
FORCE = 'force'
JOINT_STATES = 'joint_states'
DEFLECTION = 'deflection'
PROFILE = '~/profile'
DESIGN_REPORT = '~/design_report'
EVENTS_TOPIC = '~/events'
STATE = '~/state'
PLANNED_MOTION = '~/planned_motion'
PLANT = '~/plant'

# Services (std_srvs/srv/Trigger).
REDESIGN = '~/redesign'
START = '~/start'
STOP = '~/stop'
RESET = '~/reset'

#: Layout labels of the profile message: rows, then samples (no comma, so
#: that ``ros2 topic echo --csv`` keeps one column per value).
PROFILE_LABELS = ('time_s|force_N', 'sample')
#: Design report fields published as their own key/value pairs.
REPORT_KEYS = ('method', 'status', 'final_time', 'sample_time', 'intervals',
               'max_output', 'residual_energy', 'solve_seconds', 'name')
#: Key of the whole design report (JSON) in the report message.
REPORT_JSON = 'report_json'
#: Keys of the shaper's state message, in order.
STATE_KEYS = ('state', 'maneuver', 'profile', 'final_time', 'designing',
              'stamp')


def absolute(name: str, node: str = SHAPER) -> str:
    """
    Return the absolute name of a topic or service in the root namespace.

    Parameters
    ----------
    name : str
        A name of this module: ``~/profile`` is private to ``node``,
        ``force`` is global.
    node : str
        The node offering a private name.

    Returns
    -------
    str
        ``/shaper/profile``, ``/force``, ...

    """
    if name.startswith('~/'):
        return f'/{node}/{name[2:]}'
    return name if name.startswith('/') else '/' + name


#: Every topic the nodes publish, under the default node names.
TOPICS = (absolute(FORCE), absolute(JOINT_STATES), absolute(DEFLECTION),
          absolute(PROFILE), absolute(DESIGN_REPORT), absolute(EVENTS_TOPIC),
          absolute(STATE), absolute(PLANT, PLANT_SIMULATOR))


def _qos_profiles() -> dict:
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                           ReliabilityPolicy)

    def reliable(depth: int, durability) -> QoSProfile:
        return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=durability)
    return {
        # the profile, the design report, the plant: late joiners get the
        # last one
        'LATCHED': reliable(1, DurabilityPolicy.TRANSIENT_LOCAL),
        # commands and states: a queue of 1000 so that a reader stalled for
        # a second at 1 kHz loses nothing (the simulator applies every
        # force at its send time, so each one matters; 100 was seen to
        # overflow on a loaded 2-core machine)
        'STREAM': reliable(1000, DurabilityPolicy.VOLATILE),
        # maneuver events: none lost in a burst
        'EVENTS': reliable(50, DurabilityPolicy.VOLATILE),
    }


_QOS: dict = {}


def __getattr__(name: str) -> Any:
    """Build the QoS profiles ``LATCHED``, ``STREAM``, ``EVENTS`` on use."""
    if name in ('LATCHED', 'STREAM', 'EVENTS'):
        if not _QOS:
            _QOS.update(_qos_profiles())
        return _QOS[name]
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def message_class(type_name: str) -> type:
    """Return the Python class of ``pkg/msg/Type`` (imports ``pkg.msg``)."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


# ------------------------------------------------------------------ profile


def encode_profile(profile: Profile) -> Any:
    """
    Return the profile message: a 2 x (N + 1) Float64MultiArray.

    Row 0 holds the times k Ts (s), row 1 the force held from each time to
    the next (N), the last one 0 at N Ts.
    """
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    n = profile.intervals + 1
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=PROFILE_LABELS[0], size=2, stride=2 * n),
        MultiArrayDimension(label=PROFILE_LABELS[1], size=n, stride=n)]
    times = [k * profile.sample_time for k in range(n)]
    msg.data = times + [float(v) for v in profile.values] + [0.0]
    return msg


def decode_profile(msg: Any) -> Profile:
    """Return the Profile of a profile message (rclpy or mcap_ros2)."""
    n = msg.layout.dim[1].size
    data = np.array(msg.data, dtype=float).reshape(2, n)
    return Profile(float(data[0, 1] - data[0, 0]), data[1, :-1])


# ------------------------------------------------------------ design report


def _text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else 'nan'
    return '' if value is None else str(value)


def encode_report(report: Mapping[str, Any], node_name: str,
                  profile_id: int) -> Any:
    """
    Return the design report message (diagnostic_msgs/DiagnosticStatus).

    Parameters
    ----------
    report : mapping
        The design report (as ``shaper-design --json`` prints it).
    node_name : str
        Name of the publishing node (the status is ``NODE: design``).
    profile_id : int
        Number of the profile the report belongs to.

    Returns
    -------
    diagnostic_msgs.msg.DiagnosticStatus
        :data:`REPORT_KEYS` as text, ``profile_id``, and the whole report
        as JSON under :data:`REPORT_JSON`.

    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    msg = DiagnosticStatus(level=DiagnosticStatus.OK,
                           name=f'{node_name}: design',
                           message=str(report.get('message', '')))
    msg.values = [KeyValue(key=k, value=_text(report.get(k)))
                  for k in REPORT_KEYS]
    msg.values.append(KeyValue(key='profile_id', value=str(profile_id)))
    msg.values.append(KeyValue(key=REPORT_JSON,
                               value=json.dumps(report, default=str)))
    return msg


def decode_report(msg: Any) -> dict:
    """Return the whole design report of a report message ({} if none)."""
    values = {kv.key: kv.value for kv in msg.values}
    return json.loads(values.get(REPORT_JSON, '{}'))


# ------------------------------------------------------ events and the plant


def encode_json(data: Mapping[str, Any]) -> Any:
    """Return a std_msgs/String carrying ``data`` as JSON (events, plant)."""
    from std_msgs.msg import String
    return String(data=json.dumps(data))


def decode_json(msg: Any) -> Any:
    """Return the data of a JSON std_msgs/String (events, plant)."""
    return json.loads(msg.data)


def started(maneuver: int, final_time: float) -> str:
    """Return the ``~/start`` response message of a started maneuver."""
    return f'maneuver {maneuver} started: {final_time:.6g} s'


def parse_started(message: str) -> tuple[int, float]:
    """Return (maneuver, final time) of a :func:`started` message."""
    head, tail = message.rsplit(':', 1)
    return int(head.split()[1]), float(tail.split()[0])


def reset_done(rest: Sequence[float], received: int, rejected: int,
               non_finite: int, too_large: int, max_force: float,
               skipped: int, clamped: int, resets: int) -> str:
    """Return the simulator's ``~/reset`` response message: its tallies."""
    return (f'at rest at {list(rest)}; since the last reset {received} '
            f'force(s) integrated, {rejected} force(s) rejected '
            f'({non_finite} non-finite, {too_large} beyond max_force '
            f'{max_force:g} N), {skipped} sequence gap(s), {clamped} stamped '
            f'too far back, {resets} state reset(s)')


def parse_reset_integrated(message: str) -> int:
    """
    Return the forces integrated in a :func:`reset_done` message.

    0 when the message holds no such tally (another reply, or cut short).
    """
    head, found, _ = message.partition(' force(s) integrated')
    last = head.rsplit(' ', 1)[-1]
    return int(last) if found and last.isdigit() else 0


# ------------------------------------------------- shaper state for late joiners


def encode_state(running: bool, maneuver: int, profile: int,
                 final_time: float | None, designing: bool,
                 stamp: float) -> Any:
    """
    Return the shaper's state message (std_msgs/String, JSON, latched).

    Parameters
    ----------
    running : bool
        Whether a maneuver is running (``state`` ``running``, else
        ``idle``).
    maneuver : int
        Number of the last maneuver started (0: none yet).
    profile : int
        Number of the profile in service (0: none yet).
    final_time : float or None
        Final time of the profile in service (s); None without one.
    designing : bool
        Whether a design (the initial one or a redesign) is running.
    stamp : float
        Time of the change (s, the node's clock).

    Returns
    -------
    std_msgs.msg.String
        JSON with the keys :data:`STATE_KEYS`.

    """
    return encode_json({
        'state': 'running' if running else 'idle',
        'maneuver': int(maneuver), 'profile': int(profile),
        'final_time': None if final_time is None else float(final_time),
        'designing': bool(designing), 'stamp': float(stamp)})


def decode_state(msg: Any) -> dict:
    """
    Return the data of a state message.

    Raises
    ------
    ValueError
        If the message lacks a key of :data:`STATE_KEYS` or its ``state``
        is neither ``idle`` nor ``running``.

    """
    data = decode_json(msg)
    missing = [k for k in STATE_KEYS if not isinstance(data, dict)
               or k not in data]
    if missing or data['state'] not in ('idle', 'running'):
        raise ValueError(f'not a shaper state message: {msg.data[:200]!r}')
    return data


# ------------------------------------------------------------ planned motion


def encode_planned_motion(times: Any, positions: Any, velocities: Any,
                          names: Any) -> Any:
    """
    Return the planned motion as a trajectory_msgs/JointTrajectory.

    One point per time, positions and velocities of every joint (mass);
    accelerations and efforts are left empty, and the header stamp is zero
    (a plan, not a command: ``time_from_start`` counts from ``~/start``).

    Parameters
    ----------
    times : array_like, shape (K,)
        Times from the start of the maneuver (s), >= 0.
    positions, velocities : array_like, shape (K, n)
        Of each mass (m, m/s).
    names : sequence of str, length n
        Joint names (the simulator's ``joint_states`` names).

    Returns
    -------
    trajectory_msgs.msg.JointTrajectory

    """
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    ns = np.round(np.asarray(times, float) * 1e9).astype(np.int64).tolist()
    pos = np.asarray(positions, float).tolist()
    vel = np.asarray(velocities, float).tolist()
    msg = JointTrajectory(joint_names=[str(n) for n in names])
    # array.array: the message setters take it without checking each value
    msg.points = [JointTrajectoryPoint(
        positions=array.array('d', p), velocities=array.array('d', v),
        time_from_start=Duration(sec=t // 10 ** 9, nanosec=t % 10 ** 9))
        for t, p, v in zip(ns, pos, vel)]
    return msg


def planned_motion_message(profile: Profile,
                           spec_data: Mapping[str, Any]) -> Any:
    """
    Return the planned motion message of a profile designed for a spec.

    The nominal plant of the spec (plain data, ``spec_from_dict``) at rest
    at ``move.from``, under ``profile``, at every sample boundary k Ts
    (:func:`~shaper_ros.design.evaluate.planned_motion`); joints named as
    the simulator names them (the plant's mass names).
    """
    spec = spec_from_dict(spec_data)
    times, positions, velocities = planned_motion(spec, profile)
    return encode_planned_motion(times, positions, velocities,
                                 spec.plant.mass_names)


def decode_planned_motion(msg: Any) -> tuple[np.ndarray, np.ndarray,
                                             np.ndarray, list[str]]:
    """
    Return (times, positions, velocities, names) of a planned motion.

    Times in s, shape (K,); positions and velocities shape (K, n).
    """
    points = list(msg.points)
    n = len(msg.joint_names)
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec
                      * 1e-9 for p in points], dtype=float)
    pos = np.array([list(p.positions) for p in points],
                   dtype=float).reshape(len(points), n)
    vel = np.array([list(p.velocities) for p in points],
                   dtype=float).reshape(len(points), n)
    return times, pos, vel, list(msg.joint_names)
