"""Run one job: validated config -> kernel parameters -> episodes -> tables. No Hydra in here, so
tests, launchers and notebooks call `run(c)` directly with a typed config (`config.compose.load`
or `config.validate.to_schema` make one from overrides or a composed config)."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, replace
from typing import Dict, Optional

import numpy as np
import pandas as pd
from scipy import stats

from ..config.schema import METRIC_NAMES, MuseumConfig
from ..engine import kernel
from ..model.params import episode_seed, pack


@dataclass
class Results:
    config: MuseumConfig
    episodes: pd.DataFrame  # one row per episode: episode, seed, every recorded metric
    summary: Dict[str, Dict[str, float]]  # metric -> mean, std, ci, level, n
    arrays: Dict[str, np.ndarray]  # visits/memory per episode, trajectory of the first episode
    wall_s: float

    def headline(self) -> str:
        m = self.config.metrics.headline
        s = self.summary[m]
        return f"{m} = {s['mean']:.3f} ± {s['ci']:.3f} (n={s['n']})"


def summarize(values: np.ndarray, level: float) -> Dict[str, float]:
    """Mean, sample std and the t-interval half-width (`ci`, at `level`) over the finite values."""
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


def run(c: MuseumConfig, progress: Optional[bool] = None) -> Results:
    """Run the episodes of the validated config `c`, return the tables."""
    if not isinstance(c, MuseumConfig):  # the boundary (app, compose.load) validates; a DictConfig never was
        raise TypeError(f"run() takes a validated MuseumConfig, got {type(c).__name__}")
    if progress is not None:
        c = replace(c, progress=progress)
    p = pack(c)
    t0 = time.perf_counter()
    rows, visits, memory = [], [], []
    trajectory: Dict[str, np.ndarray] = {}
    bar = _progress(c)
    for e in range(c.episode_offset, c.episode_offset + c.episodes):
        seed = episode_seed(c.seed, e)
        metrics, v, mem, traj_r, traj_t, traj_g = kernel.run_episode(p, seed)
        rows.append({"episode": e, "seed": str(seed), **dict(zip(METRIC_NAMES, metrics.tolist()))})
        visits.append(v)
        memory.append(mem)
        if not trajectory and traj_r.shape[0]:
            trajectory = {"traj_robots": traj_r, "traj_targets": traj_t, "traj_memory": traj_g}
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t0
    keep = ["episode", "seed"] + [m for m in METRIC_NAMES if m in c.metrics.record]
    episodes = pd.DataFrame(rows)[keep]
    summary = {m: summarize(episodes[m].to_numpy(), c.metrics.ci_level)
               for m in METRIC_NAMES if m in c.metrics.record}
    arrays = {"visits": np.stack(visits), "memory": np.stack(memory), **trajectory}
    return Results(c, episodes, summary, arrays, wall)
