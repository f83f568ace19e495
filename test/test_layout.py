"""Layout rule: the planning core imports no ROS; the ROS adapters live in ``ros/``."""

from __future__ import annotations

import ast
import json
import os
from pathlib import Path
import subprocess
import sys

from ros_helpers import REPO

PACKAGE = REPO / 'spejbl_gait_planner'
#: Modules allowed to use ROS: the adapters.
ROS_SIDE = ('ros',)
_ROS_PACKAGES = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'std_srvs',
                 'geometry_msgs', 'sensor_msgs', 'trajectory_msgs', 'tf2_msgs',
                 'spejbl_gait_msgs', 'mcap_ros2', 'rosbags')


def _core_modules() -> list[str]:
    names = []
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(PACKAGE).with_suffix('').parts
        if parts[0] in ROS_SIDE:
            continue
        names.append('.'.join(('spejbl_gait_planner',) + parts).removesuffix('.__init__'))
    return names


def test_core_modules_import_no_ros_package() -> None:
    """No core module names a ROS package in an import statement (also not lazily)."""
    offenders = []
    for module in _core_modules():
        path = PACKAGE.joinpath(*module.split('.')[1:])
        if not path.with_suffix('.py').exists():
            path = path / '__init__'
        path = path.with_suffix('.py')
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            offenders += [f'{module}: {name}' for name in names
                          if name.split('.')[0] in _ROS_PACKAGES]
    assert offenders == []


def test_importing_the_whole_core_loads_no_rclpy() -> None:
    """Import every core module in a fresh interpreter: rclpy and message packages stay out."""
    script = (f'import importlib, json, sys\n'
              f'for name in {_core_modules()!r}:\n'
              f'    importlib.import_module(name)\n'
              f'print(json.dumps(sorted(sys.modules)))\n')
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            cwd=REPO, env=dict(os.environ), timeout=120, check=True)
    loaded = json.loads(result.stdout.strip().splitlines()[-1])
    assert [m for m in loaded if m.split('.')[0] in _ROS_PACKAGES] == []
    assert 'spejbl_gait_planner.walk' in loaded and 'spejbl_gait_planner.planning' in loaded


def test_ros_adapters_are_in_the_ros_subpackage() -> None:
    assert {p.name for p in (PACKAGE / 'ros').glob('*.py')} >= {
        '__init__.py', 'node.py', 'parameters.py', 'messages.py', 'playback.py'}
    assert not (PACKAGE / 'node.py').exists()
    assert Path(PACKAGE / 'walk.py').exists()  # the ROS-free playback kinematics
