"""
Find a real ROS 2 command line (ros2, colcon) for the tests that drive it.

Looked for, in order: the env file named by ``SHAPER_ROS2_ENV`` (what
``shared/ros2-cli/build.sh VENV`` writes as ``VENV/ros2_env.sh``; `.ci/run`
builds one and sets it), then ``ros2`` on PATH (a system ROS 2 install,
sourced).  Tests that need it skip with the reason when neither is there.
"""

from __future__ import annotations

import os
from pathlib import Path
import shlex
import shutil
import subprocess

ENV_VARIABLE = 'SHAPER_ROS2_ENV'


class Ros2Cli:
    """Run shell commands with a ROS 2 command line on PATH."""

    def __init__(self, env_file: Path | None) -> None:
        self.env_file = env_file

    def _script(self, command: str) -> str:
        if self.env_file is None:
            return command
        return f'. {shlex.quote(str(self.env_file))} && {command}'

    def popen(self, command: str, env: dict, log) -> subprocess.Popen:
        """Start ``command`` in bash (in its own process group)."""
        return subprocess.Popen(['bash', '-c', self._script(command)],
                                env=env, stdout=log,
                                stderr=subprocess.STDOUT,
                                start_new_session=True)

    def run(self, command: str, env: dict, timeout: float = 120.0
            ) -> subprocess.CompletedProcess:
        """Run ``command`` in bash and return what it printed."""
        return subprocess.run(['bash', '-c', self._script(command)],
                              env=env, capture_output=True, text=True,
                              timeout=timeout)


def find_ros2() -> tuple[Ros2Cli | None, str]:
    """Return (a Ros2Cli, '') or (None, why there is none)."""
    named = os.environ.get(ENV_VARIABLE, '')
    if named:
        path = Path(named)
        if path.is_file():
            return Ros2Cli(path), ''
        return None, f'{ENV_VARIABLE}={named} is not a file'
    if shutil.which('ros2') and shutil.which('colcon'):
        return Ros2Cli(None), ''
    return None, (f'no ROS 2 command line: set {ENV_VARIABLE} to the '
                  'ros2_env.sh that shared/ros2-cli/build.sh writes, or '
                  'source a ROS 2 Jazzy install (ros2 and colcon on PATH)')


# What a copy of the package for a workspace leaves out.
COPY_IGNORE = ('.venv', 'build', 'install', 'log', '.git', '*.egg-info',
               '__pycache__', '.pytest_cache', 'demo_output', 'reproduction',
               'out', 'node_modules', '.ros2-cli', '.ros2-cli.log')


def copy_package(root: Path, workspace: Path) -> Path:
    """Copy the package at ``root`` to ``workspace/src/shaper_ros``."""
    dest = workspace / 'src' / 'shaper_ros'
    shutil.copytree(root, dest,
                    ignore=shutil.ignore_patterns(*COPY_IGNORE))
    return dest
