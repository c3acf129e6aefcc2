"""The kernel's neighbour grid (large swarms) changes which robot pairs are tested, never a result:
kernel == reference bit for bit with the grid forced on, forced off and chosen automatically."""

from __future__ import annotations

import numpy as np
import pytest

from museum_lab.engine import kernel, space
from museum_lab.model import reference
from museum_lab.model.params import pack
from museum_lab.config.schema import Memory, MuseumConfig, TargetKind, Weighting
from museum_lab.config.validate import validate

MODES = (space.NEIGHBOURS_AUTO, space.NEIGHBOURS_ALL, space.NEIGHBOURS_GRID)


def _swarm(robots: int, targets: int, size: float, steps: int) -> MuseumConfig:
    c = MuseumConfig(steps=steps)
    c.world.robots, c.targets.count, c.world.size = robots, targets, size
    c.world.doors = [[size / 2, 0.0], [0.0, size / 3]]
    return c


def _paper_tracking() -> MuseumConfig:
    c = MuseumConfig(steps=1500)
    c.metrics.trajectory_every = 1
    return c


def _crowded_start() -> MuseumConfig:
    # 30 robots starting 0.25 m apart: each feels several others at once, so the order in which
    # their repulsions are added shows in the positions (a grid adding them out of order fails).
    c = _swarm(30, 40, 6.0, 120)
    c.world.robot_starts = [[2.4 + 0.25 * (k % 6), 2.4 + 0.25 * (k // 6)] for k in range(30)]
    c.metrics.trajectory_every = 1
    return c


def _dense_shared_memory() -> MuseumConfig:
    c = _swarm(16, 40, 5.0, 250)
    c.targets.kind, c.search_policy.memory, c.world.sensor_range = TargetKind.doors, Memory.shared, 0.8
    c.targets.absence_mean = 30.0  # targets enter early, so robots sense and track within the episode
    c.world.grid, c.targets.preferred_area = 20, [5, 9, 5, 9]
    c.world.obstacles, c.tracker.weighting = [[2.0, 3.0, 0.4]], Weighting.nearby
    return c


@pytest.mark.parametrize("make", [_paper_tracking, _crowded_start, _dense_shared_memory])
def test_grid_on_off_and_auto_equal_reference(make):
    c = make()
    validate(c)
    p = pack(c)
    assert space.neighbour_grid_size(p.fp, p.ip, space.NEIGHBOURS_GRID) > 1  # the grid path runs
    ref = reference.run_episode(p, 11)
    for mode in MODES:
        out = kernel.run_episode(p, 11, mode)
        for name, a, b in zip(("metrics", "visits", "memory", "traj_r", "traj_t", "traj_g"), out, ref):
            assert np.array_equal(a, b, equal_nan=True), f"neighbours={mode}: {name} differs"


def test_grid_switches_on_only_for_large_swarms_in_large_arenas():
    def auto(c):
        p = pack(c)
        return space.neighbour_grid_size(p.fp, p.ip)

    assert auto(MuseumConfig()) == 1  # the paper's 3 robots in 5 m
    assert auto(_swarm(10, 30, 9.1, 10)) == 1  # few robots: all pairs are cheaper
    assert auto(_swarm(200, 600, 40.8, 10)) > 1
    assert auto(_swarm(200, 600, 1.5, 10)) == 1  # arena under 4 interaction reaches wide
