"""A PRM* roadmap of a layout's free space, exported as a networkx graph for analysis.

The roadmap is OMPL's PRM* grown for a time budget with the same FCL validity and swept
motion checks as :func:`planners.sampling.plan_path`, so every edge is a collision-free
straight drive of the disc footprint. Nodes carry ``pos`` (x, y) in metres, edges
``weight`` (their length); networkx then answers reachability, shortest paths and
connectivity questions about the layout.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import networkx as nx
import numpy as np

from planners.errors import InstanceError
from planners.sampling.backend import (
    OMPL_FEATURE,
    SegmentValidator,
    make_space,
    ompl_log,
    seed_ompl,
)
from planners.sampling.validity import FootprintChecker
from warehouse.extras import absent_module
from warehouse.layout import Layout

try:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
except ModuleNotFoundError:  # the 'ompl' extra, as in planners.sampling.backend
    ob = og = ou = absent_module("ompl", OMPL_FEATURE)


def prm_roadmap(
    layout: Layout,
    *,
    time_limit: float = 1.0,
    seed: int | None = None,
    static_discs: Sequence[Sequence[float]] = (),
) -> nx.Graph:
    """The PRM* roadmap grown for ``time_limit`` seconds, as an undirected weighted graph.

    Raises:
        InstanceError: if ``time_limit`` is not a positive number.
    """
    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit)
            and time_limit > 0):
        raise InstanceError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    if seed is not None:
        seed_ompl(seed)
    discs = np.array(static_discs, dtype=np.float64).reshape(-1, 3)
    checker = FootprintChecker(layout, discs)
    space = make_space("disc", layout, layout.cell_size)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: checker.free(s[0], s[1]))
    si = setup.getSpaceInformation()
    si.setMotionValidator(SegmentValidator(ob.SpaceInformation(space), checker))
    prm = og.PRMstar(si)
    with ompl_log(ou.LOG_ERROR):
        si.setup()
        prm.setProblemDefinition(setup.getProblemDefinition())
        prm.setup()
        began = time.perf_counter()
        prm.growRoadmap(time_limit)
        grown_s = time.perf_counter() - began
    data = ob.PlannerData(si)
    prm.getPlannerData(data)
    graph = nx.Graph(layout=layout.name, grown_s=grown_s)
    positions = []
    for index in range(data.numVertices()):
        state = data.getVertex(index).getState()
        positions.append((float(state[0]), float(state[1])))
        graph.add_node(index, pos=positions[-1])
    for index in range(data.numVertices()):
        for other in data.getEdges(index):
            if other > index:
                length = math.dist(positions[index], positions[other])
                graph.add_edge(index, other, weight=length)
    return graph
