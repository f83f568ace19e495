"""The pinned lock and its source builds (scripts/lock_sources.py, used by the bootstrap).

A distribution that exists only as a source distribution is built without build isolation, so
its build backend must be installed first; the lock declares each such entry. These tests check
the declarations against the lock itself and against pip's report of the real installation.
"""

import importlib.metadata
import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LOCK = ROOT / 'requirements.lock'


def _load_lock_sources():
    path = ROOT / 'scripts' / 'lock_sources.py'
    spec = importlib.util.spec_from_file_location('lock_sources', path)
    module = importlib.util.module_from_spec(spec)
    sys.modules['lock_sources'] = module
    spec.loader.exec_module(module)
    return module


lock_sources = _load_lock_sources()


@pytest.fixture(scope='module')
def sources():
    return lock_sources.LockSources.parse(LOCK.read_text(encoding='utf-8'))


def test_empy_is_the_declared_source_build_with_setuptools(sources):
    assert sources.source_builds == {'empy': ('setuptools',)}
    assert sources.backend_requirements() == [sources.pins['setuptools']]


def test_build_backends_are_installed_at_the_locked_versions(sources):
    for requirement in sources.backend_requirements():
        name, version = requirement.split('==')
        assert importlib.metadata.version(name) == version, requirement


def test_install_report_shows_exactly_the_declared_source_builds(sources):
    """The bootstrap's pip report: every other distribution came as a wheel."""
    report_path = Path(sys.prefix) / 'pip-report.json'
    if not report_path.exists():
        pytest.skip(f'{report_path} missing: this interpreter was not set up by the bootstrap')
    report = json.loads(report_path.read_text(encoding='utf-8'))
    assert sources.audit(report) == []
    installed = {lock_sources.canonical(i['metadata']['name']) for i in report['install']}
    assert installed == set(sources.pins) - {'setuptools'}


def test_audit_names_an_undeclared_source_build(sources):
    report = {'install': [
        {'metadata': {'name': 'empy'}, 'download_info': {'url': 'https://x/empy-4.2.1.tar.gz'}},
        {'metadata': {'name': 'PyYAML'},
         'download_info': {'url': 'https://x/PyYAML-6.0.4.tar.gz'}},
    ]}
    problems = sources.audit(report)
    assert len(problems) == 1 and 'PyYAML==6.0.4 was built from source' in problems[0]


def test_audit_names_a_stale_declaration(sources):
    report = {'install': [{'metadata': {'name': 'empy'},
                           'download_info': {'url': 'https://x/empy-4.2.1-py3-none-any.whl'}}]}
    assert any('came as a wheel' in p for p in sources.audit(report))


def test_missing_wheel_in_pip_log_is_named(sources):
    log = ('ERROR: Could not find a version that satisfies the requirement zict==3.0.0 '
           '(from versions: none)\nERROR: No matching distribution found for zict==3.0.0\n')
    assert sources.missing_wheels(log) == ['zict==3.0.0']


@pytest.mark.parametrize('text, message', [
    ('foo==1\n#   sdist bar: setuptools\n', 'bar is not pinned'),
    ('foo==1\n#   sdist foo: setuptools\n', 'build backend setuptools of foo is not pinned'),
    ('foo==1\nsetuptools==79\n#   sdist foo: setuptools\n#   sdist setuptools: wheel\nwheel==1\n',
     'is itself built from source'),
    ('foo>=1\n', "is not a pinned 'name==version'"),
])
def test_bad_declarations_are_refused_with_the_name(text, message):
    with pytest.raises(lock_sources.LockError, match=message):
        lock_sources.LockSources.parse(text)
