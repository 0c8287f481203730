# Quick loop: `pytest -m "not slow"` skips the tests marked @pytest.mark.slow (over ~8 s of
# call time each: training runs, Ray clusters, the browser, reproduce_paper --quick). CI and a
# plain `pytest -q` still run everything; only deselect them by hand while iterating.
"""Shared test helpers: paths to the benchmark data and small hand-made layouts."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "mapf-benchmark"


@pytest.fixture(scope="session")
def mapf_data() -> Path:
    """The MovingAI benchmark folder beside the project (``../shared/data``)."""
    if not DATA.is_dir():
        raise FileNotFoundError(f"benchmark data not found at {DATA}")
    return DATA
