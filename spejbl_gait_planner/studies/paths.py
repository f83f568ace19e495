"""Paths into a robot or gait mapping: ``segments.pelvis.com[2]``, ``joints.*.velocity_limit``.

Keys are separated by dots, list items by ``[i]``; ``*`` (a key) or ``[*]`` (an index) stands
for every entry. :func:`resolve_path` returns every scalar a path names, or raises
:class:`~spejbl_gait_planner.errors.ConfigError` naming the path and what is missing.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from spejbl_gait_planner.errors import ConfigError

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\*|-?\d+)\]|(\.)")


def _tokens(path: str, key: str) -> list[str | int]:
    """Split a path into keys (str), indices (int) and wildcards ('*' or '[*]')."""
    if not isinstance(path, str) or not path.strip():
        raise ConfigError(key, path, "a path must be a non-empty string")
    tokens: list[str | int] = []
    position, expect_key = 0, True
    for match in _TOKEN.finditer(path):
        if match.start() != position:
            break
        position = match.end()
        name, index, dot = match.groups()
        if dot:
            if expect_key:
                raise ConfigError(key, path, "empty key in path")
            expect_key = True
        elif name is not None:
            if not expect_key:
                raise ConfigError(key, path, "a key must follow a '.'")
            tokens.append(name)
            expect_key = False
        else:
            if expect_key and tokens:
                raise ConfigError(key, path, "an index must follow a key")
            tokens.append("[*]" if index == "*" else int(index))
            expect_key = False
    if position != len(path) or expect_key:
        raise ConfigError(key, path, "is not a path like segments.pelvis.com[2]")
    return tokens


def resolve_path(data: Any, path: str, key: str) -> list[tuple[Any, str | int, str]]:
    """Return (container, key-or-index, concrete path) of every scalar the path names.

    Raises:
        ConfigError: naming ``key`` and the path when a key or an index does not exist or
            the path ends on a mapping or a list.
    """
    nodes: list[tuple[Any, str | int | None, str]] = [(data, None, "")]
    for token in _tokens(path, key):
        expanded: list[tuple[Any, str | int | None, str]] = []
        for parent, last, where in nodes:
            node = parent if last is None else parent[last]
            if token == "*" and isinstance(node, Mapping):
                expanded.extend((node, k, f"{where}.{k}" if where else k) for k in node)
            elif token == "[*]" and isinstance(node, list):
                expanded.extend((node, i, f"{where}[{i}]") for i in range(len(node)))
            elif token in ("*", "[*]"):
                raise ConfigError(key, path, f"'{token}' at '{where or '<root>'}' does not "
                                             "match a mapping (*) or a list ([*])")
            elif isinstance(token, int):
                if not isinstance(node, list) or not -len(node) <= token < len(node):
                    size = f"{len(node)} items" if isinstance(node, list) else "not a list"
                    raise ConfigError(key, path, f"no item [{token}] at '{where}' ({size})")
                expanded.append((node, token, f"{where}[{token}]"))
            else:
                if not isinstance(node, Mapping) or token not in node:
                    known = sorted(node) if isinstance(node, Mapping) else "not a mapping"
                    raise ConfigError(key, path, f"unknown key '{token}' at "
                                                 f"'{where or '<root>'}'; expected one of {known}")
                expanded.append((node, token, f"{where}.{token}" if where else token))
        nodes = expanded
    for parent, last, where in nodes:
        value = parent[last]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, path, f"must name numbers, but '{where}' is {value!r}")
    return [(parent, last, where) for parent, last, where in nodes]
