"""Labels that say what ran: an algorithm and the additions its run had.

``sdrl`` is the paper's Algorithm 1 alone; ``+bc`` marks the behaviour-cloning warm start of
the actor (``--bc-warm-start``, for sdrl, ppo and gail), ``+oracle`` the planner oracle
(``--oracle planner``: the planners label the states the policy visits), ``+anneal`` (sdrl
only) eta annealed linearly over the run to ``--eta-final`` (0 when the label is turned into
flags: supervision that hands over to the env's reward alone). A label is what
every table, figure legend, curve name, ``summary.md`` and Rerun path shows, and what
``python -m sdrl.compare --algos`` and ``tools/bench.py train --algos`` take: ``sdrl``,
``sdrl+bc``, ``sdrl+oracle``, ``sdrl+anneal``, ``ppo``, ``ppo+bc``, ``ppo+oracle``, ``gail``,
``gail+bc``, ``bc``, ``sac``.
"""

from __future__ import annotations

from sdrl.errors import TrainConfigError
from sdrl.training.config import ALGOS

ADDITIONS = {"bc": ["--bc-warm-start"], "oracle": ["--oracle", "planner"],
             "anneal": ["--eta-final", "0"]}
"""Each addition of a label (after a ``+``) and the trainer flags it stands for, in the
order labels list them (``TrainConfig.label`` writes them in this order)."""
TAKES_ADDITIONS = ("sdrl", "ppo", "gail")
"""The algorithms that take additions (the on-policy learners)."""
ONLY = {"anneal": "sdrl"}
"""Additions only one algorithm takes (the others fix eta)."""


def variant_flags(label: str) -> list[str]:
    """The ``python -m sdrl.train`` flags a label stands for.

    Raises:
        TrainConfigError: an unknown algorithm or addition, or additions out of order.
    """
    algo, *additions = label.split("+")
    if algo not in ALGOS:
        raise TrainConfigError(f"{label!r}: the algorithm must be one of {', '.join(ALGOS)}")
    if additions and algo not in TAKES_ADDITIONS:
        raise TrainConfigError(f"{label!r}: only {', '.join(TAKES_ADDITIONS)} take additions")
    unknown = [name for name in additions if name not in ADDITIONS]
    if unknown:
        raise TrainConfigError(f"{label!r}: unknown addition {unknown[0]!r} (known: "
                               f"{', '.join('+' + name for name in ADDITIONS)})")
    misplaced = [name for name in additions if ONLY.get(name, algo) != algo]
    if misplaced:
        raise TrainConfigError(f"{label!r}: only {ONLY[misplaced[0]]} takes "
                               f"+{misplaced[0]} ({algo} fixes eta)")
    canonical = [name for name in ADDITIONS if name in additions]
    if additions != canonical:
        raise TrainConfigError(f"{label!r}: write it {'+'.join([algo, *canonical])!r}")
    return ["--algo", algo, *(flag for name in additions for flag in ADDITIONS[name])]


def check_labels(labels: tuple[str, ...], flag: str) -> None:
    """Refuse an empty or invalid list of labels given to ``flag``."""
    if not labels:
        raise TrainConfigError(f"{flag} takes one or more labels such as sdrl, sdrl+bc, ppo")
    for label in labels:
        try:
            variant_flags(label)
        except TrainConfigError as exc:
            raise TrainConfigError(f"{flag} {exc}") from None
