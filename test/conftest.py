# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
Session fixtures: the designs the tests examine, each computed once.

The paper benchmark (section 6) at N = 500 in its four variants, the same
at N = 100 for the independent-LP comparison, and the three-mass damped
chain of config/three_mass_damped.yaml.  Independent sweeps of Table 1's
figures are cached here too.
"""

import os

# One OpenBLAS thread, set before numpy loads: on this 2-core machine the
# default thread pool makes a 5x5 scipy.linalg.expm take ~8 ms instead of
# ~0.03 ms whenever another process is busy (the results are the same).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
# ROS 2 over loopback only, on a domain of this run's own (set before rclpy
# loads; node processes inherit it).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 120))

from pathlib import Path  # noqa: E402

from builders import benchmark_sweep, SWEEP_GRID  # noqa: E402
import pytest  # noqa: E402

from shaper_ros import paper  # noqa: E402
from shaper_ros.design import design_profile, load_spec  # noqa: E402
import yaml  # noqa: E402

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def _designed(spec):
    result = design_profile(spec)
    assert result.status == 'optimal', result.message
    return result


@pytest.fixture(scope='session')
def nonrobust():
    """Design paper Fig. 3: nonrobust time-optimal, N = 500."""
    return _designed(paper.benchmark_spec('time_optimal', intervals=500))


@pytest.fixture(scope='session')
def robust():
    """Design paper Fig. 6: sensitivity to k zero at tf, N = 500."""
    return _designed(paper.benchmark_spec('robust', intervals=500))


@pytest.fixture(scope='session')
def minimax1(robust):
    """Design paper minimax 1: eps = 0.03, kp = 0.7, at the robust tf."""
    return _designed(paper.benchmark_spec(
        'minimax', 'test_minimax1', intervals=500,
        final_time=robust.final_time, **paper.MINIMAX1))


@pytest.fixture(scope='session')
def minimax2(robust):
    """Design paper minimax 2: 1.2 x the robust tf, eps = 0.005 (README)."""
    return _designed(paper.benchmark_spec(
        'minimax', 'test_minimax2', intervals=500,
        final_time=paper.MINIMAX2_TIME_FACTOR * robust.final_time,
        **paper.MINIMAX2))


@pytest.fixture(scope='session')
def minimax2_printed_eps(robust):
    """Run minimax 2 with the paper's printed eps = 0.0005 (any status)."""
    return design_profile(paper.benchmark_spec(
        'minimax', 'test_minimax2_printed', intervals=500,
        final_time=paper.MINIMAX2_TIME_FACTOR * robust.final_time,
        energy_tolerance=0.0005, pseudo_spring=0.7))


@pytest.fixture(scope='session')
def paper_designs(nonrobust, robust, minimax1, minimax2):
    """Return the four designs of Table 1 by name."""
    return {'nonrobust': nonrobust, 'robust': robust, 'minimax1': minimax1,
            'minimax2': minimax2}


@pytest.fixture(scope='session')
def table1_sweeps(paper_designs):
    """
    Simulate Table 1's figures of every delivered profile independently.

    Maps a design name to (sqrt E(tf) per k, max |x1 - x2| per k) on
    SWEEP_GRID.
    """
    return {name: benchmark_sweep(r.profile.values, r.profile.sample_time,
                                  SWEEP_GRID)
            for name, r in paper_designs.items()}


@pytest.fixture(scope='session')
def nonrobust_n100():
    """Design the nonrobust benchmark at N = 100 (independent LP check)."""
    return _designed(paper.benchmark_spec('time_optimal', intervals=100))


@pytest.fixture(scope='session')
def robust_n100():
    """Design the robust benchmark at N = 100 (independent LP check)."""
    return _designed(paper.benchmark_spec('robust', intervals=100))


@pytest.fixture(scope='session')
def three_mass_data():
    """Read config/three_mass_damped.yaml as plain data (hand-built models)."""
    return yaml.safe_load((CONFIG / 'three_mass_damped.yaml').read_text())


@pytest.fixture(scope='session')
def three_mass_spec():
    """Load the three-mass damped spec (robust, N = 400)."""
    return load_spec(CONFIG / 'three_mass_damped.yaml')


@pytest.fixture(scope='session')
def three_mass_robust(three_mass_spec):
    """Design the three-mass chain robustly (sensitivity to k2)."""
    return _designed(three_mass_spec)


@pytest.fixture(scope='session')
def three_mass_time_optimal(three_mass_spec):
    """Design the three-mass chain time-optimally (nonrobust)."""
    return _designed(three_mass_spec.with_design(method='time_optimal'))


@pytest.fixture(scope='session')
def ros():
    """Initialize rclpy once; shut it down after the session."""
    import rclpy
    if not rclpy.ok():
        rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture(scope='module')
def pool():
    """One design worker process for a module's in-process shaper nodes."""
    from shaper_ros.nodes.worker import make_pool
    p = make_pool()
    yield p
    p.shutdown(wait=True, cancel_futures=True)
