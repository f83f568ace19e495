"""Full ``ros2msg`` message definitions, as rosbag2 stores them in MCAP schemas.

A schema of encoding ``ros2msg`` holds the text of the recorded type followed by the text of
every type it depends on (recursively, each once), each introduced by a line of 80 ``=`` and a
line ``MSG: pkg/Type``::

    std_msgs/Header header
    string[] joint_names
    ================================================================================
    MSG: std_msgs/Header
    builtin_interfaces/Time stamp
    string frame_id
    ...

Definitions are read from the ``share`` directories of the installed interface packages
(``<prefix>/share/<pkg>/msg/<Type>.msg`` and ``<prefix>/share/<pkg>/srv/<Type>.srv`` for every
prefix on ``AMENT_PREFIX_PATH``, then ``sys.prefix``), or registered from text for types whose
packages are not installed (``tf2_msgs/msg/TFMessage`` is registered by default).
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import os
from pathlib import Path
import re
import sys
from typing import Iterable, Sequence

from ..errors import RecordingError

SEPARATOR = '=' * 80
"""Line that separates two definitions in a concatenated ``ros2msg`` schema."""

BUILTIN_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})
"""Field types of the ROS 2 ``.msg`` format that are not messages (no dependency)."""

TF_MESSAGE_TYPE = 'tf2_msgs/msg/TFMessage'
TF_MESSAGE_DEFINITION = 'geometry_msgs/TransformStamped[] transforms'
# RIHS01 hash of tf2_msgs/msg/TFMessage in Jazzy (the test suite recomputes it with rosbags).
TF_MESSAGE_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'

_NAME = r'[A-Za-z][A-Za-z0-9_]*'
_TYPE_NAME_RE = re.compile(rf'^({_NAME})/(?:(msg|srv)/)?({_NAME})$')
# Field type at the start of a definition line: base type, optional string bound, array suffix.
_FIELD_TYPE_RE = re.compile(
    r'^(?P<base>[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*){0,2})'
    r'(?:<=\d+)?(?:\[(?:<=)?\d*\])?$'
)
_SRV_SUFFIXES = ('_Request', '_Response')


@dataclass(frozen=True)
class TypeName:
    """A ROS 2 interface type name split into its parts.

    Attributes:
        package: interface package, e.g. ``trajectory_msgs``.
        kind: ``msg`` or ``srv``.
        name: type name, e.g. ``JointTrajectory`` or ``PlanGait_Request``.
    """

    package: str
    kind: str
    name: str

    @classmethod
    def parse(cls, type_name: str) -> TypeName:
        """Parse ``pkg/msg/Type``, ``pkg/srv/Type_Request`` or ``pkg/Type`` (a message).

        Raises:
            RecordingError: the name has another form, or a ``srv`` name lacks the
                ``_Request``/``_Response`` suffix.
        """
        match = _TYPE_NAME_RE.match(type_name) if isinstance(type_name, str) else None
        if match is None:
            raise RecordingError(
                f"type name must look like 'pkg/msg/Type' or 'pkg/srv/Type_Request' "
                f'(got {type_name!r})')
        package, kind, name = match.group(1), match.group(2) or 'msg', match.group(3)
        if kind == 'srv' and not name.endswith(_SRV_SUFFIXES):
            raise RecordingError(
                f"a service type is recorded as its '_Request' or '_Response' part "
                f'(got {type_name!r})')
        return cls(package, kind, name)

    @property
    def full(self) -> str:
        """Name as rosbag2 writes it in topic metadata and schema names: ``pkg/kind/Type``."""
        return f'{self.package}/{self.kind}/{self.name}'

    @property
    def short(self) -> str:
        """Name as it appears after ``MSG:`` in a concatenated definition: ``pkg/Type``."""
        return f'{self.package}/{self.name}'

    @property
    def file_stem(self) -> str:
        """Name of the interface file without extension (a service drops its suffix)."""
        if self.kind == 'srv':
            return self.name.rsplit('_', 1)[0]
        return self.name


def default_search_prefixes() -> list[Path]:
    """Install prefixes searched for interface files: ``AMENT_PREFIX_PATH``, then ``sys.prefix``.

    Returns:
        Prefixes in search order, without duplicates.
    """
    prefixes: list[Path] = []
    for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if entry:
            prefixes.append(Path(entry))
    prefixes.append(Path(sys.prefix))
    unique: list[Path] = []
    for prefix in prefixes:
        if prefix not in unique:
            unique.append(prefix)
    return unique


def split_service(text: str, part: str) -> str:
    """Return the request or response part of a ``.srv`` text.

    Args:
        text: full ``.srv`` text (request, a line ``---``, response).
        part: ``_Request`` or ``_Response``.

    Raises:
        RecordingError: the text has no ``---`` separator line, or ``part`` is unknown.
    """
    lines = text.splitlines()
    separators = [i for i, line in enumerate(lines) if line.strip() == '---']
    if not separators:
        raise RecordingError(f"service definition has no '---' separator line: {text[:80]!r}")
    cut = separators[0]
    if part == '_Request':
        return '\n'.join(lines[:cut])
    if part == '_Response':
        return '\n'.join(lines[cut + 1:])
    raise RecordingError(f"service part must be '_Request' or '_Response' (got {part!r})")


def field_dependencies(text: str, package: str) -> list[TypeName]:
    """Message types that the fields of one definition text refer to, in order, each once.

    Built-in types are skipped; ``Header`` means ``std_msgs/Header``; a type without a package
    belongs to ``package``. Constants (built-in types only) and comments are ignored.

    Args:
        text: one ``.msg`` text (or one part of a ``.srv``).
        package: package of the type the text defines.

    Raises:
        RecordingError: a line does not start with a valid field type.
    """
    found: list[TypeName] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split('#', 1)[0].strip() if not _is_string_constant(raw) else raw.strip()
        if not line:
            continue
        token = line.split()[0]
        match = _FIELD_TYPE_RE.match(token)
        if match is None:
            raise RecordingError(
                f"line {number} of a '{package}' definition has no valid field type: {raw!r}")
        base = match.group('base')
        if base in BUILTIN_TYPES:
            continue
        if '/' in base:
            dep = TypeName.parse(base)
        elif base == 'Header':
            dep = TypeName('std_msgs', 'msg', 'Header')
        else:
            dep = TypeName(package, 'msg', base)
        if dep.kind != 'msg':
            raise RecordingError(f'a field cannot have a service type: {raw!r}')
        if dep not in found:
            found.append(dep)
    return found


@dataclass(frozen=True)
class Field:
    """One field of a message definition.

    Attributes:
        name: field name.
        nested: message type of the field (or of its elements), None for built-in types.
        is_array: whether the field is an array or sequence.
    """

    name: str
    nested: TypeName | None
    is_array: bool


def parse_fields(text: str, package: str) -> list[Field]:
    """Fields of one definition text, constants excluded.

    Args:
        text: one ``.msg`` text (or one part of a ``.srv``).
        package: package of the type the text defines.

    Raises:
        RecordingError: a line is not a valid field or constant.
    """
    fields: list[Field] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        if _is_string_constant(raw):
            continue
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or _FIELD_TYPE_RE.match(tokens[0]) is None:
            raise RecordingError(
                f"line {number} of a '{package}' definition is not a field: {raw!r}")
        if re.match(r'^\S+\s+[A-Za-z0-9_]+\s*=', line):
            continue  # a constant
        deps = field_dependencies(tokens[0] + ' x', package)
        fields.append(Field(tokens[1], deps[0] if deps else None, tokens[0].endswith(']')))
    return fields


def _is_string_constant(line: str) -> bool:
    """Whether a line declares a string constant (whose value may contain ``#``)."""
    stripped = line.strip()
    return bool(re.match(r'^w?string(?:<=\d+)?\s+[A-Z][A-Z0-9_]*\s*=', stripped))


class DefinitionLibrary:
    """Finds message definitions and builds full ``ros2msg`` schema texts.

    Args:
        prefixes: install prefixes to search (each holding ``share/<pkg>/msg``); defaults to
            :func:`default_search_prefixes` evaluated at each look-up.
        register_defaults: pre-register definitions of types usually missing here
            (``tf2_msgs/msg/TFMessage``).
    """

    def __init__(self, prefixes: Sequence[Path] | None = None,
                 register_defaults: bool = True) -> None:
        self._prefixes = None if prefixes is None else [Path(p) for p in prefixes]
        self._texts: dict[TypeName, str] = {}
        self._hashes: dict[TypeName, str] = {}
        self._registered: set[TypeName] = set()
        if register_defaults:
            self.register(TF_MESSAGE_TYPE, TF_MESSAGE_DEFINITION, TF_MESSAGE_HASH)

    @property
    def prefixes(self) -> list[Path]:
        """Install prefixes searched, in order."""
        return list(self._prefixes) if self._prefixes is not None else default_search_prefixes()

    def register(self, type_name: str, text: str, type_hash: str = '') -> None:
        """Register the definition text of a type (its own text, without dependencies).

        A registered text takes precedence over installed files. Its dependencies must be
        registered or installed when a schema is built.

        Args:
            type_name: ``pkg/msg/Type`` (or ``pkg/srv/Type_Request``).
            text: the ``.msg`` text of the type.
            type_hash: its ``RIHS01_...`` type description hash, or ``""`` if unknown.

        Raises:
            RecordingError: the name or the text is invalid.
        """
        parsed = TypeName.parse(type_name)
        if not isinstance(text, str):
            raise RecordingError(f'definition of {type_name} must be text (got {text!r})')
        field_dependencies(text, parsed.package)
        self._texts[parsed] = text.rstrip()
        self._hashes[parsed] = type_hash
        self._registered.add(parsed)

    def is_registered(self, type_name: str) -> bool:
        """Whether ``type_name`` was registered from text (not read from an installed file)."""
        return TypeName.parse(type_name) in self._registered

    def interface_file(self, type_name: str) -> Path:
        """Installed ``.msg``/``.srv`` file that defines ``type_name``.

        Raises:
            RecordingError: no prefix holds the file; the message lists the places searched.
        """
        parsed = TypeName.parse(type_name)
        suffix = '.srv' if parsed.kind == 'srv' else '.msg'
        relative = Path('share', parsed.package, parsed.kind, parsed.file_stem + suffix)
        searched = []
        for prefix in self.prefixes:
            candidate = prefix / relative
            if candidate.is_file():
                return candidate
            searched.append(str(candidate))
        raise RecordingError(
            f'no definition of {parsed.full}: not registered and none of {searched} exists')

    def own_text(self, type_name: str) -> str:
        """Definition text of one type, without its dependencies (trailing blanks removed).

        Raises:
            RecordingError: the type is neither registered nor installed, or unreadable.
        """
        parsed = TypeName.parse(type_name)
        if parsed not in self._texts:
            path = self.interface_file(parsed.full)
            try:
                text = path.read_text(encoding='utf-8')
            except (OSError, UnicodeDecodeError) as exc:
                raise RecordingError(f'cannot read definition {path}: {exc}') from exc
            if parsed.kind == 'srv':
                text = split_service(text, '_' + parsed.name.rsplit('_', 1)[1])
            self._texts[parsed] = text.rstrip()
        return self._texts[parsed]

    def fields(self, type_name: str) -> list[Field]:
        """Fields of ``type_name`` (constants excluded), in definition order.

        Raises:
            RecordingError: the definition is missing or invalid.
        """
        parsed = TypeName.parse(type_name)
        return parse_fields(self.own_text(parsed.full), parsed.package)

    def dependencies(self, type_name: str) -> list[TypeName]:
        """All message types ``type_name`` depends on, depth first, each once, itself excluded.

        Raises:
            RecordingError: a definition is missing or invalid.
        """
        root = TypeName.parse(type_name)
        order: list[TypeName] = []

        def visit(current: TypeName) -> None:
            for dep in field_dependencies(self.own_text(current.full), current.package):
                if dep != root and dep not in order:
                    order.append(dep)
                    visit(dep)

        visit(root)
        return order

    def schema_text(self, type_name: str) -> str:
        """Full ``ros2msg`` schema text: the type's text, then every dependency once.

        Raises:
            RecordingError: a definition is missing or invalid.
        """
        parts = [self.own_text(type_name)]
        for dep in self.dependencies(type_name):
            parts.append(f'{SEPARATOR}\nMSG: {dep.short}\n{self.own_text(dep.full)}')
        return '\n'.join(parts) + '\n'

    def type_hash(self, type_name: str) -> str:
        """``RIHS01_...`` type description hash, or ``""`` when unknown.

        Installed types take it from the ``<Type>.json`` file that rosidl generates next to
        the ``.msg``; registered types from :meth:`register`.
        """
        parsed = TypeName.parse(type_name)
        if parsed in self._hashes:
            return self._hashes[parsed]
        digest = ''
        try:
            path = self.interface_file(parsed.full).with_suffix('.json')
            hashes = json.loads(path.read_text(encoding='utf-8')).get('type_hashes', [])
            digest = next((str(entry.get('hash_string', '')) for entry in hashes
                           if entry.get('type_name') == parsed.full), '')
        except (RecordingError, OSError, ValueError, AttributeError):
            digest = ''
        self._hashes[parsed] = digest
        return digest

    def known_types(self) -> Iterable[str]:
        """Full names of the types read or registered so far."""
        return sorted(t.full for t in self._texts)


_DEFAULT_LIBRARY = DefinitionLibrary()


def default_library() -> DefinitionLibrary:
    """Return the process-wide library, used when a writer is given none."""
    return _DEFAULT_LIBRARY


def message_definition(type_name: str) -> str:
    """Full ``ros2msg`` schema text of ``type_name`` from the default library.

    Raises:
        RecordingError: a definition is missing or invalid.
    """
    return _DEFAULT_LIBRARY.schema_text(type_name)


def register_definition(type_name: str, text: str, type_hash: str = '') -> None:
    """Register a definition text in the default library (see :meth:`DefinitionLibrary.register`).

    Raises:
        RecordingError: the name or the text is invalid.
    """
    _DEFAULT_LIBRARY.register(type_name, text, type_hash)
