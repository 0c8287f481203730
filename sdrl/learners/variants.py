"""Labels that say what ran, turned back into the configs they stand for.

``sdrl`` is the paper's Algorithm 1 alone; ``+bc`` marks the behaviour-cloning warm start of
the actor (``--bc-warm-start``, for sdrl, ppo and gail), ``+oracle`` the planner oracle
(``--oracle planner``: the planners label the states the policy visits), ``+anneal`` (sdrl
only) eta annealed linearly over the run to 0 (``--eta-final 0``: supervision that hands
over to the env's reward alone), ``+shield`` (any learner) the env stepping the actions
through the CS-PIBT collision shield (``--shield pibt``). A label is what every table, figure
legend, curve name, ``summary.md`` and Rerun path shows
(:func:`sdrl.training.config.label_of` derives it from a config), and what
``python -m sdrl.compare --algos`` and ``tools/bench.py train --algos`` take: ``sdrl``,
``sdrl+bc``, ``sdrl+oracle``, ``sdrl+anneal``, ``ppo``, ``ppo+bc``, ``ppo+oracle``, ``gail``,
``gail+bc``, ``bc``, ``sac``, any registered learner's name, and any of them ``+shield``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from sdrl.errors import TrainConfigError
from sdrl.training import registry
from sdrl.training.commandline import config_of, parse_command_line
from sdrl.training.config import LearnerConfig, TrainConfig, TrainShield


def variant(label: str, base: LearnerConfig | None = None) -> LearnerConfig:
    """The learner config a label stands for: ``base`` (default: the learner's defaults)
    with the label's additions turned on.

    Raises:
        TrainConfigError: an unknown learner or addition, an addition the learner does not
            take, or additions out of order.
    """
    algo, *additions = label.split("+")
    if algo not in registry.learner_names():
        raise TrainConfigError(f"{label!r}: the algorithm must be one of "
                               f"{', '.join(registry.learner_names())}")
    options = base if base is not None else registry.learner(algo).load_config()()
    if options.algo != algo:
        raise TrainConfigError(f"{label!r}: the options given are {options.algo}'s")
    unknown = [name for name in additions if name not in registry.ADDITIONS]
    if unknown:
        raise TrainConfigError(f"{label!r}: unknown addition {unknown[0]!r} (known: "
                               f"{', '.join('+' + name for name in registry.ADDITIONS)})")
    refused = [name for name in additions
               if name not in options.takes and name not in registry.RUN_ADDITIONS]
    if refused:
        takers = [name for name in registry.learner_names()
                  if refused[0] in registry.learner(name).load_config().takes]
        raise TrainConfigError(f"{label!r}: {algo} takes no +{refused[0]} (only "
                               f"{', '.join(takers) or 'none'})")
    canonical = [name for name in registry.ADDITIONS if name in additions]
    if additions != canonical:
        raise TrainConfigError(f"{label!r}: write it {'+'.join([algo, *canonical])!r}")
    for name in additions:
        if name not in registry.RUN_ADDITIONS:
            options = options.with_addition(name)
    return options


def with_variant(config: TrainConfig, label: str) -> TrainConfig:
    """``config`` running the label's learner and additions (its own options kept when the
    learner is the same)."""
    algo, *additions = label.split("+")
    base = config.options if config.algo == algo else None
    shield: TrainShield = "pibt" if "shield" in additions else "none"
    evaluation = config.eval if shield == config.shield else replace(config.eval, shield=shield)
    return replace(config, algo=algo, learner=variant(label, base), shield=shield,
                   eval=evaluation)


def check_labels(labels: tuple[str, ...], flag: str) -> None:
    """Refuse an empty or invalid list of labels given to ``flag``."""
    if not labels:
        raise TrainConfigError(f"{flag} takes one or more labels such as sdrl, sdrl+bc, ppo")
    for label in labels:
        try:
            variant(label)
        except TrainConfigError as exc:
            raise TrainConfigError(f"{flag} {exc}") from None


def parse_config(flags: Sequence[str], label: str | None = None,
                 prog: str = "python -m sdrl.train") -> TrainConfig:
    """The config of ``python -m sdrl.train FLAGS``, running ``label``'s learner and
    additions on top of them when a label is given (how drivers build their runs)."""
    if label is not None:
        flags = ["--algo", label.split("+")[0], *flags]
    config = config_of(parse_command_line(flags, prog))
    return config if label is None else with_variant(config, label)
