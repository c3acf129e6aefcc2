"""What the search metrics count (beyond the paper's ss): new finds against re-acquisitions of
the target just lost, searches begun by an exit, losses by cause, track phases, first finds,
redundant finds and tracking, on hand-built episodes whose every event is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from museum_lab.model.params import A, M, Mode, Where

DOORS = ("world=search", "targets=doors")
NEAR, FAR = (0.5, 1.7), (3.5, 3.5)  # a target's place in and out of the robot's range


def at(ep, j, xy, state=Where.INSIDE):
    ep.tgt.x[j], ep.tgt.y[j] = xy
    ep.tgt.state[j] = state


def step(ep, t):
    ep.switch_modes(t, ep.sense(t)[0])


def test_new_find_drift_loss_reacquisition_exit_loss_and_a_new_find(hand_episode):
    ep = hand_episode(*DOORS, robots=[(0.3, 1.7)], targets=[(*FAR, Where.INSIDE), (*FAR, Where.OUTSIDE)])
    for t in range(10):
        step(ep, t)  # searching, nothing in range
    at(ep, 0, NEAR)
    step(ep, 10)  # finds target 0: a new find after 10 steps, its first find
    at(ep, 0, FAR)
    step(ep, 11)  # target 0 drifted out of range, still inside: a drift loss
    for t in range(12, 15):
        step(ep, t)
    at(ep, 0, NEAR)
    step(ep, 15)  # the very target just lost: a re-acquisition after 4 steps, not a new find
    at(ep, 0, NEAR, Where.OUTSIDE)
    step(ep, 16)  # it left through a door: an exit loss
    for t in range(17, 20):
        step(ep, t)
    at(ep, 1, NEAR)
    step(ep, 20)  # another target: a new find, 4 steps after a search begun by an exit
    assert ep.mode == [Mode.TRACK]
    acc = ep.acc
    assert (acc[A.SEARCHES], acc[A.SEARCH_STEPS]) == (3, 10 + 4 + 4)
    assert (acc[A.NEW_SEARCHES], acc[A.NEW_STEPS], acc[A.REACQUISITIONS]) == (2, 10 + 4, 1)
    assert (acc[A.EXIT_SEARCHES], acc[A.EXIT_STEPS]) == (1, 4)
    assert (acc[A.LOSSES_EXIT], acc[A.LOSSES_DRIFT]) == (1, 1)
    assert (acc[A.PHASES], acc[A.PHASE_STEPS]) == (2, 1 + 1)
    m = ep.finish()
    assert (m[M.SS_MEAN], m[M.SS_NEW], m[M.N_NEW], m[M.REACQUISITIONS], m[M.SS_EXIT]) == (6.0, 7.0, 2, 1, 4.0)
    assert (m[M.LOSSES_EXIT], m[M.LOSSES_DRIFT], m[M.DRIFT_FRACTION], m[M.TRACK_PHASE_MEAN]) == (1, 1, 0.5, 1.0)
    assert m[M.FIRST_FIND_MEAN] == 10.0


def test_a_target_sensed_in_the_last_track_phase_but_not_nearest_still_counts_as_reacquired(hand_episode):
    """Tracking two targets and losing both, then finding either again is a re-acquisition."""
    ep = hand_episode(*DOORS, robots=[(0.3, 1.7)], targets=[(*NEAR, Where.INSIDE), (0.3, 1.95, Where.INSIDE)])
    step(ep, 0)
    at(ep, 0, FAR)
    at(ep, 1, FAR)
    step(ep, 1)
    at(ep, 1, (0.3, 1.95))
    step(ep, 5)
    assert ep.acc[A.REACQUISITIONS] == 1 and ep.acc[A.NEW_SEARCHES] == 1


def test_a_find_of_a_target_a_teammate_tracks_is_redundant_one_of_an_unwatched_target_is_not(hand_episode):
    # sensor 0.8 m: robot 0 tracks target 0; robot 1 (1 m to its right) and robot 2 (far) search
    ep = hand_episode(*DOORS, robots=[(1.0, 1.0), (2.0, 1.0), (4.0, 4.0)],
                      targets=[(1.0, 1.2, Where.INSIDE), (2.5, 4.0, Where.INSIDE)])
    step(ep, 0)  # robot 0 finds target 0, sensed by no one else: not redundant
    assert ep.mode == [Mode.TRACK, Mode.SEARCH, Mode.SEARCH]
    at(ep, 0, (1.5, 1.0))  # between robots 0 and 1: both sense it
    at(ep, 1, (4.0, 3.8))  # beside robot 2 only
    step(ep, 5)  # robot 1 finds the target robot 0 tracks (redundant); robot 2 an unwatched one (not)
    assert ep.mode == [Mode.TRACK] * 3
    assert (ep.acc[A.SEARCHES], ep.acc[A.REDUNDANT_FINDS]) == (3, 1)
    # tracking robot-steps: robot 0 at step 0 alone; at step 5 robots 0 and 1 share their target
    assert (ep.acc[A.TRACKING], ep.acc[A.REDUNDANT_TRACKING]) == (4, 2)
    m = ep.finish()
    assert (m[M.FINDS_REDUNDANT], m[M.REDUNDANT_SHARE]) == (1 / 3, 2 / 4)


def test_a_find_is_redundant_only_when_every_target_it_senses_is_sensed_by_another_robot(hand_episode):
    """A finder with one target of its own adds to P; two searchers finding one target at the same
    step are both redundant (each could be removed with P unchanged)."""
    ep = hand_episode(*DOORS, robots=[(1.0, 1.0), (2.0, 1.0), (4.0, 4.0), (4.6, 4.0)],
                      targets=[(1.0, 1.2, Where.INSIDE), (2.5, 4.0, Where.INSIDE), (2.2, 1.0, Where.OUTSIDE)])
    step(ep, 0)  # robot 0 tracks target 0
    at(ep, 0, (1.5, 1.0))
    at(ep, 2, (2.2, 1.0))  # robot 1's own
    at(ep, 1, (4.3, 4.0))  # robots 2 and 3 find it together
    step(ep, 1)
    assert ep.mode == [Mode.TRACK] * 4
    assert (ep.acc[A.SEARCHES], ep.acc[A.REDUNDANT_FINDS]) == (4, 2)
    assert ep.finish()[M.FINDS_REDUNDANT] == 2 / 4


def test_no_search_metric_is_invented_when_nothing_happens(hand_episode):
    ep = hand_episode(*DOORS, robots=[(0.3, 1.7)], targets=[(*FAR, Where.OUTSIDE)])
    for t in range(5):
        step(ep, t)
    m = ep.finish()
    assert all(math.isnan(m[k]) for k in (M.SS_NEW, M.SS_EXIT, M.DRIFT_FRACTION, M.TRACK_PHASE_MEAN, M.FIRST_FIND_MEAN,
                                          M.FINDS_REDUNDANT, M.REDUNDANT_SHARE))
    assert m[M.N_NEW] == 0 and m[M.REACQUISITIONS] == 0


def test_counts_add_up_over_an_episode(make_params, run_kernel):
    p = make_params(*DOORS, "search_policy=local", "targets.preference=0.5", "tracker.edge_pull=0", "steps=20000")
    m = run_kernel(p, 2)["metrics"]
    assert m[M.N_NEW] + m[M.REACQUISITIONS] == m[M.N_SEARCHES]
    # every completed track phase ended in a loss, and every loss but the open searches was searched
    assert m[M.LOSSES_EXIT] + m[M.LOSSES_DRIFT] == m[M.N_SEARCHES] - (4 - m[M.N_CENSORED])
    assert m[M.LOSSES_DRIFT] > m[M.LOSSES_EXIT] > 0  # the taper loses targets inside the museum
    assert np.isfinite(m[M.SS_EXIT]) and m[M.FIRST_FIND_MEAN] < 20000


@pytest.mark.parametrize("policy", ["none", "local", "shared"])
def test_at_the_defaults_robots_lose_targets_only_when_they_leave(make_params, run_kernel, policy):
    """The paper's robots lose a target when it leaves the museum ("the robot cannot follow it
    out"): at the default attraction tail drift losses stay at most 5 % of all losses (the taper
    reading, edge_pull=0, makes most losses drifts: the other half of this test)."""
    base = ("+experiment=search_memory", f"search_policy={policy}", "targets.preference=0.5", "steps=15000")
    held = np.stack([run_kernel(make_params(*base), s)["metrics"] for s in (1, 2)])
    losses = held[:, M.LOSSES_EXIT] + held[:, M.LOSSES_DRIFT]
    assert losses.sum() > 20 and held[:, M.LOSSES_DRIFT].sum() <= 0.05 * losses.sum()
    taper = np.stack([run_kernel(make_params(*base, "tracker.edge_pull=0"), s)["metrics"] for s in (1, 2)])
    assert taper[:, M.LOSSES_DRIFT].sum() > 0.5 * (taper[:, M.LOSSES_EXIT] + taper[:, M.LOSSES_DRIFT]).sum()
