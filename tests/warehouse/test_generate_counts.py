"""Generator counts that do not fit are said, not silently reduced (issue 24, item 13)."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from warehouse.generate import RackParams, generate_world


def test_pillars_beyond_what_fits_warn_with_the_count_that_fits():
    params = RackParams(width=16, height=16, pillars=60)
    with pytest.warns(UserWarning, match=r"RackParams.pillars is 60 but only \d+ fit") as record:
        world = generate_world(0, params)
    placed = int(re.search(r"only (\d+) fit", str(record[0].message)).group(1))
    bare = generate_world(0, RackParams(width=16, height=16))
    extra = (world.grid != 0) & (bare.grid == 0)
    assert 0 < placed < 60 and int(extra.sum()) == placed


def test_pillars_that_fit_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        world = generate_world(0, RackParams(width=32, height=32, pillars=2))
    assert np.asarray(world.grid).any()
