"""
QoS profiles as plain data, in rosbag2's representation.

A profile is a dict with the keys of :data:`QOS_KEYS`, in that order: policies as the names
metadata version 9 writes (``keep_last``, ``reliable``, ``transient_local``...), durations
as ``{'sec', 'nsec'}``.  :func:`qos_profile_yaml` gives the ``offered_qos_profiles`` string
of an MCAP channel; :func:`qos_from_yaml` and :func:`qos_from_list` read it back (also the
integer policies of metadata versions <= 8).  :func:`qos_to_dict` and :func:`dict_to_qos`
convert from and to rclpy's ``QoSProfile``; only :func:`dict_to_qos` imports rclpy, so
reading and analysing bags works without it.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import yaml

#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
#: Key order of one rosbag2 QoS profile.
QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
_DURATION_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')

# Policy names by rmw enum value; versions <= 8 of the metadata store the integers.
_POLICY_NAMES = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 2: 'manual_by_node',
                   3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'},
}
_QOS_DEFAULTS: dict[str, Any] = {
    'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
    'liveliness': 'system_default', 'avoid_ros_namespace_conventions': False,
}

_NS = 1_000_000_000


def _policy(key: str, value: Any) -> str:
    """Return the rosbag2 name of a QoS policy value given as name, enum or int."""
    names = _POLICY_NAMES[key]
    if isinstance(value, bool):
        raise ValueError(f'QoS {key}: expected a policy name or int, got {value!r}')
    if isinstance(value, int):
        if int(value) not in names:
            raise ValueError(f'QoS {key}: unknown value {int(value)}; expected one of '
                             f'{sorted(names)}')
        return names[int(value)]
    if isinstance(value, str):
        text = value.strip().lower()
        if text in names.values():
            return text
        raise ValueError(f'QoS {key}: unknown policy {value!r}; expected one of '
                         f'{sorted(set(names.values()))}')
    name = getattr(value, 'name', None)
    if isinstance(name, str):
        return _policy(key, name)
    raise ValueError(f'QoS {key}: expected a policy name or int, got {value!r}')


def _duration(key: str, value: Any) -> dict[str, int]:
    """Return ``{'sec', 'nsec'}`` from a mapping, nanoseconds, ``'infinite'`` or None."""
    if value is None:
        return {'sec': 0, 'nsec': 0}
    if isinstance(value, str) and value.strip().lower() == 'infinite':
        return dict(INFINITE_DURATION)
    if isinstance(value, Mapping):
        extra = set(value) - {'sec', 'nsec'}
        if extra:
            raise ValueError(f'QoS {key}: unexpected keys {sorted(extra)} (want sec, nsec)')
        sec, nsec = value.get('sec', 0), value.get('nsec', 0)
    elif isinstance(value, int) and not isinstance(value, bool):
        sec, nsec = divmod(int(value), _NS)
    elif hasattr(value, 'nanoseconds'):
        sec, nsec = divmod(int(value.nanoseconds), _NS)
    else:
        raise ValueError(f'QoS {key}: expected {{sec, nsec}}, nanoseconds or None, '
                         f'got {value!r}')
    if (not isinstance(sec, int) or not isinstance(nsec, int) or isinstance(sec, bool)
            or sec < 0 or not 0 <= nsec < _NS):
        raise ValueError(f'QoS {key}: need integers sec >= 0 and 0 <= nsec < 1e9, '
                         f'got {value!r}')
    return {'sec': int(sec), 'nsec': int(nsec)}


def normalize_qos(profile: Mapping[str, Any]) -> dict[str, Any]:
    """
    Complete and check one QoS profile given as a plain mapping.

    Parameters
    ----------
    profile : mapping
        Any of the keys of :data:`QOS_KEYS`.  Policies may be rosbag2 names
        (``'transient_local'``), rmw integers (metadata version <= 8) or enums; durations
        ``{'sec', 'nsec'}``, integer nanoseconds, ``'infinite'`` or None (0, unspecified).
        Missing keys default to keep_last 10, reliable, volatile, zero durations,
        system_default liveliness.

    Returns
    -------
    dict
        All keys of :data:`QOS_KEYS` in rosbag2's order and representation.

    Raises
    ------
    ValueError
        On an unknown key or value.

    """
    if not isinstance(profile, Mapping):
        raise ValueError(f'QoS profile: expected a mapping, got {type(profile).__name__}')
    unknown = set(profile) - set(QOS_KEYS)
    if unknown:
        raise ValueError(f'QoS profile: unknown keys {sorted(unknown)}; allowed {QOS_KEYS}')
    out: dict[str, Any] = {}
    for key in QOS_KEYS:
        value = profile.get(key, _QOS_DEFAULTS.get(key))
        if key in _POLICY_NAMES:
            out[key] = _policy(key, value)
        elif key in _DURATION_KEYS:
            out[key] = _duration(key, value)
        elif key == 'depth':
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'QoS depth: expected an integer >= 0, got {value!r}')
            out[key] = int(value)
        else:
            if not isinstance(value, bool):
                raise ValueError(f'QoS {key}: expected true or false, got {value!r}')
            out[key] = value
    return out


def qos_profile_yaml(qos_dict_list: Iterable[Mapping[str, Any]]) -> str:
    """
    Serialize QoS profiles as rosbag2 writes ``offered_qos_profiles`` in MCAP channels.

    Parameters
    ----------
    qos_dict_list : iterable of mapping
        One profile per publisher (see :func:`normalize_qos`).

    Returns
    -------
    str
        Block-style YAML list, no trailing newline (like yaml-cpp's ``YAML::Dump``);
        ``'[]'`` for no profiles.

    """
    profiles = [normalize_qos(p) for p in qos_dict_list]
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False).rstrip('\n')


def qos_from_yaml(text: str | None) -> list[dict[str, Any]]:
    """
    Parse an ``offered_qos_profiles`` value back into plain dicts (for replay).

    Parameters
    ----------
    text : str or None
        The YAML string of a channel's metadata, or of metadata versions 4-8.  An empty
        string or None gives an empty list.

    Returns
    -------
    list of dict
        Normalized profiles (see :func:`normalize_qos`); integer policies become names.

    Raises
    ------
    ValueError
        If the text is not a YAML list of QoS mappings.

    """
    if text is None or not str(text).strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'offered_qos_profiles: not valid YAML: {err}') from err
    return qos_from_list(data)


def qos_from_list(data: Any) -> list[dict[str, Any]]:
    """
    Normalize an already parsed list of QoS mappings (metadata.yaml, version 9).

    Parameters
    ----------
    data : list of mapping or None
        Parsed ``offered_qos_profiles``.

    Returns
    -------
    list of dict
        Normalized profiles.

    Raises
    ------
    ValueError
        If ``data`` is not a list of mappings or a profile is invalid.

    """
    if data is None:
        return []
    if isinstance(data, str):
        return qos_from_yaml(data)
    if not isinstance(data, list):
        raise ValueError(f'offered_qos_profiles: expected a list, got {type(data).__name__}')
    return [normalize_qos(p) for p in data]


def qos_to_dict(profile: Any) -> dict[str, Any]:
    """
    Convert an rclpy ``QoSProfile`` to the plain dict used here.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile
        Any object with rclpy's QoS attributes (enums with ``name``, durations with
        ``nanoseconds``); rclpy itself is not imported.

    Returns
    -------
    dict
        Normalized profile; ``rclpy.duration.Infinite`` becomes
        ``{sec: 9223372036, nsec: 854775807}``.

    """
    return normalize_qos({key: getattr(profile, key) for key in QOS_KEYS})


def dict_to_qos(profile: Mapping[str, Any], default_depth: int = 10) -> Any:
    """
    Build an rclpy ``QoSProfile`` from a QoS dict (imports rclpy).

    Parameters
    ----------
    profile : mapping
        QoS dict (see :func:`normalize_qos`).
    default_depth : int
        Depth used when the recorded history is unknown or the depth is 0 (graph queries
        report offered profiles that way; rosbag2 then uses keep_last 10).

    Returns
    -------
    rclpy.qos.QoSProfile
        The profile.

    """
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    qos = normalize_qos(profile)
    history, depth = qos['history'], qos['depth']
    if history in ('unknown', 'system_default'):
        history = 'keep_last'
    if history == 'keep_last' and depth == 0:
        depth = default_depth

    def enum(kind: Any, name: str) -> Any:
        if name == 'unknown':
            return kind.SYSTEM_DEFAULT
        return getattr(kind, name.upper(), kind.SYSTEM_DEFAULT)

    def duration(value: Mapping[str, int]) -> Any:
        return Duration(nanoseconds=value['sec'] * _NS + value['nsec'])

    return QoSProfile(
        history=enum(HistoryPolicy, history), depth=depth,
        reliability=enum(ReliabilityPolicy, qos['reliability']),
        durability=enum(DurabilityPolicy, qos['durability']),
        deadline=duration(qos['deadline']), lifespan=duration(qos['lifespan']),
        liveliness=enum(LivelinessPolicy, qos['liveliness']),
        liveliness_lease_duration=duration(qos['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=qos['avoid_ros_namespace_conventions'])
