"""Configs of the trainers: frozen dataclasses, one docstring per field, the CLI's source.

:class:`TrainConfig` holds what every run shares (the world, the budget, the seed, the run
directory, the evaluation); its ``learner`` field holds the options of the one learner that
runs, a :class:`LearnerConfig` that the learner's module defines (SDRL's eta and its
schedule, GAIL's discriminator, PPO's and SAC's hyper-parameters) and
:mod:`sdrl.training.registry` names. ``python -m sdrl.train`` is generated from both by
tyro: the learner's fields are flags of the root (``--eta``, ``--ppo.*``, ``--gail.*``,
``--sac.*``, ``--bc.*``, ``--oracle``) beside the shared ones and ``--eval.*``. A config
round-trips through JSON (:func:`to_dict` / :func:`from_dict`), which is how ``config.json``
and the checkpoints store it. Invalid values raise :class:`~sdrl.errors.TrainConfigError`
naming the flag.

Step counts are **env steps**: one transition of one environment, in which all of its
vehicles move at once (agent steps are env steps times the number of vehicles).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, Literal

from planners.shield import ShieldName
from sdrl.common.envflags import TrainAssignment, env_options
from sdrl.errors import TrainConfigError
from sdrl.training.registry import ADDITIONS, learner
from warehouse.config import check_memory as check_env_memory
from warehouse.scenarios import Motion, ScenarioName
from warehouse.spec import EnvSpec

TrainShield = Literal["none", "pibt"]
"""The shields a run may train under (naive would only hide the collision penalties: its
trajectories are the unshielded ones)."""

DEFAULT_ALGO = "sdrl"
"""The learner of a run that names none."""

MAX_NUM_ENVS = 4096
"""Largest ``--num-envs``: parallel envs of one vector env (the paper used 10)."""
MAX_EPISODES = 10_000
"""Largest ``--eval.episodes`` (and the benchmark's ``--episodes``): every episode is one env
of a single vector env."""
MAX_SEED = 2**62
"""Largest seed: env ``i`` is seeded ``seed + i``, and every seed derived so stays a 64-bit
integer (torch takes at most 2**64 - 1, h5py's attributes 2**63 - 1)."""
MAX_ROLLOUT = 100_000
"""Largest ``--ppo.num-steps`` (CleanRL's largest is 2048)."""
MAX_BUFFER = 100_000_000
"""Largest replay or label buffer (``--sac.buffer-size``, ``--oracle.buffer-size``), in
per-vehicle transitions."""
MAX_BATCH = 1_000_000
"""Largest minibatch of a learner (``--sac.batch-size``, ``--bc.batch-size``,
``--gail.minibatch-size``)."""
MAX_WIDTH = 8192
"""Widest hidden layer (``--ppo.hidden-sizes`` and the others)."""
MAX_LAYERS = 16
"""Most hidden layers of a network."""
MAX_LEARNING_RATE = 1e30
"""Largest Adam step size: torch's float32 Adam divides it by ``1 - beta1`` and fails with an
overflow near 3e37; far below that, a run diverges and :mod:`sdrl.training.loop` stops it."""


@dataclass(frozen=True)
class LearnerConfig:
    """The options of one learner: the base of every learner's config dataclass.

    A subclass sets :attr:`algo` to its registry name, checks its own ranges in
    ``__post_init__`` and the options it shares with the run in :meth:`check_run`, and
    reports the additions its label carries.
    """

    algo: ClassVar[str] = ""
    """The learner's name in :mod:`sdrl.training.registry`."""
    takes: ClassVar[tuple[str, ...]] = ()
    """The label additions (:data:`~sdrl.training.registry.ADDITIONS`) this config can carry."""

    def additions(self) -> tuple[str, ...]:
        """The additions of this run's label, in :data:`ADDITIONS` order."""
        return ()

    def with_addition(self, addition: str) -> LearnerConfig:
        """This config with one addition turned on (:mod:`sdrl.learners.variants`).

        Raises:
            TrainConfigError: the learner does not take it.
        """
        raise TrainConfigError(f"{self.algo} takes no +{addition}")

    @property
    def needs_experts(self) -> bool:
        """Whether the run reads the expert dataset."""
        return False

    def check_run(self, run: TrainConfig) -> None:
        """Refuse options that do not fit the run (its motion model, say)."""

    @classmethod
    def from_legacy(cls, values: dict[str, Any]) -> dict[str, Any]:
        """This config's fields from a config saved before learners owned their options (the
        learners' keys sat at the top level then)."""
        return {f.name: values[f.name] for f in dataclasses.fields(cls) if f.name in values}


@dataclass(frozen=True)
class EvalConfig:
    """The deterministic evaluation that ends a run (and ``python -m sdrl.evaluate``)."""

    episodes: int = 20
    """Episodes, one per env seed ``seed, seed + 1, ...``."""
    seed: int = 100_000
    """First env seed of the evaluation (far from the training seeds)."""
    greedy: bool = False
    """Take the most likely action instead of sampling with a torch generator seeded by
    ``seed`` (either is reproducible; greedy policies loop where observations alias)."""
    optimality_gap: bool = True
    """Plan the evaluation instances to measure the optimality gap (policy / planner steps)."""
    every: int = 0
    """Also evaluate every this many env steps during training, logging ``eval/*`` columns
    in losses.csv (0: only the final evaluation)."""
    shield: ShieldName = "none"
    """Run the policy's actions through a collision shield (none, naive, pibt;
    planners.shield); a run trained with ``--shield pibt`` is evaluated with it."""

    def __post_init__(self) -> None:
        check_positive(self, "episodes", prefix="eval.")
        check_at_least_zero(self, "every", prefix="eval.")
        check_at_most(self, MAX_EPISODES, "episodes", prefix="eval.")
        check_seed(self.seed, "--eval.seed")


@dataclass(frozen=True)
class TrainConfig:
    """Train SDRL (GAIL supervision + PPO, the paper's Algorithm 1) or a baseline.

    With no arguments: SDRL (Algorithm 1, no warm start) on the ``dynamic`` scenario,
    generating the expert dataset with the planners first if none is cached, then a
    deterministic evaluation.
    """

    algo: str | None = None
    """The learner (default: ``learner``'s, or sdrl): sdrl (PPO on eta * w_in + (1 - eta) *
    w_ex), ppo (eta = 0), gail (eta = 1), bc, sac, or one registered later."""
    scenario: ScenarioName | None = None
    """Built-in scenario (default: dynamic, unless ``--layout`` is given)."""
    layout: Path | None = None
    """A layout file (YAML/JSON/MovingAI map) instead of a scenario: ``warehouse/Custom-v0``
    with the default env options (fixed positions, collisions penalised, 200 steps)."""
    motion: Motion = "lattice"
    """Motion model: lattice (N/E/S/W cells) or continuous (unicycle; OMPL-planned experts)."""
    n_vehicles: int | None = None
    """Vehicles per episode, drawn from the start zone at every reset (default: the
    scenario's or the layout's own; procedural 8)."""
    n_cargo: int | None = None
    """Cargoes per episode, drawn from the cargo zone at every reset (default: the
    scenario's or the layout's own; procedural 24)."""
    min_size: int | None = None
    """``--scenario procedural``: smallest side of a generated layout, cells (default 16)."""
    max_size: int | None = None
    """``--scenario procedural``: largest side of a generated layout, cells (default 32)."""
    max_steps: int | None = None
    """Step limit of an episode (default: the scenario's; procedural: 4 x (rows + cols) of
    each layout)."""
    guidance: bool | None = None
    """Add the shortest-path moves to each nearest cargo to the observation (default: the
    scenario's; see warehouse.observe)."""
    assignment: TrainAssignment | None = None
    """Each vehicle's target cargo, the one its observation and guidance point at: nearest
    (default) or greedy (a unique greedy assignment, recomputed every step; warehouse's
    ``EnvConfig.assignment``). The tour planner's assignment (tours) is planned per episode
    at deployment (``python -m sdrl.benchmark --assignment tours``), not in training."""
    total_steps: int | None = None
    """Env-step budget (default: dynamic 1M, simple-fixed 200k, complex-fixed 3M, procedural
    500k, custom 1M)."""
    num_envs: int = 10
    """Parallel envs of the vector env (the paper used 10 replicas)."""
    seed: int = 1
    """Seed of the networks, the samplers and the envs (env i is seeded seed + i)."""
    experts: Path | None = None
    """Expert dataset (Minari directory or id); default: generated/reused by the planners."""
    expert_episodes: int = 200
    """Episodes to plan when the expert dataset has to be generated."""
    out: Path | None = None
    """Run directory (default: runs/<label>-<scenario>-seed<seed>-<time>)."""
    resume: bool = False
    """Continue the run in ``--out`` from its latest checkpoint (its config.json wins)."""
    device: str = "cpu"
    """Torch device."""
    rrd: Path | None = None
    """Record the finished run to this Rerun file: its curves and its best policy replayed
    beside the planner's expert (view with ``rerun FILE``); nothing is written without it."""
    tensorboard: Path | None = None
    """Also write TensorBoard event files to this directory: CleanRL's tags
    (``charts/episodic_return``, ``charts/SPS``, ``losses/...``) against ``global_step``; a
    resumed run appends to it."""
    torch_threads: int = 1
    """Torch intra-op threads while the policy acts (1 is fastest for its small batches,
    measured)."""
    update_threads: int | None = None
    """Torch intra-op threads of the on-policy learners' updates (default: every core this
    process may use when a PPO minibatch has at least 2048 samples, where two threads run
    1.4-1.7x faster, else ``torch_threads``; ``sdrl.compare`` gives 1 to each of several runs
    trained at once)."""
    checkpoint_every: int = 20_000
    """Env steps between checkpoints (latest and best); one is always written at the end."""
    log_window: int = 50
    """Finished episodes in the recent-completion average (progress bar, best checkpoint)."""
    stop_at_completion: float | None = None
    """Stop training early once the recent-completion average (a full ``log_window`` of
    training episodes) reaches this; None: train for the whole budget."""
    learner: LearnerConfig | None = None
    """The learner's own options (default: the ``algo``'s defaults)."""
    shield: TrainShield = "none"
    """pibt: the env executes the policy's sampled actions through the CS-PIBT collision
    shield (planners.shield), and the learner is trained on the sampled actions, the shield
    being part of the env's dynamics (label ``+shield``; docs/hybrid.md)."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Final evaluation settings."""

    def __post_init__(self) -> None:
        options = self.learner
        algo = self.algo if self.algo is not None else (
            options.algo if options is not None else DEFAULT_ALGO)
        if options is None:
            options = learner(algo).load_config()()
        elif options.algo != algo:
            raise TrainConfigError(f"--algo {algo} was given options of {options.algo!r}")
        object.__setattr__(self, "algo", algo)
        object.__setattr__(self, "learner", options)
        check_positive(self, "num_envs", "checkpoint_every", "log_window", "torch_threads")
        if self.update_threads is not None:
            check_positive(self, "update_threads")
        check_positive(self, "expert_episodes")
        for name in ("n_vehicles", "n_cargo", "min_size", "max_size", "max_steps"):
            if getattr(self, name) is not None:
                check_positive(self, name)
        env_options(self.scenario, min_size=self.min_size, max_size=self.max_size,
                    error=TrainConfigError)  # world sizes of another scenario fail here
        check_at_most(self, MAX_NUM_ENVS, "num_envs")
        check_seed(self.seed, "--seed")
        check_finite(self)
        if self.total_steps is not None and self.total_steps < 1:
            raise TrainConfigError(f"--total-steps must be >= 1, got {self.total_steps}")
        if self.scenario is not None and self.layout is not None:
            raise TrainConfigError("--layout replaces the scenario: give --scenario or --layout")
        if self.stop_at_completion is not None and not 0.0 < self.stop_at_completion <= 1.0:
            raise TrainConfigError(
                f"--stop-at-completion must be in (0, 1], got {self.stop_at_completion}"
            )
        options.check_run(self)
        self._check_task()
        if self.shield == "pibt" and self.eval.shield == "none":
            object.__setattr__(self, "eval", replace(self.eval, shield="pibt"))

    def _check_task(self) -> None:
        """Refuse what only the collect task has: the cargo trace of ``--rrd`` and the
        planner oracle's cargo-tour labels."""
        oracle = "oracle" in self.options.additions()
        if self.rrd is None and not oracle:
            return
        task = self.env.task
        if task == "collect":
            return
        if self.rrd is not None:
            raise TrainConfigError(
                f"--rrd records cargo-collection episodes; record {task} episodes with "
                f"python -m sdrl.benchmark --task {task} --out DIR --record N")
        raise TrainConfigError(f"the planner oracle labels cargo-collection states (cargo "
                               f"tours); it has no labels for the {task} task")

    @property
    def options(self) -> LearnerConfig:
        """The learner's options (``learner``, never None after construction)."""
        assert self.learner is not None
        return self.learner

    @cached_property
    def env(self) -> EnvSpec:
        """The env of the run: the scenario (default ``dynamic``) or the layout file."""
        options = env_options(self.scenario, n_vehicles=self.n_vehicles,
                              n_cargo=self.n_cargo, min_size=self.min_size,
                              max_size=self.max_size, max_steps=self.max_steps,
                              guidance=self.guidance, assignment=self.assignment,
                              error=TrainConfigError)
        return EnvSpec.of(self.scenario, self.layout, self.motion, options)

    @property
    def steps(self) -> int:
        """The env-step budget (``total_steps`` or the world's default,
        :attr:`warehouse.worlds.World.budget`)."""
        if self.total_steps is not None:
            return self.total_steps
        return self.env.world.budget

    @property
    def label(self) -> str:
        """What ran, as tables and figures show it (:func:`label_of`)."""
        return label_of(self)

    @property
    def needs_experts(self) -> bool:
        """Whether this run reads the expert dataset."""
        return self.options.needs_experts


def label_of(config: TrainConfig) -> str:
    """A run's label: its learner and the additions its options report, in
    :data:`~sdrl.training.registry.ADDITIONS` order (``sdrl``, ``sdrl+bc``, ``ppo+oracle``)."""
    additions = (*config.options.additions(), *(("shield",) if config.shield == "pibt" else ()))
    ordered = [name for name in ADDITIONS if name in additions]
    return "+".join([str(config.algo), *ordered])


def flag_name(prefix: str, name: str) -> str:
    return "--" + prefix + name.replace("_", "-")


def check_positive(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if value < 1:
            raise TrainConfigError(f"{flag_name(prefix, name)} must be >= 1, got {value}")


def check_at_least_zero(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if value < 0:
            raise TrainConfigError(f"{flag_name(prefix, name)} must be >= 0, got {value}")


def check_at_most(config: object, limit: float, *names: str, prefix: str = "") -> None:
    """Sizes that go straight to allocation (and step sizes), bounded before any work."""
    for name in names:
        value = getattr(config, name)
        if value > limit:
            raise TrainConfigError(f"{flag_name(prefix, name)} must be <= {_shown(limit)}, "
                                   f"got {_shown(value)}")


def _shown(number: float) -> str:
    return f"{number:,}" if isinstance(number, int) else f"{number:g}"


def check_seed(seed: int, flag: str) -> None:
    """A seed in ``[0, MAX_SEED]``."""
    if seed < 0:
        raise TrainConfigError(f"{flag} must be >= 0, got {seed}")
    if seed > MAX_SEED:
        raise TrainConfigError(f"{flag} must be <= 2**62 (env i is seeded {flag[2:]} + i), "
                               f"got {seed}")


def check_above_zero(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if not value > 0:
            raise TrainConfigError(f"{flag_name(prefix, name)} must be > 0, got {value}")


def check_finite(config: Any, prefix: str = "") -> None:
    """Every float field of ``config`` is a number (NaN and infinities are typos here)."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise TrainConfigError(f"{flag_name(prefix, f.name)} must be a finite number, got "
                                   f"{value}")


def check_unit(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if not 0.0 < value <= 1.0:
            raise TrainConfigError(f"{flag_name(prefix, name)} must be in (0, 1], got {value}")


def check_widths(sizes: tuple[int, ...], prefix: str) -> None:
    """Hidden layer widths: 1 to :data:`MAX_LAYERS` layers, each 1 to :data:`MAX_WIDTH` wide."""
    if not sizes or min(sizes) < 1:
        raise TrainConfigError(f"--{prefix}hidden-sizes needs positive widths, got {sizes}")
    if len(sizes) > MAX_LAYERS or max(sizes) > MAX_WIDTH:
        raise TrainConfigError(f"--{prefix}hidden-sizes takes at most {MAX_LAYERS} layers of "
                               f"at most {MAX_WIDTH} units, got {sizes}")


def network_bytes(in_dim: int, hidden_sizes: tuple[int, ...], out_dim: int) -> int:
    """Training memory of one MLP: float32 weights, their gradients and Adam's two moments."""
    widths = (in_dim, *hidden_sizes, out_dim)
    return 16 * sum((a + 1) * b for a, b in zip(widths, widths[1:], strict=False))


def check_memory(need: int, what: str, fix: str) -> None:
    """Refuse storage of ``need`` bytes beyond this machine's memory, before allocating it
    (:func:`warehouse.config.check_memory` with the trainer's error)."""
    check_env_memory(need, what, fix, TrainConfigError)


def learning_rate_flags(options: LearnerConfig) -> list[str]:
    """The step-size flags of a learner's options (``--ppo.learning-rate``, ``--sac.q-lr``)."""
    def is_rate(config: object, name: str) -> bool:
        return isinstance(getattr(config, name), float) and (
            name == "learning_rate" or name.endswith("_lr"))

    flags = []
    for f in dataclasses.fields(options):
        value = getattr(options, f.name)
        if dataclasses.is_dataclass(value):
            flags += [flag_name(f"{f.name}.", g.name) for g in dataclasses.fields(value)
                      if is_rate(value, g.name)]
        elif is_rate(options, f.name):
            flags.append(flag_name("", f.name))
    return flags


def to_dict(config: object) -> dict[str, Any]:
    """A JSON-able dict of a config (paths become strings, tuples lists)."""

    def convert(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: convert(getattr(value, f.name)) for f in dataclasses.fields(value)
                    if f.init}
        if isinstance(value, Path):
            return str(value)
        if isinstance(value, tuple):
            return list(value)
        return value

    return convert(config)


LEGACY_LEARNER_KEYS = ("eta", "eta_final", "bc_warm_start", "ppo", "gail", "sac", "bc",
                       "oracle")
"""Top-level keys of configs saved before each learner owned its options."""


def from_dict(cls: type, values: dict[str, Any]) -> Any:
    """Rebuild a config dataclass from :func:`to_dict` output, rejecting unknown keys.

    A :class:`TrainConfig` rebuilds its ``learner`` as the config class its ``algo``
    registers, and takes the flat layout of older saved configs too.
    """
    if cls is TrainConfig:
        values = _learner_from_dict(values)
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise TrainConfigError(f"unknown {cls.__name__} key {unknown[0]!r} in a saved config")
    kwargs = {name: value if name == "learner" and cls is TrainConfig
              else _coerce(hints[name], value) for name, value in values.items()}
    return cls(**kwargs)


def _learner_from_dict(values: dict[str, Any]) -> dict[str, Any]:
    algo = values.get("algo") or DEFAULT_ALGO
    options_class = learner(algo).load_config()
    if "learner" in values:
        options = values["learner"]
    else:  # saved before the learners owned their options
        legacy = {key: values[key] for key in LEGACY_LEARNER_KEYS if key in values}
        if legacy.get("bc_warm_start", False) is None:  # None meant "on for sdrl" then
            legacy["bc_warm_start"] = algo == "sdrl"
        options = options_class.from_legacy(legacy)
    rest = {key: value for key, value in values.items()
            if key not in LEGACY_LEARNER_KEYS and key != "learner"}
    if not isinstance(options, dict):
        raise TrainConfigError(f"a saved config's learner must be a mapping, got {options!r}")
    return {**rest, "algo": algo, "learner": from_dict(options_class, options)}


def _coerce(hint: Any, value: Any) -> Any:
    if value is None:
        return None
    options = typing.get_args(hint) if _is_union(hint) else (hint,)
    for option in options:
        if isinstance(option, type) and dataclasses.is_dataclass(option):
            return from_dict(option, value)
        if option is Path:
            return Path(value)
        if typing.get_origin(option) is tuple:
            return tuple(value)
    return value


def _is_union(hint: Any) -> bool:
    return typing.get_origin(hint) in (typing.Union, types.UnionType)
