"""World invariants over many seeds of the paper's two scenarios (kernel, every step recorded):
everything stays in the museum and out of obstacles, nothing is NaN, robots move at most v_max and
targets at their speed per step, and the metrics are mutually consistent (0 <= P <= targets inside,
P <= sensed robot-target pairs, A = P / targets, visits = target-steps inside)."""

from __future__ import annotations

import numpy as np
import pytest

from museum_lab.model.params import OUTPUT_NAMES
from museum_lab.engine import kernel
from museum_lab.model import params
from museum_lab.model.params import M, Where

SEEDS = range(20)
STEPS = 1500
SCENARIOS = {
    "tracking": ("world=tracking", "targets=random", "tracker=conditional"),
    "search+obstacles": ("world=search", "targets=doors", "search_policy=shared", "targets.stay_mean=300",
                         "targets.absence_mean=200", "targets.preference=0.5",
                         "world.obstacles=[[1.5,1.5,0.4],[3.4,3.1,0.3]]"),
}
EPS = 1e-9


def surface_distance(xy: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest obstacle surface (negative inside); +inf without any."""
    if len(obstacles) == 0:
        return np.full(xy.shape[:-1], np.inf)
    d = np.hypot(xy[..., None, 0] - obstacles[:, 0], xy[..., None, 1] - obstacles[:, 1]) - obstacles[:, 2]
    return d.min(axis=-1)


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_world_invariants_hold_over_many_seeds(make_params, scenario):
    p = make_params(*SCENARIOS[scenario], f"steps={STEPS}", "metrics.trajectory_every=1")
    L, R, T = p.fp[params.F.SIZE], int(p.ip[params.I.ROBOTS]), int(p.ip[params.I.TARGETS])
    vmax, tspeed = p.fp[params.F.VMAX], p.fp[params.F.TSPEED]
    for seed in SEEDS:
        out = dict(zip(OUTPUT_NAMES, kernel.run_episode(p, params.episode_seed(1, seed))))
        m, r, t = out["metrics"], out["traj_robots"], out["traj_targets"]
        where = f"{scenario} seed {seed}"
        assert np.all(np.isfinite(r)) and np.all(np.isfinite(t)) and np.all(np.isfinite(out["memory"])), where
        for name, xy in (("robot", r[..., :2]), ("target", t[..., :2])):
            assert np.all((xy >= 0.0) & (xy <= L)), f"{where}: a {name} left the museum"
        inside = t[..., 2] != Where.OUTSIDE
        assert np.all(surface_distance(r[..., :2], p.obstacles) >= -EPS), f"{where}: robot in an obstacle"
        assert np.all(surface_distance(t[..., :2], p.obstacles)[inside] >= -EPS), f"{where}: target in an obstacle"
        assert set(np.unique(r[..., 2])) <= {params.Mode.SEARCH, params.Mode.TRACK}

        # speeds: v_max * min(1, |F|) for robots (projection out of an obstacle may add a little),
        # the constant target speed between two frames inside (reflections only shorten the step)
        robot_steps = np.hypot(*np.diff(r[..., :2], axis=0).transpose(2, 0, 1))
        if len(p.obstacles) == 0:
            assert robot_steps.max() <= vmax * (1 + EPS), where
        both_inside = inside[1:] & inside[:-1]
        target_steps = np.hypot(*np.diff(t[..., :2], axis=0).transpose(2, 0, 1))[both_inside]
        assert target_steps.max() <= tspeed * (1 + EPS), where

        assert 0.0 <= m[M.P] <= m[M.INSIDE_MEAN] <= T, where
        assert m[M.P] <= R * m[M.PER_ROBOT_MEAN] + EPS, where  # each tracked target is sensed by >= 1 robot
        assert m[M.A] == pytest.approx(m[M.P] / T)
        assert 0.0 <= m[M.TRACK_FRACTION] <= 1.0 and 0 <= m[M.N_CENSORED] <= R and m[M.N_SEARCHES] >= 0
        assert np.isnan(m[M.SS_MEAN]) or 0.0 <= m[M.SS_MEAN] <= STEPS
        assert 0.0 <= m[M.MIN_ROBOT_DIST] <= L * np.sqrt(2) and m[M.CLOSE_STEPS] >= 0
        assert out["visits"].sum() == round(m[M.INSIDE_MEAN] * STEPS) == inside.sum(), where


def test_random_waypoint_searcher_is_never_parked_at_an_unreachable_goal(hand_episode):
    """Wall repulsion balances the goal pull ~0.41 m from a corner goal; none.yaml's arrive radius
    must cover that, or the baseline robot parks until a target happens to pass."""
    ep = hand_episode("search_policy=none", robots=[(0.6, 0.6)])
    ep.select_goals(0)  # the first selection sets the (never reached) re-selection time
    ep.gx[0], ep.gy[0] = 0.03, 0.03  # a uniform draw can land here
    goals = set()
    for t in range(1, 3000):
        ep.step(t)
        goals.add((ep.gx[0], ep.gy[0]))
    assert len(goals) > 1, f"parked at ({ep.rx[0]:.3f}, {ep.ry[0]:.3f}) with goal (0.03, 0.03) for 3000 steps"
