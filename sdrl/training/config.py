"""Configs of the trainers: frozen dataclasses, one docstring per field, the CLI's source.

``python -m sdrl.train`` is generated from :class:`TrainConfig` by tyro, so every flag and
its help text come from the fields below; nested configs become ``--ppo.*``, ``--gail.*``,
``--sac.*``, ``--bc.*`` and ``--eval.*``. A config round-trips through JSON
(:func:`to_dict` / :func:`from_dict`), which is how ``config.json`` and the checkpoints
store it. Invalid values raise :class:`~sdrl.errors.TrainConfigError` naming the flag.

Step counts are **env steps**: one transition of one environment, in which all of its
vehicles move at once (agent steps are env steps times the number of vehicles).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import tyro

from sdrl.common.envflags import env_options
from sdrl.errors import TrainConfigError
from warehouse.scenarios import Motion, ScenarioName
from warehouse.spec import EnvSpec

Algo = Literal["sdrl", "ppo", "gail", "bc", "sac"]
"""The learners of ``--algo``."""
ALGOS: tuple[Algo, ...] = get_args(Algo)
RewardForm = Literal["positive", "negative", "logit"]

DEFAULT_TOTAL_STEPS = {
    "dynamic": 1_000_000,
    "simple-fixed": 200_000,
    "complex-fixed": 3_000_000,
    "procedural": 500_000,
    None: 1_000_000,
}
"""Env-step budget per scenario when ``--total-steps`` is not given (None: a custom layout)."""

DEFAULT_ETA = {"sdrl": 0.5, "ppo": 0.0, "gail": 1.0}
"""Weight of the internal reward per on-policy algorithm (equation 4 of the paper)."""


@dataclass(frozen=True)
class PPOConfig:
    """Proximal policy optimisation (Schulman et al. 2017), the policy module of SDRL."""

    num_steps: int = 128
    """Rollout length per env between updates."""
    learning_rate: float = 3e-4
    """Adam step size of the actor-critic (annealed linearly to 0 if ``anneal_lr``)."""
    anneal_lr: bool = True
    """Anneal the learning rate linearly to 0 over the run."""
    gamma: float = 0.99
    """Discount factor (kappa in equation 3 of the paper)."""
    gae_lambda: float = 0.95
    """Lambda of generalised advantage estimation."""
    num_minibatches: int = 4
    """Minibatches per epoch over the rollout's per-vehicle samples."""
    update_epochs: int = 4
    """Passes over the rollout per update."""
    norm_adv: bool = True
    """Normalise advantages within each minibatch."""
    clip_coef: float = 0.2
    """Ratio clipping of the surrogate objective."""
    clip_vloss: bool = True
    """Clip the value loss around the rollout's value estimates."""
    ent_coef: float = 0.01
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value loss coefficient."""
    max_grad_norm: float = 0.5
    """Global gradient norm clip."""
    reward_scale: float = 0.1
    """Multiplier of the external reward w_ex (Table 1's terms reach +60 in one step)."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Hidden layer widths of the actor and of the critic (separate tanh MLPs)."""
    target_kl: float | None = None
    """Stop an update's epochs early once the approximate KL to the rollout policy exceeds
    this (CleanRL's ``target_kl``); None: always run ``update_epochs``."""


@dataclass(frozen=True)
class GAILConfig:
    """The supervision module: a GAIL discriminator (Ho & Ermon 2016) giving w_in."""

    reward_form: RewardForm = "logit"
    """w_in from D = P(expert | s, a): ``positive`` -log(1 - D), ``negative`` log D,
    ``logit`` log D - log(1 - D)."""
    state_only: bool = False
    """Discriminate on the observation alone instead of (observation, one-hot action)."""
    centre_actions: bool = True
    """Subtract each state's mean of w_in over the five actions: keeps the discriminator's
    preference among actions, drops its state-occupancy term (sdrl.learners.gail; measured in
    docs/training.md, "Making equation 4 pay")."""
    absorbing: bool = False
    """Absorbing-state bootstrap of terminal states (Kostrikov et al. 2019); off by default:
    with short expert episodes it pays for ending early (docs/training.md)."""
    grad_penalty: float = 10.0
    """Coefficient of the gradient penalty on expert/policy interpolates."""
    learning_rate: float = 1e-3
    """Adam step size of the discriminator."""
    epochs: int = 4
    """Passes of the discriminator over each rollout."""
    warmup_epochs: int = 0
    """Extra passes over the first rollout, the initial policy's samples against the
    experts, before the first PPO update (a cold discriminator is near chance)."""
    minibatch_size: int = 512
    """Policy samples per discriminator step (with as many expert samples)."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the discriminator (ReLU)."""
    normalize_reward: bool = False
    """Normalise w_in by its running mean and standard deviation (off: a discriminator near
    chance then gives a small w_in instead of unit-variance noise; measured)."""
    reward_clip: float = 5.0
    """Clip of the normalised w_in."""


@dataclass(frozen=True)
class SACConfig:
    """Soft actor-critic for discrete actions (Christodoulou 2019)."""

    buffer_size: int = 100_000
    """Replay capacity in per-vehicle transitions."""
    learning_starts: int = 5_000
    """Env steps of uniform random actions before learning."""
    batch_size: int = 256
    """Replay samples per gradient step."""
    policy_lr: float = 3e-4
    """Adam step size of the actor."""
    q_lr: float = 3e-4
    """Adam step size of the twin Q networks and of the temperature."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.005
    """Polyak rate of the target Q networks."""
    update_every: int = 4
    """Vector-env steps between gradient steps."""
    target_entropy_scale: float = 0.89
    """Target entropy as a fraction of the uniform policy's entropy log(5)."""
    reward_scale: float = 0.1
    """Multiplier of the external reward."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Hidden layer widths of the actor and of each Q network."""


@dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning (Pomerleau 1991): cross-entropy on the expert actions."""

    epochs: int = 20
    """Passes over the expert transitions (``--algo bc``: spread over the env-step budget)."""
    batch_size: int = 256
    """Expert samples per gradient step."""
    learning_rate: float = 1e-3
    """Adam step size."""
    warm_start_updates: int = 1000
    """Gradient steps of the BC warm start of the actor (sdrl; gail and ppo on request)."""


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

    def __post_init__(self) -> None:
        _positive(self, "episodes", prefix="eval.")
        _at_least_zero(self, "seed", "every", prefix="eval.")


OracleKind = Literal["none", "planner"]
"""Who labels the states the policy visits: nobody, or the planners (``--oracle``)."""
OraclePlanner = Literal["cbs", "prioritized", "lacam"]
"""The lattice tour planners the oracle can call (named as the expert generator names them)."""


@dataclass(frozen=True)
class OracleConfig:
    """The planners as an online oracle, DAgger-style (Ross et al. 2011): after every rollout
    they label some of the states the policy visited with their next action for every vehicle
    (:mod:`sdrl.experts.oracle`); the labels join the discriminator's expert samples and,
    with ``bc_coef``, a behaviour-cloning term of the PPO loss (sdrl, gail, ppo)."""

    kind: Annotated[OracleKind, tyro.conf.arg(name="oracle", prefix_name=False)] = "none"
    """``planner``: label visited states with the planners (the run's label gains
    ``+oracle``); ``none``: the fixed experts only."""
    rate: float = 0.01
    """Fraction of each rollout's env states (num_steps x num_envs) labelled, drawn
    uniformly without replacement; at least one per rollout."""
    budget: float = 0.25
    """Planner seconds per labelled state; a state without a plan by then is skipped and
    counted (``oracle/timeouts``)."""
    planner: OraclePlanner = "cbs"
    """Tour planner of the labels; ``cbs`` is the expert generator's default (CBS, then
    prioritized SIPP, then LaCAM as the budget runs out)."""
    bc_coef: float = 0.5
    """Weight of a cross-entropy term on the labels added to every PPO minibatch's loss
    (0: off, the labels then only reach the discriminator, which measured no faster on
    ``dynamic``; docs/training.md). Must be > 0 when eta = 0 (``--algo ppo``)."""
    buffer_size: int = 10_000
    """Labelled (observation, action) pairs kept, one per vehicle; the oldest go first."""


@dataclass(frozen=True)
class TrainConfig:
    """Train SDRL (GAIL supervision + PPO, the paper's Algorithm 1) or a baseline.

    With no arguments: SDRL (Algorithm 1, no warm start) on the ``dynamic`` scenario,
    generating the expert dataset with the planners first if none is cached, then a
    deterministic evaluation.
    """

    algo: Algo = "sdrl"
    """sdrl (PPO on eta * w_in + (1 - eta) * w_ex), ppo (eta = 0), gail (eta = 1), bc, sac."""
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
    total_steps: int | None = None
    """Env-step budget (default: dynamic 1M, simple-fixed 200k, complex-fixed 3M, procedural
    500k, custom 1M)."""
    num_envs: int = 10
    """Parallel envs of the vector env (the paper used 10 replicas)."""
    eta: float | None = None
    """Weight of the internal reward in equation 4 (default: sdrl 0.5; ppo 0; gail 1)."""
    eta_final: float | None = None
    """Anneal eta linearly from ``--eta`` to this over the run (sdrl; None: constant)."""
    seed: int = 1
    """Seed of the networks, the samplers and the envs (env i is seeded seed + i)."""
    experts: Path | None = None
    """Expert dataset (Minari directory or id); default: generated/reused by the planners."""
    expert_episodes: int = 200
    """Episodes to plan when the expert dataset has to be generated."""
    bc_warm_start: bool = False
    """Pretrain the actor by behaviour cloning before PPO (sdrl, ppo, gail; the run is then
    labelled ``sdrl+bc``, ``ppo+bc``, ``gail+bc``). Off: ``--algo sdrl`` is Algorithm 1."""
    out: Path | None = None
    """Run directory (default: runs/<algo>-<scenario>-seed<seed>-<time>)."""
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
    """Torch intra-op threads (1 is fastest for these small networks, measured)."""
    checkpoint_every: int = 20_000
    """Env steps between checkpoints (latest and best); one is always written at the end."""
    log_window: int = 50
    """Finished episodes in the recent-completion average (progress bar, best checkpoint)."""
    stop_at_completion: float | None = None
    """Stop training early once the recent-completion average (a full ``log_window`` of
    training episodes) reaches this; None: train for the whole budget."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO settings (sdrl, ppo, gail)."""
    gail: GAILConfig = field(default_factory=GAILConfig)
    """Discriminator settings (sdrl, gail)."""
    sac: SACConfig = field(default_factory=SACConfig)
    """Discrete SAC settings (sac)."""
    bc: BCConfig = field(default_factory=BCConfig)
    """Behaviour cloning settings (bc, and the warm start)."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Final evaluation settings."""
    oracle: OracleConfig = field(default_factory=OracleConfig)
    """The planner oracle (``--oracle planner``; sdrl, gail, ppo)."""

    def __post_init__(self) -> None:
        _positive(self, "num_envs", "checkpoint_every", "log_window", "torch_threads")
        _positive(self, "expert_episodes")
        for name in ("n_vehicles", "n_cargo", "min_size", "max_size", "max_steps"):
            if getattr(self, name) is not None:
                _positive(self, name)
        env_options(self.scenario, min_size=self.min_size, max_size=self.max_size,
                    error=TrainConfigError)  # world sizes of another scenario fail here
        _at_least_zero(self, "seed")
        _check_oracle(self)
        for name in ("ppo", "gail", "sac", "bc"):
            _finite(getattr(self, name), prefix=f"{name}.")
        _finite(self)
        if self.total_steps is not None and self.total_steps < 1:
            raise TrainConfigError(f"--total-steps must be >= 1, got {self.total_steps}")
        if self.scenario is not None and self.layout is not None:
            raise TrainConfigError("--layout replaces the scenario: give --scenario or --layout")
        if self.stop_at_completion is not None and not 0.0 < self.stop_at_completion <= 1.0:
            raise TrainConfigError(
                f"--stop-at-completion must be in (0, 1], got {self.stop_at_completion}"
            )
        if self.ppo.target_kl is not None and self.ppo.target_kl <= 0:
            raise TrainConfigError(f"--ppo.target-kl must be > 0, got {self.ppo.target_kl}")
        if self.eta is not None:
            if self.algo != "sdrl":
                raise TrainConfigError(
                    f"--eta applies to --algo sdrl only ({self.algo} fixes it); drop --eta"
                )
            if not 0.0 <= self.eta <= 1.0:
                raise TrainConfigError(f"--eta must be in [0, 1], got {self.eta}")
        if self.eta_final is not None:
            if self.algo != "sdrl":
                raise TrainConfigError(f"--eta-final applies to --algo sdrl only, not "
                                       f"{self.algo}; drop --eta-final")
            if not 0.0 <= self.eta_final <= 1.0:
                raise TrainConfigError(f"--eta-final must be in [0, 1], got {self.eta_final}")
        if self.bc_warm_start and self.algo in ("bc", "sac"):
            raise TrainConfigError(f"--bc-warm-start is for sdrl, gail and ppo, not {self.algo}")
        _positive(self.ppo, "num_steps", "num_minibatches", "update_epochs", prefix="ppo.")
        _unit(self.ppo, "gamma", "gae_lambda", prefix="ppo.")
        _above_zero(self.ppo, "learning_rate", "clip_coef", "vf_coef", "max_grad_norm",
                    "reward_scale", prefix="ppo.")
        _at_least_zero(self.ppo, "ent_coef", prefix="ppo.")
        _positive(self.gail, "epochs", "minibatch_size", prefix="gail.")
        _at_least_zero(self.gail, "warmup_epochs", prefix="gail.")
        _above_zero(self.gail, "learning_rate", "reward_clip", prefix="gail.")
        _at_least_zero(self.gail, "grad_penalty", prefix="gail.")
        _positive(self.sac, "buffer_size", "batch_size", "update_every", prefix="sac.")
        _at_least_zero(self.sac, "learning_starts", prefix="sac.")
        _unit(self.sac, "gamma", "tau", "target_entropy_scale", prefix="sac.")
        _above_zero(self.sac, "policy_lr", "q_lr", "reward_scale", prefix="sac.")
        _positive(self.bc, "epochs", "batch_size", "warm_start_updates", prefix="bc.")
        _above_zero(self.bc, "learning_rate", prefix="bc.")
        for name in ("ppo", "gail", "sac"):
            sizes = getattr(self, name).hidden_sizes
            if not sizes or min(sizes) < 1:
                raise TrainConfigError(f"--{name}.hidden-sizes needs positive widths, got {sizes}")

    @cached_property
    def env(self) -> EnvSpec:
        """The env of the run: the scenario (default ``dynamic``) or the layout file."""
        options = env_options(self.scenario, n_vehicles=self.n_vehicles,
                              n_cargo=self.n_cargo, min_size=self.min_size,
                              max_size=self.max_size, max_steps=self.max_steps,
                              guidance=self.guidance, error=TrainConfigError)
        return EnvSpec.of(self.scenario, self.layout, self.motion, options)

    @property
    def steps(self) -> int:
        """The env-step budget (``total_steps`` or the scenario's default)."""
        if self.total_steps is not None:
            return self.total_steps
        return DEFAULT_TOTAL_STEPS[self.env.scenario]

    @property
    def eta_value(self) -> float:
        """eta of equation 4 (``--eta``, or the algorithm's: sdrl 0.5, ppo 0, gail 1) at the
        start of the run."""
        return self.eta if self.eta is not None else DEFAULT_ETA.get(self.algo, 0.0)

    def eta_at(self, progress: float) -> float:
        """eta after ``progress`` (0 to 1) of the run: constant, or annealed linearly to
        ``eta_final``."""
        if self.eta_final is None:
            return self.eta_value
        return self.eta_value + (self.eta_final - self.eta_value) * progress

    @property
    def label(self) -> str:
        """What ran, as tables and figures show it: the algorithm and its additions
        (``sdrl``, ``sdrl+bc``, ...; see :mod:`sdrl.learners.variants`)."""
        return (self.algo + ("+bc" if self.bc_warm_start else "")
                + ("+oracle" if self.oracle.kind == "planner" else "")
                + ("+anneal" if self.eta_final is not None else ""))

    @property
    def needs_experts(self) -> bool:
        """Whether this run reads the expert dataset."""
        return self.algo in ("bc", "gail") or self.bc_warm_start or self.supervised

    @property
    def supervised(self) -> bool:
        """Whether the discriminator's reward enters equation 4 at some point of the run."""
        return max(self.eta_value, self.eta_at(1.0)) > 0.0


def _check_oracle(config: TrainConfig) -> None:
    """The oracle's own ranges, and the runs it fits."""
    oracle = config.oracle
    _finite(oracle, prefix="oracle.")
    _unit(oracle, "rate", prefix="oracle.")
    _above_zero(oracle, "budget", prefix="oracle.")
    _at_least_zero(oracle, "bc_coef", prefix="oracle.")
    _positive(oracle, "buffer_size", prefix="oracle.")
    if oracle.kind == "none":
        changed = [f.name for f in dataclasses.fields(oracle)
                   if f.name != "kind" and getattr(oracle, f.name) != f.default]
        if changed:
            raise TrainConfigError(f"{_flag('oracle.', changed[0])} applies with --oracle "
                                   "planner; add that or drop the flag")
        return
    if config.algo not in ("sdrl", "gail", "ppo"):
        raise TrainConfigError(f"--oracle planner is for the on-policy learners sdrl, gail "
                               f"and ppo, not {config.algo}")
    if config.motion != "lattice":
        raise TrainConfigError("--oracle planner labels lattice moves; it does not work with "
                               f"--motion {config.motion}")
    if not config.supervised and oracle.bc_coef == 0.0:
        raise TrainConfigError("--oracle planner with eta = 0 has no discriminator to feed: "
                               "give --oracle.bc-coef > 0 (e.g. 0.5) for a BC term")


def _flag(prefix: str, name: str) -> str:
    return "--" + prefix + name.replace("_", "-")


def _positive(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if value < 1:
            raise TrainConfigError(f"{_flag(prefix, name)} must be >= 1, got {value}")


def _at_least_zero(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if value < 0:
            raise TrainConfigError(f"{_flag(prefix, name)} must be >= 0, got {value}")


def _above_zero(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if not value > 0:
            raise TrainConfigError(f"{_flag(prefix, name)} must be > 0, got {value}")


def _finite(config: Any, prefix: str = "") -> None:
    """Every float field of ``config`` is a number (NaN and infinities are typos here)."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, float) and not math.isfinite(value):
            raise TrainConfigError(f"{_flag(prefix, f.name)} must be a finite number, got "
                                   f"{value}")


def _unit(config: object, *names: str, prefix: str = "") -> None:
    for name in names:
        value = getattr(config, name)
        if not 0.0 < value <= 1.0:
            raise TrainConfigError(f"{_flag(prefix, name)} must be in (0, 1], got {value}")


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


def from_dict(cls: type, values: dict[str, Any]) -> Any:
    """Rebuild a config dataclass from :func:`to_dict` output, rejecting unknown keys."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise TrainConfigError(f"unknown {cls.__name__} key {unknown[0]!r} in a saved config")
    if cls is TrainConfig and values.get("bc_warm_start", False) is None:
        # Runs saved before the warm start became a flag: None meant "on for sdrl".
        values = {**values, "bc_warm_start": values.get("algo", "sdrl") == "sdrl"}
    kwargs = {name: _coerce(hints[name], value) for name, value in values.items()}
    return cls(**kwargs)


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
