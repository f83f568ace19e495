"""Generic machinery of the seeded loader fuzz tests (robot description and gait options).

A fuzz module supplies what is its own: the valid packaged mapping and text, its seed, how
the loader spells a path, the wrong values and new keys to draw, its domain mutations and
the rule which error keys are related to a mutated path. The functions here walk and edit
the mapping, apply the mutations every loader shares, build the cases deterministically
(same seed and index, same case) and run the loaders on them.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
import math
from pathlib import Path
import random
import string
from typing import Any, Callable, Sequence

import pytest
from spejbl_gait_planner.errors import ConfigError
import yaml

#: The kinds of :func:`text_case`.
TEXT_MUTATIONS = ('truncate', 'garbage', 'tabs', 'lines')
#: The mutation kinds that :func:`generic_mutation` applies.
GENERIC_KINDS = ('delete', 'unknown', 'rename', 'replace', 'negate', 'scale')
#: A wrong-value candidate standing for a random multiple (-2 to 2) of the old magnitude.
RANDOM_MULTIPLE = object()


class Index(int):
    """A list index inside a path (a plain value in a path is a mapping key)."""


#: A path in the mapping: mapping keys (any hashable) or Index list positions.
KeyPath = tuple


@dataclass
class Case:
    """One fuzz case: the broken data, the mutated paths and a readable description."""

    data: Any
    paths: list[KeyPath]
    description: list[str]


def walk(node: Any, lists: bool, path: KeyPath = ()) -> list[tuple[KeyPath, Any]]:
    """Every (path, node) below and including ``node``, depth first, in a stable order.

    Args:
        node: the root of the walk.
        lists: also descend into lists (their items get :class:`Index` components).
        path: the path of ``node``.
    """
    found = [(path, node)]
    if isinstance(node, dict):
        for key, child in node.items():
            found += walk(child, lists, path + (key,))
    elif lists and isinstance(node, list):
        for index, child in enumerate(node):
            found += walk(child, lists, path + (Index(index),))
    return found


def _subscript(component: Any) -> Any:
    """Return what indexes the container for a path component."""
    return int(component) if isinstance(component, Index) else component


def get_node(data: Any, path: KeyPath) -> Any:
    """Return the node at ``path``."""
    for component in path:
        data = data[_subscript(component)]
    return data


def set_node(data: Any, path: KeyPath, value: Any) -> Any:
    """Set the node at ``path`` (returns the new root when ``path`` is the root)."""
    if not path:
        return value
    get_node(data, path[:-1])[_subscript(path[-1])] = value
    return data


def delete_node(data: Any, path: KeyPath) -> None:
    """Delete the node at ``path`` (a mapping entry or list item, not the root)."""
    del get_node(data, path[:-1])[_subscript(path[-1])]


def is_number(value: Any) -> bool:
    """Whether ``value`` is an int or a float (a bool is not a number here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def bad_value(rng: random.Random, old: Any,
              wrong_values: Callable[[Any, float], list[Any]]) -> Any:
    """Draw a replacement: wrong type, non-finite, out of range, or another number.

    Args:
        rng: the case's random generator.
        old: the value replaced; its magnitude (1 unless a finite non-zero number) scales
            the numbers drawn.
        wrong_values: ``(old, magnitude) -> candidates``, in draw order; a
            :data:`RANDOM_MULTIPLE` candidate draws a random multiple of the magnitude.
    """
    magnitude = abs(old) if is_number(old) and math.isfinite(old) and old != 0 else 1.0
    value = rng.choice(wrong_values(old, magnitude))
    return rng.uniform(-2.0, 2.0) * magnitude if value is RANDOM_MULTIPLE else value


def recorder(case: Case, path_text: Callable[[KeyPath], str]) -> Callable[[KeyPath, str], None]:
    """Return ``record(path, what)``, which notes a mutated path and its description in case.

    Args:
        case: the case being built.
        path_text: spells a path as the loader does.
    """
    def record(path: KeyPath, what: str) -> None:
        case.paths.append(path)
        case.description.append(f"{what} @ {path_text(path) or '<root>'}")

    return record


def generic_mutation(rng: random.Random, kind: str, data: Any,
                     nodes: list[tuple[KeyPath, Any]], record: Callable[[KeyPath, str], None],
                     new_keys: Sequence[Any],
                     wrong_values: Callable[[Any, float], list[Any]]) -> Any:
    """Apply a mutation of a kind in :data:`GENERIC_KINDS` (in place when possible).

    Delete a key or list item, add an unknown key, rename a key, replace a value by a wrong
    one, negate or scale a number; a kind that finds nothing to mutate leaves the data.

    Args:
        rng: the case's random generator.
        kind: one of :data:`GENERIC_KINDS`.
        data: the root of the data.
        nodes: ``walk(data, ...)``, the nodes that may be mutated.
        record: notes a mutation (see :func:`recorder`).
        new_keys: the keys to add or rename to (``_x`` appended when present already).
        wrong_values: the candidates of :func:`bad_value`.

    Returns:
        The root of the data (a new one when the root was replaced).
    """
    dicts = [(p, n) for p, n in nodes if isinstance(n, dict)]
    numbers = [(p, n) for p, n in nodes if is_number(n)]
    if kind == 'delete' and len(nodes) > 1:
        path, _ = rng.choice(nodes[1:])
        delete_node(data, path)
        record(path, 'delete')
    elif kind in ('unknown', 'rename') and dicts:
        path, node = rng.choice(dicts)
        new_key = rng.choice(new_keys)
        if new_key in node:
            new_key = f'{new_key}_x'
        if kind == 'rename' and node:
            old_key = rng.choice(list(node))
            node[new_key] = node.pop(old_key)
            record(path + (old_key,), 'rename from')
        else:
            node[new_key] = bad_value(rng, 1.0, wrong_values)
        record(path + (new_key,), 'add unknown' if kind == 'unknown' else 'rename to')
    elif kind == 'replace' and len(nodes) > 1:
        path, node = rng.choice(nodes[1:])
        value = bad_value(rng, node, wrong_values)
        data = set_node(data, path, value)
        record(path, f'replace by {value!r:.40}')
    elif kind in ('negate', 'scale') and numbers:
        path, node = rng.choice(numbers)
        if kind == 'negate':
            value = -node if node != 0 else -1e-3
        else:
            value = node * rng.choice([0.0, 1e-6, 1e6, -3.0, 100.0, 0.5])
        data = set_node(data, path, value)
        record(path, f'{kind} to {value!r}')
    return data


def mapping_case(seed: int, index: int, valid: Any,
                 mutate_once: Callable[[random.Random, Any, Case], Any]) -> Case:
    """Build mapping case ``index``: ``valid`` after one to three random mutations.

    Args:
        seed: the fuzz module's seed (the case is deterministic for a seed and an index).
        index: the number of the case.
        valid: the valid mapping (copied, not changed).
        mutate_once: applies one random mutation, records it in the case and returns the
            root of the data.
    """
    rng = random.Random(seed * 1000 + index)
    case = Case(data=copy.deepcopy(valid), paths=[], description=[])
    count = rng.choices([1, 2, 3], weights=[6, 3, 1])[0]
    while not case.paths or len(case.description) < count:
        case.data = mutate_once(rng, case.data, case)
    return case


def key_is_related(key: str, paths: list[KeyPath], related_keys: Callable[[KeyPath], list[str]],
                   separators: str) -> bool:
    """Whether ``key`` is an ancestor, equal or descendant of a key related to a mutated path.

    Args:
        key: the key named by the error.
        paths: the mutated paths (the root path, replaced document, relates every key).
        related_keys: ``path -> keys`` an error caused by mutating ``path`` may name.
        separators: the characters that may follow an ancestor's key in a descendant's.
    """
    for path in paths:
        if not path:
            return True  # the whole document was replaced
        for text in related_keys(path):
            for longer, shorter in ((key, text), (text, key)):
                if longer == shorter or (longer.startswith(shorter)
                                         and longer[len(shorter)] in separators):
                    return True
    return False


def outcome(load: Callable[[], Any], description: str) -> tuple[str, Any]:
    """Run a loader: ('ok', what it loaded) or ('error', ConfigError); anything else fails."""
    try:
        return 'ok', load()
    except ConfigError as error:
        assert isinstance(error.key, str), description  # '' names an empty-string key
        return 'error', error
    except Exception as error:  # noqa: BLE001 - the point: nothing else may escape
        pytest.fail(f'{type(error).__name__} escaped the loader for {description}: {error}')


def check_mapping_case(index: int, case: Case, directory: Path, *,
                       from_mapping: Callable[[Any], Any], from_file: Callable[[Path], Any],
                       check_loaded: Callable[[Any], None],
                       is_related: Callable[[str, list[KeyPath]], bool],
                       check_error: Callable[[ConfigError], None] | None = None) -> None:
    """Load mapping case ``index`` from the mapping and from a YAML file: the same outcome.

    A case loads, and then passes ``check_loaded``, or raises ConfigError whose key is
    related to a mutated path (and that passes ``check_error``); no other exception may
    escape. The data written to ``directory/mapping_<index>.yaml`` must give the same
    outcome through the file, with the same key.

    Args:
        index: the number of the case.
        case: the case.
        directory: where the YAML file is written.
        from_mapping: the loader of a mapping (given a copy of the case data).
        from_file: the loader of a file.
        check_loaded: asserts that what loaded is valid.
        is_related: ``(key, paths) -> bool``, the relation rule of the error keys (see
            :func:`key_is_related`).
        check_error: further assertions on the error of the mapping.
    """
    description = f"case {index}: {'; '.join(case.description)}"
    status, result = outcome(lambda: from_mapping(copy.deepcopy(case.data)), description)
    if status == 'ok':
        check_loaded(result)
    else:
        assert is_related(result.key, case.paths), (
            f'{result.key=} is unrelated to the mutations of {description} ({result})')
        if check_error is not None:
            check_error(result)

    # The same data written as a YAML file must give the same outcome through the file.
    path = directory / f'mapping_{index:03d}.yaml'
    path.write_text(yaml.safe_dump(case.data, sort_keys=False, allow_unicode=True),
                    encoding='utf-8')
    file_status, file_result = outcome(lambda: from_file(path), description)
    assert file_status == status, f'{description}: mapping {status}, file {file_status}'
    if status == 'error':
        assert file_result.key == result.key, description


def text_case(text: str, seed: int, kind: str, index: int, *, retab_indents: bool) -> bytes:
    """YAML text case: ``text`` broken by ``kind``, deterministic per seed, kind and index.

    Args:
        text: the packaged YAML text.
        seed: the fuzz module's seed.
        kind: one of :data:`TEXT_MUTATIONS`: truncate, overwrite bytes by garbage, insert
            tabs, or delete, duplicate, indent or dedent lines.
        index: the number of the case.
        retab_indents: the ``tabs`` kind replaces the indentation of an indented line by a
            tab (with probability 0.6) instead of always inserting a tab at a random column.
    """
    rng = random.Random(f'{seed}-{kind}-{index}')
    raw = text.encode('utf-8')
    if kind == 'truncate':
        return raw[:rng.randrange(len(raw))]
    if kind == 'garbage':
        data = bytearray(raw)
        for _ in range(rng.randint(1, 6)):
            alphabet = rng.choice([bytes(range(256)), string.printable.encode('ascii')])
            chunk = bytes(rng.choice(alphabet) for _ in range(rng.randint(1, 4)))
            position = rng.randrange(len(data))
            data[position:position + rng.randint(0, 2)] = chunk
        return bytes(data)
    lines = text.splitlines(keepends=True)
    if kind == 'tabs':
        for _ in range(rng.randint(1, 3)):
            row = rng.randrange(len(lines))
            line = lines[row]
            if retab_indents and line.startswith(' ') and rng.random() < 0.6:
                lines[row] = '\t' + line.lstrip(' ')
            else:
                column = rng.randrange(len(line))
                lines[row] = line[:column] + '\t' + line[column:]
        return ''.join(lines).encode('utf-8')
    for _ in range(rng.randint(1, 3)):  # 'lines': delete, duplicate, indent or dedent
        row = rng.randrange(len(lines))
        edit = rng.choice(['delete', 'duplicate', 'indent', 'dedent'])
        if edit == 'delete':
            del lines[row]
        elif edit == 'duplicate':
            lines.insert(row, lines[row])
        elif edit == 'indent':
            lines[row] = '   ' + lines[row]
        else:
            lines[row] = lines[row].lstrip(' ')
    return ''.join(lines).encode('utf-8')


def check_text_case(kind: str, index: int, data: bytes, directory: Path,
                    from_file: Callable[[Path], Any], check_loaded: Callable[[Any], None]) -> None:
    """Load text case ``data`` from a file: a ConfigError, or a result that ``check_loaded``.

    Args:
        kind: the kind of the text case.
        index: the number of the case.
        data: the YAML bytes (see :func:`text_case`).
        directory: where the file ``text_<kind>_<index>.yaml`` is written.
        from_file: the loader of a file.
        check_loaded: asserts that what loaded is valid.
    """
    path = directory / f'text_{kind}_{index:02d}.yaml'
    path.write_bytes(data)
    status, result = outcome(lambda: from_file(path), f'{kind} text case {index}')
    if status == 'ok':
        check_loaded(result)
