"""Reading untrusted text files: the one reader of every input file, strict YAML and JSON,
and the line of every field.

:func:`read_text` reads layouts, ``.map`` and ``.scen`` files alike: only regular files (a
FIFO would block the reader forever, ``/dev/zero`` never ends) of at most ``MAX_FILE_BYTES``
of UTF-8. The YAML safe loader is made stricter (:class:`_LayoutYaml`) and JSON is read by
:mod:`json` with duplicate keys refused; every problem is a one-line
:class:`~warehouse.errors.LayoutError` naming the file and line. The schema itself is
checked by :mod:`warehouse.loaders`.
"""

from __future__ import annotations

import json
import os
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

from warehouse.errors import LayoutError

MAX_DEPTH = 32
"""Deepest nesting accepted in a layout file (a layout needs 5 levels, down to
``obstacles[i].center[j]``), far below where the recursive YAML composer would exhaust the
stack."""
MAX_FILE_BYTES = 4 * 1024 * 1024
"""Largest input file read, in bytes (4 MiB): a map or ``grid:`` block at
``geometry.MAX_CELLS`` is about 1 MB, and the largest MovingAI scenarios are under 100 kB."""
MAX_YAML_NODES = 20_000
"""Most YAML nodes (keys, values, list items) a layout file may hold: PyYAML composes them in
pure Python at about 10,000 a second on a busy 2-core machine, so this bounds the parse to
seconds. A box written out is 11 nodes, so about 1,800 fit; a ``grid:`` block is one node,
and a saved 256 x 256 generated layout is 15. JSON files, parsed in C, take up to
``geometry.MAX_BOXES`` boxes."""

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def read_text(path: Path, what: str, error: type[ValueError] = LayoutError) -> str:
    """The UTF-8 text of an untrusted input file.

    The file is opened without blocking and checked on the open handle, so a FIFO or a
    device swapped in after a check is refused too; at most ``MAX_FILE_BYTES + 1`` bytes
    are read.

    Args:
        path: the file.
        what: what the file is, for messages ("layout", "map", "scenario").
        error: the error class raised (a package's own, e.g. the planners').

    Raises:
        error: naming the file, if it cannot be opened, is not a regular file, is larger
            than ``MAX_FILE_BYTES`` or is not UTF-8 text.
    """
    try:
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror}") from None
    try:
        mode = os.fstat(handle).st_mode
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _KINDS if test(mode)), "a special file")
            raise error(f"{path}: not a regular file ({kind}); give the {what} as a file")
        data = b""
        while len(data) <= MAX_FILE_BYTES:
            chunk = os.read(handle, MAX_FILE_BYTES + 1 - len(data))
            if not chunk:
                break
            data += chunk
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror}") from None
    finally:
        os.close(handle)
    if len(data) > MAX_FILE_BYTES:
        raise error(
            f"{path}: the {what} file is larger than the {MAX_FILE_BYTES:,} bytes allowed; "
            "use a smaller file (larger cells, fewer boxes)"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: {not_text(exc)}") from None


def not_text(exc: UnicodeDecodeError) -> str:
    """The one-line problem of a file that does not decode as UTF-8 (binary, UTF-16)."""
    return (
        f"not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); save it "
        "as UTF-8"
    )


class _LayoutYaml(yaml.SafeLoader):
    """The safe loader made strict for untrusted files: no aliases (a few hundred bytes of
    nested aliases stand for billions of nodes), no duplicate keys (the last would silently
    win) and no merge keys (``<<:`` would bring in keys past that check), at most
    ``MAX_DEPTH`` levels and ``MAX_YAML_NODES`` nodes, and unreadable scalars (a 5000-digit
    int, a date that does not exist) reported at their line."""

    def __init__(self, text: str, source: str):
        super().__init__(text)
        self.source = source
        self.depth = 0
        self.nodes = 0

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
        self.nodes += 1
        if self.nodes > MAX_YAML_NODES:
            raise self.fail(
                event,
                f"more than {MAX_YAML_NODES:,} YAML values; draw obstacles as a 'grid:' block "
                "and zones as rectangles, or write the layout as JSON",
            )
        self.depth += 1
        node = super().compose_node(parent, index)
        self.depth -= 1
        if isinstance(node, yaml.MappingNode):
            seen: dict[tuple[str, Any], int] = {}
            for key, _ in node.value:
                if not isinstance(key, yaml.ScalarNode):
                    continue
                line = key.start_mark.line + 1
                if key.tag == "tag:yaml.org,2002:merge":
                    raise self.fail(
                        key,
                        "YAML merge key '<<': merge keys are not allowed in layout files (they "
                        "can repeat a key unseen); write the keys out",
                    )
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


def _more_nodes_than(data: Any, limit: int) -> bool:
    """Whether parsed JSON holds more than ``limit`` values and keys (YAML nodes)."""
    count, stack = 0, [data]
    while stack and count <= limit:
        item = stack.pop()
        count += 1
        if isinstance(item, dict):
            count += len(item)
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return count > limit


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
        LayoutError: naming the file and line, on a file :func:`read_text` refuses, text that
            is not valid YAML or JSON, or uses aliases, merge keys, duplicate keys, more than
            ``MAX_DEPTH`` levels or more than ``MAX_YAML_NODES`` nodes.
    """
    text = read_text(path, "layout")
    node: yaml.Node | None = None
    if path.suffix.lower() == ".json":
        data = _read_json(path, text)
        try:
            # JSON is YAML for the line numbers, except where PyYAML's YAML 1.1 disagrees;
            # a file too large for the YAML composer goes without them.
            if not _more_nodes_than(data, MAX_YAML_NODES):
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
