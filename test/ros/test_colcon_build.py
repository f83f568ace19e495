"""Both packages build with colcon in a fresh workspace that has the venv as its underlay."""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import textwrap

import pytest

REPO = Path(__file__).resolve().parents[2]
# The venv (sys.prefix) holds the ROS 2 wheels: it is the underlay of the workspace.
UNDERLAY = Path(sys.prefix)
PY_SITE = f'lib/python{sys.version_info.major}.{sys.version_info.minor}/site-packages'


def _colcon():
    exe = Path(sys.executable).parent / 'colcon'
    if exe.exists():
        return str(exe)
    found = shutil.which('colcon')
    if not found:
        pytest.skip('colcon is not installed')
    return found


def _prepend(env, var, paths):
    parts = [str(p) for p in paths] + [p for p in env.get(var, '').split(os.pathsep) if p]
    env[var] = os.pathsep.join(dict.fromkeys(parts))


@pytest.mark.slow
def test_colcon_build_of_both_packages(tmp_path):
    build, install, log = tmp_path / 'build', tmp_path / 'install', tmp_path / 'log'
    env = dict(os.environ)
    _prepend(env, 'AMENT_PREFIX_PATH', [UNDERLAY])
    _prepend(env, 'CMAKE_PREFIX_PATH', [UNDERLAY])
    env['COLCON_HOME'] = str(tmp_path / 'colcon_home')  # no user defaults.yaml
    cmd = [
        _colcon(), '--log-base', str(log), 'build',
        # colcon does not look for packages inside another package's folder: name both.
        '--base-paths', str(REPO), str(REPO / 'msg_defs'),
        '--build-base', str(build), '--install-base', str(install),
        '--event-handlers', 'console_direct-', 'desktop_notification-',
        '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}',
        '-DPython3_FIND_VIRTUALENV=ONLY', '-DBUILD_TESTING=OFF',
    ]
    result = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, (
        f'colcon build failed ({result.returncode}):\n{result.stdout[-4000:]}\n'
        f'{result.stderr[-4000:]}')
    assert 'Summary: 2 packages finished' in result.stdout, result.stdout[-2000:]

    msgs = install / 'spejbl_gait_msgs'
    planner = install / 'spejbl_gait_planner'
    assert (msgs / PY_SITE / 'spejbl_gait_msgs' / 'srv').is_dir()
    assert (planner / 'share' / 'spejbl_gait_planner' / 'package.xml').is_file()
    assert (planner / 'share' / 'spejbl_gait_planner' / 'config' / 'spejbl.yaml').is_file()
    # ROS layout of the console scripts (what `ros2 run spejbl_gait_planner ...` looks for).
    for script in ('gait_planner_node', 'spejbl-gait'):
        assert (planner / 'lib' / 'spejbl_gait_planner' / script).is_file(), script

    # Use the install without sourcing its setup scripts: set the variables by hand.
    run_env = dict(env)
    _prepend(run_env, 'AMENT_PREFIX_PATH', [msgs, planner])
    _prepend(run_env, 'PYTHONPATH', [msgs / PY_SITE, planner / PY_SITE])
    _prepend(run_env, 'LD_LIBRARY_PATH', [msgs / 'lib'])
    probe = textwrap.dedent('''
        import importlib.util, json
        import spejbl_gait_msgs.srv
        from spejbl_gait_msgs.srv import PlanGait
        from ament_index_python.packages import get_package_share_directory
        PlanGait.Request(step_duration=0.58)
        print(json.dumps({
            'msgs': spejbl_gait_msgs.srv.__file__,
            'planner': importlib.util.find_spec('spejbl_gait_planner').origin,
            'share_msgs': get_package_share_directory('spejbl_gait_msgs'),
            'share_planner': get_package_share_directory('spejbl_gait_planner'),
        }))
    ''')
    probe_run = subprocess.run([sys.executable, '-c', probe], cwd=tmp_path, env=run_env,
                               capture_output=True, text=True, timeout=120)
    assert probe_run.returncode == 0, probe_run.stderr[-4000:]
    reported = json.loads(probe_run.stdout.splitlines()[-1])
    where = {key: Path(value).resolve() for key, value in reported.items()}
    assert where['msgs'].is_relative_to(msgs.resolve()), where
    assert where['planner'].is_relative_to(planner.resolve()), where
    assert where['share_msgs'] == (msgs / 'share' / 'spejbl_gait_msgs').resolve()
    assert where['share_planner'] == (planner / 'share' / 'spejbl_gait_planner').resolve()
