"""
Analysis of recorded runs: maneuvers, measured figures, predictions.

Reads a bag written by ``shaper_recorder`` (no rclpy: the mcap library and
mcap-ros2-support decode it; truncated bags work up to their last complete
chunk, damaged chunks are skipped), decodes defensively (a message of an
unexpected type or with contents that make no sense is skipped with a note
naming the topic and why), finds the maneuvers from the shaper's ``events``, and for each one
measures, from the simulator's ``joint_states``, the maneuver's final time,
the largest constrained output over it, the residual energy at its end and
the settling time, and sets them beside two predictions: the design report
recorded in the same bag (the design's own figures, on the nominal plant)
and the design module's evaluation of the recorded profile on the plant the
simulator ran (``plant_simulator/plant``).
"""

from __future__ import annotations

import bisect
from collections import Counter
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

from .design import evaluate, Profile, spec_from_dict
from .design.discrete import stamped_response
from .design.errors import cut
from .design.spec import plant_from_data
from .interface import (absolute, decode_json, decode_profile, decode_report,
                        DESIGN_REPORT, EVENTS_TOPIC, FORCE, JOINT_STATES,
                        PLANT, PLANT_SIMULATOR, PROFILE)
from .recording import decode_messages, ReadReport

# settled once |output| stays within this fraction of its limit
SETTLE_BAND = 0.02
# The residual energy is read from the simulator's state this long after
# tf, mapped back to tf by the plant's free motion (exact: the force is
# zero after tf).  The simulator superposes a force that arrived late into
# its state; the states it published before that arrival miss it, so the
# first state after tf is not yet the plant's final word on a busy machine.
RESIDUAL_GUARD = 0.2


@dataclass
class Maneuver:
    """
    One maneuver of a recorded run and its figures.

    Attributes
    ----------
    index : int
        Maneuver number of the shaper.
    method : str
        Design method of the profile.
    plant_values : dict
        Parameter values of the simulated plant.
    start_ns : int
        Start stamp (system clock, ns).
    final_time : float
        The profile's N Ts (s).
    measured : dict
        ``final_time`` (start to complete event), ``max_output``,
        ``residual_energy`` (J, at tf: from the state RESIDUAL_GUARD s
        later, mapped back by the free motion), ``settling_time``
        (s after the end, None if never within the band while recorded),
        ``samples`` (states used).
    report : dict
        The design report recorded with the profile (nominal plant).
    predicted : dict
        ``max_output`` and ``residual_energy`` of the design module's
        evaluation of the profile on the simulated plant.
    delivered : dict
        The same figures for the forces as recorded, each held from its
        send stamp (the exact response at the states' stamps): predicted
        minus delivered is what the delivery cost, delivered minus measured
        what the simulation and the transport did.
    series : dict
        Time series for plots (``t`` s from start, ``x``, ``v``, ``y``,
        ``energy``, ``force_t``, ``force``).

    """

    index: int
    method: str
    plant_values: dict
    start_ns: int
    final_time: float
    measured: dict
    report: dict
    predicted: dict
    delivered: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        """Return the plain-data figures (no time series)."""
        return {'maneuver': self.index, 'method': self.method,
                'plant': self.plant_values, 'final_time': self.final_time,
                'measured': self.measured, 'predicted': self.predicted,
                'delivered': self.delivered,
                'report': {k: self.report.get(k) for k in (
                    'max_output', 'residual_energy', 'final_time',
                    'solve_seconds')}}


@dataclass
class Analysis:
    """
    Everything found in a bag.

    Attributes
    ----------
    path : str
    maneuvers : list of Maneuver
    counts : dict
        Messages per topic.
    notes : list of str
        What could not be read or analyzed and why: where reading stopped,
        messages skipped per topic, maneuvers left out.
    reading : dict
        How far the bag was read (see ``ReadReport.to_dict``).

    """

    path: str
    maneuvers: list
    counts: dict
    notes: list
    reading: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Return the plain-data analysis."""
        return {'bag': self.path, 'counts': self.counts, 'notes': self.notes,
                'reading': {k: v for k, v in self.reading.items() if k != 'notes'},
                'maneuvers': [m.summary() for m in self.maneuvers]}


#: The type each analyzed topic must have been recorded with.
EXPECTED_TYPES = {
    absolute(EVENTS_TOPIC): 'std_msgs/msg/String',
    absolute(PROFILE): 'std_msgs/msg/Float64MultiArray',
    absolute(DESIGN_REPORT): 'diagnostic_msgs/msg/DiagnosticStatus',
    absolute(PLANT, PLANT_SIMULATOR): 'std_msgs/msg/String',
    absolute(JOINT_STATES): 'sensor_msgs/msg/JointState',
    absolute(FORCE): 'std_msgs/msg/Float64',
}
_MANEUVER_EVENTS = ('start', 'complete', 'stop')
_LAST_NS = 2 ** 63 - 1             # latest stamp (ns) that fits int64: the year 2262
_LAST_STAMP = _LAST_NS / 1e9       # the same in s
#: Most intervals of a recorded profile (design.intervals' own limit).
MAX_PROFILE_INTERVALS = 200_000
#: Most maneuvers analyzed in one bag (each is measured and predicted).
MAX_MANEUVERS = 1000
# what a message or a maneuver that does not make sense raises in numpy, the design
# module (SpecError is a ValueError) or the decoders
_BAD_DATA = (ValueError, TypeError, KeyError, IndexError, AttributeError, ArithmeticError)


class _Skip(ValueError):
    """A message or maneuver left out; the text says why."""


def _finite(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise _Skip(f'{what} is {cut(repr(value), 40)}, not a finite number')
    return float(value)


def _json_object(msg: Any, decode=decode_json, what: str = 'JSON') -> dict:
    """Return the JSON object a message carries; _Skip if it is not one."""
    try:
        data = decode(msg)
    except (ValueError, TypeError, AttributeError, RecursionError) as exc:
        raise _Skip(f'{what} does not parse ({cut(exc, 60)})') from exc
    if not isinstance(data, dict):
        raise _Skip(f'{what} {type(data).__name__}, not an object')
    return data


def _event(msg: Any) -> dict:
    data = _json_object(msg)
    kind = data.get('event')
    if not isinstance(kind, str):
        raise _Skip("event JSON without an 'event' text")
    if kind in _MANEUVER_EVENTS:
        number = data.get('maneuver')
        if isinstance(number, bool) or not isinstance(number, int):
            raise _Skip(f"{cut(kind, 20)} event without an integer 'maneuver'")
        stamp = _finite(data.get('stamp'), f'{kind} event stamp')
        if not 0 <= stamp < _LAST_STAMP:
            raise _Skip(f'{kind} event stamp {stamp:g} s out of range')
    return data


def _profile(msg: Any) -> Profile:
    dims = list(msg.layout.dim)
    if len(dims) != 2:
        raise _Skip(f'profile layout with {len(dims)} dimensions, not 2')
    n, size = int(dims[1].size), len(msg.data)
    if n < 2 or size != 2 * n:
        raise _Skip(f'profile of {size} values, not 2 x {n} with {n} >= 2')
    if n - 1 > MAX_PROFILE_INTERVALS:
        raise _Skip(f'profile of {n - 1} intervals, more than '
                    f'{MAX_PROFILE_INTERVALS}')
    try:
        return decode_profile(msg)
    except _BAD_DATA as exc:
        raise _Skip(f'not a profile ({cut(exc, 80)})') from exc


def _report(msg: Any) -> dict:
    return _json_object(msg, decode_report, 'report JSON')


def _plant(msg: Any) -> dict:
    data = _json_object(msg)
    if not isinstance(data.get('plant'), dict) or not isinstance(data.get('output'), list):
        raise _Skip("plant JSON without a 'plant' object and an 'output' list")
    for k, value in enumerate(data['output']):
        _finite(value, f'output[{k}]')
    return data


def _state(msg: Any) -> tuple:
    stamp = int(msg.header.stamp.sec) * 10 ** 9 + int(msg.header.stamp.nanosec)
    pos, vel = list(msg.position), list(msg.velocity)
    if not pos or len(pos) != len(vel):
        raise _Skip(f'{len(pos)} positions and {len(vel)} velocities')
    for k, value in enumerate(pos + vel):
        _finite(value, f'state [{k}]')
    return stamp, pos, vel


def _force(msg: Any) -> float:
    return _finite(msg.data, 'force')


def _collect(path: str | Path, read: ReadReport) -> dict:
    """Decode the analyzed topics; skip (and count in ``read``) what makes no sense."""
    found = {name: [] for name in ('events', 'profiles', 'reports', 'plants', 'states',
                                   'forces')}
    handlers = {
        absolute(EVENTS_TOPIC): ('events', _event, None),
        absolute(PROFILE): ('profiles', _profile, 'log'),
        absolute(DESIGN_REPORT): ('reports', _report, 'log'),
        absolute(PLANT, PLANT_SIMULATOR): ('plants', _plant, 'log'),
        absolute(JOINT_STATES): ('states', _state, None),
        absolute(FORCE): ('forces', _force, 'pub')}
    for topic, log_time, pub_time, msg in decode_messages(
            path, EXPECTED_TYPES, types=EXPECTED_TYPES, report=read):
        name, parse, stamp = handlers[topic]
        try:
            if max(log_time, pub_time) > _LAST_NS:
                raise _Skip(f'stamp {max(log_time, pub_time)} ns is after 2262')
            value = parse(msg)
        except _BAD_DATA as exc:
            read.skip(topic, str(exc) if isinstance(exc, _Skip) else
                      f'{type(exc).__name__}: {cut(exc, 80)}')
            if name in ('profiles', 'reports'):
                value = None        # keeps the n-th profile with the n-th report
            else:
                continue
        found[name].append(value if stamp is None else
                           (log_time if stamp == 'log' else pub_time, value))
    # states of one plant: the most common number of joints
    widths = Counter(len(s[1]) for s in found['states'])
    if len(widths) > 1:
        width = widths.most_common(1)[0][0]
        for s in found['states']:
            if len(s[1]) != width:
                read.skip(absolute(JOINT_STATES), f'{len(s[1])} joints, the others '
                          f'have {width}')
        found['states'] = [s for s in found['states'] if len(s[1]) == width]
    return found


def _latest(items: list, times: list, t_ns: int):
    """Return the value of the last item logged at or before t_ns (sorted times)."""
    k = bisect.bisect_right(times, t_ns)
    return items[k - 1][1] if k else None


def _reset_index(t: np.ndarray, x: np.ndarray, v: np.ndarray) -> int:
    """
    Return where the states jump (a simulator reset), or len(t).

    Between two published states a mass moves by about its velocity times
    the gap; a jump ten times larger (and above 1 um) is a reset.
    """
    if t.size < 2:
        return t.size
    dt = np.diff(t)[:, None]
    step = np.abs(np.diff(x, axis=0))
    allowed = 10.0 * (np.abs(v[:-1]) + np.abs(v[1:])) * dt + 1e-6
    jumps = np.nonzero((step > allowed).any(axis=1))[0]
    return int(jumps[0]) + 1 if jumps.size else t.size


def _residual_index(t: np.ndarray, tf: float) -> int | None:
    """Index of the state the residual energy is read from (None: none)."""
    later = np.nonzero(t >= tf + RESIDUAL_GUARD)[0]
    if later.size:
        return int(later[0])
    after = np.nonzero(t >= tf)[0]
    return int(after[0]) if after.size else None


def _energy_at(tf: float, t: float, dq: np.ndarray, v: np.ndarray,
               A: np.ndarray, M: np.ndarray, K: np.ndarray) -> float:
    """
    Energy about the target at tf (J) of the state (dq, v) seen at t >= tf.

    The plant moves freely after tf (zero force; the target is a rest
    position), so ``z(tf) = expm(-A (t - tf)) z(t)`` exactly.
    """
    z = scipy.linalg.expm(-A * (t - tf)) @ np.concatenate([dq, v])
    n = dq.size
    return float(0.5 * z[n:] @ M @ z[n:] + 0.5 * z[:n] @ K @ z[:n])


def _maneuver(ev: dict, until_ns: int, pair: tuple, plant_msg: dict | None,
              end: dict | None, streams: dict) -> Maneuver:
    """Measure one maneuver and predict it; _Skip (or bad data) says why not."""
    profile, report = pair
    if profile is None or report is None:
        raise _Skip('its profile or design report was not readable')
    if not isinstance(report.get('spec'), dict) or plant_msg is None:
        raise _Skip('no spec in the report or no simulator plant recorded')
    start_ns = int(ev['stamp'] * 1e9)
    spec = spec_from_dict(report['spec'])
    plant = plant_from_data(plant_msg['plant'])
    M, _, K = plant.matrices()
    n = M.shape[0]
    row = np.array(plant_msg['output'], dtype=float)
    st, pos, vel = streams['st'], streams['pos'], streams['vel']
    if row.shape != (2 * n,):
        raise _Skip(f'the simulator output row has {row.size} entries, its plant '
                    f'{n} masses')
    if spec.move.end.shape != (n,):
        raise _Skip(f'the design moves {spec.move.end.size} masses, the simulated plant '
                    f'has {n}')
    # states sorted by stamp: the maneuver's are one slice
    window = slice(*(int(k) for k in np.searchsorted(st, [start_ns, until_ns])))
    if window.stop <= window.start:
        raise _Skip('no joint_states')
    if pos.shape[1] != n:
        raise _Skip(f'joint_states carry {pos.shape[1]} joints, the plant has {n} masses')
    tf = profile.final_time
    t = (st[window] - start_ns) * 1e-9
    x, v = pos[window], vel[window]
    cut_at = _reset_index(t, x, v)
    t, x, v = t[:cut_at], x[:cut_at], v[:cut_at]
    y = np.hstack([x, v]) @ row
    dq = x - spec.move.end
    energy = 0.5 * np.einsum('ki,ij,kj->k', v, M, v) + \
        0.5 * np.einsum('ki,ij,kj->k', dq, K, dq)
    during, after = t <= tf, t >= tf
    A, B = plant.state_space()
    k_end = _residual_index(t, tf)
    complete = bool(end and end['event'] == 'complete')
    measured = {
        'final_time': end['stamp'] - ev['stamp'] if complete else None,
        'stopped': bool(end and end['event'] == 'stop'),
        'max_output': float(np.abs(y[during]).max()) if during.any() else None,
        'residual_energy': _energy_at(tf, t[k_end], dq[k_end], v[k_end], A,
                                      M, K) if k_end is not None else None,
        'samples': window.stop - window.start,
        # the shaper's own account of its ticks (complete event)
        'delivery': end.get('delivery') if complete and isinstance(
            end.get('delivery'), dict) else None}
    bound = spec.constraints[0].bound if spec.constraints else float(np.abs(y).max())
    outside = np.nonzero(after & (np.abs(y) > SETTLE_BAND * bound))[0]
    if not after.any():
        measured['settling_time'] = None
    elif outside.size == 0:
        measured['settling_time'] = 0.0
    elif outside[-1] == len(t) - 1:
        measured['settling_time'] = None       # not within the record
    else:
        measured['settling_time'] = float(t[outside[-1] + 1] - tf)
    values = plant.values()
    names = set(spec.plant.parameter_names)
    sim_values = {k: v for k, v in values.items() if k in names}
    key = (id(profile), id(report), tuple(sorted(sim_values.items())))
    if key not in streams['predictions']:      # one per profile and plant
        pred = evaluate(spec, profile, sim_values) if len(sim_values) == len(
            names) else None
        streams['predictions'][key] = {
            'max_output': next(iter(pred.peaks.values()))
            if pred and pred.peaks else None,
            'residual_energy': pred.residual_energy if pred else None}
    predicted = dict(streams['predictions'][key])
    ft, fv = streams['ft'], streams['fv']
    fwin = slice(*np.searchsorted(ft, [start_ns, until_ns]))
    # what was sent when it was sent, from rest at the start (as predicted):
    # the exact response at the same stamps as the measured states
    stamps = st[window][:cut_at]
    xd = stamped_response(A, B, spec.move.state('start'), start_ns, ft, fv, stamps)
    yd, dqd, vd = xd @ row, xd[:, :n] - spec.move.end, xd[:, n:]
    delivered = {'max_output': float(np.abs(yd[during]).max()) if during.any() else None,
                 'residual_energy': _energy_at(tf, t[k_end], dqd[k_end], vd[k_end], A,
                                               M, K) if k_end is not None else None}
    return Maneuver(
        index=int(ev['maneuver']), method=cut(str(report.get('method')), 40),
        plant_values=values, start_ns=start_ns, final_time=tf,
        measured=measured, report=report, predicted=predicted,
        delivered=delivered,
        series={'t': t, 'x': x, 'v': v, 'y': y, 'energy': energy,
                'force_t': (ft[fwin] - start_ns) * 1e-9, 'force': fv[fwin],
                'bound': bound,
                'output': spec.constraints[0].name if spec.constraints else 'output'})


def analyze(path: str | Path) -> Analysis:
    """
    Analyze a recorded run.

    Parameters
    ----------
    path : str or Path
        Bag directory (or its ``.mcap`` file).

    Returns
    -------
    Analysis
        With a note for everything left out: where reading stopped (a file cut short
        or damaged), messages skipped per topic and why (an unexpected type, contents
        that do not make sense), maneuvers that could not be analyzed and why.

    Raises
    ------
    shaper_ros.recording.BagReadError
        If the path is not a readable bag (BagNotFoundError if it names none).

    """
    read = ReadReport()
    found = _collect(path, read)
    states = sorted(found['states'], key=lambda s: s[0])
    forces = sorted(found['forces'])
    streams = {
        'st': np.array([s[0] for s in states], dtype=np.int64),
        'pos': np.array([s[1] for s in states]) if states else np.zeros((0, 0)),
        'vel': np.array([s[2] for s in states]) if states else np.zeros((0, 0)),
        'ft': np.array([f[0] for f in forces], dtype=np.int64),
        'fv': np.array([f[1] for f in forces]), 'predictions': {}}
    # the n-th profile was published with the n-th report (one install)
    pairs = sorted(((t, (p, r)) for (t, p), (_, r) in zip(found['profiles'],
                                                          found['reports'])),
                   key=lambda item: item[0])
    plants = sorted(found['plants'], key=lambda item: item[0])
    pair_times, plant_times = [t for t, _ in pairs], [t for t, _ in plants]
    events = found['events']
    starts = sorted((e for e in events if e['event'] == 'start'), key=lambda e: e['stamp'])
    ends = {e['maneuver']: e for e in events if e['event'] in ('complete', 'stop')}
    notes, maneuvers = [], []
    st = streams['st']
    if len(starts) > MAX_MANEUVERS:
        notes.append(f'{len(starts)} maneuvers started: the first '
                     f'{MAX_MANEUVERS} are analyzed')
    for i, ev in enumerate(starts[:MAX_MANEUVERS]):
        start_ns = int(ev['stamp'] * 1e9)
        until = int(starts[i + 1]['stamp'] * 1e9) if i + 1 < len(starts) else \
            int(st[-1]) + 1 if st.size else start_ns
        pair = _latest(pairs, pair_times, start_ns)
        if pair is None:
            notes.append(f'maneuver {ev["maneuver"]}: no recorded profile')
            continue
        try:
            maneuvers.append(_maneuver(ev, until, pair,
                                       _latest(plants, plant_times, start_ns),
                                       ends.get(ev['maneuver']), streams))
        except _BAD_DATA as exc:
            why = str(exc) if isinstance(exc, _Skip) else \
                f'{type(exc).__name__}: {exc}'
            notes.append(f'maneuver {ev["maneuver"]}: not analyzed: {cut(why, 200)}')
    if not starts:
        notes.append('no maneuver started in this recording')
    return Analysis(path=str(path), maneuvers=maneuvers, counts=dict(read.counts),
                    notes=[cut(n, 300) for n in read.lines()] + notes,
                    reading=read.to_dict())
