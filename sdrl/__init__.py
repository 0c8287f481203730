"""Learners for the warehouse: SDRL (GAIL supervision + PPO) and its baselines.

SDRL follows the paper's Algorithm 1: a GAIL discriminator (Ho & Ermon 2016) gives an
internal reward that is mixed with the environment's reward (equation 4) and optimised by
PPO (Schulman et al. 2017). Baselines: PPO, GAIL, behaviour cloning and discrete SAC
(Christodoulou 2019). ``python -m sdrl.train`` trains, ``python -m sdrl.evaluate`` evaluates,
``sdrl.load_policy(CHECKPOINT)`` gives the trained policy for inference
(:mod:`sdrl.deploy.policy`), ``sdrl.Controller`` drives any warehouse env with it under a
collision shield (:mod:`sdrl.deploy.controller`) and ``python -m sdrl.export`` writes it as
ONNX; this package is the only one that imports torch. It needs the ``train`` extra
(``pip install 'sdrl-warehouse[train]'``) and refuses to import without it, naming the extra.
"""

from __future__ import annotations

import os
from typing import Any

from sdrl.common.interrupts import quiet_start

quiet_start()  # first: Ctrl-C while the rest loads is one line and exit 130

from warehouse.extras import VERSION, require  # noqa: E402

# Checked without importing anything: sdrl.experts must stay quick to import.
require("train", "sdrl")

# Idle OpenMP threads sleep instead of spinning: a two-thread update then costs no more than
# one thread when another process holds the second core (spinning made it 5x slower there,
# measured). Read by libgomp when torch loads, so it is set before any sdrl module imports it.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = VERSION
__all__ = ["Controller", "ControllerConfig", "Policy", "drive", "load_policy"]


def __getattr__(name: str) -> Any:
    """``sdrl.load_policy``, ``sdrl.Policy``, ``sdrl.Controller`` and ``sdrl.drive``, imported
    on first use (PEP 562): importing the torch-free :mod:`sdrl.experts` must not load torch."""
    if name in ("Policy", "load_policy"):
        from sdrl.deploy import policy

        return getattr(policy, name)
    if name in __all__:
        from sdrl.deploy import controller

        return getattr(controller, name)
    raise AttributeError(f"module 'sdrl' has no attribute {name!r}")
