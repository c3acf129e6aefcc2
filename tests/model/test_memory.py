"""Memory-based searching (paper Section 1): the F update rule (1.2.1), selection by argmax of
p = f1 f2 / t (1.2.2), the shared table G of Eq. 1 and the team goal (1.3), tie-breaking, and
shared memory without communication falling back to local."""

from __future__ import annotations

import numpy as np
import pytest

from museum_lab.model import params, reference
from museum_lab.model.rules import eq1

IN, OUT = params.Where.INSIDE, params.Where.OUTSIDE
HOME = (1.25, 1.25)  # centre of grid 22 (row 2, col 2)
# with the 0.5 m tracking sensor, grid 22 and its 4 edge neighbours have centres within range
HOME_CELLS = {22, 21, 23, 12, 32}
SEARCH_DOORS = ("world=search", "targets=doors", "targets.stay_mean=300", "targets.absence_mean=200",
                "targets.preference=0.5", "steps=2000")


def centre(c: int, g: int = 10, cell: float = 0.5):
    return ((c % g + 0.5) * cell, (c // g + 0.5) * cell)


def update(ep: reference.Episode, t: int) -> None:
    sensed, _, _ = ep.sense(t)
    ep.update_memory(t, sensed)


def test_memory_update_not_found_subtracts_preference_sub(hand_episode):
    ep = hand_episode("search_policy=local", robots=[HOME])
    sub = ep.fp[params.F.SUB]
    assert sub == pytest.approx(0.05)
    update(ep, 9)  # memory time t = step + 1 = 10
    for c in range(ep.C):
        expected = (-sub, 10.0) if c in HOME_CELLS else (0.0, 0.0)
        assert (ep.F1[0][c], ep.F2[0][c]) == pytest.approx(expected, abs=1e-15), c


def test_memory_update_found_adds_preference_add_in_the_targets_grid(hand_episode):
    ep = hand_episode("search_policy=local", robots=[HOME], targets=[(1.3, 1.2, OUT)])
    add, sub = ep.fp[params.F.ADD], ep.fp[params.F.SUB]
    assert add == pytest.approx(0.1)
    update(ep, 9)  # target outside: not found anywhere
    ep.tgt.state[0] = IN  # now it is in grid 22, 0.07 m from the robot
    update(ep, 19)  # t = 20: old f1 = -sub, f2 = 10
    assert ep.F1[0][22] == pytest.approx(add + (-sub) * 10.0 / 20.0, abs=1e-15)
    for c in HOME_CELLS - {22}:
        assert ep.F1[0][c] == pytest.approx(-sub + (-sub) * 10.0 / 20.0, abs=1e-15)
    assert all(ep.F2[0][c] == 20.0 for c in HOME_CELLS)


@pytest.mark.parametrize("t_now", [11, 100, 10000])
def test_old_observation_fades_as_f2_over_t(hand_episode, t_now):
    ep = hand_episode("search_policy=local", robots=[HOME])
    ep.F1[0][22], ep.F2[0][22] = 1.0, 10.0  # f1 = 1 last updated at t = 10
    update(ep, t_now - 1)
    assert ep.F1[0][22] == pytest.approx(-ep.fp[params.F.SUB] + 1.0 * 10.0 / t_now, abs=1e-15)
    assert ep.F2[0][22] == float(t_now)


@pytest.mark.parametrize("world", ["tracking", "search"])
@pytest.mark.parametrize("xy", [(0.0, 0.0), (5.0, 5.0), (2.5, 2.5), (1.0, 1.0), (0.3, 4.9), (4.99, 0.77),
                                (3.141, 2.718)])
def test_only_grids_whose_centre_is_within_sensor_range_are_updated(hand_episode, world, xy):
    ep = hand_episode(f"world={world}", "search_policy=local", robots=[xy])
    update(ep, 4)
    r2 = ep.fp[params.F.SENSOR2]
    expected = {c for c in range(ep.C)
                if (centre(c)[0] - xy[0]) ** 2 + (centre(c)[1] - xy[1]) ** 2 <= r2}
    assert expected and {c for c in range(ep.C) if ep.F2[0][c] == 5.0} == expected
    assert all(ep.F2[0][c] == 0.0 for c in range(ep.C) if c not in expected)


def test_eq1_on_a_hand_built_pair_of_F_matrices(hand_episode):
    ep = hand_episode("search_policy=shared", robots=[(1.0, 1.0), (4.0, 4.0)])
    C = ep.C
    ep.F1, ep.F2 = np.zeros((2, C)), np.zeros((2, C))
    for c, f1, f2 in [(0, (0.2, -0.1), (10.0, 30.0)),  # both robots observed it
                      (1, (0.3, 0.0), (5.0, 0.0)),  # only robot 0 did
                      (3, (-0.05, -0.05), (7.0, 9.0))]:
        for r in range(2):
            ep.F1[r][c], ep.F2[r][c] = f1[r], f2[r]
    assert eq1(ep.F1, ep.F2, 0) == pytest.approx((0.2 * 10 - 0.1 * 30) / 40)
    assert eq1(ep.F1, ep.F2, 1) == pytest.approx(0.3)
    assert eq1(ep.F1, ep.F2, 3) == pytest.approx(-0.05)
    assert eq1(ep.F1, ep.F2, 2) == 0.0  # never observed by anyone: sum f2 = 0 counts as 0


def test_shared_G_equals_eq1_of_all_robots_F_throughout_an_episode(make_params):
    ep = reference.Episode(make_params(*SEARCH_DOORS, "search_policy=shared"), seed=3)
    for t in range(1500):
        ep.step(t)
        if t % 100 == 99:
            assert ep.G == [eq1(ep.F1, ep.F2, c) for c in range(ep.C)], t
    assert sum(v != 0.0 for v in ep.G) > 20  # the team has seen a good part of the museum


def test_local_selection_is_argmax_of_f1_f2_over_t_not_of_f1(hand_episode):
    ep = hand_episode("search_policy=local", robots=[centre(5)])
    ep.F1[0][5], ep.F2[0][5] = 0.3, 10.0  # p = 3 / t
    ep.F1[0][90], ep.F2[0][90] = 0.2, 100.0  # p = 20 / t: older-looking f1 is smaller, but fresher
    ep.select_goals(199)
    assert (ep.gx[0], ep.gy[0]) == pytest.approx(centre(90))


def argmax(ep, scores, ref):
    return ep.argmax_cell(scores, *ref)


@pytest.mark.parametrize("ref, expected", [
    ((3.3, 1.2), 26),  # all equal: the grid under the reference point is nearest
    ((1.0, 1.0), 11),  # grids 11, 12, 21, 22 equally near: lowest index
    ((5.0, 5.0), 99),
])
def test_argmax_ties_go_to_nearest_grid_then_lowest_index(hand_episode, ref, expected):
    ep = hand_episode("search_policy=local", robots=[(2.5, 2.5)])
    assert argmax(ep, [0.0] * ep.C, ref) == expected


@pytest.mark.parametrize("ref, expected", [((4.9, 0.1), 7), ((0.1, 4.9), 92)])
def test_argmax_largest_score_wins_and_ties_among_maxima_go_to_nearest(hand_episode, ref, expected):
    ep = hand_episode("search_policy=local", robots=[(2.5, 2.5)])
    scores = [0.0] * ep.C
    scores[7] = scores[92] = 1.0
    scores[int(ref[1] / 0.5) * 10 + int(ref[0] / 0.5)] = 0.5  # the grid under the robot loses
    assert argmax(ep, scores, ref) == expected


def test_argmax_index_tie_rule_takes_lowest_index_regardless_of_distance(hand_episode):
    ep = hand_episode("search_policy=local", "search_policy.tie_break=index", robots=[(2.5, 2.5)])
    assert argmax(ep, [0.0] * ep.C, (4.9, 4.9)) == 0
    scores = [0.0] * ep.C
    scores[7] = scores[92] = 1.0
    assert argmax(ep, scores, (0.1, 4.9)) == 7


def test_shared_every_searching_robot_goes_to_the_same_argmax_grid(hand_episode):
    ep = hand_episode("search_policy=shared", robots=[(0.5, 0.5), (4.5, 1.0), (2.0, 4.5)])
    ep.G[77] = 0.4
    ep.mode[2] = params.Mode.TRACK
    ep.gx[2], ep.gy[2] = 1.0, 1.0
    ep.next_select = [0, 10 ** 9, 0]  # robot 1 is not due itself; robot 0 is
    ep.select_goals(50)
    assert [(ep.gx[i], ep.gy[i]) for i in (0, 1)] == [centre(77)] * 2
    assert (ep.gx[2], ep.gy[2]) == (1.0, 1.0)  # a tracking robot keeps its goal


def test_local_robots_choose_from_their_own_memory(hand_episode):
    ep = hand_episode("search_policy=local", robots=[(0.5, 0.5), (4.5, 1.0)])
    ep.F1[0][77], ep.F2[0][77] = 0.4, 1.0
    ep.F1[1][12], ep.F2[1][12] = 0.4, 1.0
    ep.select_goals(0)
    assert [(ep.gx[i], ep.gy[i]) for i in (0, 1)] == [centre(77), centre(12)]


def test_shared_searching_robots_share_one_goal_through_an_episode(make_params):
    ep = reference.Episode(make_params(*SEARCH_DOORS, "search_policy=shared"), seed=5)
    together = 0
    for t in range(2000):
        ep.step(t)
        goals = {(ep.gx[i], ep.gy[i]) for i in range(ep.R) if ep.mode[i] == params.Mode.SEARCH}
        assert len(goals) <= 1, t
        together += sum(m == params.Mode.SEARCH for m in ep.mode) >= 2
    assert together > 100  # the team really searched together


def test_shared_without_communication_is_local_memory(make_params, run_kernel):
    local = make_params(*SEARCH_DOORS, "search_policy=local")
    for overrides in (("search_policy=shared", "search_policy.communication=false"),
                      ("search_policy=shared_nocomm",)):
        nocomm = make_params(*SEARCH_DOORS, *overrides)
        assert nocomm.ip[params.I.MEMORY] == 1
        assert all(np.array_equal(a, b) for a, b in zip(nocomm, local))
    shared = make_params(*SEARCH_DOORS, "search_policy=shared")
    assert shared.ip[params.I.MEMORY] == 2
    runs = [run_kernel(p, seed=1)["metrics"] for p in (local, shared)]
    assert not np.array_equal(*runs, equal_nan=True)  # so the mapping above matters


def test_no_memory_policy_keeps_no_table(make_params, run_kernel):
    out = run_kernel(make_params(*SEARCH_DOORS, "search_policy=none", "metrics.trajectory_every=50"))
    assert not out["memory"].any() and not out["traj_memory"].any()


# -- the readings of the update rule (search_policy.found / update / credit, docs/model.md) ---------
def step_memory(ep: reference.Episode, t: int) -> None:
    """Step t up to the memory update: sense, switch modes (what the readings look at), update."""
    sensed, _, _ = ep.sense(t)
    ep.switch_modes(t, sensed)
    ep.update_memory(t, sensed)


@pytest.mark.parametrize("found,credited", [("cell", {22}), ("any", HOME_CELLS)])
def test_found_any_credits_every_observable_grid_when_a_target_is_sensed(hand_episode, found, credited):
    ep = hand_episode("search_policy=local", f"search_policy.found={found}", robots=[HOME],
                      targets=[(1.3, 1.2, IN)])
    step_memory(ep, 9)
    add, sub = ep.fp[params.F.ADD], ep.fp[params.F.SUB]
    assert {c: ep.F1[0][c] for c in HOME_CELLS} == {c: add if c in credited else -sub for c in HOME_CELLS}


@pytest.mark.parametrize("update,tracker_updates", [("always", True), ("searching", False)])
def test_update_searching_leaves_a_tracking_robots_F_untouched(hand_episode, update, tracker_updates):
    ep = hand_episode("search_policy=shared", f"search_policy.update={update}", robots=[HOME, (3.75, 3.75)],
                      targets=[(1.3, 1.2, IN)])
    step_memory(ep, 9)
    assert ep.mode == [params.Mode.TRACK, params.Mode.SEARCH]
    assert (np.count_nonzero(ep.F2[0]) > 0) == tracker_updates
    assert np.count_nonzero(ep.F2[1]) == 5  # the searching robot updates its 5 observable grids


@pytest.mark.parametrize("credit,tracking_gain", [("observed", True), ("search_find", False)])
def test_credit_search_find_credits_only_the_step_a_search_ends(hand_episode, credit, tracking_gain):
    ep = hand_episode("search_policy=local", f"search_policy.credit={credit}", robots=[HOME],
                      targets=[(1.3, 1.2, IN)])
    add, sub = ep.fp[params.F.ADD], ep.fp[params.F.SUB]
    step_memory(ep, 9)  # the search ends on the target: credited under both
    assert ep.F1[0][22] == add
    step_memory(ep, 19)  # still sensed, now while tracking
    assert ep.mode == [params.Mode.TRACK]
    assert ep.F1[0][22] == pytest.approx((add if tracking_gain else -sub) + add * 10.0 / 20.0, abs=1e-15)
