"""Strict YAML reading with a line number for every key path.

PyYAML resolves YAML 1.1 scalars: `no`, `on`, `yes`, `off` become booleans, `1:30` becomes
90, `010` becomes 8 (octal), `0x1f` 31 and `1_000` 1000. Task files are YAML 1.2 in spirit,
so such plain scalars are refused with a message asking to write them plainly or quote them;
duplicate keys (silently last-wins in PyYAML) are refused too. Aliases are expanded, but not
recursive ones, nor beyond MAX_NODES values in all; nesting is limited to MAX_DEPTH levels.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import yaml

from compiler.errors import TaskError

KeyPath = tuple  # tuple of str | int, e.g. ("workpiece", "polygons", 0, "outline")

_BOOL_OK = {"true", "false"}
_NON_DECIMAL_INT = re.compile(r"^[-+]?(0[0-9_]+|0x[0-9a-fA-F_]+|0b[01_]+|[0-9]+_[0-9_]*)$")
_SEXAGESIMAL = re.compile(r"^[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?$")
MAX_DEPTH = 100        # nested collections (a task file needs 7; PyYAML's composer recurses)
MAX_NODES = 100_000    # values after expanding aliases (a task file has about 1,000)


class _Loader(yaml.SafeLoader):
    """SafeLoader whose composer refuses nesting deeper than MAX_DEPTH (no RecursionError)."""

    def __init__(self, text: str, file: str):
        super().__init__(text)
        self._file, self._depth = file, 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise TaskError(f"nested more than {MAX_DEPTH} levels deep", file=self._file,
                                line=mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


@dataclass
class Document:
    """A parsed YAML document and where each of its nodes came from."""

    file: str
    data: object
    lines: dict = field(default_factory=dict)  # KeyPath -> 1-based line

    def line_of(self, path: KeyPath) -> int | None:
        """Line of the deepest existing prefix of `path` (the culprit or its parent)."""
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return self.lines.get((), 1)

    def error(self, path: KeyPath, message: str) -> TaskError:
        return TaskError(message, file=self.file, line=self.line_of(path), key=format_path(path))


def format_path(path: KeyPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "<top>"


def read_yaml(text: str, file: str) -> Document:
    try:
        loader = _Loader(text, file)  # the reader refuses control characters right here
        try:
            root = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise TaskError(f"not valid YAML: {problem}", file=file, line=line) from None
    doc = Document(file=file, data=None)
    if root is None:
        raise TaskError("the file is empty", file=file, line=1)
    loader = yaml.SafeLoader("")
    doc.data = _build(root, (), doc, loader, set(), [0])
    return doc


def _build(node, path: KeyPath, doc: Document, loader, active: set, count: list) -> object:
    """active: ids of the collection nodes being built (an alias to one of them is a cycle);
    count: [values built so far] (aliases can expand exponentially)."""
    doc.lines[path] = node.start_mark.line + 1
    count[0] += 1
    if count[0] > MAX_NODES:
        raise doc.error(path, f"more than {MAX_NODES} values after expanding aliases")
    if id(node) in active:
        raise doc.error(path, "recursive alias: this value contains itself")
    if len(path) > MAX_DEPTH:  # aliases inside aliases can nest deeper than the text does
        raise doc.error(path, f"nested more than {MAX_DEPTH} levels deep")
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
        active.add(id(node))
        try:
            return _build_collection(node, path, doc, loader, active, count)
        finally:
            active.discard(id(node))
    try:
        value = loader.construct_object(node, deep=True)
    except Exception:  # noqa: BLE001 - for a bad explicit tag (!!int abc, !!bool maybe,
        # !!timestamp x, !!python/...) PyYAML's constructors raise ValueError, KeyError,
        # IndexError, AttributeError or ConstructorError
        shown = f"'{node.value}'" if len(node.value) <= 40 else "the value"
        tag = node.tag.replace("tag:yaml.org,2002:", "!!")
        raise doc.error(path, f"cannot read {shown} with the tag {tag}; remove the tag") from None
    return _check_plain(node, value, path, doc)


def _build_collection(node, path, doc, loader, active, count) -> object:
    if isinstance(node, yaml.MappingNode):
        out: dict = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise TaskError("mapping keys must be plain names", file=doc.file,
                                line=key_node.start_mark.line + 1, key=format_path(path))
            key = key_node.value
            if key in out:
                raise TaskError(f"duplicate key '{key}' (first given on line "
                                f"{doc.lines[path + (key,)]})", file=doc.file,
                                line=key_node.start_mark.line + 1,
                                key=format_path(path + (key,)))
            doc.lines[path + (key,)] = key_node.start_mark.line + 1
            out[key] = _build(value_node, path + (key,), doc, loader, active, count)
            doc.lines[path + (key,)] = key_node.start_mark.line + 1
        return out
    return [_build(item, path + (i,), doc, loader, active, count)
            for i, item in enumerate(node.value)]


def _check_plain(node, value, path: KeyPath, doc: Document) -> object:
    if node.style is None:  # plain scalar: check for YAML 1.1 surprises
        if isinstance(value, bool) and node.value.lower() not in _BOOL_OK:
            raise doc.error(path, f"'{node.value}' is read as the boolean {value} by YAML 1.1;"
                                  f" write true/false, or quote it if you mean text")
        if (isinstance(value, (int, float)) and not isinstance(value, bool)
                and _SEXAGESIMAL.match(node.value)):
            raise doc.error(path, f"'{node.value}' is read as a base-60 number by YAML 1.1;"
                                  f" quote it")
        if (isinstance(value, int) and not isinstance(value, bool)
                and _NON_DECIMAL_INT.match(node.value)):
            raise doc.error(path, f"'{node.value}' is read as the number {value} by YAML 1.1 "
                                  f"(octal, hexadecimal or with '_'); write {value}, or quote "
                                  f"it if you mean text")
    return value
