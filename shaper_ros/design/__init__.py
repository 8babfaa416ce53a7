"""
Design of shaped force profiles by linear programming (numpy/scipy only).

The workflow is validate, build, solve, wrap::

    from shaper_ros.design import load_spec, design_profile
    spec = load_spec('config/paper_nonrobust.yaml')   # SpecError if malformed
    result = design_profile(spec)                              # DesignResult
    result.status, result.final_time, result.profile

Nothing under this package imports ROS.
"""

from .continuous import output_bounds, OutputBounds, trajectory_bounds
from .designer import design_profile
from .errors import SpecError
from .evaluate import evaluate, Evaluation, simulate, Sweep, sweep, Trajectory
from .force_profile import Profile
from .formulation import DesignLP, minimax_lp, reach_lp
from .grid import Grid
from .lp import LinearProgram, LPSolution, solve_lp, SolverOptions
from .minimax import parameter_samples
from .plain_data import plain
from .plant import Modes, Parameter, Plant, rigid_body_time
from .postprocess import dechatter, Dechattered, holding_gain
from .result import DesignResult, SearchPoint
from .spec import (DesignOptions, DesignSpec, load_spec, Move, OutputLimit,
                   spec_from_dict, Uncertainty)

__all__ = [
    'DesignResult', 'SearchPoint', 'design_profile', 'parameter_samples',
    'SpecError', 'Evaluation', 'Sweep', 'Trajectory', 'evaluate', 'simulate',
    'sweep', 'DesignLP', 'minimax_lp', 'reach_lp', 'LinearProgram',
    'LPSolution', 'SolverOptions', 'solve_lp', 'Modes', 'Parameter', 'Plant',
    'Dechattered', 'dechatter', 'holding_gain', 'Profile', 'DesignOptions',
    'DesignSpec', 'Move', 'OutputLimit', 'Uncertainty', 'load_spec',
    'spec_from_dict', 'plain', 'rigid_body_time', 'Grid', 'output_bounds',
    'OutputBounds', 'trajectory_bounds',
]
