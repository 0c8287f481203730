"""The layout generators and ``python -m warehouse generate``, checked against FCL.

Every generated layout is compared with :func:`warehouse.geometry.occupancy_grid` (the FCL
rasterisation the engine uses): the generator's own grid and zone masks must equal what the
engine would derive from the layout.
"""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from warehouse.__main__ import main
from warehouse.distances import reachable_from
from warehouse.errors import ConfigError
from warehouse.generate import (
    GeneratedWorld,
    GeneratorParams,
    RackParams,
    RandomParams,
    generate_layout,
    generate_world,
    generated_grid,
)
from warehouse.geometry import FREE, OBSTACLE, occupancy_grid
from warehouse.loaders import load_layout
from warehouse.validate import validate_layout
from warehouse.zones import check_counts, zone_mask

REPO = Path(__file__).resolve().parents[2]
SIDES = ("north", "south", "east", "west")


def check_world(world: GeneratedWorld, seed: int, params: GeneratorParams) -> None:
    """Everything a generated layout promises, against the FCL occupancy grid."""
    layout = world.layout
    validate_layout(layout)
    grid = occupancy_grid(layout)
    assert np.array_equal(world.grid, grid)
    assert set(np.unique(grid)) <= {FREE, OBSTACLE}
    assert layout.shape == (params.height, params.width)
    assert layout.name == f"{params.family}-{params.width}x{params.height}-s{seed}"
    assert (layout.vehicles, layout.cargo) == ((), ())
    assert (layout.cell_size, layout.vehicle_radius) == (1.0, 0.3)
    free = grid == FREE
    for zone, mask in (("start_zone", world.start_mask), ("cargo_zone", world.cargo_mask)):
        cells = getattr(layout, zone)
        assert mask.any(), f"{zone} is empty"
        assert np.array_equal(zone_mask(layout, zone, free), mask), f"{zone} not free or wrong"
        if cells is not None:  # None: every free cell
            assert list(cells) == sorted(cells) and len(set(cells)) == len(cells), zone
            index = np.array(cells)
            assert (index >= 0).all() and (index < [params.width, params.height]).all(), zone
    # One free component: every cargo cell is reachable from every start cell.
    first = np.argwhere(world.start_mask)[:1, ::-1]
    assert reachable_from(free, first).sum() == free.sum()
    check_boxes(layout, ~free)


def check_boxes(layout, blocked: np.ndarray) -> None:
    """Axis-aligned whole-cell boxes that tile the blocked cells without overlap."""
    cover = np.zeros(blocked.shape, dtype=int)
    for box in layout.obstacles:
        assert box.yaw_deg == 0.0
        (cx, cy), (sx, sy) = box.center, box.size
        c0, r0 = cx - sx / 2, cy - sy / 2
        assert min(sx, sy) >= 1 and all(float(v).is_integer() for v in (c0, r0, sx, sy))
        cover[int(r0):int(r0 + sy), int(c0):int(c0 + sx)] += 1
    assert np.array_equal(cover, blocked.astype(int))


@st.composite
def rack_params(draw) -> RackParams:
    width, height = draw(st.integers(12, 40)), draw(st.integers(12, 40))
    border, depth = draw(st.integers(1, 2)), draw(st.integers(1, 3))
    axis, side = draw(st.sampled_from(("x", "y"))), draw(st.sampled_from(SIDES))
    station_along = side in (("east", "west") if axis == "x" else ("north", "south"))
    along = (width if axis == "x" else height) - 2 * border - (depth if station_along else 0)
    length = draw(st.integers(1, min(8, along)))
    return RackParams(
        width=width, height=height, border=border, station_depth=depth, station_side=side,
        rack_axis=axis, rack_length=length,
        rack_length_jitter=draw(st.integers(0, min(length - 1, along - length))),
        rack_depth=draw(st.integers(1, 3)), aisle_width=draw(st.integers(1, 3)),
        cross_aisle_every=draw(st.integers(1, 3)), cross_aisle_width=draw(st.integers(1, 3)),
        missing_racks=draw(st.floats(0.0, 0.9)), pillars=draw(st.integers(0, 12)),
    )


random_params = st.builds(RandomParams, width=st.integers(12, 40), height=st.integers(12, 40),
                          density=st.floats(0.0, 0.35))
seeds = st.integers(0, 2**32)


@pytest.mark.filterwarnings("ignore:RackParams.pillars")  # pillars that do not fit warn
@settings(max_examples=120, deadline=None)
@given(seeds, rack_params())
def test_rack_layouts_are_valid_connected_and_zoned(seed, params):
    world = generate_world(seed, params)
    check_world(world, seed, params)
    racks = world.grid == OBSTACLE
    rack_faces = np.zeros_like(racks)
    rack_faces[1:] |= racks[:-1]
    rack_faces[:-1] |= racks[1:]
    rack_faces[:, 1:] |= racks[:, :-1]
    rack_faces[:, :-1] |= racks[:, 1:]
    assert (rack_faces[world.cargo_mask]).all(), "a cargo cell touches no rack"
    assert not (world.start_mask & world.cargo_mask).any(), "a loading cell faces a rack"


@settings(max_examples=60, deadline=None)
@given(seeds, random_params)
def test_random_layouts_are_valid_and_keep_one_component(seed, params):
    world = generate_world(seed, params)
    check_world(world, seed, params)
    free = world.grid == FREE
    assert np.array_equal(world.start_mask, free) and np.array_equal(world.cargo_mask, free)
    assert world.layout.start_zone is None and world.layout.cargo_zone is None


@settings(max_examples=30, deadline=None)
@given(seeds, st.integers(16, 32), st.integers(16, 32))
def test_default_racks_fit_the_default_fleet(seed, width, height):
    world = generate_world(seed, RackParams(width=width, height=height))
    check_counts(world.layout, world.grid, n_vehicles=8, n_cargo=24)


@pytest.mark.parametrize("params", [RackParams(), RandomParams(), RackParams(pillars=6)],
                         ids=["racks", "random", "pillars"])
def test_same_seed_same_layout_and_different_seeds_differ(params):
    layouts = [generate_layout(seed, params) for seed in range(12)]
    assert generate_layout(5, params) == layouts[5]
    assert len({layout.obstacles for layout in layouts}) == len(layouts)
    grid, start, cargo = generated_grid(5, params)
    world = generate_world(5, params)
    assert np.array_equal(grid, world.grid) and np.array_equal(start, world.start_mask)
    assert np.array_equal(cargo, world.cargo_mask)


@pytest.mark.parametrize("params", [
    RackParams(width=12, height=12), RandomParams(width=12, height=12),
    RackParams(width=256, height=256, pillars=40), RandomParams(width=256, height=256),
], ids=["racks-12", "random-12", "racks-256", "random-256"])
def test_smallest_and_largest_worlds(params):
    check_world(generate_world(3, params), 3, params)


@pytest.mark.parametrize(("cls", "kwargs", "field"), [
    (RackParams, {"width": 11}, "width"),
    (RandomParams, {"height": 257}, "height"),
    (RackParams, {"aisle_width": 0}, "aisle_width"),
    (RackParams, {"rack_length": 3, "rack_length_jitter": 3}, "rack_length_jitter"),
    (RackParams, {"missing_racks": 1.0}, "missing_racks"),
    (RackParams, {"width": 12, "rack_length": 11}, "rack_length"),
    (RackParams, {"height": 12, "rack_depth": 9}, "rack_depth"),
    (RandomParams, {"density": 0.5}, "density"),
])
def test_bad_parameters_name_the_field(cls, kwargs, field):
    with pytest.raises(ConfigError, match=rf"{cls.__name__}\.{field} is .*[;:] "):
        cls(**kwargs)


def test_negative_seed_is_refused():
    with pytest.raises(ConfigError, match="seed is -1"):
        generate_world(-1, RackParams())


def test_cli_writes_a_layout_that_loads_back_and_a_preview(tmp_path):
    out, png = tmp_path / "L.yaml", tmp_path / "L.png"
    run = subprocess.run(
        [sys.executable, "-m", "warehouse", "generate", "racks", "--seed", "7", "--width", "48",
         "--height", "32", "--pillars", "4", "--out", str(out), "--preview", str(png)],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert f"wrote {out}: racks-48x32-s7" in run.stdout and f"wrote {png}" in run.stdout
    params = RackParams(width=48, height=32, pillars=4)
    world = generate_world(7, params)
    loaded = load_layout(out)
    assert np.array_equal(occupancy_grid(loaded), world.grid)
    assert (loaded.start_zone, loaded.cargo_zone) == (world.layout.start_zone,
                                                      world.layout.cargo_zone)
    image = matplotlib.image.imread(png)
    assert image.shape[:2] == (32 * 8, 48 * 8)
    assert not list(tmp_path.glob(".*.tmp")), "a temporary file was left behind"


def test_cli_random_family_with_flags_around_the_subcommand(tmp_path, capsys):
    out = tmp_path / "R.yaml"
    assert main(["generate", "--seed", "3", "random", "--width", "20", "--height", "14",
                 "--density", "0.2", "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out}: random-20x14-s3")
    world = generate_world(3, RandomParams(width=20, height=14, density=0.2))
    loaded = load_layout(out)
    assert (loaded.start_zone, loaded.cargo_zone) == (None, None)
    assert np.array_equal(occupancy_grid(loaded), world.grid)


@pytest.mark.parametrize("argv", [
    ["generate", "racks", "--width", "5", "--out", "x.yaml"],
    ["generate", "racks", "--bogus", "1", "--out", "x.yaml"],
    ["generate", "random", "--density", "0.9", "--out", "x.yaml"],
    ["generate", "racks", "--seed", "-2", "--out", "x.yaml"],
    ["generate", "racks"],
    ["generate", "--out", "x.yaml"],
    [],
])
def test_cli_bad_arguments_are_one_line_and_exit_2(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1, captured.err
    assert captured.err.startswith("python -m warehouse: error: ")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("family", [RackParams, RandomParams])
def test_cli_help_lists_every_parameter_with_its_docstring(family, capsys):
    name = {RackParams: "racks", RandomParams: "random"}[family]
    with pytest.raises(SystemExit) as exit_info:
        main(["generate", name, "--help"])
    assert exit_info.value.code == 0
    text = re.sub(r"\s+", " ", re.sub(r"[│╭╮╰╯─]", " ", capsys.readouterr().out))
    assert f"usage: python -m warehouse generate {name}" in text
    fields = [f for f in family.__dataclass_fields__.values() if f.init]
    source = inspect.getsource(family)
    for f in fields:
        doc = re.search(rf"\n    {f.name}: [^\n]*\n    \"\"\"(.*?)\"\"\"", source, re.S)
        assert doc, f.name
        first_words = " ".join(doc.group(1).split()[:4])
        assert f"--{f.name.replace('_', '-')}" in text and first_words in text, f.name
    for flag in ("--seed", "--out", "--preview", "--cell-pixels"):
        assert flag in text
