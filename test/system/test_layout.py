"""Layout rules: the folders show the architecture and imports run one way.

- the planning core imports no ROS package; the ROS adapters live in ``ros/``;
- the core (everything but ``ros/``, ``cli/``, ``studies/``, ``library/`` and ``walker/``, the
  front ends) imports nothing from those five, also not through relative imports;
- the top folder holds at most six modules besides the subpackages; no module over 450 lines;
- no module imports another module's private name.
"""

from __future__ import annotations

import ast
import json
import os
from pathlib import Path
import subprocess
import sys

from ros_helpers import REPO

PACKAGE = REPO / 'spejbl_gait_planner'
#: Subpackages that sit above the core: adapters and front ends.
OUTER = ('ros', 'cli', 'studies', 'library', 'walker')
_ROS_PACKAGES = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'std_srvs',
                 'geometry_msgs', 'sensor_msgs', 'trajectory_msgs', 'tf2_msgs', 'nav_msgs',
                 'spejbl_gait_msgs', 'mcap_ros2', 'rosbags')
SUBPACKAGES = {'robot', 'gait', 'nlp', 'solve', 'walk', 'simulation', 'studies', 'library', 'cli',
               'ros', 'walker'}
MAX_TOP_MODULES = 6
MAX_MODULE_LINES = 450


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix('').parts
    return '.'.join(('spejbl_gait_planner',) + parts).removesuffix('.__init__')


def _imported_modules(path: Path) -> list[tuple[str, list[str]]]:
    """Return (absolute module, imported names) for every import statement of ``path``."""
    package = _module_name(path)
    if path.name != '__init__.py':
        package = package.rsplit('.', 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [alias.name for alias in node.names]
            if node.level:
                base = package.split('.')
                base = base[:len(base) - (node.level - 1)]
                module = '.'.join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ''
            found.append((module, names))
    return found


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob('*.py') if '__pycache__' not in p.parts)


def _core_modules() -> list[str]:
    return [_module_name(p) for p in _modules()
            if p.relative_to(PACKAGE).parts[0] not in OUTER and p.name != '__main__.py']


def test_core_modules_import_no_ros_package() -> None:
    """No core module names a ROS package in an import statement (also not lazily)."""
    offenders = []
    for path in _modules():
        if path.relative_to(PACKAGE).parts[0] == 'ros':
            continue
        offenders += [f'{_module_name(path)}: {module}' for module, _ in _imported_modules(path)
                      if module.split('.')[0] in _ROS_PACKAGES]
    assert offenders == []


def test_the_core_imports_nothing_from_the_outer_subpackages() -> None:
    """Relative imports count too (``from ..ros.recording import`` is still ros)."""
    outer = tuple(f'spejbl_gait_planner.{name}' for name in OUTER)
    offenders = []
    for path in _modules():
        if path.relative_to(PACKAGE).parts[0] in OUTER:
            continue
        offenders += [f'{_module_name(path)}: {module}' for module, _ in _imported_modules(path)
                      if module.startswith(outer)]
    assert offenders == []


def test_relative_imports_are_resolved_like_python() -> None:
    """The resolver above must see a relative import into ``ros/`` (a check that can fail)."""
    probe = PACKAGE / 'cli' / 'main.py'
    fake = probe.with_name('_probe_layout.py')
    fake.write_text('from ..ros.recording import RecordingSettings\n')
    try:
        assert ('spejbl_gait_planner.ros.recording', ['RecordingSettings']) in (
            _imported_modules(fake))
    finally:
        fake.unlink()


def test_no_private_name_is_imported_across_modules() -> None:
    offenders = []
    for path in _modules():
        offenders += [f'{_module_name(path)}: {module}.{name}'
                      for module, names in _imported_modules(path)
                      if module.startswith('spejbl_gait_planner')
                      for name in names if name.startswith('_')]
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
    assert 'spejbl_gait_planner.walk.chain' in loaded
    assert 'spejbl_gait_planner.planning' in loaded


def test_the_folders_show_the_architecture() -> None:
    subpackages = {p.name for p in PACKAGE.iterdir() if (p / '__init__.py').is_file()}
    assert subpackages == SUBPACKAGES
    top = sorted(p.name for p in PACKAGE.glob('*.py') if p.name != '__init__.py')
    assert len(top) <= MAX_TOP_MODULES, top
    assert {p.name for p in (PACKAGE / 'ros').glob('*.py')} >= {
        '__init__.py', 'node.py', 'parameters.py', 'messages.py', 'playback.py'}


def test_no_module_is_over_the_line_budget() -> None:
    long = {str(p.relative_to(REPO)): n for p in _modules()
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert long == {}


def test_tests_mirror_the_subpackages() -> None:
    tests = REPO / 'test'
    assert {p.name for p in tests.iterdir() if p.is_dir() and p.name != '__pycache__'} >= (
        SUBPACKAGES | {'system'})


def test_test_modules_have_unique_names() -> None:
    """Test modules have one basename each: pytest imports them by it (no packages)."""
    names: dict[str, list[str]] = {}
    for path in sorted((REPO / 'test').rglob('test_*.py')):
        names.setdefault(path.name, []).append(str(path.relative_to(REPO)))
    assert {name: paths for name, paths in names.items() if len(paths) > 1} == {}
