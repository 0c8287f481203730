"""When progress bars are drawn: asked for, and not switched off by tqdm's own variable."""

from __future__ import annotations

import os


def bar_disabled(show_progress: bool) -> bool:
    """Whether a tqdm bar stays hidden: not asked for, or ``TQDM_DISABLE`` set to anything
    (tqdm's own convention, which an explicit ``disable=`` would otherwise override)."""
    return not show_progress or bool(os.environ.get("TQDM_DISABLE"))
