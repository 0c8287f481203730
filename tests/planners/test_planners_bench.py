"""The planners benchmark runs end to end on a tiny configuration."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("planners_bench",
                                                  REPO / "perf" / "planners_bench.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["planners_bench"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_quick_benchmark_prints_every_table(mapf_data, capsys):
    code = _bench().main([
        "--data", str(mapf_data), "--maps", "empty-8-8", "--scens", "1", "--agents", "4", "8",
        "--time-limit", "5", "--variants", "full", "plain", "--fleet-agents", "30",
        "--fleet-scens", "1", "--fleet-solvers", "pp", "lacam", "--deadline-agents", "50",
        "--deadline-limit", "0.05", "--deadline-rounds", "1", "--heldout-maps", "empty-8-8",
        "--heldout-agents", "4", "8", "--ladder-agents", "10", "20", "--ladder-scens", "1",
        "--compare", "full", "plain",
    ])
    out = capsys.readouterr().out
    assert code in (0, 1)
    assert "time ours/pymapf on the" in out
    assert "Held-out even-1 scenarios" in out
    assert "target: full solves all 2 within 5 s: met" in out
    assert "CBS ladder on warehouse-10-20-10-2-1" in out
    assert "published CBSH2-RTC" in out
    assert "time / plain on the" in out
    assert out.count("cost mismatches between optimal solvers: 0") == 3
    assert "Large fleet on warehouse-10-20-10-2-1" in out
    assert "Deadlines on warehouse-10-20-10-2-1" in out
    assert out.count("100%") >= 7


def test_missing_data_is_exit_2(tmp_path):
    assert _bench().main(["--data", str(tmp_path / "nowhere")]) == 2
