"""The learners, one entry each: what ``--algo`` takes, how a run is labelled and drawn.

An entry names its learner class and its config dataclass by ``"module:Name"`` entry points
(gymnasium's registration style), so this table sits below the learners it lists and a
saved config can be rebuilt without the caller importing them. :func:`register` adds a
learner at run time (a plugin, or a test's toy learner); the CLI choices, the colours of the
figures and of Rerun, the order of result rows and the labels of :mod:`sdrl.learners.variants`
all read this table.

A run's **label** says what ran (:func:`label_of`): the learner's name, then each addition its
config reports, in the order of :data:`ADDITIONS` (``sdrl+bc+oracle``).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from sdrl.errors import TrainConfigError

ADDITIONS = ("bc", "oracle", "anneal", "shield")
"""Additions a label can carry, in the order labels write them: ``+bc`` the behaviour-cloning
warm start (``--bc-warm-start``), ``+oracle`` the planner oracle (``--oracle planner``),
``+anneal`` eta annealed over the run (``--eta-final``), ``+shield`` training through the
CS-PIBT collision shield (``--shield pibt``)."""
RUN_ADDITIONS = ("shield",)
"""The additions that are run options (``TrainConfig``), open to every learner."""
OTHER_COLOUR = (110, 110, 110)
"""Curve colour of a label whose learner has no entry."""


@dataclass(frozen=True)
class LearnerEntry:
    """One learner of ``--algo``.

    Attributes:
        name: the ``--algo`` value and the first part of every label of its runs.
        learner: the learner class, or its ``"module:Class"`` entry point (constructed with
            the run's config, the training envs, the experts, a torch generator and a
            device; see :class:`sdrl.training.loop.Learner`).
        config: its frozen config dataclass (a :class:`sdrl.training.config.LearnerConfig`),
            or that class's entry point.
        colour: RGB of its curves; labels with additions take ``addition_colours``.
        summary: one line for ``--help`` and the docs.
        addition_colours: RGB per label with additions (``{"sdrl+bc": (...)}``).
    """

    name: str
    learner: str | type
    config: str | type
    colour: tuple[int, int, int]
    summary: str
    addition_colours: tuple[tuple[str, tuple[int, int, int]], ...] = ()

    def load_learner(self) -> Any:
        """The learner class."""
        return _load(self.learner, f"learner {self.name!r}")

    def load_config(self) -> Any:
        """The config dataclass."""
        return _load(self.config, f"learner {self.name!r}")


def _load(entry_point: str | type, what: str) -> Any:
    if not isinstance(entry_point, str):
        return entry_point
    module, _, name = entry_point.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise TrainConfigError(f"{what}: cannot load {entry_point!r} ({exc})") from None


_ONPOLICY = "sdrl.learners.onpolicy"
_LEARNERS: dict[str, LearnerEntry] = {}


def register(entry: LearnerEntry) -> None:
    """Add a learner (its name must be new and free of ``+``).

    Raises:
        TrainConfigError: the name is taken or not a plain word.
    """
    if entry.name in _LEARNERS:
        raise TrainConfigError(f"a learner named {entry.name!r} is already registered")
    if not entry.name or "+" in entry.name or entry.name != entry.name.strip():
        raise TrainConfigError(f"learner name {entry.name!r} must be a word without '+'")
    _LEARNERS[entry.name] = entry


def unregister(name: str) -> None:
    """Remove a learner added with :func:`register`."""
    _LEARNERS.pop(name, None)


@contextmanager
def registered(entry: LearnerEntry) -> Iterator[LearnerEntry]:
    """``entry`` registered for the duration of a ``with`` block."""
    register(entry)
    try:
        yield entry
    finally:
        unregister(entry.name)


def learner_names() -> tuple[str, ...]:
    """Registered learner names, in registration order (the order of result tables)."""
    return tuple(_LEARNERS)


def learner(name: str) -> LearnerEntry:
    """The entry of ``--algo name``.

    Raises:
        TrainConfigError: no learner has that name.
    """
    try:
        return _LEARNERS[name]
    except KeyError:
        raise TrainConfigError(f"unknown learner {name!r}; choose one of "
                               f"{', '.join(_LEARNERS)}") from None


def label_rank(label: str) -> tuple[int, int, str]:
    """Sort key of a run label: its learner's registration order, then its additions'."""
    name, *additions = label.split("+")
    names = learner_names()
    first = names.index(name) if name in names else len(names)
    rank = sum(1 << ADDITIONS.index(a) for a in additions if a in ADDITIONS)
    return first, rank, label


def label_colour(label: str) -> tuple[int, int, int]:
    """The fixed colour of a run label's curves (figures and Rerun alike)."""
    entry = _LEARNERS.get(label.split("+")[0])
    if entry is None:
        return OTHER_COLOUR
    return dict(entry.addition_colours).get(label, entry.colour if "+" not in label
                                             else OTHER_COLOUR)


for _entry in (
    LearnerEntry("sdrl", f"{_ONPOLICY}:OnPolicy", f"{_ONPOLICY}:SDRLConfig", (220, 40, 40),
                 "the paper's Algorithm 1: PPO on eta * w_in + (1 - eta) * w_ex",
                 (("sdrl+bc", (130, 20, 20)), ("sdrl+oracle", (240, 120, 170)),
                  ("sdrl+anneal", (250, 90, 20)), ("sdrl+shield", (150, 30, 200)))),
    LearnerEntry("ppo", f"{_ONPOLICY}:OnPolicy", f"{_ONPOLICY}:PPOBaselineConfig",
                 (40, 110, 220), "PPO on the env reward alone (eta = 0)",
                 (("ppo+bc", (20, 50, 130)), ("ppo+shield", (0, 170, 220)))),
    LearnerEntry("gail", f"{_ONPOLICY}:OnPolicy", f"{_ONPOLICY}:GAILBaselineConfig",
                 (40, 170, 70), "PPO on the discriminator's reward alone (eta = 1)",
                 (("gail+bc", (20, 100, 40)),)),
    LearnerEntry("bc", "sdrl.learners.bc:BehaviourCloning", "sdrl.learners.bc:BCBaselineConfig",
                 (150, 70, 200), "behaviour cloning on the expert actions"),
    LearnerEntry("sac", "sdrl.learners.sac:SACLearner", "sdrl.learners.sac:SACBaselineConfig",
                 (230, 150, 20), "discrete soft actor-critic on the env reward"),
):
    register(_entry)
