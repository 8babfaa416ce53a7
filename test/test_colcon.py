# Copyright 2026 shaper_ros maintainers
# Licensed under the Apache License, Version 2.0

"""
The package builds in a ROS 2 workspace and installs where ros2 run looks.

colcon (colcon-core, colcon-ros, colcon-python-setup-py from PyPI) builds a
copy of the package in a temporary workspace.  ``ros2 run PKG EXE`` finds
PKG's prefix through the ament index and runs ``PREFIX/lib/PKG/EXE``; the
test does the same lookup with ament_index_python, then starts the
installed shaper_node and waits for its force topic.
"""

import os
from pathlib import Path
import subprocess
import sys

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from ros2_cli import copy_package
from ros_helpers import Probe, wait_for
from shaper_ros.client import spinning
from shaper_ros.interface import LATCHED
from std_msgs.msg import Float64

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ('shaper_node', 'plant_simulator', 'shaper_recorder',
               'shaper-design', 'shaper-demo', 'shaper-analyze')


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build a copy of the package with colcon."""
    ws = tmp_path_factory.mktemp('ws')
    copy_package(ROOT, ws)
    colcon = Path(sys.executable).parent / 'colcon'
    env = dict(os.environ, PATH=f'{colcon.parent}:{os.environ["PATH"]}')
    proc = subprocess.run([str(colcon), 'build', '--base-paths', 'src'],
                          cwd=ws, env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return ws


@pytest.mark.slow
def test_ament_index_and_executables(workspace):
    prefix = workspace / 'install' / 'shaper_ros'
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / \
        'packages' / 'shaper_ros'
    assert marker.is_file()
    assert (prefix / 'share' / 'shaper_ros' / 'package.xml').is_file()
    assert (prefix / 'share' / 'shaper_ros' / 'config' /
            'shaper.yaml').is_file()
    # ros2run: get_package_prefix(pkg), then PREFIX/lib/PKG/EXE
    old = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = str(prefix)
    try:
        found = Path(get_package_prefix('shaper_ros'))
    finally:
        if old is None:
            del os.environ['AMENT_PREFIX_PATH']
        else:
            os.environ['AMENT_PREFIX_PATH'] = old
    assert found == prefix
    for exe in EXECUTABLES:
        path = found / 'lib' / 'shaper_ros' / exe
        assert path.is_file(), sorted(os.listdir(path.parent))
        assert os.access(path, os.X_OK)


@pytest.mark.slow
@pytest.mark.ros
def test_installed_shaper_node_runs(workspace, ros, tmp_path):
    prefix = workspace / 'install' / 'shaper_ros'
    site = next(prefix.glob('lib/python3*/site-packages'))
    # rcutils writes each log line at once (no buffer lost at SIGTERM)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix),
               RCUTILS_LOGGING_BUFFERED_STREAM='0',
               PYTHONPATH=os.pathsep.join(
                   [str(site), os.environ.get('PYTHONPATH', '')]))
    log_path = tmp_path / 'node.log'
    log = open(log_path, 'w')
    proc = subprocess.Popen(
        [str(prefix / 'lib' / 'shaper_ros' / 'shaper_node'), '--ros-args',
         '-r', '__node:=shaper_colcon', '-p', 'publish_rate:=50.0',
         '--params-file', str(prefix / 'share' / 'shaper_ros' / 'config' /
                              'shaper.yaml')],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    probe = Probe('probe_colcon')
    forces = probe.record(Float64, '/force')
    reports = probe.record(DiagnosticStatus, '/shaper_colcon/design_report',
                           LATCHED)
    try:
        with spinning(probe):
            wait_for(lambda: len(forces) >= 10 and reports, 120,
                     what='the installed node publishing its design')
            # it ran the installed copy of the package, which says so
            wait_for(lambda: 'designed; in service' in log_path.read_text(),
                     60, what='the installed node logging its design')
        assert proc.poll() is None
    finally:
        proc.terminate()
        proc.wait(timeout=15)
        log.close()
    text = log_path.read_text()
    assert 'Traceback' not in text, text[-2000:]
