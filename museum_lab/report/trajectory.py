"""One episode's frames for the animation and the pictures: a job's stored trajectory, or its
first episode re-run (same seed, bit-identical kernel) at the sampling asked for."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..config import compose
from ..config.schema import Memory, MuseumConfig
from ..jobs import batch, records, run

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


def sampled(c: MuseumConfig, every: Optional[int] = None) -> MuseumConfig:
    """`c` recording every `every` steps (default: `default_every`)."""
    return replace(c, metrics=replace(c.metrics, trajectory_every=every or default_every(c)))


def _frames(c: MuseumConfig, arrays) -> Trajectory:
    """The Trajectory of `c`'s first episode from its recorded arrays (as `run.episodes` keeps them)."""
    return Trajectory(c, c.metrics.trajectory_every, arrays["traj_robots"], arrays["traj_targets"],
                      arrays["traj_memory"])


def simulate(c: MuseumConfig, every: Optional[int] = None) -> Trajectory:
    """Run the first episode of `c` (index episode_offset) recording every `every` steps."""
    c = sampled(c, every)
    return _frames(c, run.first_trajectories([c])[0])


def from_overrides(overrides: Sequence[str], every: Optional[int] = None) -> Trajectory:
    """The first episode of the config these Hydra overrides compose."""
    return simulate(compose.load(overrides), every)


def thinned(tr: Trajectory, max_frames: int) -> Trajectory:
    """Every s-th frame of `tr`, s the smallest that leaves at most `max_frames`: frame k is
    still the state at step k * every, so nothing is interpolated."""
    s = max(1, math.ceil(tr.robots.shape[0] / max_frames))
    return replace(tr, every=tr.every * s, robots=tr.robots[::s], targets=tr.targets[::s], memory=tr.memory[::s])


def _stored(job_dir: Path, c: MuseumConfig, every: Optional[int]) -> Optional[Trajectory]:
    """The job's stored trajectory of its first episode, if it has one sampled every `every` steps
    (None: as stored)."""
    stored = c.metrics.trajectory_every
    if stored and every in (None, stored):
        with np.load(Path(job_dir) / records.ARRAYS_FILE, allow_pickle=False) as a:
            if "traj_robots" in a:
                return _frames(c, a)
    return None


def from_job(job_dir: Path, every: Optional[int] = None) -> Trajectory:
    """The job's stored trajectory of its first episode, or that episode re-run when it has none
    (or a different sampling `every` is asked for)."""
    c = records.read_config(job_dir)
    return _stored(job_dir, c, every) or simulate(c, every)


def from_jobs(asked: Sequence[Tuple[Path, Optional[int]]]) -> List[Trajectory]:
    """`from_job` of each (job_dir, every), the episodes to re-run run together in one process
    forked from the jobs' fork server (`batch.elsewhere`), where the kernel is loaded already:
    this process imports no numba."""
    configs = [records.read_config(job_dir) for job_dir, _ in asked]
    found = [_stored(job_dir, c, every) for (job_dir, every), c in zip(asked, configs)]
    rerun = [sampled(c, every) for (_, every), c, tr in zip(asked, configs, found) if tr is None]
    frames = iter(batch.elsewhere(run.first_trajectories, rerun) if rerun else [])
    reruns = iter(rerun)
    return [tr if tr is not None else _frames(next(reruns), next(frames)) for tr in found]
