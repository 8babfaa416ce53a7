"""
Analysis of recorded runs: maneuvers, measured figures, predictions.

Reads a bag written by ``shaper_recorder`` (no rclpy: the mcap library and
mcap-ros2-support decode it; truncated bags work up to their last complete
chunk), finds the maneuvers from the shaper's ``events``, and for each one
measures, from the simulator's ``joint_states``, the maneuver's final time,
the largest constrained output over it, the residual energy at its end and
the settling time, and sets them beside two predictions: the design report
recorded in the same bag (the design's own figures, on the nominal plant)
and the design module's evaluation of the recorded profile on the plant the
simulator ran (``plant_simulator/plant``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .design import evaluate, spec_from_dict
from .design.spec import plant_from_data
from .interface import (absolute, decode_json, decode_profile, decode_report,
                        DESIGN_REPORT, EVENTS_TOPIC, FORCE, JOINT_STATES,
                        PLANT, PLANT_SIMULATOR, PROFILE)
from .recording import decode_messages

# settled once |output| stays within this fraction of its limit
SETTLE_BAND = 0.02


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
        ``residual_energy`` (J, at the end of the move), ``settling_time``
        (s after the end, None if never within the band while recorded),
        ``samples`` (states used).
    report : dict
        The design report recorded with the profile (nominal plant).
    predicted : dict
        ``max_output`` and ``residual_energy`` of the design module's
        evaluation of the profile on the simulated plant.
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
    series: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        """Return the plain-data figures (no time series)."""
        return {'maneuver': self.index, 'method': self.method,
                'plant': self.plant_values, 'final_time': self.final_time,
                'measured': self.measured, 'predicted': self.predicted,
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
        What could not be analyzed and why.

    """

    path: str
    maneuvers: list
    counts: dict
    notes: list

    def to_dict(self) -> dict:
        """Return the plain-data analysis."""
        return {'bag': self.path, 'counts': self.counts, 'notes': self.notes,
                'maneuvers': [m.summary() for m in self.maneuvers]}


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 10 ** 9 + int(msg.header.stamp.nanosec)


def _latest(items: list, t_ns: int):
    """Return the last (log_time, value) item logged at or before t_ns."""
    best = None
    for log_time, value in items:
        if log_time <= t_ns:
            best = value
    return best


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

    """
    counts: dict[str, int] = {}
    events, profiles, reports, plants = [], [], [], []
    states, forces = [], []
    for topic, log_time, pub_time, msg in decode_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
        if topic == absolute(EVENTS_TOPIC):
            events.append(decode_json(msg))
        elif topic == absolute(PROFILE):
            profiles.append((log_time, decode_profile(msg)))
        elif topic == absolute(DESIGN_REPORT):
            reports.append((log_time, decode_report(msg)))
        elif topic == absolute(PLANT, PLANT_SIMULATOR):
            plants.append((log_time, decode_json(msg)))
        elif topic == absolute(JOINT_STATES):
            states.append((_stamp(msg), list(msg.position),
                           list(msg.velocity)))
        elif topic == absolute(FORCE):
            forces.append((pub_time, float(msg.data)))
    notes = []
    # the n-th profile was published with the n-th report (one install)
    pairs = [(t, p, r) for (t, p), (_, r) in zip(profiles, reports)]
    states.sort()
    forces.sort()
    st = np.array([s[0] for s in states], dtype=np.int64)
    pos = np.array([s[1] for s in states]) if states else np.zeros((0, 0))
    vel = np.array([s[2] for s in states]) if states else np.zeros((0, 0))
    ft = np.array([f[0] for f in forces], dtype=np.int64)
    fv = np.array([f[1] for f in forces])
    starts = [e for e in events if e['event'] == 'start']
    ends = {e['maneuver']: e for e in events
            if e['event'] in ('complete', 'stop')}
    maneuvers = []
    for i, ev in enumerate(starts):
        start_ns = int(ev['stamp'] * 1e9)
        found = [(p, r) for t, p, r in pairs if t <= start_ns]
        if not found:
            notes.append(f'maneuver {ev["maneuver"]}: no recorded profile')
            continue
        profile, report = found[-1]
        plant_msg = _latest(plants, start_ns)
        if 'spec' not in report or plant_msg is None:
            notes.append(f'maneuver {ev["maneuver"]}: no spec in the report '
                         'or no simulator plant recorded')
            continue
        spec = spec_from_dict(report['spec'])
        plant = plant_from_data(plant_msg['plant'])
        row = np.array(plant_msg['output'])
        next_start = int(starts[i + 1]['stamp'] * 1e9) if i + 1 < len(
            starts) else int(st[-1]) + 1 if st.size else start_ns
        tf = profile.final_time
        window = (st >= start_ns) & (st < next_start)
        if not window.any():
            notes.append(f'maneuver {ev["maneuver"]}: no joint_states')
            continue
        t = (st[window] - start_ns) * 1e-9
        x, v = pos[window], vel[window]
        cut = _reset_index(t, x, v)
        t, x, v = t[:cut], x[:cut], v[:cut]
        y = np.hstack([x, v]) @ row
        M, _, K = plant.matrices()
        dq = x - spec.move.end
        energy = 0.5 * np.einsum('ki,ij,kj->k', v, M, v) + \
            0.5 * np.einsum('ki,ij,kj->k', dq, K, dq)
        during = t <= tf
        after = t >= tf
        end = ends.get(ev['maneuver'])
        measured = {
            'final_time': (end['stamp'] - ev['stamp']) if end and
            end['event'] == 'complete' else None,
            'stopped': bool(end and end['event'] == 'stop'),
            'max_output': float(np.abs(y[during]).max()) if during.any()
            else None,
            'residual_energy': float(energy[after][0]) if after.any()
            else None,
            'samples': int(window.sum())}
        bound = spec.constraints[0].bound if spec.constraints else \
            float(np.abs(y).max())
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
        pred = evaluate(spec, profile, sim_values) if len(sim_values) == len(
            names) else None
        predicted = {'max_output': next(iter(pred.peaks.values()))
                     if pred and pred.peaks else None,
                     'residual_energy': pred.residual_energy if pred
                     else None}
        fwin = (ft >= start_ns) & (ft < next_start)
        maneuvers.append(Maneuver(
            index=int(ev['maneuver']), method=str(report.get('method')),
            plant_values=values, start_ns=start_ns, final_time=tf,
            measured=measured, report=report, predicted=predicted,
            series={'t': t, 'x': x, 'v': v, 'y': y, 'energy': energy,
                    'force_t': (ft[fwin] - start_ns) * 1e-9,
                    'force': fv[fwin], 'bound': bound,
                    'output': spec.constraints[0].name
                    if spec.constraints else 'output'}))
    if not starts:
        notes.append('no maneuver started in this recording')
    return Analysis(path=str(path), maneuvers=maneuvers, counts=counts,
                    notes=notes)


def table(analysis: Analysis) -> str:
    """Return the predicted-vs-measured table as text."""
    head = (f"{'#':>2} {'method':<12} {'plant':<10} {'tf (s)':>8} "
            f"{'max out pred':>12} {'measured':>9} {'E pred (J)':>11} "
            f"{'E meas (J)':>11} {'settle (s)':>10}")
    lines = [head]

    def num(value, fmt):
        if isinstance(value, (int, float)):
            return format(value, fmt)
        width = int(fmt.split('.')[0])
        return '-'.rjust(width)
    for m in analysis.maneuvers:
        values = ','.join(f'{k}={v:g}' for k, v in m.plant_values.items())
        lines.append(
            f'{m.index:2d} {m.method:<12} {values:<10} '
            f'{num(m.measured["final_time"], "8.4f")} '
            f'{num(m.predicted["max_output"], "12.5f")} '
            f'{num(m.measured["max_output"], "9.5f")} '
            f'{num(m.predicted["residual_energy"], "11.3e")} '
            f'{num(m.measured["residual_energy"], "11.3e")} '
            f'{num(m.measured["settling_time"], "10.3f")}')
    lines.append(f'settle: time after tf until |output| stays within '
                 f'{SETTLE_BAND:.0%} of its limit; - : not within the record '
                 f'(an undamped residual vibration never settles)')
    return '\n'.join(lines)
