# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
shaper-bench-soak: its figures' arithmetic, and a short run end to end.

The soak itself (10 minutes at 1 kHz) is a benchmark, run by hand; here a
few seconds at a low rate check that it starts the three nodes, counts,
samples and stops them cleanly.
"""

import json

import numpy as np
import pytest
from shaper_ros.bench import soak_bench


def test_slope_is_megabytes_per_hour():
    # 0.5 MB per minute, exactly, plus a sample that is missing
    samples = [(60.0 * k, 100.0 + 0.5 * k) for k in range(6)]
    assert soak_bench.slope_mb_per_hour(samples + [(400.0, None)]) == \
        pytest.approx(30.0, rel=1e-9)
    assert soak_bench.slope_mb_per_hour(samples[:2]) is None


def test_period_errors_of_a_jittered_stream():
    period_ns = 1_000_000
    stamps = np.arange(1001, dtype=np.int64) * period_ns
    stamps[500] += 300_000                  # one tick 0.3 ms late
    errors = soak_bench.period_errors(stamps, 1000.0)
    # the late tick makes one period 0.3 ms long and the next 0.3 ms short
    assert errors['max_ms'] == pytest.approx(0.3, abs=1e-9)
    assert errors['p50_ms'] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.ros
@pytest.mark.slow
def test_a_short_soak_runs_and_counts(ros, capsys):
    code = soak_bench.main(['--duration', '6', '--rate', '200',
                            '--redesign-period', '3', '--sample-period', '1',
                            '--json', '--quiet'])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    forces = out['forces']
    # 200 Hz for 6 s: about 1200 sent, none lost on loopback; the window
    # is 6 s plus the redesign call that ends it (seconds on a busy
    # machine), and the maneuvers' sample boundaries add ticks to the grid
    assert forces['window_s'] >= 6.0
    assert 1000 <= forces['sent'] <= 2 * 200 * forces['window_s']
    assert forces['dropped_probe'] == 0 and forces['dropped_recorder'] == 0
    assert forces['dropped_simulator'] == 0
    # the simulator counts from reset to reset, and the resets' calls take
    # a while on a busy machine (a loaded CI run: 65 more than the window)
    assert forces['sent'] <= forces['sent_around_resets']
    assert forces['sent'] - 20 <= forces['integrated'] \
        <= forces['sent_around_resets'] + 20
    redesigns = out['redesigns']
    assert redesigns['failed'] == 0
    assert len(redesigns['seconds']) == redesigns['done'] >= 1
    # the second is due at 3 s and asked for once the first has answered
    # (and the maneuver started): on a busy machine the first can take
    # most of the 6 s, and then there is no second
    if redesigns['seconds'][0] < 6.0 - 1.0:
        assert redesigns['done'] >= 2, redesigns
    assert set(out['memory']) == {'shaper', 'worker', 'simulator',
                                  'recorder', 'bench'}
    # sampled between blocking redesign calls: on a busy machine a few
    # seconds of them leave fewer samples, but a slope needs two
    assert all(len(m['samples']) >= 2 for m in out['memory'].values())
    assert out['bag']['bytes'] > 0
    assert out['exit_codes'] == {'shaper': 0, 'simulator': 0, 'recorder': 0}
