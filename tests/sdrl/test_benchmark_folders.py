"""A benchmark results folder holding files that are not benchmark results: the report names
each in a warning and draws the tables from the rest, after a run and on a redraw."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from sdrl.benchmark.cli import main as benchmark_main
from sdrl.benchmark.lifelong_report import write_lifelong_out
from sdrl.benchmark.report import redraw

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
PLANTED = {
    "notes.json": b"[1, 2]",
    "x.json": b'{"x": 1}',
    "broken.json": b'{"method": "pp", "suite": ',
    "binary.json": b"\xff\xfe\x00garbage",
    "forged.json": json.dumps({"method": "m", "suite": "small", "groups": [],
                               "instances": [], "collisions_per_vehicle": 5}).encode(),
    "nan.json": b'{"method": "m", "suite": "small", "groups": [], "instances": [], '
                b'"collisions_per_vehicle": {"mean": NaN, "ci95": [0, 1]}}',
    "no-groups.json": json.dumps({"method": "m", "suite": "small", "groups": [{}],
                                  "instances": []}).encode(),
}
"""Files a user or another program might leave in ``results/``, none a benchmark result."""


def plant(results: Path) -> None:
    results.mkdir(parents=True, exist_ok=True)
    for name, content in PLANTED.items():
        (results / name).write_bytes(content)
    (results / "folder.json").mkdir()


def warned(stderr: str) -> set[str]:
    """The planted file names the warnings name, one line each."""
    lines = [line for line in stderr.splitlines() if line.startswith("warning: ")]
    assert all("not a benchmark result" in line for line in lines), lines
    return {Path(line.split()[1]).name for line in lines}


def test_a_run_into_a_folder_with_stray_files_writes_its_tables(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    plant(out / "results")
    assert benchmark_main(["--planner", "pp", "--suite", "small", "--out", str(out)]) == 0
    assert warned(capsys.readouterr().err) == {*PLANTED, "folder.json"}
    assert "| pp |" in (out / "table.md").read_text()
    for name, content in PLANTED.items():  # left as they were
        assert (out / "results" / name).read_bytes() == content


def test_a_redraw_of_older_results_with_stray_files_draws_every_result(tmp_path,
                                                                       capsys) -> None:
    # The committed generalisation results predate the makespan ratio: its plot has no line
    # and the tables no column, where a missing key once stopped the redraw.
    out = tmp_path / "procedural-32"
    shutil.copytree(RESULTS / "generalisation" / "procedural-32" / "results", out / "results")
    plant(out / "results")
    drawn = redraw(out, "procedural-32")
    assert warned(capsys.readouterr().err) == {*PLANTED, "folder.json"}
    assert len(drawn) == len(list((RESULTS / "generalisation" / "procedural-32" / "results")
                                  .glob("*.json")))
    table = (out / "table.md").read_text()
    assert "| sdrl | latest.pt | 3 | 1 |" in table and "makespan" not in table
    assert (out / "makespan_ratio_vs_fleet.png").stat().st_size > 0


def test_a_lifelong_run_into_a_folder_with_stray_files_writes_its_tables(tmp_path,
                                                                        capsys) -> None:
    out = tmp_path / "lifelong-large"
    shutil.copytree(RESULTS / "lifelong" / "lifelong-large" / "results", out / "results")
    plant(out / "results")
    result = json.loads((out / "results" / "rhcr.json").read_text())
    drawn = write_lifelong_out(out, result)
    assert warned(capsys.readouterr().err) == {*PLANTED, "folder.json"}
    assert {r["method"] for r in drawn} >= {"rhcr", "pibt"}
    assert "| rhcr | - | 1 |" in (out / "table.md").read_text()
