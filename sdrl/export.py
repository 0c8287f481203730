"""``python -m sdrl.export CHECKPOINT --onnx FILE``: a trained policy as an ONNX model.

The model is the actor alone, for any ONNX runtime:

=========== ======================== ======================================================
``obs``     float32 ``(batch, obs_dim)`` per-vehicle observations; ``batch`` is a dynamic
                                     axis (any number of vehicles of any number of envs)
``logits``  float32 ``(batch, 5)``   the greedy action is their argmax, a sampled one a draw
                                     from their softmax (:mod:`warehouse.actions`)
=========== ======================== ======================================================

The model's metadata (``metadata_props``) records what it expects: ``sdrl.env`` (the run's
:class:`~warehouse.spec.EnvSpec` as JSON), ``sdrl.obs_dim`` and ``sdrl.actions`` (the action
names). With ONNX Runtime::

    session = onnxruntime.InferenceSession("policy.onnx")
    (logits,) = session.run(None, {"obs": obs.reshape(-1, obs_dim)})

The exporter is torch's default, ``torch.export``-based one (``dynamo=True``), which needs
the ``onnxscript`` package; the TorchScript exporter it replaces is deprecated in torch 2.13.
The file is written atomically (:mod:`warehouse.atomic`): an interrupted export leaves any
previous model in place. ``--onnx`` is checked before the checkpoint is read (a folder, a
path under a file or a read-only place is refused); a full disk is one line, exit 2.
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import torch
import tyro

from sdrl.common.commands import check_output_file, run_cli
from sdrl.common.runfiles import disk_errors
from sdrl.deploy.policy import Policy, load_policy
from warehouse.actions import ACTION_NAMES, CONTINUOUS_ACTION_NAMES, NUM_ACTIONS
from warehouse.atomic import atomic_path
from warehouse.extras import require

INPUT_NAME = "obs"
"""The model's input: ``(batch, obs_dim)`` float32 observations."""
OUTPUT_NAME = "logits"
"""The model's output: ``(batch, 5)`` float32 logits."""


@contextlib.contextmanager
def _quiet_exporter() -> Iterator[None]:
    """Silence the exporter's notes that do not concern this model (torchvision operators it
    skips, a deprecation inside torch's own tree utilities)."""
    registration = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = registration.level
    registration.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            yield
    finally:
        registration.setLevel(level)


def export_onnx(policy: Policy, path: str | Path) -> Path:
    """Write ``policy``'s actor to ``path`` as ONNX (see the module doc); the path written.

    Raises:
        MissingExtraError: the ``onnx`` extra (onnx, onnxscript) is not installed.
        SdrlError: the disk is full or unwritable.
    """
    require("onnx", "ONNX export")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    example = torch.zeros(2, policy.obs_dim)  # a batch of 2: torch.export specialises 0 and 1
    with _quiet_exporter():
        program = torch.onnx.export(
            policy.actor, (example,), dynamo=True, input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME], dynamic_shapes=({0: torch.export.Dim("batch")},),
            verbose=False,
        )
    assert program is not None  # export returns the program when no file is given
    names = CONTINUOUS_ACTION_NAMES if policy.env.motion == "continuous" else ACTION_NAMES
    program.model.metadata_props.update({
        "sdrl.env": json.dumps(policy.env.to_dict()),
        "sdrl.obs_dim": str(policy.obs_dim),
        "sdrl.actions": ",".join(names),
    })
    with disk_errors(path), atomic_path(path) as temp:
        program.save(temp, external_data=False)
    return path


@dataclass(frozen=True)
class ExportArgs:
    """Export a checkpoint's policy as an ONNX model: logits from a batch of per-vehicle
    observations.

    Usage: ``python -m sdrl.export CHECKPOINT --onnx FILE``.
    """

    checkpoint: Annotated[Path, tyro.conf.Positional]
    """A checkpoint written by ``python -m sdrl.train`` (e.g. RUN/checkpoints/best.pt)."""
    onnx: Path
    """The ONNX file to write (replaced atomically if it exists)."""


def export(args: ExportArgs) -> int:
    """Export, and say what was written."""
    check_output_file(args.onnx, "--onnx")  # before the checkpoint is read and traced
    policy = load_policy(args.checkpoint)
    path = export_onnx(policy, args.onnx)
    print(f"wrote {path}: {INPUT_NAME} (batch, {policy.obs_dim}) float32 -> {OUTPUT_NAME} "
          f"(batch, {NUM_ACTIONS}); trained on {policy.env.name}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command line of :class:`ExportArgs`."""
    return run_cli(ExportArgs, sys.argv[1:] if argv is None else argv, "python -m sdrl.export",
                   export)


if __name__ == "__main__":
    raise SystemExit(main())
