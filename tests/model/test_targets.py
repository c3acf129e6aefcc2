"""Door targets (paper 3.2): they stay inside for the configured mean, leave through a door, stay
out for the configured mean and re-enter; outside they cannot be sensed or followed. The measured
pf (visits of the preferred grids / 9 x mean visits of all grids) is about 1 without preference
and rises with it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from museum_lab.model import params
from museum_lab.model.params import M, Where

DOORS = ("world=search", "targets=doors")
SHORT_STAYS = ("targets.stay_mean=300", "targets.absence_mean=200")  # many door passages per run


def state_runs(states: np.ndarray):
    """Lengths (steps) of the complete runs of each state, per target, from per-step states; the
    first run (the initial absence) and the last (cut by the episode end) are left out. Also
    returns the (from, to) state transitions seen."""
    runs = {Where.OUTSIDE: [], Where.INSIDE: [], Where.EXITING: []}
    transitions = set()
    for s in states.T.astype(int):
        bounds = np.r_[0, np.flatnonzero(np.diff(s)) + 1, len(s)]
        for a, b in zip(bounds[1:-2], bounds[2:-1]):
            runs[s[a]].append(b - a)
        transitions |= {(int(s[a - 1]), int(s[a])) for a in bounds[1:-1]}
    return {k: np.array(v) for k, v in runs.items()}, transitions


@pytest.mark.parametrize("overrides, spread_ratio, tol", [
    # paper means 1500 / 1200, uniform mean * U[0.5, 1.5]: ~260 runs, standard error ~2 %
    (("steps=120000",), 0.5 / math.sqrt(3), 0.06),
    # other means and exponential times (std = mean): ~320 runs, standard error ~6 %
    (("steps=60000", *SHORT_STAYS, "targets.time_distribution=exponential"), 1.0, 0.15),
])
def test_doors_stay_and_absence_durations_match_configured_means(make_params, run_kernel, overrides, spread_ratio, tol):
    p = make_params(*DOORS, *overrides, "metrics.trajectory_every=1")
    stay, absence = p.fp[params.F.STAY], p.fp[params.F.ABSENCE]
    runs, transitions = state_runs(run_kernel(p, seed=11)["traj_targets"][:, :, 2])
    # inside -> walk to a door -> outside -> re-enter, and nothing else
    assert transitions == {(Where.INSIDE, Where.EXITING), (Where.EXITING, Where.OUTSIDE), (Where.OUTSIDE, Where.INSIDE)}
    assert len(runs[Where.INSIDE]) > 250 and len(runs[Where.OUTSIDE]) > 250
    assert runs[Where.INSIDE].mean() == pytest.approx(stay, rel=tol)
    assert runs[Where.OUTSIDE].mean() == pytest.approx(absence, rel=tol)
    assert runs[Where.INSIDE].std() == pytest.approx(spread_ratio * stay, rel=0.2)
    assert runs[Where.OUTSIDE].std() == pytest.approx(spread_ratio * absence, rel=0.2)


def test_targets_enter_and_leave_through_doors(make_params, run_kernel):
    p = make_params(*DOORS, *SHORT_STAYS, "steps=20000", "metrics.trajectory_every=1")
    traj = run_kernel(p, seed=2)["traj_targets"]
    doors, step = p.doors, p.fp[params.F.TSPEED]
    dist_to_door = lambda xy: np.min(np.hypot(*(xy[:, None, :] - doors[None]).transpose(2, 0, 1)), axis=1)  # noqa: E731
    s = traj[:, :, 2]
    entered = (s[1:] == Where.INSIDE) & (s[:-1] == Where.OUTSIDE)
    left = (s[1:] == Where.OUTSIDE) & (s[:-1] == Where.EXITING)
    assert entered.sum() > 50 and left.sum() > 50
    assert np.all(dist_to_door(traj[1:, :, :2][entered]) < 1e-12)  # appears exactly at a door
    assert np.all(dist_to_door(traj[1:, :, :2][left]) <= step + 1e-12)  # within its last step


def test_no_target_is_sensed_while_outside_hand_built(hand_episode):
    ep = hand_episode(*DOORS, robots=[(0.3, 1.7)], targets=[(0.3, 1.7, Where.OUTSIDE)])
    sensed, count, _ = ep.sense(0)
    assert sensed == [[]] and count == [0]
    ep.tgt.state[0] = Where.EXITING  # walking to the door it is still in the museum
    sensed, count, _ = ep.sense(0)
    assert [s[0] for s in sensed[0]] == [0] and count == [1]


def test_robot_loses_a_target_that_leaves_and_searches_again(hand_episode):
    ep = hand_episode(*DOORS, robots=[(0.3, 1.7)], targets=[(0.5, 1.7, Where.INSIDE)])
    ep.switch_modes(10, ep.sense(0)[0])
    assert ep.mode == [params.Mode.TRACK] and ep.acc[params.A.SEARCH_STEPS] == 10 and ep.acc[params.A.SEARCHES] == 1
    ep.tgt.state[0] = Where.OUTSIDE
    ep.switch_modes(40, ep.sense(0)[0])
    assert ep.mode == [params.Mode.SEARCH] and ep.search_start == [40] and ep.next_select == [40]


def test_no_target_is_sensed_while_outside_over_an_episode(make_params, run_kernel):
    """P, the robots' modes and the visit counts, recomputed from the recorded positions using only
    targets inside the museum, equal what the kernel accounted."""
    p = make_params(*DOORS, *SHORT_STAYS, "search_policy=shared", "steps=20000", "metrics.trajectory_every=1")
    out = run_kernel(p, seed=4)
    r, t = out["traj_robots"], out["traj_targets"]
    steps, g, cell = r.shape[0], int(p.ip[params.I.GRID]), p.fp[params.F.CELL]
    dx = t[:, None, :, 0] - r[:, :, None, 0]  # frames x robots x targets, as the model computes it
    dy = t[:, None, :, 1] - r[:, :, None, 1]
    in_range = dx * dx + dy * dy <= p.fp[params.F.SENSOR2]
    inside = t[:, :, 2] != Where.OUTSIDE
    assert (in_range & ~inside[:, None, :]).any(), "no outside target ever came in range: test is void"
    sensed = in_range & inside[:, None, :]
    m = out["metrics"]
    assert m[M.P] == sensed.any(axis=1).sum() / steps
    assert m[M.PER_ROBOT_MEAN] == sensed.sum() / (steps * r.shape[1])
    assert np.array_equal(r[:, :, 2] == params.Mode.TRACK, sensed.any(axis=2))
    assert m[M.INSIDE_MEAN] == inside.sum() / steps
    # visits (pf's input) are the grids of the targets inside, at their true positions
    col = np.minimum(g - 1, (t[:, :, 0] / cell).astype(int))
    row = np.minimum(g - 1, (t[:, :, 1] / cell).astype(int))
    assert np.array_equal(out["visits"], np.bincount((row * g + col)[inside], minlength=g * g))


@pytest.mark.parametrize("area", ["[5,7,5,7]", "[2,3,6,8]"])
def test_pf_is_preferred_visits_over_n_times_mean_visits(make_params, run_kernel, area):
    out = run_kernel(make_params(*DOORS, "targets.preference=0.4", f"targets.preferred_area={area}",
                                 "steps=5000"))
    r0, r1, c0, c1 = json.loads(area)
    v = out["visits"].reshape(10, 10)
    preferred = v[r0:r1 + 1, c0:c1 + 1]
    assert out["metrics"][M.PF] == pytest.approx(preferred.sum() / (preferred.size * v.mean()), rel=1e-12)


@pytest.mark.parametrize("scenario", [("targets=random",), DOORS])
def test_pf_is_about_one_without_preference(episode_metrics, make_params, scenario):
    # A formula without the 9x (pf ~ 9), per grid instead of per mean (~ 1/100 or ~ 100), or the
    # centre grid only (~ 1/9) is far outside this band; the mean's standard error is ~ 0.03.
    pf = episode_metrics(make_params("world=search", *scenario, "targets.preference=0", "steps=30000"), 30)[:, M.PF]
    assert pf.mean() == pytest.approx(1.0, abs=0.15)


def test_pf_rises_with_preference(episode_metrics, make_params):
    means = [episode_metrics(make_params(*DOORS, f"targets.preference={q}", "steps=30000"), 10)[:, M.PF].mean()
             for q in (0.0, 0.2, 0.5)]
    assert means[0] + 0.3 < means[1] and means[1] + 0.3 < means[2], means
