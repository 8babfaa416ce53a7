"""
The entry point of the design: :func:`design_profile`.

``design_profile(spec)`` validates nothing further (the spec is already
valid): it checks that the rest states hold the limits and that the target
is reachable, then runs the design the spec asks for, which builds the LPs,
solves them with HiGHS, checks the answer by an exact simulation that does
not use the LP's state variables, post-processes it, and returns a
:class:`~shaper_ros.design.result.DesignResult`.  Malformed input raised
:class:`SpecError` earlier; here every outcome, including infeasibility
and solver trouble, is a result with ``status`` and ``message``.
"""

from __future__ import annotations

import numpy as np

from .adaptive import minimax_over_range
from .checks import beyond_precision, limits_at_rest, unreachable
from .errors import cut, SpecError
from .minimax_modes import design_minimax
from .range_check import with_range_check
from .result import DesignResult, Progress
from .spec import DesignSpec
from .time_optimal import time_optimal_design


_NUMERICAL = (np.linalg.LinAlgError, FloatingPointError, OverflowError,
              ZeroDivisionError, ValueError)


def design_profile(spec: DesignSpec, progress: Progress | None = None
                   ) -> DesignResult:
    """
    Design the profile the spec asks for.

    Parameters
    ----------
    spec : DesignSpec
        A validated specification (:func:`load_spec`).
    progress : callable, optional
        Called with a short line of text at each step of long work.

    Returns
    -------
    DesignResult
        A numerical failure inside (LinAlgError, overflow, a non-finite
        intermediate) comes back with status ``numerical_error``.

    """
    say = progress or (lambda _msg: None)
    try:
        trouble = limits_at_rest(spec) or unreachable(spec)
        if trouble:
            return DesignResult(status='infeasible', message=trouble,
                                method=spec.design.method, spec=spec)
        trouble = beyond_precision(spec)
        if trouble:
            return DesignResult(status='numerical_error', message=trouble,
                                method=spec.design.method, spec=spec)
        if spec.design.method == 'minimax':
            # adaptive samples (or the fixed ones), range-checked
            return minimax_over_range(
                spec, say, lambda s, samples: design_minimax(s, say,
                                                             samples))
        return with_range_check(time_optimal_design(spec, say), say)
    except SpecError:
        raise
    except _NUMERICAL as exc:
        # numbers at the edges of floating point (an SVD that does not
        # converge, an overflow) are solver trouble, not a crash
        return DesignResult(status='numerical_error',
                            message=cut(f'numerical failure in the design: '
                                        f'{type(exc).__name__}: {exc}', 300),
                            method=spec.design.method, spec=spec)


__all__ = ['design_profile']
