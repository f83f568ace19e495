"""House-keeping rules: no re-exports, no renamed imports, no citations of absent files."""

from __future__ import annotations

import ast
from pathlib import Path
import re

from ros_helpers import REPO

PACKAGE = REPO / 'spejbl_gait_planner'


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob('*.py') if '__pycache__' not in p.parts)


def test_no_module_re_exports_what_it_imports() -> None:
    """A name is imported to be used; its users import it from where it is defined.

    ``# noqa: F401`` on an import is how a re-export hides from flake8 (cli/main.py once
    re-exported the EXIT_* codes of errors.py that way).
    """
    offenders = [f'{path.relative_to(REPO)}:{number}'
                 for path in _modules()
                 for number, line in enumerate(path.read_text().splitlines(), 1)
                 if re.search(r'noqa:\s*F401', line)]
    assert offenders == []


def test_no_package_name_is_renamed_on_import() -> None:
    """``from x import A as B`` of the package's own names makes a second name (an alias)."""
    offenders = []
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or '').startswith(
                    'spejbl_gait_planner'):
                offenders += [f'{path.relative_to(REPO)}:{node.lineno} {alias.name} as '
                              f'{alias.asname}' for alias in node.names
                              if alias.asname and alias.asname != alias.name]
    assert offenders == []


def test_cited_files_are_in_the_repository() -> None:
    """Docstrings and comments cite files of the repository, not notes kept elsewhere."""
    cited = re.compile(r'\b(design\.md|design notes)\b')
    roots = [PACKAGE, REPO / 'test', REPO / 'scripts']
    offenders = [f'{path.relative_to(REPO)}:{number}'
                 for root in roots for path in sorted(root.rglob('*.py'))
                 if path.resolve() != Path(__file__).resolve()
                 for number, line in enumerate(path.read_text().splitlines(), 1)
                 if cited.search(line) and not (REPO / 'design.md').exists()]
    assert offenders == []
