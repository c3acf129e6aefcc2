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


def test_unwatched_design_passes_by_targets_a_tracking_teammate_senses(hand_episode):
    """search_policy.ends_on=unwatched: a searcher that senses only a target a tracking robot senses
    keeps searching, pulled to its goal; one with an unwatched target tracks it, and so do two
    searchers that find one unwatched target together (no one tracked it before)."""
    from museum_lab.model.params import A, Where
    from museum_lab.model.rules import goal_pull

    ep = hand_episode("world=search", "targets=doors", "search_policy.ends_on=unwatched",
                      robots=[(1.0, 1.0), (2.0, 1.0), (4.0, 4.0), (4.6, 4.0)],
                      targets=[(1.0, 1.2, Where.INSIDE), (4.3, 4.0, Where.OUTSIDE)])

    def step(t):
        sensed, count, dmin = ep.sense(t)
        ep.switch_modes(t, sensed)
        return sensed, count, dmin

    step(0)  # robot 0 finds target 0, unwatched until now
    assert ep.mode == [Mode.TRACK, Mode.SEARCH, Mode.SEARCH, Mode.SEARCH]
    ep.tgt.x[0], ep.tgt.y[0] = 1.5, 1.0  # between robots 0 and 1: both sense it
    ep.gx[1], ep.gy[1] = 2.0, 3.0
    sensed, count, dmin = step(1)
    assert [j for j, *_ in sensed[1]] == [0]
    assert ep.mode[1] == Mode.SEARCH and ep.acc[A.SEARCHES] == 1  # passed by: no find
    assert ep.drive_force(1, sensed, count, dmin) == goal_pull(2.0, 3.0, 2.0, 1.0)
    ep.tgt.state[1] = Where.INSIDE  # between robots 2 and 3, watched by no tracking robot
    step(2)
    assert ep.mode == [Mode.TRACK, Mode.SEARCH, Mode.TRACK, Mode.TRACK] and ep.acc[A.SEARCHES] == 3


def test_the_paper_ends_a_search_on_any_sensed_target(hand_episode):
    from museum_lab.model.params import Where

    ep = hand_episode("world=search", "targets=doors", robots=[(1.0, 1.0), (2.0, 1.0)],
                      targets=[(1.0, 1.2, Where.INSIDE)])
    ep.switch_modes(0, ep.sense(0)[0])
    ep.tgt.x[0], ep.tgt.y[0] = 1.5, 1.0
    ep.switch_modes(1, ep.sense(1)[0])
    assert ep.mode == [Mode.TRACK, Mode.TRACK]


def test_a_target_only_passed_by_is_a_new_find_later_not_a_reacquisition(hand_episode):
    """Under ends_on=unwatched a sighting that ends no search joins no track phase: robot 1 passes
    by target 0 (robot 0 tracks it), then tracks and loses target 1; finding target 0 after that is
    a new find (it never tracked it), as under the paper's switch."""
    from museum_lab.model.params import A, Where

    ep = hand_episode("world=search", "targets=doors", "search_policy.ends_on=unwatched",
                      robots=[(1.0, 1.0), (2.0, 1.0)], targets=[(1.0, 1.2, Where.INSIDE), (2.0, 1.3, Where.OUTSIDE)])

    def step(t, j=None, x=None, y=None, state=Where.INSIDE):
        if j is not None:
            ep.tgt.x[j], ep.tgt.y[j], ep.tgt.state[j] = x, y, state
        ep.switch_modes(t, ep.sense(t)[0])

    step(0)  # robot 0 finds target 0
    step(1, 0, 1.5, 1.0)  # both sense it: robot 1 passes by
    step(2, 0, 1.0, 1.2)
    step(3, 1, 2.0, 1.3)  # robot 1 finds target 1
    step(4, 1, 3.5, 3.5)  # and loses it
    step(5, 0, 2.2, 1.0)  # robot 0 loses target 0, robot 1 finds it unwatched
    assert ep.mode == [Mode.SEARCH, Mode.TRACK]
    assert (ep.acc[A.SEARCHES], ep.acc[A.NEW_SEARCHES], ep.acc[A.REACQUISITIONS]) == (3, 3, 0)
