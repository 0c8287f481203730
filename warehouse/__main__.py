"""Command line: ``python -m warehouse generate {racks,random,...} --out L.yaml [flags]``.

``generate racks`` (or ``random``, or any family of :mod:`warehouse.generate.families`)
builds a layout with :mod:`warehouse.generate`: the family is the subcommand (``--family
racks`` is the same), one per registered family, and its parameters are the flags after it
(``--width``, ``--rack-length``, ...), and ``--seed``, ``--out`` and ``--preview`` may stand
before or after it. The layout is
written as YAML (atomically); ``--preview PNG`` also draws it (:mod:`warehouse.preview`).
Each file written is reported on one line. A file that exists is refused unless ``--force``
is given, and the preview may never be the layout file itself.

Exit status: 0 written, 2 bad flags or values (one line on stderr).
"""

from __future__ import annotations

import functools
import operator
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Generic, TypeVar

import tyro

from warehouse.cli import UsageError, parse, program
from warehouse.config import MAX_CELL_PIXELS
from warehouse.errors import ConfigError, WarehouseError
from warehouse.extras import installed, missing_extra
from warehouse.generate import GeneratorParams, families, generate_world
from warehouse.preview import save_png, zone_image
from warehouse.writers import save_layout

PROG = program("python -m warehouse")
P = TypeVar("P")


@dataclass(frozen=True)
class GenerateArgs(Generic[P]):
    """Generate a warehouse layout with zones and write it as YAML (and a preview PNG)."""

    params: tyro.conf.OmitArgPrefixes[P]
    """The generator family (subcommand) and its parameters."""
    out: Path
    """Layout file to write (.yaml)."""
    seed: int = 0
    """Generator seed (>= 0): the same seed and flags give the same layout."""
    preview: Path | None = None
    """Also draw the layout to this PNG (blocked dark, start blue, cargo orange, both green)."""
    cell_pixels: int = 8
    """Pixels per cell edge in the preview (1 to 32)."""
    force: bool = False
    """Overwrite ``--out`` and ``--preview`` when they exist (without it an existing file is
    refused and left as it is)."""

    def __post_init__(self) -> None:
        if not 1 <= self.cell_pixels <= MAX_CELL_PIXELS:
            raise ConfigError(f"--cell-pixels is {self.cell_pixels}; use 1 to {MAX_CELL_PIXELS}")


def command() -> Any:
    """The commands, by name: ``generate`` with one subcommand per registered family."""
    choices: Any = functools.reduce(operator.or_, [
        Annotated[f.params, tyro.conf.subcommand(f.name)] for f in families()])
    generate: Any = Annotated[GenerateArgs[choices], tyro.conf.subcommand("generate")]  # type: ignore[valid-type]
    # A union needs two members; the hidden None leaves "generate" the only command.
    commands: Any = generate | Annotated[None, tyro.conf.Suppress]
    return tyro.conf.OmitSubcommandPrefixes[tyro.conf.CascadeSubcommandArgs[commands]]  # type: ignore[misc]


def _generate(args: GenerateArgs[GeneratorParams]) -> int:
    _check_outputs(args)
    world = generate_world(args.seed, args.params)
    layout = world.layout
    _write("--out", args.out, lambda: save_layout(layout, args.out))
    rows, cols = layout.shape
    print(f"wrote {args.out}: {layout.name}, {cols} x {rows} cells, {len(layout.obstacles)} "
          f"boxes, start zone {world.start_mask.sum()} cells, cargo zone "
          f"{world.cargo_mask.sum()} cells")
    preview = args.preview
    if preview is not None:
        image = zone_image(world.grid, world.start_mask, world.cargo_mask, args.cell_pixels)
        _write("--preview", preview, lambda: save_png(image, preview))
        print(f"wrote {preview}: {image.shape[1]} x {image.shape[0]} pixels")
    return 0


def _check_outputs(args: GenerateArgs[GeneratorParams]) -> None:
    """Refuse, before any work, a preview without its extra, a preview that would land on
    the layout and (without ``--force``) a file that exists."""
    if args.preview is not None and not installed("matplotlib"):  # before the layout is made
        raise missing_extra("viewer", "a layout preview")
    if args.preview is not None and args.preview.resolve() == args.out.resolve():
        raise UsageError(f"--preview {args.preview} is the --out layout file; give the preview "
                         "its own .png path")
    for flag, path in (("--out", args.out), ("--preview", args.preview)):
        if path is not None and path.exists() and not args.force:
            raise UsageError(f"{flag} {path} exists; pass --force to overwrite it, or give "
                             "another path")


def _write(flag: str, path: Path, write: Callable[[], object]) -> None:
    try:
        write()
    except OSError as exc:
        raise UsageError(f"cannot write {flag} {path}: {exc.strerror}") from None


def family_as_subcommand(argv: Sequence[str]) -> list[str]:
    """``--family NAME`` (the flag form) as the subcommand ``NAME``, in place."""
    out, words = [], iter(argv)
    for word in words:
        if word == "--family":
            out.append(next(words, "--family"))
        elif word.startswith("--family="):
            out.append(word.split("=", 1)[1])
        else:
            out.append(word)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (bad arguments: 2 with one line on stderr)."""
    try:
        args: GenerateArgs[GeneratorParams] = parse(
            command(), family_as_subcommand(sys.argv[1:] if argv is None else argv), PROG,
            description="Tools of the warehouse package: generate layouts.")
        return _generate(args)
    except (UsageError, WarehouseError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
