"""One episode's frames for the animation and the pictures: a job's stored trajectory, or its
first episode re-run (same seed, bit-identical kernel) at the sampling asked for."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..config import compose
from ..config.schema import Memory, MuseumConfig
from ..jobs import records
from ..model.params import episode_seed, pack

MAX_FRAMES = 300  # default sampling: about this many frames whatever the episode length


@dataclass
class Trajectory:
    """Frames of one episode: frame k is the state at step k * every."""

    config: MuseumConfig
    every: int
    robots: np.ndarray  # (F, R, 3): x, y, mode
    targets: np.ndarray  # (F, T, 3): x, y, state
    memory: np.ndarray  # (F, C): team memory G (zeros without memory)

    @property
    def has_memory(self) -> bool:
        return self.config.search_policy.memory is not Memory.none


def default_every(c: MuseumConfig) -> int:
    """Steps between frames: the config's own trajectory sampling, else about MAX_FRAMES frames."""
    return c.metrics.trajectory_every or max(1, math.ceil(c.steps / MAX_FRAMES))


def simulate(c: MuseumConfig, every: Optional[int] = None) -> Trajectory:
    """Run the first episode of `c` (index episode_offset) recording every `every` steps."""
    from ..engine import kernel  # here: the figures' process imports this module, and needs no numba

    every = every or default_every(c)
    c = replace(c, metrics=replace(c.metrics, trajectory_every=every))
    out = kernel.run_episode(pack(c), episode_seed(c.seed, c.episode_offset))
    return Trajectory(c, every, out[3], out[4], out[5])


def from_overrides(overrides: Sequence[str], every: Optional[int] = None) -> Trajectory:
    """The first episode of the config these Hydra overrides compose."""
    return simulate(compose.load(overrides), every)


def thinned(tr: Trajectory, max_frames: int) -> Trajectory:
    """Every s-th frame of `tr`, s the smallest that leaves at most `max_frames`: frame k is
    still the state at step k * every, so nothing is interpolated."""
    s = max(1, math.ceil(tr.robots.shape[0] / max_frames))
    return replace(tr, every=tr.every * s, robots=tr.robots[::s], targets=tr.targets[::s], memory=tr.memory[::s])


def from_job(job_dir: Path, every: Optional[int] = None) -> Trajectory:
    """The job's stored trajectory of its first episode, or that episode re-run when it has none
    (or a different sampling `every` is asked for)."""
    c = records.read_config(job_dir)
    stored = c.metrics.trajectory_every
    if stored and every in (None, stored):
        with np.load(Path(job_dir) / records.ARRAYS_FILE, allow_pickle=False) as a:
            if "traj_robots" in a:
                return Trajectory(c, stored, a["traj_robots"], a["traj_targets"], a["traj_memory"])
    return simulate(c, every)
