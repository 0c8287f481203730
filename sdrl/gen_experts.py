"""``python tools/gen_experts.py`` (or ``sdrl-gen-experts``): planner-synthesised, replay-verified
expert datasets in Minari format.

Example: ``python tools/gen_experts.py --scenario dynamic --episodes 200 --out DATA_DIR``
writes ``DATA_DIR/warehouse/dynamic-cbs-v0``; open it with
``MINARI_DATASETS_PATH=DATA_DIR`` and ``minari.load_dataset("warehouse/dynamic-cbs-v0")``.
Fleets: ``--scenario procedural --n-vehicles 64 --n-cargo 128 --min-size 64 --max-size 64``
(a fresh generated warehouse every episode) or ``--layout MAP --n-vehicles K --n-cargo C``
(vehicles and cargo drawn from the layout's zones at every reset).
An interrupted run resumes when the same command is run again. ``--backend ray`` runs the
attempts as Ray tasks (a local instance, or ``--ray-address`` of a cluster); the dataset is
the same as the local backend's.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from sdrl.common.commands import run_cli
from sdrl.common.envflags import TrainAssignment, env_options
from sdrl.errors import GenerationError
from sdrl.experts.backends import BackendName
from sdrl.experts.generate import Backend, generate
from sdrl.experts.spec import ExpertSpec, default_planner, expert_planners
from warehouse.scenarios import Motion, ScenarioName
from warehouse.spec import EnvSpec


def planner_choices() -> Any:
    """``--planner``'s choices, the expert planners registered when the flags are parsed."""
    return Literal[expert_planners()] | None


@dataclass(frozen=True)
class GenExpertsArgs:
    """Generate replay-verified expert datasets with the planners (Minari format)."""

    out: Path
    """Directory the dataset is written into (``OUT/warehouse/<name>-<planner>-v0``)."""
    scenario: ScenarioName | None = None
    """Built-in scenario (default: dynamic, unless ``--layout`` is given)."""
    layout: Path | None = None
    """A layout file (.yaml, .json, .map) instead of a scenario."""
    n_vehicles: int | None = None
    """Vehicles per episode, drawn from the start zone at every reset (default: the
    scenario's or the layout's own)."""
    n_cargo: int | None = None
    """Cargoes per episode, drawn from the cargo zone at every reset (default: the
    scenario's or the layout's own)."""
    min_size: int | None = None
    """``--scenario procedural``: smallest side of a generated layout, cells (default 16)."""
    max_size: int | None = None
    """``--scenario procedural``: largest side of a generated layout, cells (default 32)."""
    max_steps: int | None = None
    """Step limit of an episode (default: the scenario's; procedural: 4 x (rows + cols) of
    each layout); a plan longer than it is counted as a failure."""
    guidance: bool | None = None
    """Record observations with the shortest-path moves to each nearest cargo (default:
    the scenario's; see warehouse.observe)."""
    assignment: TrainAssignment | None = None
    """The observations' target cargo: nearest (default) or greedy (as ``sdrl.train
    --assignment``, so that a run finds the dataset it asks for)."""
    motion: Motion = "lattice"
    """Motion model of the env."""
    planner: Annotated[str | None, tyro.conf.arg(constructor_factory=planner_choices)] = None
    """Tour planner (default: auto on the lattice, ompl for continuous)."""
    sampler: str = "bitstar"
    """OMPL planner of ``--planner ompl`` (rrtstar, prmstar, bitstar, rrtconnect,
    informed_rrtstar)."""
    episodes: int = 200
    """Verified episodes to keep (1..300,000)."""
    seed: int = 0
    """Base seed of the episode resets (attempt i resets with seed * 1,000,000 + i, which must
    fit in 64 bits)."""
    time_limit: float = 10.0
    """Planning seconds per episode (0..10^6)."""
    workers: int = 1
    """Planning processes (local backend; 1..4 per CPU)."""
    backend: BackendName = "local"
    """Local processes, or Ray tasks (``pip install '.[ray]'``)."""
    ray_address: str | None = None
    """Ray cluster: ``auto``, ``ray://HOST:10001``; default: a local instance listening on
    127.0.0.1 only."""
    batch_size: int = 8
    """Attempts per Ray task (``--backend ray``; 1..10,000)."""
    overwrite: bool = False
    """Replace an existing dataset (or an unfinished run with other settings)."""
    quiet: bool = False
    """No progress bar."""

    def env_options(self) -> dict[str, Any]:
        """The :class:`EnvSpec` options the flags set (:func:`sdrl.common.envflags.env_options`)."""
        return env_options(self.scenario, n_vehicles=self.n_vehicles, n_cargo=self.n_cargo,
                           min_size=self.min_size, max_size=self.max_size,
                           max_steps=self.max_steps, guidance=self.guidance,
                           assignment=self.assignment,
                           error=GenerationError)

    def spec(self) -> ExpertSpec:
        """The dataset these flags describe."""
        if self.scenario is not None and self.layout is not None:
            raise GenerationError("give --scenario or --layout, not both")
        env = EnvSpec.of(self.scenario, self.layout, self.motion, self.env_options())
        env.make().reset(seed=0)  # bad layouts, options and counts fail here, before planning
        return ExpertSpec(env=env, planner=self.planner or default_planner(self.motion),
                          sampler=self.sampler, episodes=self.episodes, seed=self.seed,
                          time_limit=self.time_limit)


def generate_from(args: GenExpertsArgs) -> int:
    """The command: generate, print the summary as JSON."""
    backend = Backend(args.backend, args.workers, args.ray_address, args.batch_size)
    try:
        summary = generate(args.spec(), args.out, overwrite=args.overwrite,
                           show_progress=not args.quiet, backend=backend)
    except KeyboardInterrupt:
        print("gen_experts: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    print(json.dumps(asdict(summary), indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the flags and generate; 2 on bad flags or input."""
    return run_cli(GenExpertsArgs, sys.argv[1:] if argv is None else argv, "gen_experts.py",
                   generate_from)


if __name__ == "__main__":
    raise SystemExit(main())
