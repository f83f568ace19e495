"""Every repository path, module and link that README.md and docs/*.md name exists.

Checked: paths under the repository's folders (``spejbl_gait_planner/...``, ``config/...``,
``test/...``, ``scripts/...``, ``bench/...``, ``docs/...``, ``msg_defs/...``, ``.ci/...``; a
glob must match a file), bare Python (in backquotes) and Markdown file names (some file of
the repository has that name),
dotted module names ``spejbl_gait_planner.x.y[.name]`` (the module exists and defines the
name) and relative Markdown links with their ``#anchors``. Generated paths (``out/...``,
``build/...``) are not repository paths and are not checked.
"""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path
import re
import subprocess

import pytest
from ros_helpers import REPO

DOCUMENTS = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
FOLDERS = ('spejbl_gait_planner', 'config', 'test', 'scripts', 'bench', 'docs', 'msg_defs',
           r'\.ci')
PATH = re.compile(r'(?<![\w./~$<>-])((?:%s)/[\w./*-]*)' % '|'.join(FOLDERS))
FILE_NAME = re.compile(r'`([\w-]+\.py)`|(?<![\w./-])([\w-]+\.md)\b')
MODULE = re.compile(r'(?<![\w./])(spejbl_gait_planner(?:\.\w+)+)')
LINK = re.compile(r'\]\(([^)\s]+)\)')


@lru_cache(maxsize=None)
def _repository_names() -> frozenset[str]:
    """Return the base names of the files git knows (tracked and not ignored)."""
    listing = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                             cwd=REPO, capture_output=True, text=True, check=True).stdout
    return frozenset(Path(line).name for line in listing.splitlines())


def _path_exists(path: str) -> bool:
    path = path.rstrip('.,')
    if '*' in path:
        return any(REPO.glob(path))
    return (REPO / path).exists()


def _defines(module: Path, name: str) -> bool:
    """Return whether ``module`` defines ``name`` at its top level."""
    for node in ast.parse(module.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if node.name == name:
                return True
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                return True
    return False


def _module_exists(dotted: str) -> bool:
    """Return whether ``a.b.c`` is a module or package, or ``a.b`` a module defining ``c``."""
    parts = dotted.split('.')
    path = REPO.joinpath(*parts)
    if path.with_suffix('.py').is_file() or (path / '__init__.py').is_file():
        return True
    module = REPO.joinpath(*parts[:-1])
    if module.with_suffix('.py').is_file():
        return _defines(module.with_suffix('.py'), parts[-1])
    if (module / '__init__.py').is_file():
        return _defines(module / '__init__.py', parts[-1])
    return False


def _slug(heading: str) -> str:
    """Return the anchor a Markdown renderer gives a heading (GitHub's rule)."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def _anchors(document: Path) -> set[str]:
    text = re.sub(r'```.*?```', '', document.read_text(), flags=re.DOTALL)
    return {_slug(line.lstrip('#')) for line in text.splitlines() if line.startswith('#')}


def _link_problem(document: Path, target: str) -> str | None:
    """Return what is wrong with a relative link of ``document``, or None."""
    if re.match(r'[a-z]+:', target):
        return None  # a URL
    file_part, _, anchor = target.partition('#')
    linked = (document.parent / file_part).resolve() if file_part else document
    if not linked.exists():
        return f'link to {target!r}: no such file'
    if anchor and linked.suffix == '.md' and anchor not in _anchors(linked):
        return f'link to {target!r}: no heading with anchor {anchor!r}'
    return None


def missing(text: str, document: Path) -> list[str]:
    """Return the problems of one document's text: names that do not exist."""
    problems = [f'path {path!r}' for path in PATH.findall(text) if not _path_exists(path)]
    names = _repository_names()
    prose = LINK.sub('](...)', text)  # link targets are checked as links
    problems += [f'file {name!r}' for pair in FILE_NAME.findall(prose)
                 if (name := ''.join(pair)) not in names]
    problems += [f'module {name!r}' for name in MODULE.findall(text)
                 if not _module_exists(name)]
    problems += [problem for target in LINK.findall(text)
                 if (problem := _link_problem(document, target))]
    return problems


@pytest.mark.parametrize('document', DOCUMENTS, ids=lambda path: path.name)
def test_every_named_path_exists(document: Path) -> None:
    problems = missing(document.read_text(), document)
    assert not problems, f'{document.relative_to(REPO)} names what does not exist: {problems}'


def test_the_documents_are_found_and_name_paths() -> None:
    assert (REPO / 'docs' / 'architecture.md') in DOCUMENTS
    found = sum(len(PATH.findall(document.read_text())) for document in DOCUMENTS)
    assert found > 50, found


def test_the_check_finds_what_does_not_exist(tmp_path: Path) -> None:
    (tmp_path / 'here.md').write_text('# A heading\n')
    text = ('`spejbl_gait_planner/nowhere.py`, `config/*.nothing`, `stroll.py`, '
            '`spejbl_gait_planner.planning.no_such_name`, [x](absent.md), [y](here.md#other), '
            '(notes.md section 2), '
            'but `spejbl_gait_planner/planning.py`, `config/*.yaml`, `test_layout.py`, '
            '`spejbl_gait_planner.ranges.RANGES`, [z](here.md#a-heading), '
            '`out/plan/figures/` and [w](https://example.org/x) are fine')
    problems = missing(text, tmp_path / 'doc.md')
    assert problems == [
        "path 'spejbl_gait_planner/nowhere.py'", "path 'config/*.nothing'", "file 'stroll.py'",
        "file 'notes.md'", "module 'spejbl_gait_planner.planning.no_such_name'",
        "link to 'absent.md': no such file",
        "link to 'here.md#other': no heading with anchor 'other'"], problems
