"""Install sizes: MB on disk of the core install, of each extra and of ``[all]``, summed over
the installed files of every distribution in the dependency closure.

The closure starts from the requirements in ``pyproject.toml`` (the core's, plus an extra's)
and follows each installed distribution's own requirements (with the extras it is asked
for, markers evaluated here); a distribution's size is the sum of the files its ``RECORD``
lists (:func:`importlib.metadata.files`), as they lie on disk. Each row is printed beside
``[all]`` measured in the same run. The figures are this environment's: with the CPU wheel
of torch that ``constraints.txt`` holds (the default Linux torch wheel also pulls CUDA
libraries, several GB more).
"""

from __future__ import annotations

import importlib.metadata
import sys
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from warehouse.cli import UsageError, parse
from warehouse.extras import DISTRIBUTION

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"
MB = 1e6


@dataclass(frozen=True)
class InstallSizesArgs:
    """Flags of ``bench.py install-sizes``."""

    dev: bool = False
    """Also measure the ``dev`` extra (the test and lint tools)."""


@dataclass(frozen=True)
class Closure:
    """The installed distributions one install pulls in.

    Attributes:
        names: canonical names of the installed distributions in the closure.
        missing: requirements of the closure that are not installed here.
    """

    names: frozenset[str]
    missing: frozenset[str]


def closure(requirements: Iterable[str]) -> Closure:
    """The distributions that ``requirements`` install, found through the installed metadata
    (the project itself excluded: its own files are the sources)."""
    pending = [Requirement(r) for r in requirements]
    seen: set[tuple[str, frozenset[str]]] = set()
    names: set[str] = set()
    missing: set[str] = set()
    while pending:
        requirement = pending.pop()
        name = canonicalize_name(requirement.name)
        key = (name, frozenset(requirement.extras))
        if key in seen:
            continue
        seen.add(key)
        try:
            dist = importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            missing.add(str(requirement))
            continue
        if name != DISTRIBUTION:
            names.add(name)
        for text in dist.requires or []:
            needed = Requirement(text)
            wanted = [""] + sorted(requirement.extras)
            if needed.marker is None or any(needed.marker.evaluate({"extra": e})
                                            for e in wanted):
                needed.marker = None
                pending.append(needed)
    return Closure(frozenset(names), frozenset(missing))


def size_of(name: str) -> int:
    """Bytes on disk of the files the ``RECORD`` of distribution ``name`` lists."""
    total = 0
    for file in importlib.metadata.files(name) or []:
        path = Path(str(file.locate()))
        if path.is_file():
            total += path.stat().st_size
    return total


def installs(dev: bool) -> dict[str, list[str]]:
    """Label to requirements of each install: the core, core plus each extra, and ``all``."""
    project = tomllib.loads(PYPROJECT.read_text())["project"]
    core = list(project["dependencies"])
    rows = {"core": core}
    for extra in project["optional-dependencies"]:
        if extra != "dev" or dev:
            rows[f"[{extra}]"] = [f"{DISTRIBUTION}[{extra}]"]
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the table; 1 when a requirement of an install is not installed here, 2 on a bad
    flag."""
    try:
        args = parse(InstallSizesArgs, argv or [], "bench.py install-sizes")
    except UsageError as exc:
        print(f"bench.py install-sizes: error: {exc}", file=sys.stderr)
        return 2
    closures = {label: closure(reqs) for label, reqs in installs(args.dev).items()}
    sizes = {name: size_of(name) for c in closures.values() for name in c.names}
    core = closures["core"].names
    everything = sum(sizes[n] for n in closures["[all]"].names)
    print(f"\n{'install':<10}{'dists':>7}{'MB':>10}{'beyond core MB':>16}{'of [all]':>10}")
    for label, found in closures.items():
        total = sum(sizes[n] for n in found.names)
        extra = sum(sizes[n] for n in found.names - core)
        print(f"{label:<10}{len(found.names):>7}{total / MB:>10.1f}{extra / MB:>16.1f}"
              f"{total / everything:>10.1%}")
    largest = sorted(closures["[all]"].names, key=sizes.__getitem__, reverse=True)[:8]
    print("\nlargest in [all]: " + ", ".join(f"{n} {sizes[n] / MB:.0f}" for n in largest))
    missing = sorted(set().union(*(c.missing for c in closures.values())))
    if missing:
        print("not installed here (not counted): " + ", ".join(missing))
    return 1 if missing else 0
