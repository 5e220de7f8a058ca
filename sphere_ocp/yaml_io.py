"""Schema-agnostic YAML helpers shared by every domain's parser.

Each domain (the robot in :mod:`sphere_ocp.model`, the problem in :mod:`sphere_ocp.ocp`,
the sweep in :mod:`sphere_ocp.sweep`, the catalog in :mod:`sphere_ocp.analysis`) parses
its own section on these; every error is a :class:`~sphere_ocp.errors.ConfigError`
naming the file, the dotted key and what was expected.

Every YAML file the package reads goes through :func:`read_yaml_mapping`, which holds
them all to the same rules (docs/problem-files.md, "YAML rules"):

* at most :data:`MAX_YAML_BYTES` bytes, UTF-8 (a leading byte-order mark is dropped);
* no key twice in one mapping;
* YAML 1.2 numbers and booleans: ``1e-2``, ``1E5``, ``.5`` are floats; only
  ``true``/``false`` (``True``, ``TRUE``, ...) are booleans, so ``yes``, ``no``,
  ``on`` and ``off`` stay strings and a boolean setting refuses them;
* aliases may repeat at most :data:`MAX_ALIAS_EXPANSION` characters in all, never
  their own anchor, and nothing nests deeper than :data:`MAX_DEPTH` levels.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from sphere_ocp.errors import ConfigError, shown

MAX_YAML_BYTES = 1024 * 1024
"""The largest YAML file read [bytes]: a problem with 1,000 zones takes about 45 kB."""
MAX_ALIAS_EXPANSION = 100_000
"""What all the aliases (``*name``) of a file may repeat, in characters of the values
they stand for (plus one per list, mapping and value), so that a few lines of aliases
cannot stand for gigabytes (the "billion laughs")."""
MAX_DEPTH = 100
"""The deepest nesting of lists and mappings (aliases included) a file may have."""

_BOOL_TAG = "tag:yaml.org,2002:bool"
_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"
_INT_TAG = "tag:yaml.org,2002:int"
# YAML 1.2's core schema: a float has a point or an exponent (a bare 12 stays an int).
_FLOAT_12 = re.compile(
    r"""^(?:[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9]+[eE][-+]?[0-9]+
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_BOOL_12 = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")


class _InputError(yaml.YAMLError):
    """A rule of :func:`read_yaml_mapping` broken at a place of the file."""

    def __init__(self, reason: str, mark: Any, key: str | None = None):
        super().__init__(reason)
        self.reason = reason
        self.line = None if mark is None else mark.line + 1
        self.key = key


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats and booleans, aliases measured as
    they are composed and nesting bounded; :meth:`check_keys_once` refuses repeated
    keys. One instance reads one file."""

    yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in (_BOOL_TAG, _FLOAT_TAG)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream: str):
        super().__init__(stream)
        self._size: dict[int, tuple[int, int]] = {}  # id(node) -> (size, depth), once composed
        self._open: set[str] = set()  # anchors whose node is being composed
        self._level = 0
        self._repeated = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        if self.check_event(AliasEvent):
            anchor = self.peek_event().anchor
            mark = self.peek_event().start_mark
            if anchor in self._open:
                raise _InputError(f"the alias *{anchor[:60]} is inside its own anchor", mark)
            node = super().compose_node(parent, index)  # refuses an undefined alias
            size, depth = self._size[id(node)]
            self._repeated += size
            if self._repeated > MAX_ALIAS_EXPANSION:
                raise _InputError(
                    f"the aliases repeat more than {MAX_ALIAS_EXPANSION} characters of "
                    "values; write the values out, or repeat less",
                    mark,
                )
            if self._level + depth >= MAX_DEPTH:
                raise _InputError(f"nested deeper than {MAX_DEPTH} levels", mark)
            return node
        event = self.peek_event()
        if self._level >= MAX_DEPTH:
            raise _InputError(f"nested deeper than {MAX_DEPTH} levels", event.start_mark)
        anchor = event.anchor
        if anchor is not None:
            self._open.add(anchor)
        self._level += 1
        try:
            node = super().compose_node(parent, index)
        finally:
            self._level -= 1
            self._open.discard(anchor)
        self._measure(node)
        return node

    def _measure(self, node: Node | None) -> None:
        """Record a composed node's size (with what its aliases repeat) and depth."""
        if node is None:
            return
        if isinstance(node, ScalarNode):
            self._size[id(node)] = (1 + len(node.value), 0)
            return
        if isinstance(node, SequenceNode):
            children = node.value
        else:
            children = [n for pair in node.value for n in pair]
        sizes = [self._size[id(c)] for c in children]
        self._size[id(node)] = (
            1 + sum(s for s, _ in sizes),
            1 + max((d for _, d in sizes), default=0),
        )

    def construct_object(self, node: Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as exc:  # int("9" * 5000), a 2024-13-45 date
            if node.tag == _INT_TAG:
                reason = f"an integer of {len(node.value)} characters is too long to read"
            else:
                what = shown(node.value) if isinstance(node, ScalarNode) else node.tag
                reason = f"cannot read the value {what}: {exc}"
            raise _InputError(reason, node.start_mark) from None

    def check_keys_once(self, root: Node) -> None:
        """Refuse a key that appears twice in one mapping (keys merged in with ``<<``
        may be overridden), naming its dotted path and both lines."""
        # A path is a linked (parent, step) pair, spelt out only for the message.
        stack: list[tuple[Node, Any]] = [(root, None)]
        done: set[int] = set()
        while stack:
            node, path = stack.pop()
            if id(node) in done:
                continue
            done.add(id(node))
            children: list[tuple[Node, Any]] = []
            if isinstance(node, SequenceNode):
                children = [(c, (path, f"[{i}]")) for i, c in enumerate(node.value)]
            elif isinstance(node, MappingNode):
                lines: dict[Any, int] = {}
                for key_node, value_node in node.value:
                    if key_node.tag == _MERGE_TAG:
                        children.append((value_node, path))
                        continue
                    step: Any = "?"
                    if isinstance(key_node, ScalarNode):
                        key = self.construct_object(key_node)
                        step = key
                        line = key_node.start_mark.line + 1
                        try:
                            first = lines.get(key)
                        except TypeError:  # unhashable: the constructor refuses it
                            first = None
                        if first is not None:
                            where = (f"on line {line}" if first == line
                                     else f"on lines {first} and {line}")  # fmt: skip
                            raise _InputError(
                                f"the key is given twice, {where}; give it once",
                                key_node.start_mark,
                                key=_spell((path, step)),
                            )
                        lines[key] = line
                    children.append((value_node, (path, step)))
            stack.extend(reversed(children))


def _spell(path: Any) -> str:
    """The dotted key of a linked path: ``cost.effort``, ``obstacles[2].x``."""
    steps = []
    while path is not None:
        path, step = path
        steps.append(step)
    out = ""
    for step in reversed(steps):
        if isinstance(step, str) and step.startswith("[") and step.endswith("]"):
            out += step
        else:
            text = str(step) if isinstance(step, str) else shown(step, 40)
            out += f".{text[:60]}" if out else text[:60]
    return out


_FLOAT_FIRST = list("-+0123456789.")
_Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_12, _FLOAT_FIRST)
_Loader.add_implicit_resolver(_BOOL_TAG, _BOOL_12, list("tTfF"))


def _decode(raw: bytes, file: str) -> str:
    """``raw`` as UTF-8 text without a leading byte-order mark, else exit 2 naming where."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"not UTF-8 text: byte 0x{raw[exc.start]:02x} on line {line} is not UTF-8 "
            "(save the file as UTF-8)",
            file=file,
        ) from None
    return text[1:] if text.startswith("\ufeff") else text


def load_yaml_text(text: str, file: str = "<text>") -> Any:
    """Parse one YAML document by the rules of :func:`read_yaml_mapping` (any top level).

    Raises
    ------
    ConfigError
        Naming ``file``, the line and, for a repeated key, its dotted path.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    loader = _Loader(text)
    loader.name = file  # PyYAML's own messages name it
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        loader.check_keys_once(node)
        return loader.construct_document(node)
    except _InputError as exc:
        where = f" (line {exc.line})" if exc.line is not None and exc.key is None else ""
        raise ConfigError(f"{exc.reason}{where}", file=file, key=exc.key) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"not valid YAML ({exc})".replace("\n", " "), file=file) from None
    finally:
        loader.dispose()


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML file whose top level must be a mapping (empty if the file is).

    The one reader of YAML files: see the module's docstring for its rules.

    Raises
    ------
    ConfigError
        Naming the file (and the line or key) when a rule is broken, the file is
        missing or unreadable, or its top level is not a mapping.
    """
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise ConfigError("file not found", file=file)
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror or exc})", file=file) from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(
            f"the file has more than {MAX_YAML_BYTES} bytes (1 MiB), the most a YAML file may "
            'hold (docs/problem-files.md, "YAML rules")',
            file=file,
        )
    data = load_yaml_text(_decode(raw, file), file)
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"expected a mapping of keys at the top level, got {type(data).__name__}",
            file=file,
        )
    return dict(data)


def check_keys(
    mapping: Mapping[str, Any],
    allowed: Iterable[str],
    required: Iterable[str] = (),
    *,
    file: str | None = None,
    prefix: str | None = None,
) -> None:
    """Refuse unknown keys and report missing ones, naming the allowed keys."""
    allowed = list(allowed)
    for key in mapping:
        if key not in allowed:
            full = f"{prefix}.{key}" if prefix else str(key)
            raise ConfigError(
                f"unknown key; allowed keys are: {', '.join(allowed)}", file=file, key=full
            )
    for key in required:
        if key not in mapping:
            full = f"{prefix}.{key}" if prefix else key
            raise ConfigError("missing required key", file=file, key=full)


def relocate(exc: ConfigError, file: str, section: str) -> ConfigError:
    """``exc`` placed in ``file`` under ``section`` (unless its key already is there).

    A key ``a`` becomes ``section.a``; a key already starting with ``section`` is kept;
    no key becomes ``section``. The file of ``exc`` wins over ``file`` if it has one.
    """
    key = exc.key
    if not key:
        key = section
    elif not (key == section or key.startswith(section + ".")):
        key = f"{section}.{key}"
    return ConfigError(exc.reason, file=exc.file or file, key=key)


def section(
    data: Mapping[str, Any],
    name: str,
    file: str | None,
    allowed: Iterable[str] | None = None,
) -> dict[str, Any]:
    """The mapping under ``name`` (empty if absent or null), its keys checked against
    ``allowed`` when given."""
    sec = data.get(name) or {}
    if not isinstance(sec, Mapping):
        raise ConfigError(f"expected a mapping, got {type(sec).__name__}", file=file, key=name)
    if allowed is not None:
        check_keys(sec, allowed, file=file, prefix=name)
    return dict(sec)


def relative_path(value: object, base: Path) -> Path:
    """``value`` as a path, relative to ``base`` unless absolute."""
    path = Path(str(value))
    return path if path.is_absolute() else base / path
