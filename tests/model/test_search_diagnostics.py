"""The search diagnostics (model/metrics.py: fresh ground, goals on the departed target's trail,
time near walls and doors, search speed), each on a hand-built episode whose every event is known.
The engine counts them as the reference does: tests/engine/test_kernel_vs_reference.py."""

from __future__ import annotations

import math

import pytest

from museum_lab.model.params import A, M, Mode, Where

HOME, RIGHT = (1.25, 1.25), (1.75, 1.25)  # centres of grids 22 and 23
# with the 0.5 m tracking sensor, the grids whose centres are within range of each
HOME_CELLS, RIGHT_CELLS = {22, 21, 23, 12, 32}, {23, 22, 24, 13, 33}


def centre(c: int, g: int = 10, cell: float = 0.5):
    return ((c % g + 0.5) * cell, (c // g + 0.5) * cell)


def perceive_at(ep, t, xy, i=0):
    ep.rx[i], ep.ry[i] = xy
    ep.perceive(t)


def test_fresh_ground_is_a_grid_entering_a_searching_robots_range_unseen_for_more_than_fresh_after(hand_episode):
    # robot 1 tracks a target beside it all along: the grids entering its range are never counted
    ep = hand_episode("metrics.fresh_after=10", "steps=5", robots=[HOME, (3.75, 3.75)],
                      targets=[(3.8, 3.75, Where.INSIDE)])
    perceive_at(ep, 0, HOME)  # 5 grids never seen
    assert ep.mode == [Mode.SEARCH, Mode.TRACK] and ep.acc[A.FRESH] == 5
    perceive_at(ep, 1, RIGHT)  # 24, 13, 33 never seen; 21, 12, 32 last seen at step 0
    assert ep.acc[A.FRESH] == 5 + 3
    perceive_at(ep, 2, HOME)  # 21, 12, 32 back after 2 steps: recently seen
    assert ep.acc[A.FRESH] == 8
    perceive_at(ep, 11, RIGHT)  # 24, 13, 33 last seen at step 1: 10 steps ago is not more than 10
    assert ep.acc[A.FRESH] == 8
    perceive_at(ep, 21, HOME)  # 21, 12, 32 last seen at step 10: 11 steps ago
    assert ep.acc[A.FRESH] == 8 + 3
    # per 100 searching robot-steps: robot 0's 5 of the 2 robots x 5 steps
    assert ep.finish()[M.FRESH_RATE] == pytest.approx(100 * 11 / 5)


def track(ep, t0, t1, xy):
    """A target at `xy` beside the robot from step t0 to t1 - 1; it leaves the museum at t1."""
    for t in range(t0, t1):
        ep.tgt.x[0], ep.tgt.y[0] = xy
        ep.tgt.state[0] = Where.INSIDE
        ep.perceive(t)
        assert ep.mode == [Mode.TRACK]
    ep.tgt.state[0] = Where.OUTSIDE
    ep.perceive(t1)  # lost: the search begins with a goal choice
    assert ep.mode == [Mode.SEARCH]


def test_a_goal_on_the_last_track_phases_trail_counts_one_off_it_does_not(hand_episode):
    ep = hand_episode("search_policy=local", robots=[HOME], targets=[(0.0, 0.0, Where.OUTSIDE)])
    track(ep, 0, 6, (1.6, 1.3))  # the target stood in grid 23: F credited there only
    assert (ep.gx[0], ep.gy[0]) == centre(23)
    assert (ep.acc[A.GOALS], ep.acc[A.TRAIL_GOALS]) == (1, 1)
    track(ep, 10, 14, (0.9, 1.3))  # a second track phase, in grid 21
    assert (ep.gx[0], ep.gy[0]) == centre(21)
    assert (ep.acc[A.GOALS], ep.acc[A.TRAIL_GOALS]) == (2, 2)
    # grid 23 made the best by hand: the trail of the phase before the last is not the trail
    ep.F1[0][23], ep.F2[0][23] = 1.0, 20.0
    ep.perceive(ep.next_select[0])  # the re-selection time
    assert (ep.gx[0], ep.gy[0]) == centre(23)
    assert (ep.acc[A.GOALS], ep.acc[A.TRAIL_GOALS]) == (3, 2)
    assert ep.finish()[M.TRAIL_GOAL_SHARE] == pytest.approx(2 / 3)


def test_no_trail_share_without_memory_goals(hand_episode):
    ep = hand_episode("search_policy=none", robots=[HOME], targets=[(0.0, 0.0, Where.OUTSIDE)])
    track(ep, 0, 3, (1.6, 1.3))
    assert ep.acc[A.GOALS] == 0 and math.isnan(ep.finish()[M.TRAIL_GOAL_SHARE])


def test_wall_and_door_time_and_speed_count_searching_robots_only(hand_episode):
    near_wall = (0.3, 2.5)  # 0.3 m from the left wall, 0.88 m from its doors
    near_door = (5.0 / 3.0, 0.6)  # 0.6 m from the bottom wall's first door, 0.6 m from the wall
    ep = hand_episode("steps=1", robots=[near_wall, near_door, (2.5, 2.5), (0.2, 0.2)],
                      targets=[(0.3, 0.3, Where.INSIDE)])
    ep.switch_modes(0, ep.sense(0)[0])  # robot 3, in the corner, tracks the target
    assert ep.mode == [Mode.SEARCH] * 3 + [Mode.TRACK]
    ep.step_robots([(1.0, 0.0), (0.5, 0.0), (0.0, 0.0), (1.0, 0.0)])  # full, half, no speed
    assert (ep.acc[A.NEAR_WALL], ep.acc[A.NEAR_DOOR]) == (1, 1)
    m = ep.finish()
    assert (m[M.WALL_TIME_SHARE], m[M.DOOR_TIME_SHARE]) == (1 / 3, 1 / 3)
    assert m[M.SEARCH_SPEED] == pytest.approx((1.0 + 0.5 + 0.0) / 3)
