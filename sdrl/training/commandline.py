"""The trainer's command line: :class:`~sdrl.training.config.TrainConfig` with the options of
the learner ``--algo`` names as root flags.

The parse has two stages: ``--algo`` is read first (:func:`algo_of`), then tyro parses the
whole command line into a dataclass built for that learner (:func:`cli_class`), so a
learner's fields are flags of the root (``--eta``, ``--ppo.num-steps``) and its ``--help``
lists them. A flag that belongs to another learner is named with its learner
(:func:`foreign_flags`). ``--config FILE`` trains a saved config as it stands.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Sequence
from dataclasses import field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from sdrl.errors import TrainConfigError
from sdrl.training import registry
from sdrl.training.config import DEFAULT_ALGO, TrainConfig, to_dict
from sdrl.training.rundir import read_config_file
from warehouse.cli import UsageError, parse

RESUME_FREE = {"resume", "out", "device", "torch_threads", "update_threads"}
"""Flags that may differ between a run and its resumption."""


def leaves(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flag name (``ppo.num_steps``; the learner's options sit at the root) to value."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(leaves(value, "" if key == "learner" and not prefix
                               else f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def flag_of(key: str) -> str:
    return "--" + key.replace("_", "-")


def cli_class(algo: str) -> type:
    """The command line of ``--algo algo``: :class:`TrainConfig` with that learner's options as
    root flags, ``--algo`` choosing among the registered learners, and ``--config``."""
    options = registry.learner(algo).load_config()
    names = registry.learner_names()
    return dataclasses.make_dataclass(
        "TrainConfig",
        [("algo", Annotated[Literal[names], tyro.conf.arg(  # type: ignore[valid-type]
            help=", ".join(f"{n}: {registry.learner(n).summary}" for n in names))],
          field(default=algo)),
         ("learner", Annotated[options, tyro.conf.arg(name="")], field(default_factory=options)),
         ("config", Annotated[Path | None, tyro.conf.arg(
             help="A config.json of a run (or one a driver wrote): train exactly that config "
                  "(only --out, --resume, --device and --torch-threads may be given beside "
                  "it).")], field(default=None))],
        bases=(TrainConfig,), frozen=True, namespace={"__doc__": TrainConfig.__doc__})


def algo_of(argv: Sequence[str]) -> str:
    """The ``--algo`` value of a command line (the default learner without one, or for a
    value the parser will refuse)."""
    for k, arg in enumerate(argv):
        value = argv[k + 1] if arg == "--algo" and k + 1 < len(argv) else (
            arg.partition("=")[2] if arg.startswith("--algo=") else None)
        if value is not None:
            return value if value in registry.learner_names() else DEFAULT_ALGO
    return DEFAULT_ALGO


def config_of(parsed: TrainConfig) -> TrainConfig:
    """The run's :class:`TrainConfig` from the parsed command line: as given, or the
    ``--config`` file's with the flags a driver may add."""
    values = {f.name: getattr(parsed, f.name) for f in dataclasses.fields(TrainConfig)}
    given = TrainConfig(**values)
    path = getattr(parsed, "config", None)
    if path is None:
        return given
    loaded = read_config_file(path)
    default, cli = (leaves(to_dict(c)) for c in (TrainConfig(algo=given.algo), given))
    extra = [key for key, value in cli.items()
             if key not in RESUME_FREE and value != default[key]]
    if extra:
        raise TrainConfigError(f"--config {path} holds the whole config; drop {flag_of(extra[0])}")
    return replace(loaded, out=given.out or loaded.out, resume=given.resume,
                   device=given.device, torch_threads=given.torch_threads,
                   update_threads=given.update_threads or loaded.update_threads)


def learner_flags(options: type) -> set[str]:
    """The flags a learner's config adds to the root (``--eta``, ``--ppo.num-steps``, ...)."""
    flags: set[str] = set()

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls, include_extras=True)
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
            metadata = typing.get_args(hint)[1:] if typing.get_origin(hint) is Annotated else ()
            name = next((m.name for m in metadata if getattr(m, "name", None)), None)
            if dataclasses.is_dataclass(base):
                walk(base, f"{prefix}{f.name}.")  # type: ignore[arg-type]
            else:
                flag = name if name is not None else prefix + f.name.replace("_", "-")
                flags.update({f"--{flag}", f"--{prefix}no-{f.name.replace('_', '-')}"})

    walk(options, "")
    return flags


def foreign_flags(argv: Sequence[str], algo: str) -> str | None:
    """A message for the first flag of another learner given to ``--algo algo`` (None: no
    such flag), so that ``--algo ppo --eta 0.5`` says where ``--eta`` belongs."""
    own = learner_flags(registry.learner(algo).load_config())
    others = {name: learner_flags(registry.learner(name).load_config())
              for name in registry.learner_names() if name != algo}
    for arg in argv:
        flag = arg.partition("=")[0]
        if not flag.startswith("--") or flag in own:
            continue
        takers = [name for name, flags in others.items() if flag in flags]
        if takers:
            return (f"{flag} applies to --algo {', '.join(takers)}, not --algo {algo}; drop "
                    f"{flag} or choose --algo {takers[0]}")
    return None


def command_line_class(argv: Sequence[str]) -> type:
    """The dataclass ``argv`` parses into (:func:`cli_class` of its ``--algo``).

    Raises:
        UsageError: a flag of another learner, named with its learner.
    """
    algo = algo_of(argv)
    message = foreign_flags(argv, algo)
    if message is not None:
        raise UsageError(message)
    return cli_class(algo)


def parse_command_line(argv: Sequence[str], prog: str = "python -m sdrl.train") -> TrainConfig:
    """``argv`` parsed for the learner its ``--algo`` names.

    Raises:
        UsageError: a bad flag (one of another learner's is named with its learner).
    """
    return parse(command_line_class(argv), argv, prog)
