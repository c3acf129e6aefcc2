"""Run one job: validated config -> kernel parameters -> episodes -> tables. No Hydra in here, so
tests, launchers and notebooks call `run(c)` directly with a typed config (`config.compose.load`
or `config.validate.to_schema` make one from overrides or a composed config).

A job's episodes can also be run in pieces (`episodes`, e.g. on several worker processes) and put
together afterwards (`assemble`): the tables are the same bytes as one `run`, since every episode
depends on (seed, index) only. Each library loads where it is used: the kernel (numba) where
episodes run, pandas and scipy where tables are made, so a pool's workers never import pandas and
the process assembling their tables never imports numba."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Dict, Optional, Sequence

import numpy as np

from ..config.schema import METRIC_NAMES, MuseumConfig
from ..model.params import episode_seed, pack

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class Results:
    config: MuseumConfig
    episodes: "pd.DataFrame"  # one row per episode: episode, seed, every recorded metric
    summary: Dict[str, Dict[str, float]]  # metric -> mean, std, ci, level, n
    arrays: Dict[str, np.ndarray]  # visits/memory per episode, trajectory of the first episode
    wall_s: float

    def headline(self) -> str:
        m = self.config.metrics.headline
        s = self.summary[m]
        return f"{m} = {s['mean']:.3f} ± {s['ci']:.3f} (n={s['n']})"


@dataclass
class Episodes:
    """Consecutive episodes [first, first + len) of one config, as the kernel returned them."""
    first: int
    seeds: np.ndarray  # uint64, one per episode
    metrics: np.ndarray  # episodes x N_METRICS
    visits: np.ndarray
    memory: np.ndarray
    trajectory: Dict[str, np.ndarray]  # of the first episode, when the config records one
    wall_s: float


def summarize(values: np.ndarray, level: float) -> Dict[str, float]:
    """Mean, sample std and the t-interval half-width (`ci`, at `level`) over the finite values."""
    from scipy import stats

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    mean = float(v.mean()) if n else math.nan
    std = float(v.std(ddof=1)) if n > 1 else math.nan
    ci = float(stats.t.ppf(0.5 + level / 2, n - 1) * std / math.sqrt(n)) if n > 1 else math.nan
    return {"mean": mean, "std": std, "ci": ci, "level": level, "n": n}


def _progress(c: MuseumConfig):
    if c.progress and sys.stderr.isatty():
        from tqdm import tqdm

        return tqdm(total=c.episodes, desc=c.name, unit="ep", leave=False)
    return None


def episodes(c: MuseumConfig, first: int, count: int, bar=None) -> Episodes:
    """Run episodes [first, first + count) of the validated config `c`."""
    from ..engine import kernel

    p = pack(c)
    t0 = time.perf_counter()
    seeds, metrics, visits, memory = [], [], [], []
    trajectory: Dict[str, np.ndarray] = {}
    for e in range(first, first + count):
        seed = episode_seed(c.seed, e)
        m, v, mem, traj_r, traj_t, traj_g = kernel.run_episode(p, seed)
        seeds.append(seed)
        metrics.append(m)
        visits.append(v)
        memory.append(mem)
        if not trajectory and traj_r.shape[0]:
            trajectory = {"traj_robots": traj_r, "traj_targets": traj_t, "traj_memory": traj_g}
        if bar is not None:
            bar.update()
    return Episodes(first, np.array(seeds, dtype=np.uint64), np.stack(metrics), np.stack(visits),
                    np.stack(memory), trajectory, time.perf_counter() - t0)


def assemble(c: MuseumConfig, parts: Sequence[Episodes]) -> Results:
    """The job's tables from its episodes, run in one piece or several (in any order)."""
    import pandas as pd

    parts = sorted(parts, key=lambda part: part.first)
    rows = [{"episode": part.first + k, "seed": str(int(seed)), **dict(zip(METRIC_NAMES, m.tolist()))}
            for part in parts for k, (seed, m) in enumerate(zip(part.seeds, part.metrics))]
    keep = ["episode", "seed"] + [m for m in METRIC_NAMES if m in c.metrics.record]
    table = pd.DataFrame(rows)[keep]
    summary = {m: summarize(table[m].to_numpy(), c.metrics.ci_level)
               for m in METRIC_NAMES if m in c.metrics.record}
    trajectory = next((part.trajectory for part in parts if part.trajectory), {})
    arrays = {"visits": np.concatenate([part.visits for part in parts]),
              "memory": np.concatenate([part.memory for part in parts]), **trajectory}
    return Results(c, table, summary, arrays, sum(part.wall_s for part in parts))


def run(c: MuseumConfig, progress: Optional[bool] = None) -> Results:
    """Run the episodes of the validated config `c`, return the tables."""
    if not isinstance(c, MuseumConfig):  # the boundary (app, compose.load) validates; a DictConfig never was
        raise TypeError(f"run() takes a validated MuseumConfig, got {type(c).__name__}")
    if progress is not None:
        c = replace(c, progress=progress)
    bar = _progress(c)
    part = episodes(c, c.episode_offset, c.episodes, bar)
    if bar is not None:
        bar.close()
    return assemble(c, [part])
