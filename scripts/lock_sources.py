#!/usr/bin/env python3
"""Which entries of requirements.lock are built from source, and what they need.

Every distribution of the lock is installed from a wheel except the ones declared in the lock's
header as ``#   sdist NAME: BACKEND [BACKEND ...]``: they have no cp312/manylinux wheel, are
built from their source distribution without build isolation, and so need their build backends
(pinned in the same lock) installed first. Standard library only: the bootstrap runs it with
the new venv's interpreter before anything is installed.

Usage (the bootstrap's steps):
  lock_sources.py backends LOCK        print the pinned build backends, one requirement a line
  lock_sources.py no-binary LOCK       print the declared source-built names, comma-separated
  lock_sources.py explain LOCK PIPLOG  name the lock entries that pip found no wheel for
  lock_sources.py audit LOCK REPORT    check pip's --report: exactly the declared ones were
                                       built from source
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s#;]+)")
_SDIST = re.compile(r"^#\s+sdist\s+([A-Za-z0-9][A-Za-z0-9._-]*)\s*:\s*(.+?)\s*$")
_NO_WHEEL = re.compile(
    r"(?:No matching distribution found for|Could not find a version that satisfies the "
    r"requirement)\s+([A-Za-z0-9][A-Za-z0-9._-]*)")


class LockError(ValueError):
    """The lock's source-build declarations are inconsistent."""


def canonical(name: str) -> str:
    """PEP 503 normalised name (``Jinja2`` → ``jinja2``, ``ruamel.yaml`` → ``ruamel-yaml``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


@dataclass(frozen=True)
class LockSources:
    """The pins of a lock file and its declared source builds."""

    pins: dict[str, str]                   # canonical name → "Name==version" as written
    source_builds: dict[str, tuple[str, ...]]  # canonical name → canonical backend names

    @classmethod
    def parse(cls, text: str) -> "LockSources":
        """Read a lock file's text; raise :class:`LockError` on a bad declaration."""
        pins: dict[str, str] = {}
        builds: dict[str, tuple[str, ...]] = {}
        for number, line in enumerate(text.splitlines(), start=1):
            stripped = line.strip()
            match = _SDIST.match(stripped)
            if match:
                backends = tuple(canonical(b) for b in match.group(2).split())
                if match.group(1) == "NAME":   # the header's description of the format
                    continue
                builds[canonical(match.group(1))] = backends
                continue
            match = _PIN.match(stripped)
            if match:
                pins[canonical(match.group(1))] = f"{match.group(1)}=={match.group(2)}"
            elif stripped and not stripped.startswith("#"):
                raise LockError(f"line {number}: {stripped!r} is not a pinned 'name==version'")
        sources = cls(pins, builds)
        sources.check()
        return sources

    def check(self) -> None:
        """Every declared source build and each of its backends must be pinned in the lock."""
        for name, backends in self.source_builds.items():
            if name not in self.pins:
                raise LockError(f"'sdist {name}' is declared but {name} is not pinned in the lock")
            if not backends:
                raise LockError(f"'sdist {name}' names no build backend")
            for backend in backends:
                if backend not in self.pins:
                    raise LockError(f"build backend {backend} of {name} is not pinned in the lock")
                if backend in self.source_builds:
                    raise LockError(f"build backend {backend} of {name} is itself built from "
                                    "source; it must come as a wheel")

    def backend_requirements(self) -> list[str]:
        """Pinned requirements of every declared build backend, in a stable order."""
        names = sorted({b for backends in self.source_builds.values() for b in backends})
        return [self.pins[name] for name in names]

    def missing_wheels(self, pip_log: str) -> list[str]:
        """Lock entries that pip (with --only-binary) found no wheel for, from its log."""
        found = {canonical(m.group(1)) for m in _NO_WHEEL.finditer(pip_log)}
        return [self.pins.get(name, name) for name in sorted(found)]

    def audit(self, report: dict) -> list[str]:
        """Problems in pip's installation report (``pip install --report``); [] when none."""
        problems = []
        built = set()
        for item in report.get("install", []):
            name = canonical(item["metadata"]["name"])
            url = item.get("download_info", {}).get("url", "")
            if not url.endswith(".whl"):
                built.add(name)
                if name not in self.source_builds:
                    problems.append(f"{self.pins.get(name, name)} was built from source ({url}) "
                                    "but is not declared as '#   sdist NAME: BACKEND' in the lock")
        for name in sorted(set(self.source_builds) - built):
            problems.append(f"{self.pins[name]} is declared as built from source but came as a "
                            "wheel: drop its 'sdist' line")
        return problems


def _main(argv: list[str]) -> int:
    if len(argv) < 2 or argv[0] not in {"backends", "no-binary", "explain", "audit"}:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        sources = LockSources.parse(Path(argv[1]).read_text(encoding="utf-8"))
    except LockError as exc:
        print(f"requirements.lock: {exc}", file=sys.stderr)
        return 1
    if argv[0] == "backends":
        print("\n".join(sources.backend_requirements()))
    elif argv[0] == "no-binary":
        print(",".join(sorted(sources.source_builds)) or ":none:")
    elif argv[0] == "explain":
        log = Path(argv[2]).read_text(encoding="utf-8", errors="replace")
        missing = sources.missing_wheels(log)
        for requirement in missing:
            print(f"  {requirement}: no wheel for cp312/manylinux. If it exists only as a source "
                  "distribution, declare it in requirements.lock as\n"
                  f"    #   sdist {requirement.split('==')[0]}: "
                  "<its build backend, e.g. setuptools>\n"
                  "  with the backend pinned in the lock.", file=sys.stderr)
        return 1 if missing else 0
    else:
        problems = sources.audit(json.loads(Path(argv[2]).read_text(encoding="utf-8")))
        for problem in problems:
            print(f"requirements.lock: {problem}", file=sys.stderr)
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
