"""Reading layout files as text: strict YAML and JSON, and the line of every field.

Layout files are untrusted, so the YAML safe loader is made stricter (:class:`_LayoutYaml`)
and JSON is read by :mod:`json` with duplicate keys refused; every problem is a one-line
:class:`~warehouse.errors.LayoutError` naming the file and line. The schema itself is
checked by :mod:`warehouse.loaders`; :func:`not_text` also serves the ``.map`` reader.
"""

from __future__ import annotations

import json
import reprlib
from pathlib import Path
from typing import Any

import yaml

from warehouse.errors import LayoutError

MAX_DEPTH = 32
"""Deepest nesting accepted in a layout file (a layout needs 5 levels, down to
``obstacles[i].center[j]``), far below where the recursive YAML composer would exhaust the
stack."""


def not_text(exc: UnicodeDecodeError) -> str:
    """The one-line problem of a file that does not decode as UTF-8 (binary, UTF-16)."""
    return (
        f"not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); save it "
        "as UTF-8"
    )


class _LayoutYaml(yaml.SafeLoader):
    """The safe loader made strict for untrusted files: no aliases (a few hundred bytes of
    nested aliases stand for billions of nodes), no duplicate keys (the last would silently
    win), at most ``MAX_DEPTH`` levels, and unreadable scalars (a 5000-digit int, a date that
    does not exist) reported at their line."""

    def __init__(self, text: str, source: str):
        super().__init__(text)
        self.source = source
        self.depth = 0

    def fail(self, node: yaml.Node | yaml.Event, problem: str) -> LayoutError:
        return LayoutError(f"{self.source}:{node.start_mark.line + 1}: {problem}")

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            raise self.fail(
                event,
                f"YAML alias '*{event.anchor}': anchors and aliases are not allowed in "
                "layout files; write the value out",
            )
        if self.depth == MAX_DEPTH:
            raise self.fail(event, f"nested deeper than {MAX_DEPTH} levels; a layout needs 5")
        self.depth += 1
        node = super().compose_node(parent, index)
        self.depth -= 1
        if isinstance(node, yaml.MappingNode):
            seen: dict[tuple[str, Any], int] = {}
            for key, _ in node.value:
                if not isinstance(key, yaml.ScalarNode):
                    continue
                line = key.start_mark.line + 1
                if (key.tag, key.value) in seen:
                    raise self.fail(
                        key,
                        f"duplicate key {key.value!r} on lines {seen[key.tag, key.value]} "
                        f"and {line}; keep one",
                    )
                seen[key.tag, key.value] = line
        return node

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except LayoutError:
            raise
        except ValueError as exc:
            raise self.fail(node, f"cannot read this value: {exc}") from None
        except (LookupError, AttributeError, TypeError):
            # PyYAML's scalar constructors index and match blindly: an explicitly tagged
            # scalar they cannot parse (!!int '', !!bool x, !!timestamp x) fails like this.
            shown = reprlib.repr(node.value) if isinstance(node, yaml.ScalarNode) else "it"
            tag = node.tag.replace("tag:yaml.org,2002:", "!!")
            raise self.fail(node, f"cannot read {shown} as {tag}; drop the tag or fix the "
                            "value") from None


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _read_yaml(path: Path, text: str) -> tuple[yaml.Node | None, Any]:
    """The node tree (for line numbers) and the data of a YAML text."""
    loader = None
    try:
        loader = _LayoutYaml(text, str(path))  # its reader checks every character here
        node = loader.get_single_node()
        return node, None if node is None else loader.construct_document(node)
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        raise LayoutError(
            f"{path}:{line}: not valid YAML: {_one_line(str(exc).splitlines()[0])}"
        ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        problem = exc.problem or exc.context or str(exc)
        raise LayoutError(f"{at}: not valid YAML: {_one_line(problem)}") from None
    except yaml.YAMLError as exc:
        raise LayoutError(f"{path}: not valid YAML: {_one_line(str(exc))}") from None
    finally:
        if loader is not None:
            loader.dispose()


def _read_json(path: Path, text: str) -> Any:
    """The data of a JSON text: duplicate keys are refused (``json`` keeps the last)."""

    def unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise LayoutError(f"{path}: duplicate key {key!r} in a JSON object; keep one")
            out[key] = value
        return out

    try:
        return json.loads(text, object_pairs_hook=unique)
    except json.JSONDecodeError as exc:
        raise LayoutError(f"{path}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    except RecursionError:
        raise LayoutError(f"{path}: not valid JSON: nested too deeply") from None
    except LayoutError:
        raise
    except ValueError as exc:  # an int of more digits than Python converts
        raise LayoutError(f"{path}: not valid JSON: {_one_line(str(exc))}") from None


def node_lines(
    node: yaml.Node, path: str, out: dict[str, int], columns: dict[str, int], text: list[str]
) -> None:
    """Record the 1-based line of every field path in a composed YAML tree, and the line and
    first column of every line of a literal block string (``path[i]``)."""
    out[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            child = f"{path}.{key.value}" if path else str(key.value)
            node_lines(value, child, out, columns, text)
            out[child] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            node_lines(item, f"{path}[{i}]", out, columns, text)
    elif isinstance(node, yaml.ScalarNode) and node.style == "|":
        # A literal block starts on the line after its indicator and keeps every line, so
        # value line i is file line start + 1 + i, indented by what the value lacks.
        for i, line in enumerate(node.value.split("\n")):
            at = node.start_mark.line + 1 + i
            if at < len(text):
                out[f"{path}[{i}]"] = at + 1
                columns[f"{path}[{i}]"] = len(text[at]) - len(line) + 1


def read_structured(path: Path) -> tuple[Any, dict[str, int], dict[str, int]]:
    """The data of a ``.yaml``/``.yml``/``.json`` layout file, the 1-based line of every field
    path and the first column of every line of a literal block (see :func:`node_lines`).

    Raises:
        LayoutError: naming the file and line, on text that is not UTF-8, not valid YAML or
            JSON, or uses aliases, duplicate keys or more than ``MAX_DEPTH`` levels.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise LayoutError(f"{path}: {not_text(exc)}") from None
    if path.suffix.lower() == ".json":
        data = _read_json(path, text)
        try:
            # JSON is YAML for the line numbers, except where PyYAML's YAML 1.1 disagrees.
            node, _ = _read_yaml(path, text)
        except LayoutError:
            node = None
    else:
        node, data = _read_yaml(path, text)
    lines: dict[str, int] = {}
    columns: dict[str, int] = {}
    if node is not None:
        node_lines(node, "", lines, columns, text.splitlines())
    return data, lines, columns
