"""The designs of the shared memory beyond the paper (conf/memory_design/, docs/model.md "Memory in
the whole museum problem") on a hand-built step: a tracking robot watches the most promising grid,
two teammates search. Engine == reference under each design: test_kernel_vs_reference.py."""

from __future__ import annotations

import pytest

from museum_lab.model.params import Mode

GRID, CELL = 10, 0.5
BEST, SECOND, THIRD = 2 * GRID + 2, 7 * GRID + 7, 5 * GRID + 5  # G's three largest grids
TRACKER, SEARCHERS = (1.25, 1.25), [(4.0, 1.0), (1.0, 4.0)]  # the tracker stands on BEST


def _goals(hand_episode, *design):
    ep = hand_episode("world=search", "search_policy=shared", *design, robots=[TRACKER, *SEARCHERS])
    ep.mode[0] = Mode.TRACK
    ep.G = [0.0] * (GRID * GRID)
    ep.G[BEST], ep.G[SECOND], ep.G[THIRD] = 0.5, 0.3, 0.2
    assert BEST in set(ep.observable_cells(0)) and SECOND not in set(ep.observable_cells(0))
    ep.select_goals(0)
    return [int(ep.gy[i] / CELL) * GRID + int(ep.gx[i] / CELL) for i in (1, 2)]


@pytest.mark.parametrize("design, goals", [
    ((), [BEST, BEST]),  # the paper: one team goal, the tracker's grid included
    (("memory_design=avoid",), [SECOND, SECOND]),  # the tracker's grids are occupied
    (("memory_design=spread",), [BEST, SECOND]),  # in robot order, each the best grid left
    (("memory_design=spread_avoid",), [SECOND, THIRD]),
])
def test_each_design_sends_the_searchers_where_it_says(hand_episode, design, goals):
    assert _goals(hand_episode, *design) == goals


def test_searchers_design_builds_g_only_from_searching_robots(make_params):
    from museum_lab.config.schema import Update
    from museum_lab.model.params import I

    assert make_params("search_policy=shared", "memory_design=searchers").ip[I.UPDATE] == Update.searching


def test_none_design_is_the_no_memory_baseline_exactly(compose_cfg):
    """memory_design=none is search_policy=none, key for key, so its jobs are museum's none jobs
    (computed once)."""
    from museum_lab.config.validate import to_schema

    design = to_schema(compose_cfg("search_policy=shared", "memory_design=none"))
    assert design.search_policy == to_schema(compose_cfg("search_policy=none")).search_policy
