"""Style checks: flake8 (max line length 99) and the ament_pep257 docstring conventions."""

from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]
PATHS = [p for p in ('spejbl_gait_planner', 'test', 'scripts', 'setup.py') if (REPO / p).exists()]
MAX_LINE_LENGTH = 99
# ament_pep257 checks every pydocstyle code except its 'ament' ignore list (D100-D107, D203,
# D212, D404). The project writes Google-style docstrings (summary on the first line,
# 'Args:' / 'Returns:' / 'Raises:' sections, units in brackets), so we also ignore the codes
# that would forbid them: D213 (summary on the second line), D406/D407 (numpy-style section
# underlines) and D413 (blank line after the last section).
PEP257_EXTRA_IGNORE = ['D213', 'D406', 'D407', 'D413']


def _run(args):
    return subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True,
                          timeout=300)


def test_flake8():
    result = _run(['-m', 'flake8', f'--max-line-length={MAX_LINE_LENGTH}',
                   '--extend-exclude=__pycache__', *PATHS])
    assert result.returncode == 0, (
        f'flake8 found problems:\n{result.stdout}{result.stderr}')


def test_pep257():
    try:
        import ament_pep257.main  # noqa: F401
    except ImportError:  # pragma: no cover - fallback when the ament wheel is absent
        pytest.skip('ament_pep257 is not installed')
    # --add-ignore takes several codes at once (a repeated option would keep only the last).
    result = _run(['-m', 'ament_pep257.main', '--add-ignore', *PEP257_EXTRA_IGNORE, '--', *PATHS])
    problems = [line for line in (result.stdout + result.stderr).splitlines()
                if ': D' in line]
    assert result.returncode == 0 and not problems, (
        'docstring problems (ament_pep257 conventions):\n' + '\n'.join(problems)
        + f'\n{result.stderr}')
