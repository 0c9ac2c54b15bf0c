"""YAML as the config and model files read it: YAML 1.2 scalars, no repeated keys, bounded input.

Internal: not part of the public API (see :mod:`hte_sweep`).

Plain scalars follow the core schema of YAML 1.2, not the YAML 1.1 rules
that PyYAML applies: ``030`` is 30 (1.1: octal 24), ``1:30`` and ``yes``
are strings (1.1: 90 and true), ``1e-4`` is a number (1.1: a string),
``2024-01-01`` is a string (1.1: a date). Whatever a file holds, reading it
is bounded: :func:`read_file` takes regular files of at most
:data:`MAX_FILE_BYTES` in UTF-8, and :func:`load` refuses nesting deeper
than :data:`MAX_DEPTH` and aliases that expand to more than
:data:`MAX_ALIAS_VALUES` values. Every problem is a ``ValueError`` that names
the file and never quotes a whole value (:func:`brief`).

>>> load("a: 030\\nb: 1:30\\nc: 1e-4\\nd: yes\\ne: 0o17\\nf: 0x1F\\n", "config")
{'a': 30, 'b': '1:30', 'c': 0.0001, 'd': 'yes', 'e': 15, 'f': 31}
"""

from __future__ import annotations

import os
import re
import stat

import yaml

from hte_sweep.errors import InputError

MAX_FILE_BYTES = 1_000_000  # a config or model file; the built-in model file is 3 kB
MAX_DEPTH = 64  # nesting levels of mappings and lists; a model file needs 8
MAX_ALIAS_VALUES = 100_000  # values that aliases may add by repeating what their anchors hold
BRIEF_CHARS = 60  # of a value quoted in a message

_CORE_TAG = "tag:yaml.org,2002:"
# The scalar tags of the YAML 1.1 rules that PyYAML's SafeLoader resolves, replaced below by
# those of the YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution).
_YAML11_TAGS = {_CORE_TAG + t for t in ("bool", "int", "float", "timestamp", "value")}
CORE_RESOLVERS = (
    ("bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    ("int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
    (
        "float",
        r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
        "-+.0123456789",
    ),
)


def brief(value, limit: int = BRIEF_CHARS) -> str:
    """``repr(value)``, cut to about ``limit`` characters for a message.

    >>> brief("x" * 100)
    "'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx... (100 characters)"
    >>> brief(list(range(30)))
    '[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, ... (30 values)'
    """
    text = repr(value)
    if len(text) <= limit:
        return text
    size = ""
    if isinstance(value, (str, bytes)):
        size = f" ({len(value):,} characters)"
    elif isinstance(value, (list, tuple, dict, set)):
        size = f" ({len(value):,} values)"
    cut = text[: limit - 4]
    if isinstance(value, (list, tuple, dict, set)) and ", " in cut:
        cut = cut[: cut.rindex(", ") + 2]  # whole items only
    return cut + "..." + size


class YamlLimitError(ValueError):
    """A file exceeds one of the bounds of :func:`load`."""


class RepeatedKeyError(ValueError):
    """A mapping names a key twice."""


class Loader(yaml.SafeLoader):
    """YAML 1.2 core-schema scalars, without repeated keys (PyYAML would keep the last of two
    without a word), with bounded nesting and alias expansion."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliased = 0
        self._sizes: dict[int, int] = {}  # id(node) -> values it holds once its aliases are expanded

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            node = self.anchors.get(event.anchor)
            if node is not None:
                size = self._sizes.get(id(node))
                if size is None:
                    raise YamlLimitError(
                        f"alias *{brief(event.anchor)[1:-1]} at line {event.start_mark.line + 1} "
                        "refers to a node that holds it (a recursive alias)"
                    )
                self._aliased += size
                if self._aliased > MAX_ALIAS_VALUES:
                    raise YamlLimitError(
                        f"aliases expand to more than {MAX_ALIAS_VALUES:,} values (at line "
                        f"{event.start_mark.line + 1}); write the values out instead"
                    )
            return super().compose_node(parent, index)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise YamlLimitError(
                f"nested deeper than {MAX_DEPTH} levels (at line {self.peek_event().start_mark.line + 1})"
            )
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, yaml.MappingNode):
            children = [child for pair in node.value for child in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = node.value
        else:
            children = []
        self._sizes[id(node)] = 1 + sum(self._sizes.get(id(child), 1) for child in children)
        return node

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
            except TypeError:  # an unhashable key, which the base class reports
                continue
            if repeated:
                raise RepeatedKeyError(f"key {brief(key)} given twice (again at line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        """YAML 1.2 integers: decimal (leading zeros allowed), ``0o`` octal, ``0x`` hexadecimal."""
        text = self.construct_scalar(node)
        if text.startswith("0o"):
            return int(text[2:], 8)
        if text.startswith("0x"):
            return int(text[2:], 16)
        return int(text, 10)


Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag not in _YAML11_TAGS]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
for _name, _pattern, _first in CORE_RESOLVERS:
    Loader.add_implicit_resolver(_CORE_TAG + _name, re.compile(_pattern), list(_first))
Loader.add_constructor(_CORE_TAG + "int", Loader.construct_yaml_int)


def read_file(path, what: str) -> str:
    """The text of the file at ``path``: a regular file of at most :data:`MAX_FILE_BYTES`, in UTF-8.

    ``what`` names it in errors (``config``, ``model_files``). A FIFO, a
    device or a directory is refused without reading from it.
    """
    name = repr(str(path))  # a path: bounded by the system, and needed whole
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat then refuses it.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"{what}: cannot read {name}: {exc.strerror}") from None
    except ValueError:  # a NUL byte in the path
        raise InputError(f"{what}: cannot read {name}: the path holds a NUL byte") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file"
        raise InputError(f"{what}: cannot read {name}: {kind}")
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise InputError(f"{what}: cannot read {name}: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise InputError(
            f"{what}: {name} is larger than {MAX_FILE_BYTES:,} bytes, the most a config or model file may hold"
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(
            f"{what}: {name} is not UTF-8 text (byte 0x{data[exc.start]:02x} at line {line}); save it as UTF-8"
        ) from None


def load(text: str, what: str):
    """Parse ``text``; errors name ``what`` (``config``, a model file) and the line."""
    if len(text) > MAX_FILE_BYTES:
        raise InputError(f"{what}: larger than {MAX_FILE_BYTES:,} characters, the most a config or model file may hold")
    try:
        return yaml.load(text, Loader=Loader)
    except (RepeatedKeyError, YamlLimitError) as exc:
        raise InputError(f"{what}: {exc}") from None
    except yaml.YAMLError as exc:
        raise InputError(f"{what}: not valid YAML{_reason(exc)}") from None


def _reason(exc: yaml.YAMLError) -> str:
    """``" at line 3: mapping values are not allowed here"``: where and why, in one line.

    >>> load("a: [1, 2\\nb: 3\\n", "config")
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: config: not valid YAML at line 2: expected ',' or ']', but got ':' (in the flow sequence from line 1)
    """
    mark = getattr(exc, "problem_mark", None)
    text = f" at line {mark.line + 1}" if mark else ""
    problem = getattr(exc, "problem", None)
    if not problem:
        return text
    problem = " ".join(str(problem).split())
    if len(problem) > 2 * BRIEF_CHARS:  # a tag or an alias name may be long
        problem = problem[: 2 * BRIEF_CHARS - 4] + "..."
    text += f": {problem}"
    if "'\\t'" in problem:
        text += " (indent with spaces; YAML does not allow tabs there)"
    context, at = getattr(exc, "context", None), getattr(exc, "context_mark", None)
    started = re.fullmatch(r"while (?:parsing|scanning) an? (.+)", context or "")
    if started and at is not None and at.line != getattr(mark, "line", None):
        # "while parsing a flow sequence": where the unclosed bracket, quote or block began
        text += f" (in the {started[1]} from line {at.line + 1})"
    return text
