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

from .checks import limits_at_rest, unreachable
from .minimax import minimax_design
from .result import DesignResult, Progress
from .spec import DesignSpec
from .time_optimal import time_optimal_design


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

    """
    say = progress or (lambda _msg: None)
    trouble = limits_at_rest(spec) or unreachable(spec)
    if trouble:
        return DesignResult(status='infeasible', message=trouble,
                            method=spec.design.method, spec=spec)
    if spec.design.method == 'minimax':
        return minimax_design(spec, say)
    return time_optimal_design(spec, say)


__all__ = ['design_profile']
