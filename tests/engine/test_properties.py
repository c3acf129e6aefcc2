"""Property tests: for random valid configs, short episodes obey the world's invariants (robots and
targets stay in the museum and out of obstacles, P never exceeds the targets inside, memory is
finite, search steps are non-negative) and the numba kernel equals the reference bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from museum_lab.engine import kernel
from museum_lab.model import reference
from museum_lab.model.params import M, Where, pack
from museum_lab.config.schema import (Credit, Found, Memory, MuseumConfig, TargetKind, TieBreak, TimeDistribution, Update,
                                      Weighting)
from museum_lab.config.validate import validate

# Pushing a point out of an obstacle puts it on the rim up to rounding; the rim counts as outside.
RIM = 1e-9


def _frac(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def obstacles(draw, size: float):
    """0-3 disjoint discs inside the arena (what validation accepts)."""
    out = []
    for _ in range(draw(st.integers(0, 3))):
        r = draw(_frac(0.05, 0.25)) * size
        lo, hi = 1.001 * r, size - 1.001 * r  # a margin against rounding in `size - x >= r`
        x, y = draw(_frac(lo, hi)), draw(_frac(lo, hi))
        if all(math.hypot(x - o[0], y - o[1]) > r + o[2] for o in out):
            out.append([x, y, r])
    return out


@st.composite
def free_points(draw, n: int, size: float, obs):
    pts = []
    for _ in range(n):
        x, y = draw(_frac(0.0, size)), draw(_frac(0.0, size))
        # A blocked point moves to the nearest arena corner, which a disc inside the arena
        # never covers (the corner is at least sqrt(2) radii from the disc's centre).
        if any(math.hypot(x - o[0], y - o[1]) < o[2] for o in obs):
            corners = [(a, b) for a in (0.0, size) for b in (0.0, size)]
            x, y = min(corners, key=lambda q: math.hypot(q[0] - x, q[1] - y))
        pts.append([x, y])
    return pts


@st.composite
def configs(draw) -> MuseumConfig:
    c = MuseumConfig(steps=draw(st.integers(200, 400)), progress=False)
    w, t, s, tr = c.world, c.targets, c.search_policy, c.tracker
    w.size = draw(_frac(2.0, 8.0))
    w.dt = draw(_frac(0.01, 0.1))
    w.robots = draw(st.integers(1, 6))
    w.robot_radius = draw(_frac(0.01, 0.05))
    w.grid = draw(st.integers(1, min(20, int(w.size / (2 * w.robot_radius)))))
    w.sensor_range = draw(_frac(0.2, 1.5))
    w.robot_speed = draw(_frac(0.05, 1.0))
    w.doors = [[f * w.size, 0.0] if wall == 0 else [w.size, f * w.size] if wall == 1 else
               [f * w.size, w.size] if wall == 2 else [0.0, f * w.size]
               for wall, f in draw(st.lists(st.tuples(st.integers(0, 3), _frac(0.0, 1.0)),
                                            min_size=1, max_size=8))]
    w.obstacles = draw(obstacles(w.size))
    if draw(st.booleans()):
        w.robot_starts = draw(free_points(w.robots, w.size, w.obstacles))

    t.kind = draw(st.sampled_from(TargetKind))
    t.count = draw(st.integers(1, 6))
    t.speed = draw(_frac(0.02, 0.5))
    t.turn_rate = draw(_frac(0.05, 2.0))
    t.preference = draw(_frac(0.0, 1.0))
    r0, r1 = sorted(draw(st.lists(st.integers(0, w.grid - 1), min_size=2, max_size=2)))
    c0, c1 = sorted(draw(st.lists(st.integers(0, w.grid - 1), min_size=2, max_size=2)))
    t.preferred_area = [r0, r1, c0, c1]
    t.stay_mean = draw(_frac(5.0, 200.0))  # short, so targets enter and leave within the episode
    t.absence_mean = draw(_frac(5.0, 200.0))
    t.time_distribution = draw(st.sampled_from(TimeDistribution))
    t.time_spread = draw(_frac(0.0, 0.99))

    tr.weighting = draw(st.sampled_from(Weighting))
    tr.reduction_ratio = draw(_frac(0.0, 1.0))
    tr.ro3 = w.sensor_range * draw(_frac(0.3, 1.0))
    tr.ro2 = tr.ro3 * draw(_frac(0.2, 0.95))
    tr.ro1 = tr.ro2 * draw(_frac(0.1, 0.95))
    tr.rr2 = draw(_frac(0.1, 1.0))
    tr.rr1 = tr.rr2 * draw(_frac(0.05, 0.95))
    tr.good_range = draw(st.none() | _frac(0.01, 1.0).map(lambda f: f * w.sensor_range))

    s.memory = draw(st.sampled_from(Memory))
    s.communication = draw(st.booleans())
    s.tie_break = draw(st.sampled_from(TieBreak))
    s.found, s.update, s.credit = (draw(st.sampled_from(e)) for e in (Found, Update, Credit))
    s.reselect_every = draw(st.integers(0, 50))  # 0 = only on arrival
    s.arrive_radius = draw(st.none() | _frac(0.05, 1.0))
    c.metrics.trajectory_every = 1  # every step, so the invariants are checked at every step
    validate(c)  # the generator must only produce configs the tool accepts
    return c


def _outside_obstacles(xy: np.ndarray, obs: np.ndarray) -> bool:
    for ox, oy, r in obs:
        if np.any(np.hypot(xy[..., 0] - ox, xy[..., 1] - oy) < r * (1.0 - RIM)):
            return False
    return True


def check_episode(c: MuseumConfig, seed: int) -> None:
    p = pack(c)
    out = kernel.run_episode(p, seed)
    ref = reference.run_episode(p, seed)
    for name, a, b in zip(("metrics", "visits", "memory", "traj_robots", "traj_targets", "traj_memory"),
                          out, ref):
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert a.tobytes() == b.tobytes(), f"kernel != reference in {name}"

    metrics, _, memory, traj_r, traj_t, traj_g = out
    L = c.world.size
    assert traj_r.shape[0] == c.steps
    assert np.all((traj_r[..., :2] >= 0.0) & (traj_r[..., :2] <= L)), "a robot left the museum"
    assert np.all((traj_t[..., :2] >= 0.0) & (traj_t[..., :2] <= L)), "a target left the museum"
    assert _outside_obstacles(traj_r[..., :2], p.obstacles), "a robot is inside an obstacle"
    present = traj_t[..., 2] != Where.OUTSIDE
    assert _outside_obstacles(traj_t[..., :2][present], p.obstacles), "a target is inside an obstacle"
    if c.targets.kind is TargetKind.random:
        assert np.all(traj_t[..., 2] == Where.INSIDE)
    assert 0.0 <= metrics[M.P] <= metrics[M.INSIDE_MEAN] <= c.targets.count
    assert np.all(np.isfinite(memory)) and np.all(np.isfinite(traj_g))
    assert math.isnan(metrics[M.SS_MEAN]) or metrics[M.SS_MEAN] >= 0.0


_SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])


@settings(max_examples=25, **_SETTINGS)
@given(configs(), st.integers(0, 2**63 - 1))
def test_random_configs_keep_invariants_and_match_reference(c, seed):
    check_episode(c, seed)


@pytest.mark.slow
@settings(max_examples=1000, **_SETTINGS)
@given(configs(), st.integers(0, 2**63 - 1))
def test_random_configs_keep_invariants_and_match_reference_1000(c, seed):
    check_episode(c, seed)
