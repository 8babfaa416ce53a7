"""
Design work run in a separate process for the shaper node.

A design is CPU-bound (HiGHS, numpy and the Python around them); run in a
thread of the node it would hold the GIL long enough to stretch the
publishing timer's periods to tens of milliseconds.  The shaper node submits
:func:`run_design` to a supervised worker process instead
(:class:`.worker_process.DesignWorker`: replaced at once when it dies,
never outliving the node, deaf to Ctrl-C, ended without waiting).
Everything crossing the process boundary is plain data.  No ROS import here.
"""

from __future__ import annotations

from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
import os
import time
import traceback

import numpy as np

from .worker_process import DesignWorker, WorkerDied
from ..design import design_profile, evaluate, Profile, spec_from_dict
from ..design.checks import certify_limits
from ..design.errors import cut, SpecError

#: Largest profile file served (bytes) and finest sample time (s).
MAX_PROFILE_BYTES = 64 * 2 ** 20
MIN_SAMPLE_TIME = 1e-6


def run_design(spec_data: dict, profile_file: str = '') -> dict:
    """
    Design (or load) a profile; return plain data.

    Parameters
    ----------
    spec_data : dict
        Spec plain data (``spec_from_dict``).
    profile_file : str
        If not empty, load this ``shaper-design`` CSV instead of designing;
        the spec's plant still gives the predicted figures.

    Returns
    -------
    dict
        ``ok`` (bool), ``status``, ``message``; when ok also ``profile``
        ({sample_time, values}) and ``report`` (the design report: method,
        final_time, sample_time, intervals, max_output, residual_energy,
        solve_seconds, ...).

    """
    t0 = time.perf_counter()
    try:
        spec = spec_from_dict(spec_data)
        if profile_file:
            return _from_file(spec, profile_file, t0)
        result = design_profile(spec)
    except SpecError as exc:
        return {'ok': False, 'status': 'bad_spec', 'message': str(exc)}
    except Exception as exc:  # noqa: B902 - reported, never crashes the node
        return {'ok': False, 'status': 'error',
                'message': f'{type(exc).__name__}: {exc}',
                'traceback': traceback.format_exc()}
    report = result.to_dict()
    report.pop('search', None)
    report['spec'] = spec.to_dict()
    out = {'ok': result.ok, 'status': result.status,
           'message': result.message, 'report': report}
    if result.ok:
        out['profile'] = {'sample_time': result.profile.sample_time,
                          'values': result.profile.values.tolist()}
    return out


def check_profile_file(path: str) -> None:
    """
    Raise SpecError unless ``path`` is a regular file of a sane size.

    Reading a FIFO or a device (``/dev/zero``) would never end.
    """
    key = f'profile_file {path}'
    if not os.path.isfile(path):
        raise SpecError(key, 'a readable CSV file (a regular file)', path)
    size = os.path.getsize(path)
    if size > MAX_PROFILE_BYTES:
        raise SpecError(key, f'a file of at most {MAX_PROFILE_BYTES} bytes',
                        size)


def _from_file(spec, path: str, t0: float) -> dict:
    check_profile_file(path)
    profile = Profile.from_csv(path)
    if profile.sample_time < MIN_SAMPLE_TIME:
        raise SpecError(f'profile_file {path}', 'a sample time of at least '
                        f'{MIN_SAMPLE_TIME:g} s', profile.sample_time)
    peak = float(np.abs(profile.values).max())
    if peak > spec.input_limit * (1 + 1e-9):
        return {'ok': False, 'status': 'bad_profile',
                'message': f'profile_file {path}: force {peak:g} exceeds '
                           f'input_limit {spec.input_limit:g}'}
    if spec.design.limits == 'continuous':
        # the node serves only what it can certify, as for its own designs
        over = certify_limits(spec, profile)
        if over:
            return {'ok': False, 'status': 'bad_profile',
                    'message': cut(f'profile_file {path}: {over}', 400)}
    ev = evaluate(spec, profile)
    report = {'status': 'optimal', 'method': 'file', 'name': spec.name,
              'message': f'profile loaded from {path}',
              'intervals': profile.intervals,
              'sample_time': profile.sample_time,
              'final_time': profile.final_time,
              'max_output': next(iter(ev.peaks.values()), float('nan')),
              'max_outputs': ev.peaks,
              'residual_energy': ev.residual_energy,
              'sqrt_residual_energy': ev.sqrt_energy,
              'terminal_error': ev.terminal_error,
              'solve_seconds': time.perf_counter() - t0,
              'spec': spec.to_dict()}
    return {'ok': True, 'status': 'optimal', 'message': report['message'],
            'report': report,
            'profile': {'sample_time': profile.sample_time,
                        'values': profile.values.tolist()}}


def make_pool() -> DesignWorker:
    """Return a supervised one-process design worker."""
    return DesignWorker()


def end_pool(pool) -> None:
    """End a worker now, without waiting for a running design."""
    terminate = getattr(pool, 'terminate', None)
    if terminate is not None:
        terminate()
    else:
        pool.shutdown(wait=False, cancel_futures=True)


def outcome(future) -> dict:
    """Return a submitted design's result dict, failures included."""
    try:
        out = future.result()
    except BrokenProcessPool as exc:
        # a DesignWorker has started a new process already
        return {'ok': False, 'status': 'error',
                'message': f'{exc} during the design; a new worker '
                           'process takes the next design'}
    except CancelledError:
        return {'ok': False, 'status': 'error',
                'message': 'the design was cancelled (shutdown)'}
    except Exception as exc:  # noqa: B902 - reported, never raised
        return {'ok': False, 'status': 'error',
                'message': f'{type(exc).__name__}: {exc}'}
    if not isinstance(out, dict) or 'ok' not in out:
        return {'ok': False, 'status': 'error',
                'message': f'unexpected worker result {out!r}'}
    return out


def check_profile(path: str) -> None:
    """Raise SpecError unless ``path`` is a profile CSV we can serve."""
    check_profile_file(path)
    Profile.from_csv(path)


def summary(report: dict) -> str:
    """Return the one-line figures of a design report."""
    def figure(key: str, spec: str) -> str:
        value = report.get(key)
        return format(value, spec) if isinstance(value, (int, float)) \
            else '?'
    return (f'{report.get("method")}: tf = {figure("final_time", ".6g")} s, '
            f'max output {figure("max_output", ".5g")}, residual energy '
            f'{figure("residual_energy", ".3g")} J')


__all__ = ['check_profile', 'check_profile_file', 'DesignWorker', 'end_pool',
           'make_pool', 'outcome', 'run_design', 'summary', 'WorkerDied']
