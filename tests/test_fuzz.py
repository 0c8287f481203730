"""Fuzzing the untrusted inputs (issue 16): layout files, env options, actions, CLI flags.

Hypothesis builds inputs from the layout schema and the flag tables, mutates them (wrong
types, missing and unknown keys, huge, NaN and negative numbers, strings where numbers go,
nested garbage, ragged grids, zones out of the world, bytes that are not UTF-8) and checks
the contract of each entry point: a valid result or the package's own error, on one line,
never a traceback. Derandomized and bounded, so CI runs the same examples in seconds
(``FUZZ_EXAMPLES=N`` runs N random ones per test instead); the hand-picked cases of
``test_abuse.py`` and ``sdrl/test_sdrl_abuse.py`` seed them as ``@example``s, as do the
crashes the fuzzer found (``# found here``). The CLI examples never train or plan for long:
every sdrl command line carries a flag that fails before any work, and planning budgets are
a fraction of a second.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import yaml
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as npst

from planners.__main__ import main as planners_main
from sdrl.compare import main as compare_main
from sdrl.evaluate import main as evaluate_main
from sdrl.export import main as export_main
from sdrl.gen_experts import main as gen_main
from sdrl.replay import main as replay_main
from sdrl.train import main as train_main
from warehouse.__main__ import main as warehouse_main
from warehouse.env import WarehouseEnv
from warehouse.errors import ActionError, LayoutError, ResetNeededError, WarehouseError
from warehouse.loaders import load_layout
from warehouse.rewards import REWARD_TERMS
from warehouse.validate import validate_layout

NAN, INF = math.nan, math.inf
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mapf-benchmark"
HUNT = int(os.environ.get("FUZZ_EXAMPLES", "0"))
"""``FUZZ_EXAMPLES=N``: N random examples per test instead of CI's fixed, derandomized set."""


def fuzz(examples: int) -> settings:
    """Hypothesis settings of one fuzz test: ``examples`` derandomized examples in CI."""
    return settings(max_examples=HUNT or examples, deadline=None, derandomize=not HUNT,
                    database=None, suppress_health_check=[
                        HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                        HealthCheck.data_too_large, HealthCheck.filter_too_much])


SECONDS = 5.0
"""Longest any one example may take: no input makes an entry point hang."""

# ---------------------------------------------------------------------------------------
# Layout files
# ---------------------------------------------------------------------------------------

BAD_NUMBERS = st.sampled_from([NAN, INF, -INF, -1, 0, -0.5, 1e300, -1e300, 2**70, 10**400,
                               1e-300, 1e7, 100_000, 3000])
SCALARS = (st.none() | st.booleans() | st.integers(-5, 20) | st.text(max_size=6)
           | st.floats(allow_nan=True, allow_infinity=True) | BAD_NUMBERS)
GARBAGE = st.recursive(SCALARS, lambda kids: st.lists(kids, max_size=3)
                       | st.dictionaries(st.text(max_size=4) | st.integers(-2, 2), kids,
                                         max_size=3), max_leaves=8)
CELL = st.lists(st.integers(-2, 10), min_size=2, max_size=2)
ZONE_ITEM = CELL | st.fixed_dictionaries({"from": CELL, "to": CELL})


@st.composite
def layout_data(draw: st.DrawFn) -> dict[str, Any]:
    """A mapping in the layout schema, small and often valid."""
    cols, rows = draw(st.integers(2, 8)), draw(st.integers(1, 8))
    cs = draw(st.sampled_from([1.0, 1.0, 0.5, 2.0]))
    data: dict[str, Any] = {"name": draw(st.text(min_size=1, max_size=8))}
    data["cell_size"] = cs
    data["vehicle_radius"] = draw(st.sampled_from([0.3, 0.1, 0.45])) * cs
    if draw(st.booleans()):
        data["wall_thickness"] = draw(st.sampled_from([0.5, 0.001, 10_000]))
    if draw(st.booleans()):
        chars = (st.sampled_from(".......#@$!") if draw(st.integers(0, 5))
                 else st.characters(codec="utf-8"))
        width = st.just(cols) if draw(st.integers(0, 4)) else st.integers(0, cols + 1)
        data["grid"] = "\n".join(draw(st.lists(width.flatmap(
            lambda w: st.text(chars, min_size=w, max_size=w)), min_size=1, max_size=rows)))
        for zone in ("start_zone", "cargo_zone"):
            if draw(st.integers(0, 2)) == 0:
                data[zone] = draw(st.lists(ZONE_ITEM, max_size=3))
    else:
        data["size"] = [cols * cs, rows * cs]
    centre = st.tuples(st.integers(0, cols - 1), st.integers(0, rows - 1)).map(
        lambda c: [(c[0] + 0.5) * cs, (c[1] + 0.5) * cs])
    if draw(st.booleans()):
        data["obstacles"] = draw(st.lists(st.fixed_dictionaries(
            {"center": centre, "size": st.lists(st.sampled_from([0.4, 1.0, 2.0]),
                                                min_size=2, max_size=2)},
            optional={"yaw": st.sampled_from([0, 30, -90, 360])}), max_size=2))
    if "grid" not in data or draw(st.booleans()):
        cells = draw(st.lists(centre, min_size=2, max_size=min(5, cols * rows), unique_by=tuple))
        split = draw(st.integers(1, len(cells) - 1))
        data["vehicles"], data["cargo"] = cells[:split], cells[split:]
    return data


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys and indices) into a nested value, the root included."""
    out = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            out += _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out += _paths(item, (*prefix, i))
    return out


@st.composite
def mutated(draw: st.DrawFn, data: dict[str, Any]) -> Any:
    """``data`` with a few random edits: replaced, deleted, added or stringified values."""
    for _ in range(draw(st.sampled_from([0, 0, 0, 0, 1, 1, 2, 3]))):
        path = draw(st.sampled_from(_paths(data)))
        if not path:
            if draw(st.booleans()):
                return draw(GARBAGE)
            data[draw(st.sampled_from(["colour", "Name", "1", "grid ", "obstacle"]))] = 1
            continue
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        old = parent[path[-1]]
        edit = draw(st.sampled_from(["garbage", "number", "string", "delete", "nest"]))
        if edit == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif edit == "number":
            parent[path[-1]] = draw(BAD_NUMBERS)
        elif edit == "string":
            parent[path[-1]] = str(old)
        elif edit == "nest":
            parent[path[-1]] = [old] if draw(st.booleans()) else {"x": old}
        else:
            parent[path[-1]] = draw(GARBAGE)
    return data


def _yaml_text(data: Any, literal_grid: bool) -> str:
    if not (literal_grid and isinstance(data, dict) and isinstance(data.get("grid"), str)):
        return yaml.safe_dump(data, allow_unicode=True, sort_keys=False)
    rest = {k: v for k, v in data.items() if k != "grid"}
    grid = "".join(f"  {row}\n" for row in data["grid"].split("\n"))
    return (yaml.safe_dump(rest, allow_unicode=True) if rest else "") + "grid: |\n" + grid


JUNK_BYTES = [b"\xff", b"\x00", b"\t", b"*a ", b"&a ", b": ", b"[", b"{", b"\xc3", b"\n  - ",
              b"\x1b", b"\xe2\x80\xa8", b"!!python/object:os.system ", b"!!binary ",
              b"!!timestamp ", b"!!set ", b"!!omap ", b"? ", b"!!float ", b"<<: {size: [1, 1]}\n",
              b"%YAML 1.1\n---\n", b"\n---\n", b"\n...\n", b"!!int ", b"!!bool ", b"\\u0000", b"\r"]
"""Bytes spliced into a layout file: invalid UTF-8, YAML anchors, tags, merge keys and
document markers, JSON escapes."""


@st.composite
def layout_files(draw: st.DrawFn) -> tuple[str, bytes]:
    """``(file name, content)`` of a layout file: schema data, mutated, serialised and maybe
    damaged as bytes; or a MovingAI map; or random text."""
    kind = draw(st.sampled_from(["yaml"] * 5 + ["json"] * 3 + ["map", "text"]))
    if kind == "map":
        header = draw(st.lists(st.sampled_from(["type octile", "height 3", "width 4", "map",
                                                "height -1", "width x", "height 99999999"]),
                               max_size=5))
        rows = draw(st.lists(st.text(st.sampled_from("@TOW.GS.. x"), max_size=5), max_size=4))
        text, name = "\n".join(header + rows) + "\n", "grid.map"
    elif kind == "text":
        text = draw(st.text(max_size=60))
        name = draw(st.sampled_from(["random.yaml", "random.json"]))
    else:
        data = draw(mutated(draw(layout_data())))
        if kind == "json":
            text, name = json.dumps(data, indent=draw(st.sampled_from([None, 1]))), "a.json"
        else:
            text = _yaml_text(data, draw(st.booleans()))
            name = draw(st.sampled_from(["layout.yaml", "my hall ä.yml", "UP.YAML"]))
    content = text.encode("utf-8")
    damage = draw(st.sampled_from([None] * 10 + ["bytes", "encoding"]))
    if damage == "bytes":
        at = draw(st.integers(0, len(content)))
        junk = draw(st.sampled_from(JUNK_BYTES))
        content = content[:at] + junk + content[at + draw(st.integers(0, 3)):]
    elif damage == "encoding":
        content = text.encode(draw(st.sampled_from(["utf-16", "latin-1"])), "replace")
    return name, content


BILLION_LAUGHS = "a: &a [x, x, x]\n" + "".join(
    f"{b}: &{b} [*{a}, *{a}, *{a}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True))
TINY = ("name: tiny\nsize: [6, 4]\nobstacles:\n  - {center: [3.5, 1.5], size: [1, 1]}\n"
        "cargo: [[4.5, 1.5], [1.5, 2.5]]\nvehicles: [[0.5, 0.5]]\n")


def _timed(call: Callable[[], Any]) -> Any:
    began = time.perf_counter()
    try:
        return call()
    finally:
        assert time.perf_counter() - began < SECONDS, "an input made this hang"


@fuzz(1000)
@given(case=layout_files())
@example(case=("laughs.yaml", BILLION_LAUGHS.encode()))
@example(case=("deep.yaml", b"name: " + b"[" * 5000 + b"]" * 5000))
@example(case=("deep.json", b"[" * 5000 + b"]" * 5000))
@example(case=("dup.yaml", TINY.replace("obstacles", "size: [2, 2]\nobstacles").encode()))
@example(case=("binary.yaml", bytes(range(256))))
@example(case=("utf16.yaml", TINY.encode("utf-16")))
@example(case=("keys.yaml", (TINY + "1: a\nnull: b\n").encode()))
@example(case=("huge.map", b"type octile\nheight 100000\nwidth 100000\nmap\n"))
@example(case=("tags.yaml", b"name: !!timestamp x\ncell_size: !!int\n"))  # found here
@example(case=("sep.json", '{"\u2028size": 1, "a\u2028": 2}'.encode()))  # found here
@example(case=("wall.yaml", (TINY + "wall_thickness: 1.0e+300\n").encode()))
def test_layout_files_load_or_raise_one_line_layout_errors(tmp_path_factory, case):
    name, content = case
    path = tmp_path_factory.mktemp("layout") / name
    path.write_bytes(content)
    try:
        layout = _timed(lambda: load_layout(path))
    except LayoutError as error:
        message = str(error)
        assert len(message.splitlines()) == 1 and message == message.strip(), message
        assert message.startswith(f"{path}:"), message
        event("LayoutError: " + " ".join(message[len(str(path)):].split()[1:3]))
    else:
        event("loaded")
        validate_layout(layout)


# ---------------------------------------------------------------------------------------
# Env options and actions
# ---------------------------------------------------------------------------------------

_REWARD_VALUES = {**{term: st.floats(-100, 100) for term in REWARD_TERMS},
                  "gamma": st.floats(0.01, 1.0), "shaping": st.sampled_from(["potential", "x"]),
                  "distance": st.sampled_from(["manhattan", "geodesic"])}
_OPTION_VALUES = {
    "randomize": st.booleans(), "reset_on_collision": st.booleans(),
    "max_steps": st.integers(1, 500), "max_episode_steps": st.integers(1, 500),
    "obs_radius": st.integers(1, 6), "nearest_cargo": st.integers(1, 12),
    "n_vehicles": st.integers(1, 12), "n_cargo": st.integers(1, 12),
    "motion": st.sampled_from(["lattice", "continuous", "x"]),
    "linear_step": st.floats(0.05, 2.0), "angular_step_deg": st.floats(1.0, 180.0),
    "pick_radius": st.floats(0.05, 2.0),
    "rewards": st.fixed_dictionaries({}, optional={**_REWARD_VALUES, "bogus": SCALARS}),
}
"""Each env option's plausible values; :data:`ENV_OPTIONS` mixes in garbage."""
ENV_OPTIONS = st.fixed_dictionaries({}, optional={
    key: (SCALARS | GARBAGE | values) if key != "rewards" else (
        values | GARBAGE | st.dictionaries(st.integers(0, 2) | st.sampled_from(REWARD_TERMS),
                                           SCALARS, max_size=3))
    for key, values in _OPTION_VALUES.items()})
VALID_OPTIONS = st.fixed_dictionaries({}, optional={
    key: values for key, values in _OPTION_VALUES.items() if key != "max_episode_steps"})


@fuzz(600)
@given(options=ENV_OPTIONS | VALID_OPTIONS
       | st.dictionaries(st.sampled_from(["bogus", "n_agents", "obs-radius"]), SCALARS,
                         min_size=1, max_size=1),
       render_mode=st.sampled_from([None] * 6 + ["ansi", "rgb_array", "x", 1]))
@example(options={"max_steps": NAN}, render_mode=None)
@example(options={"max_steps": 2**70}, render_mode=None)
@example(options={"obs_radius": 10_000}, render_mode=None)
@example(options={"n_cargo": -1}, render_mode=None)
@example(options={"rewards": {"gamma": NAN}}, render_mode=None)
@example(options={"rewards": {"agent": "a lot"}}, render_mode=None)
@example(options={"rewards": {1: 0.0, "bogus": 0.0}}, render_mode=None)  # found here
@example(options={"max_episode_steps": "\r"}, render_mode=None)  # found here
def test_env_options_make_an_env_or_raise_a_warehouse_error(options, render_mode):
    try:
        env = _timed(lambda: WarehouseEnv(scenario="dynamic", render_mode=render_mode,
                                          **options))
        env.reset(seed=0)
    except WarehouseError as error:
        assert len(str(error).splitlines()) == 1, str(error)
        event(f"{type(error).__name__}: {str(error).split()[0].split('=')[0]}")
        return
    event("env made")
    for _ in range(3):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert obs.shape == env.observation_space.shape
        if terminated or truncated:
            env.reset()
    assert (env.render() is None) == (render_mode is None)


_ENVS: dict[tuple[str, str], WarehouseEnv] = {}


def _env(scenario: str, motion: str) -> WarehouseEnv:
    if (scenario, motion) not in _ENVS:
        _ENVS[scenario, motion] = WarehouseEnv(scenario=scenario, motion=motion)
    return _ENVS[scenario, motion]


DTYPES = (npst.integer_dtypes() | npst.unsigned_integer_dtypes() | npst.floating_dtypes()
          | npst.boolean_dtypes() | npst.complex_number_dtypes()
          | npst.unicode_string_dtypes(max_len=3) | npst.datetime64_dtypes())
ACTIONS = (st.integers(1, 5).flatmap(lambda n: st.lists(st.integers(0, 4), min_size=n,
                                                        max_size=n))
           | npst.arrays(DTYPES, npst.array_shapes(min_dims=0, max_dims=3, max_side=6))
           | npst.arrays(npst.integer_dtypes() | npst.floating_dtypes(), st.sampled_from(
               [(1,), (5,), (1, 1), (0,)]), elements={"min_value": -1, "max_value": 5})
           | st.lists(st.integers(-1, 5), min_size=1, max_size=6)
           | st.integers(-1, 5) | GARBAGE)


@fuzz(600)
@given(where=st.sampled_from([("dynamic", "lattice"), ("complex-fixed", "lattice"),
                              ("simple-fixed", "continuous")]),
       reset=st.booleans(), actions=st.lists(ACTIONS, min_size=1, max_size=6))
@example(where=("complex-fixed", "lattice"), reset=True, actions=["north"])
@example(where=("complex-fixed", "lattice"), reset=True, actions=[None, {0: 1}])
@example(where=("complex-fixed", "lattice"), reset=True, actions=[[1, [2]], [b"1"] * 5])
@example(where=("simple-fixed", "continuous"), reset=True, actions=[np.array([NAN])])
@example(where=("dynamic", "lattice"), reset=True, actions=[np.array([1e300]), [2.5], [-1]])
def test_actions_step_or_raise_action_errors(where, reset, actions):
    env = _env(*where) if reset else WarehouseEnv(scenario=where[0], motion=where[1])
    if reset:
        env.reset(seed=0)
    ended = False
    for action in actions:
        try:
            _, _, terminated, truncated, _ = env.step(action)
        except ResetNeededError:
            assert ended or not reset
            event("ResetNeededError")
            continue
        except ActionError as error:
            assert len(str(error).splitlines()) == 1, str(error)
            event(f"ActionError: {' '.join(str(error).split()[:3])}")
            continue
        assert reset and not ended
        event("stepped")
        ended = terminated or truncated


# ---------------------------------------------------------------------------------------
# Command lines
# ---------------------------------------------------------------------------------------

FLOATS = ["nan", "inf", "-inf", "-1", "0", "1e300", "abc", "", "1e-300", "1,5", "0x10"]
INTS = ["-1", "0", "abc", "", "1.5", str(2**70), "99999", "nan", "1e3", "+2"]
PATHS = ["@MISSING@", "@DIR@", "@FILE@", "@GARBAGE@", "@FOREIGN@", "@FILE@/sub", "@SCEN@",
         "@MAP@", "@LAYOUT@", ""]
"""Placeholders for the files of :func:`files` (:func:`_argv` puts them in)."""
JUNK = st.text(max_size=8) | st.sampled_from(["--help", "-h", "--", "-", "--bogus", "solve",
                                              "sample", "--no-json", "-x"])
Flags = dict[str, tuple[list[str], list[str]] | None]
"""A command's flags: good and bad values of each, or None for a switch."""


def _flag(name: str, values: tuple[list[str], list[str]] | None) -> st.SearchStrategy:
    """``[name, value]`` (mostly a good value; sometimes ``--name=value`` or no value)."""
    if values is None:
        return st.just([name])
    good, bad = values
    value = st.sampled_from(good + good + bad) if good else st.sampled_from(bad)
    form = st.sampled_from(["pair"] * 8 + ["joined", "alone"])
    return st.tuples(form, value).map(
        lambda p: [name, p[1]] if p[0] == "pair" else [f"{name}={p[1]}"]
        if p[0] == "joined" else [name])


@st.composite
def command_line(draw: st.DrawFn, flags: Flags, required: tuple[str, ...] = (),
                 tail: tuple[str, ...] = ()) -> list[str]:
    """Some of ``flags`` (each ``required`` one usually) in any order, rarely a junk token,
    then ``tail``."""
    names = [n for n in required if n in flags and draw(st.sampled_from([True] * 6 + [False]))]
    others = sorted(set(flags) - set(required))
    names += draw(st.lists(st.sampled_from(others), max_size=5)) if others else []
    groups = [draw(_flag(name, flags[name])) for name in names]
    if draw(st.sampled_from([False] * 6 + [True])):
        groups.append([draw(JUNK)])
    return [token for group in draw(st.permutations(groups)) for token in group] + list(tail)


SOLVE: Flags = {
    "--map": (["@MAP@"], ["@BIGMAP@", *PATHS]), "--scen": (["@SCEN@"], PATHS),
    "--agents": (["1", "2", "3"], [*INTS, "40"]),
    "--solver": (["cbs", "ecbs", "pp", "lacam", "pibt", "astar", "auto"],
                 ["x", "CBS", "prioritized"]),
    "--weight": (["1", "1.5", "1000"], FLOATS), "--time-limit": (["0.5", "5"], FLOATS),
    "--connectivity": (["4", "8"], ["6", "x"]), "--seed": (["0", "7"], INTS), "--json": None}
POINTS = ["0.5,0.5", "4.5,1.5", "1.5,2.5", "8.5,1.5", "0.5,9.5,1.57"]
BAD_POINTS = ["nan,1", "1e300,1", "-5,-5", "a,b", "", "1,2,3,4", "inf,inf", "4.5,4.5,nan",
              "100,100", "3.5,1.5"]
SAMPLE: Flags = {
    "--layout": (["@LAYOUT@"], PATHS), "--scenario": (["simple-fixed", "dynamic"], ["x"]),
    "--start": (POINTS, BAD_POINTS), "--goal": (POINTS, BAD_POINTS),
    "--planner": (["rrtstar", "prmstar", "bitstar", "rrtconnect", "informed_rrtstar"], ["x"]),
    "--motion": (["disc", "reeds_shepp", "dubins"], ["x"]), "--seed": (["0", "3"], INTS),
    "--turning-radius": (["0.5", "1"], FLOATS), "--simplify": None, "--no-simplify": None,
    "--json": None}


def _without(flags: Flags, name: str) -> Flags:
    return {key: values for key, values in flags.items() if key != name}


SAMPLE_BUDGET = ("--time-limit", "0.05")
"""Every sample command line ends with this budget, so no example plans for long (a bad
``--time-limit`` before it is overridden; the abuse tests and ``@example``s cover those)."""


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The files the placeholders of :data:`PATHS` stand for."""
    root = tmp_path_factory.mktemp("fuzz-files")
    (root / "dir").mkdir()
    (root / "file").write_text("not a run\n")
    (root / "garbage.pt").write_bytes(b"PK\x03\x04" + bytes(range(256)))
    torch.save({"format": Fraction(1, 3)}, root / "foreign.pt")  # not weights_only
    (root / "layout.yaml").write_text(TINY)
    return {"@MAP@": str(DATA / "empty-8-8.map"), "@SCEN@": str(DATA / "empty-8-8-random-1.scen"),
            "@BIGMAP@": str(DATA / "empty-16-16.map"), "@MISSING@": str(root / "missing.pt"),
            "@DIR@": str(root / "dir"), "@FILE@": str(root / "file"),
            "@GARBAGE@": str(root / "garbage.pt"), "@FOREIGN@": str(root / "foreign.pt"),
            "@LAYOUT@": str(root / "layout.yaml")}


def _argv(tokens: list[str], files: dict[str, str]) -> list[str]:
    out = []
    for token in tokens:
        for key, value in files.items():
            token = token.replace(key, value)
        out.append(token)
    return out


def exit_code(main: Callable[[list[str]], int], argv: list[str], capsys) -> int:
    """Run a CLI's ``main(argv)`` in-process: its exit code, which must be 0, 1 or 2, with a
    single stderr line for 2 and no traceback; any other exception fails the test."""
    capsys.readouterr()
    try:
        code = _timed(lambda: main(argv))
    except SystemExit as stop:
        code = 0 if stop.code is None else stop.code
    captured = capsys.readouterr()
    err = captured.err
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert len(err.strip().splitlines()) == 1, (argv, err)
    event(f"exit {code}: {' '.join(err.split()[3:5]) or captured.out[:12]}")
    return code


@fuzz(300)
@given(argv=command_line(SOLVE, ("--map", "--scen", "--agents")).map(lambda a: ["solve", *a])
       | command_line(_without(SAMPLE, "--layout"), ("--scenario",), SAMPLE_BUDGET).map(
           lambda a: ["sample", *a])
       | command_line(_without(SAMPLE, "--scenario"), ("--layout", "--start", "--goal"),
                      SAMPLE_BUDGET).map(lambda a: ["sample", *a])
       | command_line({**SOLVE, **SAMPLE}))
@example(argv=["solve", "--map", "@MAP@", "--scen", "@SCEN@", "--agents", "2", "--time-limit",
               "nan"])
@example(argv=["solve", "--map", "@MAP@", "--scen", "@SCEN@", "--agents", "2", "--solver",
               "ecbs", "--weight", "inf"])
@example(argv=["solve", "--map", "@MAP@", "--scen", "@SCEN@", "--agents", "2", "--seed",
               str(2**70)])
@example(argv=["solve", "--map", "@GARBAGE@", "--scen", "@SCEN@", "--agents", "1"])
@example(argv=["sample", "--scenario", "simple-fixed", "--seed", "-1"])
@example(argv=["sample", "--scenario", "simple-fixed", "--time-limit", "nan"])
def test_planner_cli_exits_0_1_or_2_with_one_line(argv, files, capsys):
    exit_code(planners_main, _argv(argv, files), capsys)


GENERATE: Flags = {
    "--out": (["@DIR@/g.yaml"], ["@DIR@", "@FILE@/g.yaml", "@DIR@/g.txt", ""]),
    "--seed": (["0", "7"], INTS), "--preview": (["@DIR@/g.png"], ["@DIR@", "@FILE@/g.png"]),
    "--cell-pixels": (["2"], INTS), "--width": (["12", "24"], [*INTS, "300"]),
    "--height": (["12", "20"], INTS)}
RACKS: Flags = {
    **GENERATE, "--rack-length": (["3"], INTS), "--pillars": (["2"], INTS),
    "--missing-racks": (["0.3"], FLOATS), "--station-side": (["north", "west"], ["x"]),
    "--rack-axis": (["y"], ["z"])}
RANDOM: Flags = {**GENERATE, "--density": (["0.2"], [*FLOATS, "0.9"])}


@fuzz(150)
@given(argv=command_line(RACKS, ("--out",)).map(lambda a: ["generate", "racks", *a])
       | command_line(RANDOM, ("--out",)).map(lambda a: ["generate", "--family", "random", *a])
       | command_line({**RACKS, **RANDOM}).map(lambda a: ["generate", *a]))
@example(argv=["generate", "racks", "--width", "-1", "--out", "@DIR@/g.yaml"])
@example(argv=["generate", "random", "--density", "nan", "--out", "@DIR@/g.yaml"])
def test_generate_cli_exits_0_or_2_with_one_line(argv, files, capsys):
    assert exit_code(warehouse_main, _argv(argv, files), capsys) in (0, 2)


OUT_FILE = ("--out", "@FILE@")
"""An existing file as the output directory: train, gen_experts and compare refuse it
before any work."""
CHECKPOINTS = ["@MISSING@", "@DIR@", "@GARBAGE@", "@FOREIGN@", "@FILE@"]
"""Never a checkpoint, so evaluate, replay and export stop before any work."""
_SCENARIOS = (["dynamic", "simple-fixed"], ["x", "procedural"])
TRAIN: Flags = {
    "--algo": (["sdrl", "ppo", "gail", "bc", "sac"], ["x"]), "--scenario": _SCENARIOS,
    "--layout": (["@LAYOUT@", "@MAP@"], PATHS), "--motion": (["lattice", "continuous"], ["x"]),
    "--total-steps": (["1000"], INTS), "--num-envs": (["2"], INTS), "--eta": (["0.5"], FLOATS),
    "--seed": (["3"], INTS), "--experts": ([], PATHS), "--expert-episodes": (["5"], INTS),
    "--resume": None, "--device": (["cpu", "meta"], ["cuda", "x"]), "--rrd": (["x.rrd"], PATHS),
    "--tensorboard": (["tb"], PATHS), "--torch-threads": (["1"], INTS),
    "--checkpoint-every": (["100"], INTS), "--stop-at-completion": (["0.9"], FLOATS),
    "--ppo.learning-rate": (["1e-3"], FLOATS), "--ppo.hidden-sizes": (["64 64", "8"], ["0", "x"]),
    "--ppo.target-kl": (["0.02", "None"], FLOATS), "--gail.reward-form": (["logit"], ["x"]),
    "--sac.q-lr": (["1e-3"], FLOATS), "--bc.epochs": (["2"], INTS),
    "--eval.episodes": (["2"], INTS), "--eval.seed": (["5"], INTS),
    "--eval.no-optimality-gap": None}
EVAL: Flags = {
    "--eval.episodes": (["2"], INTS), "--eval.seed": (["5"], INTS), "--eval.greedy": None,
    "--eval.every": (["0"], INTS), "--scenario": _SCENARIOS, "--layout": (["@LAYOUT@"], PATHS),
    "--summary": (["@DIR@/s.json"], PATHS)}
REPLAY: Flags = {
    "--episodes": (["1"], INTS), "--rrd": (["@DIR@/r.rrd"], PATHS), "--seed": (["3"], INTS),
    "--web": None, "--web-port": (["9090"], ["0", "70000", "x"]),
    "--grpc-port": (["9876"], ["-1", "9090", "x"])}
EXPORT: Flags = {"--onnx": (["@DIR@/p.onnx"], PATHS)}
GEN: Flags = {
    "--scenario": (["dynamic", "simple-fixed", "procedural"], ["x"]),
    "--layout": (["@LAYOUT@", "@MAP@"], PATHS), "--n-vehicles": (["2"], INTS),
    "--n-cargo": (["3"], INTS), "--min-size": (["12", "16"], INTS),
    "--max-size": (["16"], [*INTS, "1000"]), "--max-steps": (["50"], INTS),
    "--motion": (["lattice", "continuous"], ["x"]),
    "--planner": (["auto", "pp", "lacam", "ompl"], ["x", "prioritized"]),
    "--sampler": (["bitstar", "rrtconnect"], ["x"]), "--episodes": (["2"], INTS),
    "--seed": (["1"], INTS), "--time-limit": (["1"], FLOATS), "--workers": (["1", "2"], INTS),
    "--batch-size": (["4"], INTS), "--overwrite": None, "--quiet": None,
    "--backend": (["local"], ["ray", "x"]), "--ray-address": (["auto"], [""])}
COMPARE: Flags = {
    "--scenario": _SCENARIOS, "--algos": (["ppo", "sdrl bc"], ["x", ""]),
    "--seeds": (["1", "2"], INTS), "--total-steps": (["100"], INTS),
    "--workers": (["1"], INTS), "--window": (["5"], INTS),
    "--train-args": (["--num-envs 2", ""], ['--seed "1', "--bogus"]),
    "--no-show-progress": None, "--backend": (["local"], ["ray", "x"]),
    "--ray-address": (["auto"], [""])}
SDRL_CLIS = {"train": (train_main, TRAIN), "evaluate": (evaluate_main, EVAL),
             "replay": (replay_main, REPLAY), "export": (export_main, EXPORT),
             "gen_experts": (gen_main, GEN), "compare": (compare_main, COMPARE)}


@st.composite
def sdrl_command_lines(draw: st.DrawFn) -> tuple[str, list[str]]:
    """A command and its arguments, refused before any training, evaluation or planning:
    the output directory is an existing file, or the checkpoint is not one."""
    name = draw(st.sampled_from(sorted(SDRL_CLIS)))
    flags = SDRL_CLIS[name][1]
    if name in ("evaluate", "replay", "export"):
        checkpoint = draw(st.sampled_from(CHECKPOINTS))
        args = draw(command_line(flags, ("--onnx",)))
        return name, [checkpoint, *args] if draw(st.booleans()) else [*args, checkpoint]
    return name, draw(command_line(flags, tail=OUT_FILE))


@fuzz(400)
@given(case=sdrl_command_lines())
@example(case=("gen_experts", ["--seed", "-1", "--out", "@FILE@"]))
@example(case=("train", ["--seed", "-1", "--out", "@FILE@"]))
@example(case=("train", ["--sac.q-lr", "nan", "--out", "@FILE@"]))
@example(case=("train", ["--resume", "--out", "@FILE@"]))
@example(case=("evaluate", ["@GARBAGE@", "--eval.seed", "-1"]))
@example(case=("evaluate", ["@FOREIGN@"]))  # found here
@example(case=("replay", ["@MISSING@", "--rrd", "@DIR@"]))
@example(case=("export", ["@GARBAGE@", "--onnx", "@DIR@/x.onnx"]))
@example(case=("compare", ["--train-args", '--seed "1', "--out", "@FILE@"]))
@example(case=("compare", ["--seeds", "1", "--algos", "ppo", "--out", "@FILE@"]))  # found here
def test_sdrl_clis_refuse_bad_flags_in_one_line(case, files, capsys):
    name, argv = case
    code = exit_code(SDRL_CLIS[name][0], _argv(argv, files), capsys)
    assert code in (0, 2), (name, argv, code)  # 0 only for --help
