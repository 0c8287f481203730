"""Packaging: the core runs without any extra, a missing extra is named in one line, the
versions agree, every console script prints its own name, and tyro's errors stay one line.

A missing package is simulated by an import hook, installed before the project is imported,
that answers every import of it (and every search for it) with ``ModuleNotFoundError``, as
for a package absent from the environment. (``sys.modules[name] = None`` would do the same
for imports, but leaves the name in ``sys.modules``, where tyro takes it for a loaded torch.)
"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

import planners
import warehouse
from perf.install_sizes import closure, size_of
from planners.__main__ import main as planners_main
from warehouse.__main__ import main as warehouse_main
from warehouse.extras import EXTRAS

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
DATA = REPO.parent / "shared" / "data" / "mapf-benchmark"
HEAVY = tuple(sorted({module for modules in EXTRAS.values() for module in modules}))
"""The packages of the extras (torch, ompl, rerun, matplotlib, tensorboard, minari, h5py,
ray, onnx, stable_baselines3, ...); the core must run with every one of them missing."""


_HIDE = """
class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in _BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


sys.meta_path.insert(0, _Hide())
"""


def _without(blocked: tuple[str, ...], code: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter in which the ``blocked`` packages are missing."""
    prologue = f"import sys\n_BLOCKED = {list(blocked)!r}\n{_HIDE}"
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-c", prologue + code], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=240)


def _command(argv: list[str], module: str) -> str:
    """Code that runs ``python -m module argv`` and exits with its status."""
    return (f"import runpy\nsys.argv = [{module!r}, *{argv!r}]\n"
            f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)\n")


def test_the_core_runs_without_any_extra():
    code = """
import gymnasium as gym
import numpy as np
import planners
import warehouse
from planners.grid import GridMap

env = gym.make("warehouse/Dynamic-v0")
env.reset(seed=0)
env.step(env.action_space.sample())
grid = GridMap(np.ones((6, 6), dtype=bool))
result = planners.solve(grid, [(0, 0), (5, 0)], [(5, 0), (0, 0)], solver="cbs", time_limit=10)
loaded = sorted(name for name in HEAVY if sys.modules.get(name) is not None)
print(result.status.name, loaded)
"""
    out = _without(HEAVY, f"HEAVY = {HEAVY!r}\n{code}")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["OPTIMAL", "[]"]


def test_planners_solve_runs_without_any_extra():
    argv = ["solve", "--map", str(DATA / "empty-8-8.map"), "--scen",
            str(DATA / "empty-8-8-random-1.scen"), "--agents", "4", "--solver", "cbs",
            "--time-limit", "20", "--json"]
    out = _without(HEAVY, _command(argv, "planners"))
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout)["status"] == "optimal"


@pytest.mark.parametrize("blocked", ["torch", "tensorboard", "minari", "h5py", "matplotlib"])
def test_sdrl_without_the_train_extra_says_so_in_one_line(blocked):
    out = _without((blocked,), _command(["--help"], "sdrl.train"))
    assert out.returncode == 1 and out.stdout == ""
    assert out.stderr.strip().splitlines() == [
        "sdrl needs the 'train' extra: pip install 'sdrl-warehouse[train]'"]


def test_sampling_without_the_ompl_extra_is_one_line_and_exit_2():
    argv = ["sample", "--scenario", "simple-fixed", "--planner", "rrtconnect",
            "--time-limit", "0.5"]
    out = _without(("ompl",), _command(argv, "planners"))
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "python -m planners: error: planners.sampling needs the 'ompl' extra: "
        "pip install 'sdrl-warehouse[ompl]'"]


def test_a_preview_without_the_viewer_extra_is_one_line_and_exit_2(tmp_path):
    argv = ["generate", "random", "--width", "12", "--height", "12", "--out",
            str(tmp_path / "a.yaml"), "--preview", str(tmp_path / "a.png")]
    out = _without(("matplotlib",), _command(argv, "warehouse"))
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "python -m warehouse: error: a layout preview needs the 'viewer' extra: "
        "pip install 'sdrl-warehouse[viewer]'"]
    assert not (tmp_path / "a.png").exists() and not (tmp_path / "a.yaml").exists()


@pytest.mark.parametrize(("blocked", "code", "message"), [
    ("rerun", "from sdrl.reporting import viz\nviz.open_recording('x.rrd')",
     "a Rerun recording needs the 'viewer' extra: pip install 'sdrl-warehouse[viewer]'"),
    ("onnxscript", "from sdrl.export import export_onnx\nexport_onnx(None, 'x.onnx')",
     "ONNX export needs the 'onnx' extra: pip install 'sdrl-warehouse[onnx]'"),
    ("stable_baselines3", "import sdrl.deploy.sb3",
     "sdrl.deploy.sb3 needs the 'sb3' extra: pip install 'sdrl-warehouse[sb3]'"),
    ("ray", "from sdrl.experts.backends import import_ray\nimport_ray()",
     "--backend ray needs the 'ray' extra: pip install 'sdrl-warehouse[ray]'"),
])
def test_each_guarded_feature_names_its_extra(tmp_path, blocked, code, message):
    out = _without((blocked,), code, cwd=tmp_path)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1].endswith(message)
    assert not list(tmp_path.iterdir())


def test_every_extra_is_in_all_and_make_installs_all():
    extras = PYPROJECT["project"]["optional-dependencies"]
    (everything,) = extras["all"]
    assert set(Requirement(everything).extras) == set(extras) - {"all", "dev"} == set(EXTRAS)
    assert "-e '.[all,dev]'" in (REPO / "Makefile").read_text()
    core = {Requirement(r).name for r in PYPROJECT["project"]["dependencies"]}
    assert not core & {"torch", "ompl", "rerun-sdk", "matplotlib", "tensorboard", "minari"}


def test_the_versions_agree_with_pyproject():
    expected = PYPROJECT["project"]["version"]
    assert importlib.metadata.version("sdrl-warehouse") == expected
    assert warehouse.__version__ == planners.__version__ == expected
    out = subprocess.run([sys.executable, "-c", "import sdrl; print(sdrl.__version__)"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == expected, out.stderr


@pytest.mark.parametrize("script", sorted(PYPROJECT["project"]["scripts"]))
def test_each_console_script_prints_its_own_name(script):
    path = Path(sys.executable).with_name(script)
    out = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"usage: {script} " in out.stdout and "python -m" not in out.stdout.split("\n\n")[0]
    bad = subprocess.run([str(path), "--no-such-flag"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1
    assert bad.stderr.startswith(f"{script}: error:")


def test_tyro_is_held_to_the_minor_version_whose_errors_are_read():
    (tyro,) = [Requirement(r) for r in PYPROJECT["project"]["dependencies"]
               if Requirement(r).name == "tyro"]
    assert importlib.metadata.version("tyro") in tyro.specifier
    assert "1.0.0" in tyro.specifier and "1.1.0" not in tyro.specifier


@pytest.mark.parametrize(("main", "argv"), [
    (warehouse_main, ["generate", "racks", "--no-such-flag"]),
    (warehouse_main, ["generate", "racks", "--seed", "abc", "--out", "x.yaml"]),
    (warehouse_main, ["generate", "racks", "--out", "/proc/no/such/folder/x.yaml"]),
    (planners_main, ["solve", "--no-such-flag"]),
    (planners_main, ["solve", "--map", "m.map", "--scen", "s.scen", "--agents", "abc"]),
    (planners_main, ["solve", "--map", "missing.map", "--scen", "missing.scen", "--agents", "2"]),
], ids=["warehouse-flag", "warehouse-value", "warehouse-unwritable-file", "planners-flag",
        "planners-value", "planners-missing-file"])
def test_a_bad_flag_value_or_file_is_one_line_and_exit_2(main, argv, tmp_path, monkeypatch,
                                                        capsys):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exit_:  # planners' fail() exits from inside
        status = exit_.code
    assert status == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and ": error: " in err, err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv", [["--no-such-flag"], ["--total-steps", "abc"],
                                  ["--config", "missing.json"]],
                         ids=["flag", "value", "missing-file"])
def test_sdrl_train_bad_flag_value_or_file_is_one_line_and_exit_2(argv, tmp_path):
    out = subprocess.run([sys.executable, "-m", "sdrl.train", *argv], cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m sdrl.train: error: "), lines


def test_install_sizes_follow_the_dependency_closure():
    core = closure(PYPROJECT["project"]["dependencies"])
    assert {"numpy", "gymnasium", "python-fcl", "tyro"} <= core.names
    assert not core.names & {"torch", "ompl", "rerun-sdk", "matplotlib", "tensorboard", "ray"}
    everything = closure(["sdrl-warehouse[all]"])
    assert core.names | {"torch", "ompl", "rerun-sdk", "ray", "onnxruntime"} <= everything.names
    assert not core.missing and not everything.missing
    assert 0 < size_of("tyro") < size_of("numpy")


def _unguarded_imports(path: Path, modules: set[str]) -> list[int]:
    """Lines of ``path`` importing one of ``modules`` outside a ``try`` that catches
    ``ModuleNotFoundError`` (or ``ImportError``)."""
    tree = ast.parse(path.read_text())
    guarded: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                isinstance(h.type, ast.Name) and h.type.id in ("ModuleNotFoundError", "ImportError")
                for h in node.handlers):
            guarded |= {n.lineno for child in node.body for n in ast.walk(child)
                        if isinstance(n, ast.Import | ast.ImportFrom)}
    lines = []
    for node in ast.walk(tree):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                 else [])
        if any(n.split(".")[0] in modules for n in names) and node.lineno not in guarded:
            lines.append(node.lineno)
    return lines


def test_warehouse_and_planners_import_extras_only_under_a_guard():
    found = [f"{path.relative_to(REPO)}:{line}"
             for package in ("warehouse", "planners")
             for path in sorted((REPO / package).rglob("*.py"))
             for line in _unguarded_imports(path, set(HEAVY))]
    assert not found, "imports of an extra's package outside try/except ModuleNotFoundError: " \
        + ", ".join(found)
