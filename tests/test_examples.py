"""Every example runs (tiny budgets) and prints what it promises."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_scripted_demo_prints_the_four_metrics_for_each_scenario(capsys):
    load("scripted_demo").main(["--episodes", "2"])
    out = capsys.readouterr().out
    assert "completion" in out and "collisions" in out
    for scenario in ("dynamic", "simple-fixed", "complex-fixed"):
        assert scenario in out


def test_reproduce_paper_quick_run_writes_figures_and_a_summary(tmp_path):
    load("reproduce_paper").main(["--quick", "--out", str(tmp_path)])
    summaries = sorted(tmp_path.rglob("summary.md"))
    figures = sorted(tmp_path.rglob("figures/*.png"))
    assert len(summaries) == 3, summaries
    assert figures and all(f.stat().st_size > 1000 for f in figures)
