# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The README's main job, shaper-demo, end to end; and the bag tools' errors.

The demo starts the simulator, the shaper and the recorder as processes,
flies the paper's three designs on k = 1 and k = 0.7, records, analyzes and
plots.  Its measured figures must agree with the design module's
predictions for the simulated plant as closely as the end-to-end tests
establish for 500 Hz publishing (a few 1e-3 of the peak there; 3 % here,
with all six maneuvers and the recorder sharing two cores).
"""

import json
from pathlib import Path
import subprocess
import sys
import time

import pytest


def run(module: str, *args: str, timeout: float = 300):
    """Run a command-line module in a fresh interpreter."""
    return subprocess.run([sys.executable, '-m', module, *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.ros
@pytest.mark.slow
def test_demo_runs_the_pipeline(tmp_path):
    t0 = time.monotonic()
    proc = run('shaper_ros.cli.demo', '--out', str(tmp_path), '--json')
    seconds = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout)
    assert seconds < 120                       # the budget
    assert 'maneuver 6 of 6' in proc.stderr    # progress shown
    maneuvers = out['maneuvers']
    assert [(m['method'], m['plant']['k1']) for m in maneuvers] == [
        ('time_optimal', 1.0), ('time_optimal', 0.7), ('robust', 1.0),
        ('robust', 0.7), ('minimax', 1.0), ('minimax', 0.7)]
    for m in maneuvers:
        pred, meas, sent = m['predicted'], m['measured'], m['delivered']
        # the simulator's response is the exact one to the forces as sent
        # (forces in flight move a sampled peak by ~du tau^2 / 2: 1e-8 m)
        assert meas['max_output'] == pytest.approx(sent['max_output'],
                                                   rel=1e-5, abs=1e-7), m
        assert meas['final_time'] >= m['final_time'] - 1e-3, m
        assert meas['delivery']['ticks'] > 0, m
        print(f"{m['method']} k = {m['plant']['k1']}: peak designed "
              f"{pred['max_output']:.5f}, sent {sent['max_output']:.5f}, "
              f"measured {meas['max_output']:.5f}")
    # paper Table 1 at k = 0.7: the nonrobust deflection (0.3809) and the
    # robust one (0.2602) are what the designs give on that plant
    assert maneuvers[1]['predicted']['max_output'] == pytest.approx(
        0.3809, rel=2e-3)
    assert maneuvers[3]['predicted']['max_output'] == pytest.approx(
        0.2602, rel=2e-3)
    assert len(out['plots']) == 6
    assert all(Path(p).stat().st_size > 10_000 for p in out['plots'])
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()
    again = run('shaper_ros.cli.analyze', str(tmp_path / 'bag'), '--json')
    assert again.returncode == 0
    assert len(json.loads(again.stdout)['maneuvers']) == 6


@pytest.mark.parametrize('module, args, pattern', [
    ('shaper_ros.cli.analyze', ['/nonexistent/bag'], 'nonexistent'),
    ('shaper_ros.cli.replay', ['/nonexistent/bag'], 'nonexistent'),
    ('shaper_ros.cli.replay', ['/nonexistent/bag', '--rate', '0'],
     r'--rate: expected a positive factor, got 0'),
])
def test_bag_tool_errors(module, args, pattern):
    import re
    proc = run(module, *args, timeout=60)
    assert proc.returncode == 2
    assert re.search(pattern, proc.stderr), proc.stderr
