"""Reading YAML files the one safe way, with errors that name the file.

`read_yaml` is the plain reader for the robot's own data files. `load_strict_yaml` is for
files people write by hand and the daemon trusts (config, scenarios): bounded in size, no
anchors or aliases (an 862-byte alias bomb expands to gigabytes), no duplicate keys (the
second `rate_hz` silently winning is how robots misbehave), and the line of every key found
in one linear pass over the composed node tree, never over an expanded document.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from yaml.composer import Composer
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

MAX_YAML_BYTES = 1 << 20          # hand-written config and scenario files are a few KB
MAX_YAML_DEPTH = 100              # nesting deeper than this is refused before Python recurses

KeyPath = tuple  # of str (mapping keys) and int (sequence indices)


def read_yaml(path: str | Path, what: str, error: type[Exception]):
    """yaml.safe_load of `path`; an unreadable file or bad YAML raises `error` naming it."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {exc}") from None


def format_key_path(keys: KeyPath) -> str:
    """('executor', 'layers', 1) -> 'executor.layers[1]'."""
    out = ""
    for k in keys:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


@dataclass(frozen=True)
class YamlDocument:
    """A parsed file and the 1-based line of every key and sequence item, by key path."""

    path: Path
    data: object
    lines: dict[KeyPath, int] = field(default_factory=dict, repr=False)

    def line(self, keys: KeyPath) -> int | None:
        """Line of `keys`, or of its nearest ancestor that has one."""
        for n in range(len(keys), 0, -1):
            line = self.lines.get(tuple(keys[:n]))
            if line:
                return line
        return None


class _StrictError(Exception):
    def __init__(self, line: int | None, message: str):
        super().__init__(message)
        self.line = line


class _StrictLoader(Composer, getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """libyaml's parser under PyYAML's composer, so every node passes `compose_node` and
    an anchor or alias is refused where it stands, before anything is composed from it."""

    def __init__(self, stream):
        super(Composer, self).__init__(stream)
        Composer.__init__(self)
        self._depth = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, AliasEvent) or getattr(event, "anchor", None) is not None:
            kind = "alias *" if isinstance(event, AliasEvent) else "anchor &"
            raise _StrictError(event.start_mark.line + 1,
                               f"YAML anchors and aliases are not allowed ({kind}{event.anchor})")
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _StrictError(event.start_mark.line + 1, f"nested deeper than {MAX_YAML_DEPTH} levels")
            return Composer.compose_node(self, parent, index)
        finally:
            self._depth -= 1


def _key_lines(root) -> dict[KeyPath, int]:
    """Line of every key and item in one pass over the node tree; duplicate keys refused."""
    lines: dict[KeyPath, int] = {}
    stack = [(root, ())]
    while stack:
        node, path = stack.pop()
        if isinstance(node, MappingNode):
            seen: dict[tuple[str, str], int] = {}
            for k, v in node.value:
                name = k.value if isinstance(k, ScalarNode) else f"<{k.id}>"
                line = k.start_mark.line + 1
                key = path + (str(name),)
                if isinstance(k, ScalarNode):
                    ident = (k.tag, k.value)
                    if ident in seen:
                        raise _StrictError(line, f"key '{format_key_path(key)}': duplicate key "
                                                 f"(first at line {seen[ident]})")
                    seen[ident] = line
                lines[key] = line
                stack.append((v, key))
        elif isinstance(node, SequenceNode):
            for i, item in enumerate(node.value):
                key = path + (i,)
                lines[key] = item.start_mark.line + 1
                stack.append((item, key))
    return lines


def load_strict_yaml(path: str | Path, what: str, error: type[Exception],
                     max_bytes: int = MAX_YAML_BYTES) -> YamlDocument:
    """Read a hand-written YAML file strictly (see the module docstring). Every failure
    raises `error` as "file:line: message" (the line where known)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size > max_bytes:
                raise error(f"{path}: {what} is {size} bytes, over the {max_bytes}-byte limit")
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    if len(raw) > max_bytes:  # grew since the stat
        raise error(f"{path}: {what} is over the {max_bytes}-byte limit")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: {what} is not UTF-8 text (byte {exc.start})") from None
    loader = _StrictLoader(text)
    try:
        node = loader.get_single_node()
        lines = _key_lines(node) if node is not None else {}
        data = loader.construct_document(node) if node is not None else None
    except _StrictError as exc:
        where = f"{path}:{exc.line}" if exc.line else str(path)
        raise error(f"{where}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        raise error(f"{where}: not valid YAML: {getattr(exc, 'problem', None) or exc}") from None
    finally:
        loader.dispose()
    return YamlDocument(path, data, lines)
