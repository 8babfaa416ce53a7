# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The package as a ROS user drives it, with the real ROS 2 command line.

colcon build, ros2 launch, ros2 param set, ros2 service call, ros2 topic
echo.

The workspace is built by the command line's own colcon and Python (as in
a ROS 2 workspace, where rclpy is not the project's pip wheel); the nodes
then run from ``install/shaper_ros/lib/shaper_ros``.  Skipped with the
reason when no ROS 2 command line is found (see ``ros2_cli.py``).
"""

import os
from pathlib import Path
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from ros2_cli import copy_package, find_ros2
from ros_helpers import Probe, wait_for
from sensor_msgs.msg import JointState
from shaper_ros.client import spinning
from shaper_ros.interface import decode_report, LATCHED
from shaper_ros.recording import read_bag
from std_msgs.msg import Float64

ROOT = Path(__file__).resolve().parents[1]
CLI, WHY = find_ros2()
pytestmark = [pytest.mark.slow, pytest.mark.ros,
              pytest.mark.skipif(CLI is None, reason=WHY)]
# What the nodes need from the command line's Python (a ROS user installs
# them with rosdep or pip, as the README says).
NEEDED = ('numpy', 'scipy', 'yaml', 'highspy', 'mcap', 'mcap_ros2',
          'matplotlib')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build the package with the command line's colcon; return install/."""
    check = CLI.run('python3 -c "import ' + ', '.join(NEEDED) + '"',
                    dict(os.environ))
    if check.returncode != 0:
        pytest.skip("the ROS 2 command line's Python lacks a dependency of "
                    f'shaper_ros ({check.stderr.strip()[-200:]}); pip '
                    'install highspy mcap mcap-ros2-support scipy '
                    'matplotlib there')
    ws = tmp_path_factory.mktemp('launch_ws')
    copy_package(ROOT, ws)
    env = {k: v for k, v in os.environ.items()
           if k not in ('VIRTUAL_ENV', 'PYTHONPATH')}
    built = CLI.run(f'cd {ws} && colcon build --base-paths src', env,
                    timeout=900)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    assert (ws / 'install' / 'shaper_ros' / 'share' / 'shaper_ros' /
            'launch' / 'shaper.launch.py').is_file()
    yield ws / 'install'
    # ros2 param/service start a daemon for this domain: stop it, so that
    # no process of the tests outlives them
    CLI.run(_sourced(ws / 'install', 'ros2 daemon stop'), _env(),
            timeout=60)


def _env() -> dict:
    return {k: v for k, v in os.environ.items()
            if k not in ('VIRTUAL_ENV', 'PYTHONPATH')}


def _sourced(install: Path, command: str) -> str:
    return f'. {install}/setup.bash && {command}'


def _stop(proc: subprocess.Popen, timeout: float = 20.0) -> int:
    """SIGINT the launch process group, as Ctrl-C would; return its code."""
    os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.wait()


def _ros2(install: Path, command: str, tries: int = 3,
          until=lambda out: True) -> str:
    """
    Run a ros2 command; retry while the graph is still discovering.

    A command that exits 0 is retried while ``until(output)`` is false:
    ``ros2 node list`` succeeds with the nodes discovered so far, which
    on a busy machine may be some of them only.
    """
    out = ''
    for _ in range(tries):
        done = CLI.run(_sourced(install, command), _env(), timeout=120)
        out = done.stdout + done.stderr
        if done.returncode == 0 and until(out):
            return out
        time.sleep(1.0)
    raise AssertionError(f'{command}: {out[-1500:]}')


def test_launch_param_set_and_service_calls(workspace, ros, tmp_path):
    bag = tmp_path / 'bag'
    log = open(tmp_path / 'launch.log', 'w')
    proc = CLI.popen(_sourced(
        workspace, 'ros2 launch shaper_ros shaper.launch.py namespace:=lt '
        f'rate:=200.0 record:=true bag:={bag}'), _env(), log)
    probe = Probe('probe_launch')
    forces = probe.record(Float64, '/lt/force')
    states = probe.record(JointState, '/lt/joint_states')
    reports = probe.record(DiagnosticStatus, '/lt/shaper/design_report',
                           LATCHED)
    try:
        with spinning(probe):
            wait_for(lambda: forces and states and reports, 120,
                     what='the launched nodes publishing under /lt')
            first = decode_report(reports[-1][1])
            assert first['method'] == 'time_optimal'
            out = _ros2(workspace, 'ros2 param set /lt/shaper design.method '
                        'robust')
            assert 'successful' in out.lower(), out
            out = _ros2(workspace, 'ros2 service call /lt/shaper/redesign '
                        'std_srvs/srv/Trigger')
            assert 'success=True' in out, out
            wait_for(lambda: decode_report(reports[-1][1])['method']
                     == 'robust', 60, what='the robust design report')
            out = _ros2(workspace, 'ros2 param get /lt/shaper design.method')
            assert 'robust' in out, out
            out = _ros2(workspace, 'ros2 service call /lt/shaper/start '
                        'std_srvs/srv/Trigger')
            assert 'success=True' in out, out
            tf = decode_report(reports[-1][1])['final_time']
            t0 = time.monotonic()
            wait_for(lambda: any(abs(m[1].data) > 0.5 for m in
                                 probe.since('/lt/force', t0)), 30,
                     what='the maneuver force on /lt/force')
            out = _ros2(workspace, 'ros2 topic echo --once '
                        '/lt/plant_simulator/plant std_msgs/msg/String')
            assert '"masses": [1.0, 1.0]' in out, out
            # the move ends; its last force samples and the rest arrive
            wait_for(lambda: probe.since('/lt/joint_states', t0 + tf + 0.5),
                     tf + 60, what='states after the maneuver')
    finally:
        code = _stop(proc)
        log.close()
    text = (tmp_path / 'launch.log').read_text()
    assert code == 0 or 'process has finished cleanly' in text, text[-3000:]
    assert 'Traceback' not in text, text[-3000:]
    recorded = list(read_bag(bag, topics=['/lt/force']))
    assert len(recorded) > 100


def test_xml_launch_starts_both_nodes(workspace, ros, tmp_path):
    log = open(tmp_path / 'launch_xml.log', 'w')
    proc = CLI.popen(_sourced(
        workspace, 'ros2 launch shaper_ros shaper.launch.xml namespace:=lx '
        'rate:=100.0'), _env(), log)
    probe = Probe('probe_launch_xml')
    forces = probe.record(Float64, '/lx/force')
    states = probe.record(JointState, '/lx/joint_states')
    try:
        with spinning(probe):
            wait_for(lambda: len(forces) > 20 and len(states) > 20, 120,
                     what='both launched nodes publishing under /lx')
            _ros2(workspace, 'ros2 node list', tries=10, until=lambda out:
                  '/lx/shaper' in out and '/lx/plant_simulator' in out)
            out = _ros2(workspace, 'ros2 param get /lx/shaper publish_rate')
            assert '100.0' in out, out
    finally:
        _stop(proc)
        log.close()
    text = (tmp_path / 'launch_xml.log').read_text()
    assert 'Traceback' not in text, text[-3000:]
