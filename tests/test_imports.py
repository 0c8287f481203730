"""Import hygiene of ``warehouse``, ``planners`` and ``sdrl``, read with ``ast`` (nothing is
imported, so a broken module is still checked and the test takes well under a second).

Three rules hold for imports *of project modules* (third-party ones are free, so optional
heavy dependencies such as ray may still be imported where they are used):

(a) no import inside a function or method body: a deferred import hides a cycle instead of
    removing it. The one exception is a package's module-level ``__getattr__`` in its
    ``__init__.py`` (PEP 562): a lazy public name, so that importing a light subpackage does
    not load a heavy sibling (``sdrl.load_policy`` must not load torch for ``sdrl.experts``);
    it dodges no cycle, since nothing imports the package for that name at import time;
(b) none under ``if TYPE_CHECKING:``: the same cycle, hidden from the interpreter only;
(c) the graph of module-level imports is acyclic. ``from pkg import name`` is an edge to the
    submodule ``pkg.name`` when there is one and to ``pkg`` (its ``__init__``) otherwise;
    relative imports are resolved against the importing module's package.

The checker at the top takes the root and the package names, and its self-tests run it on a
small tree built in ``tmp_path`` with a deliberate cycle, a deferred import and a
``TYPE_CHECKING`` import.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("warehouse", "planners", "sdrl")


@dataclass(frozen=True)
class ImportRef:
    """One import of a project module by a project module."""

    importer: str
    """Dotted name of the importing module (``pkg`` for ``pkg/__init__.py``)."""
    target: str
    """Dotted name of the imported module, resolved as in the module docstring."""
    location: str
    """``path/relative/to/root.py:line`` of the import statement."""
    function: str | None
    """Qualified name of the enclosing function or method (``Class.method``), None at module
    (or class body) level."""
    type_checking: bool
    """Whether the import sits under ``if TYPE_CHECKING:``."""

    @property
    def module_level(self) -> bool:
        """Executed when the importer is imported (so an edge of the import graph)."""
        return self.function is None and not self.type_checking


def find_modules(root: Path, packages: Sequence[str]) -> dict[str, Path]:
    """Dotted module name to file of every ``.py`` file under the packages, recursively."""
    modules: dict[str, Path] = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if "__pycache__" in parts:
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    """``TYPE_CHECKING`` or ``typing.TYPE_CHECKING`` (any module alias)."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


class _Collector(ast.NodeVisitor):
    """Every import statement (and literal ``import_module`` call) with its context."""

    def __init__(self) -> None:
        self.found: list[tuple[int, int, str | None, list[str], str | None, bool]] = []
        """(line, level, from-module, names, enclosing function, under TYPE_CHECKING)."""
        self._scopes: list[tuple[str, bool]] = []
        """Enclosing (class or function name, is a function), outermost first."""
        self._type_checking = 0

    def _add(self, line: int, level: int, module: str | None, names: list[str]) -> None:
        in_function = any(is_function for _, is_function in self._scopes)
        function = ".".join(name for name, _ in self._scopes) if in_function else None
        self.found.append((line, level, module, names, function, self._type_checking > 0))

    def _visit_scope(self, node: ast.AST, is_function: bool) -> None:
        self._scopes.append((getattr(node, "name", "<lambda>"), is_function))
        self.generic_visit(node)
        self._scopes.pop()

    def _visit_function(self, node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) -> None:
        self._visit_scope(node, True)

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        self._visit_scope(node, False)

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _visit_function

    def visit_If(self, node: ast.If) -> None:
        test, negated = node.test, False
        if isinstance(test, ast.UnaryOp) and isinstance(test.op, ast.Not):
            test, negated = test.operand, True
        if not _is_type_checking(test):
            self.generic_visit(node)
            return
        self.visit(node.test)
        guarded, runtime = (node.orelse, node.body) if negated else (node.body, node.orelse)
        self._type_checking += 1
        for child in guarded:
            self.visit(child)
        self._type_checking -= 1
        for child in runtime:
            self.visit(child)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node.lineno, 0, alias.name, [])

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        self._add(node.lineno, node.level, node.module, [a.name for a in node.names])

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", None)
        if (
            name in ("import_module", "__import__")
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            self._add(node.lineno, 0, node.args[0].value, [])
        self.generic_visit(node)


def _base_module(importer: str, is_package: bool, level: int, module: str | None) -> str | None:
    """Absolute name of the ``from`` part (None if it climbs above the top level)."""
    if level == 0:
        return module
    package = importer.split(".") if is_package else importer.split(".")[:-1]
    if level - 1 >= len(package):
        return None
    base = package[: len(package) - (level - 1)]
    return ".".join([*base, module] if module else base)


def module_imports(
    name: str, path: Path, root: Path, modules: dict[str, Path], packages: Sequence[str]
) -> list[ImportRef]:
    """The imports of project modules made by module ``name`` (file ``path``)."""
    collector = _Collector()
    collector.visit(ast.parse(path.read_bytes(), filename=str(path)))
    is_package = path.name == "__init__.py"
    refs = []
    for line, level, module, names, function, type_checking in collector.found:
        base = _base_module(name, is_package, level, module)
        if base is None or base.split(".")[0] not in packages:
            continue
        submodules = [f"{base}.{n}" for n in names if f"{base}.{n}" in modules]
        if len(submodules) < len(names) or not names:
            submodules.append(base)  # a name of the module itself, or a plain import
        location = f"{path.relative_to(root).as_posix()}:{line}"
        refs += [
            ImportRef(name, target, location, function, type_checking)
            for target in dict.fromkeys(submodules)
            if target != name
        ]
    return refs


def project_imports(root: Path, packages: Sequence[str]) -> list[ImportRef]:
    """Every import of a project module by a project module under ``root``."""
    modules = find_modules(root, packages)
    return [
        ref
        for name, path in modules.items()
        for ref in module_imports(name, path, root, modules, packages)
    ]


def deferred_imports(refs: Iterable[ImportRef]) -> list[str]:
    """Rule (a): ``file:line: module`` of each project import inside a function body."""
    return [
        f"{r.location}: imports {r.target} inside {r.function}()"
        for r in refs
        if r.function is not None and not _lazy_export(r)
    ]


def _lazy_export(ref: ImportRef) -> bool:
    """A PEP 562 ``__getattr__`` of a package ``__init__.py`` (see rule (a))."""
    return ref.function == "__getattr__" and ref.location.split(":")[0].endswith("__init__.py")


def type_checking_imports(refs: Iterable[ImportRef]) -> list[str]:
    """Rule (b): ``file:line: module`` of each project import under ``if TYPE_CHECKING:``."""
    return [
        f"{r.location}: imports {r.target} under if TYPE_CHECKING" for r in refs if r.type_checking
    ]


def import_graph(refs: Iterable[ImportRef]) -> dict[str, dict[str, ImportRef]]:
    """Importer to imported module to the first module-level import making that edge."""
    graph: dict[str, dict[str, ImportRef]] = {}
    for ref in refs:
        if ref.module_level:
            graph.setdefault(ref.importer, {}).setdefault(ref.target, ref)
    return graph


def _strongly_connected(graph: dict[str, dict[str, ImportRef]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one module, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph.get(node, {}):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(components)


def _shortest_cycle(graph: dict[str, dict[str, ImportRef]], members: list[str]) -> list[str]:
    """A shortest cycle through ``members[0]`` inside the component, as a module list."""
    start, inside = members[0], set(members)
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for succ in sorted(graph.get(node, {})):
                if succ == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return path[::-1]
                if succ in inside and succ not in parents:
                    parents[succ] = node
                    following.append(succ)
        frontier = following
    raise AssertionError(f"no cycle through {start} in its own component")


def import_cycles(refs: Iterable[ImportRef]) -> list[list[str]]:
    """Rule (c): one cycle (a list of modules, each importing the next and the last the
    first) per strongly connected component of the module-level import graph."""
    graph = import_graph(refs)
    return [_shortest_cycle(graph, members) for members in _strongly_connected(graph)]


def describe_cycle(refs: Iterable[ImportRef], cycle: list[str]) -> str:
    """``a -> b -> a`` followed by the ``file:line`` of each edge."""
    graph = import_graph(refs)
    edges = [graph[a][b] for a, b in zip(cycle, [*cycle[1:], cycle[0]], strict=True)]
    chain = " -> ".join([*cycle, cycle[0]])
    return chain + "".join(f"\n    {e.location}: {e.importer} imports {e.target}" for e in edges)


# -- the project ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def refs() -> list[ImportRef]:
    return project_imports(REPO, PACKAGES)


def test_every_package_is_scanned() -> None:
    modules = find_modules(REPO, PACKAGES)
    assert set(PACKAGES) <= set(modules), f"package __init__ missing from {sorted(modules)}"
    for package in PACKAGES:
        assert sum(m.startswith(f"{package}.") for m in modules) >= 3, package


def test_no_project_module_is_imported_inside_a_function(refs: list[ImportRef]) -> None:
    found = deferred_imports(refs)
    assert not found, (
        "deferred imports of project modules (import at the top; break the "
        "cycle they dodge by moving shared code):\n" + "\n".join(found)
    )


def test_no_project_module_is_imported_under_type_checking(refs: list[ImportRef]) -> None:
    found = type_checking_imports(refs)
    assert not found, (
        "project imports under `if TYPE_CHECKING:` (import at runtime; with "
        "`from __future__ import annotations` this costs nothing):\n" + "\n".join(found)
    )


def test_module_level_imports_are_acyclic(refs: list[ImportRef]) -> None:
    cycles = import_cycles(refs)
    assert not cycles, "import cycles:\n" + "\n".join(describe_cycle(refs, c) for c in cycles)


SDRL_FLOORS = (
    ("sdrl.errors",),
    ("sdrl.common",),
    ("sdrl.experts",),
    ("sdrl.nn",),
    ("sdrl.training",),
    ("sdrl.learners",),
    ("sdrl.deploy",),
    ("sdrl.reporting",),
    ("sdrl.benchmark",),
    ("sdrl",),
)
"""The floors of ``sdrl``, bottom first: shared errors; command-line, file and progress
helpers; the torch-free expert pipeline; networks and buffers; the training machinery
(configs, run directory, checkpoints, session, loop, evaluation); the learners; the trained
policy for users; reports (compare, claims, figures, Rerun); the held-out benchmark; and the
entry points directly under ``sdrl/`` (``sdrl.train``, ``sdrl.compare``, ...). A module may
import its own floor and the floors below it, never one above."""
SDRL_TOP_LEVEL_LIMIT = 12
"""Modules directly under ``sdrl/`` (entry points, ``errors``, the package files)."""


def floor_of(module: str, floors: Sequence[tuple[str, ...]]) -> int | None:
    """Index of the floor whose longest matching prefix names ``module`` (None: none)."""
    best: tuple[int, int] | None = None
    for index, prefixes in enumerate(floors):
        for prefix in prefixes:
            inside = module == prefix or module.startswith(prefix + ".")
            if inside and (best is None or len(prefix) > best[0]):
                best = (len(prefix), index)
    return None if best is None else best[1]


def upward_imports(refs: Iterable[ImportRef], floors: Sequence[tuple[str, ...]]) -> list[str]:
    """``file:line`` of every import of a module on a higher floor than its importer."""
    found = []
    for ref in refs:
        low, high = floor_of(ref.importer, floors), floor_of(ref.target, floors)
        if low is not None and high is not None and high > low:
            found.append(f"{ref.location}: {ref.importer} (floor {low}) imports "
                         f"{ref.target} (floor {high})")
    return found


def test_sdrl_imports_run_down_its_floors(refs: list[ImportRef]) -> None:
    found = upward_imports(refs, SDRL_FLOORS)
    assert not found, "imports that run up the floors of sdrl:\n" + "\n".join(found)


def test_every_sdrl_module_has_a_floor_and_a_name_of_its_own() -> None:
    modules = find_modules(REPO, ("sdrl",))
    top = sorted(path.name for path in (REPO / "sdrl").glob("*.py"))
    assert len(top) <= SDRL_TOP_LEVEL_LIMIT, f"{len(top)} modules under sdrl/: {top}"
    for module in modules:
        assert floor_of(module, SDRL_FLOORS) is not None, module
    names: dict[str, str] = {}
    for module, path in modules.items():
        if path.name in ("__init__.py", "__main__.py"):
            continue
        leaf = module.rsplit(".", 1)[-1]
        assert leaf not in names, f"{module} and {names[leaf]} share the name {leaf!r}"
        names[leaf] = module


def test_checker_finds_an_import_that_runs_up() -> None:
    floors = (("low",), ("high",))
    ref = ImportRef("low.a", "high.b", "low/a.py:3", None, False)
    assert upward_imports([ref], floors) == ["low/a.py:3: low.a (floor 0) imports high.b (floor 1)"]
    down = ImportRef("high.b", "low.a", "high/b.py:1", None, False)
    assert upward_imports([down], floors) == []
    assert floor_of("sdrl.training.config", SDRL_FLOORS) == 4
    assert floor_of("sdrl.train", SDRL_FLOORS) == len(SDRL_FLOORS) - 1


# -- the checker itself, on a tree with known faults ---------------------------------------


def _write_tree(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


FAULTY_TREE = {
    "alpha/__init__.py": "from alpha.core import Thing\n",
    "alpha/core.py": "import numpy\n\nfrom . import util\n\nThing = util.helper\n",
    "alpha/util.py": (
        "from typing import TYPE_CHECKING\n"
        "\n"
        "from alpha import core  # the cycle: core -> util -> core\n"
        "\n"
        "if TYPE_CHECKING:\n"
        "    from beta.model import Model\n"
        "\n"
        "\n"
        "def helper():\n"
        "    import json\n"  # third-party (stdlib) inside a function: allowed
        "\n"
        "    from beta.model import Model\n"
        "    return Model, json\n"
    ),
    "beta/__init__.py": "",
    "beta/model.py": "from alpha import Thing\n\n\nclass Model:\n    x = Thing\n",
    "beta/deep/__init__.py": "",
    "beta/deep/leaf.py": (
        "import importlib\n"
        "\n"
        "from .. import model\n"
        "from ..model import Model\n"
        "\n"
        "\n"
        "class Leaf:\n"
        "    def load(self):\n"
        "        return importlib.import_module('alpha.util'), model, Model\n"
    ),
}


def test_checker_finds_the_deferred_type_checking_and_cyclic_imports(tmp_path: Path) -> None:
    _write_tree(tmp_path, FAULTY_TREE)
    refs = project_imports(tmp_path, ("alpha", "beta"))
    assert deferred_imports(refs) == [
        "alpha/util.py:12: imports beta.model inside helper()",
        "beta/deep/leaf.py:9: imports alpha.util inside Leaf.load()",
    ]
    assert type_checking_imports(refs) == [
        "alpha/util.py:6: imports beta.model under if TYPE_CHECKING"
    ]
    assert import_cycles(refs) == [["alpha.core", "alpha.util"]]
    described = describe_cycle(refs, ["alpha.core", "alpha.util"])
    assert described.startswith("alpha.core -> alpha.util -> alpha.core\n")
    assert "alpha/core.py:3: alpha.core imports alpha.util" in described
    assert "alpha/util.py:3: alpha.util imports alpha.core" in described


def test_checker_resolves_relative_and_submodule_imports(tmp_path: Path) -> None:
    _write_tree(tmp_path, FAULTY_TREE)
    graph = import_graph(project_imports(tmp_path, ("alpha", "beta")))
    assert {a: sorted(b) for a, b in graph.items()} == {
        "alpha": ["alpha.core"],
        "alpha.core": ["alpha.util"],  # `from . import util` is the submodule, not alpha
        "alpha.util": ["alpha.core"],
        "beta.model": ["alpha"],  # `from alpha import Thing`: a name of alpha/__init__
        "beta.deep.leaf": ["beta.model"],  # `from .. import model`, `from ..model import`
    }


def test_checker_passes_a_clean_tree(tmp_path: Path) -> None:
    _write_tree(
        tmp_path,
        {
            "gamma/__init__.py": "from gamma.a import f\n",
            "gamma/a.py": (
                "from gamma import b\n\n\ndef f():\n    import numpy\n\n    return numpy, b\n"
            ),
            "gamma/b.py": "import os\n",
        },
    )
    refs = project_imports(tmp_path, ("gamma",))
    assert len(refs) == 2
    assert not deferred_imports(refs) and not type_checking_imports(refs)
    assert not import_cycles(refs)
