"""``python -m warehouse generate`` never overwrites a file unless told to (``--force``), and
never writes the preview over the layout."""

from __future__ import annotations

from pathlib import Path

import pytest

from warehouse.__main__ import main
from warehouse.loaders import load_layout

RACKS = ["generate", "racks", "--seed", "7", "--width", "16", "--height", "12"]


def one_error(capsys: pytest.CaptureFixture[str]) -> str:
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and error.startswith("python -m warehouse: error: ")
    return error


@pytest.mark.parametrize("flag", ["--out", "--preview"])
def test_an_existing_file_is_refused_unless_forced(flag, tmp_path: Path, capsys) -> None:
    out, png = tmp_path / "L.yaml", tmp_path / "L.png"
    existing = out if flag == "--out" else png
    existing.write_text("mine")
    argv = [*RACKS, "--out", str(out), "--preview", str(png)]
    assert main(argv) == 2
    error = one_error(capsys)
    assert f"{flag} {existing} exists" in error and "--force" in error
    assert existing.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == [existing.name]  # nothing written
    assert main([*argv, "--force"]) == 0
    assert load_layout(out).name == "racks-16x12-s7"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_preview_never_replaces_the_layout(tmp_path: Path, capsys) -> None:
    out = tmp_path / "L.yaml"
    for extra in ([], ["--force"]):
        assert main([*RACKS, "--out", str(out), "--preview", str(tmp_path / "." / "L.yaml"),
                     *extra]) == 2
        assert "--preview" in one_error(capsys)
        assert not out.exists()
