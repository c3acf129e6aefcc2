"""Run one job: validated config -> kernel parameters -> episodes -> tables. No Hydra in here, so
tests, launchers and notebooks call `run(c)` directly with a typed config (`config.compose.load`
or `config.validate.to_schema` make one from overrides or a composed config).

A job's episodes can also be run in pieces (`episodes`, e.g. on several worker processes) and put
together afterwards (`assemble`): the tables are the same bytes as one `run`, since every episode
depends on (seed, index) only. Each library loads where it is used: the kernel (numba) where
episodes run, pandas and scipy where tables are made, so a pool's workers never import pandas and
the process assembling their tables never imports numba.

A long job (expected to take LONG_JOB_S or more) says so before it starts and, given its job
folder, keeps every finished episode there (`.episodes-<job key>/<index>.npz`, the key naming its
config and code) until the job is written: a rerun after a kill takes them up and loses at most
the episodes that were running. Run whole (`run`) or in pieces on a pool (`piece`), the same rule (`keeping`) decides.

A job whose `policy.impl` names a policy (museum_lab/policies/__init__.py: the protocol) runs each
piece of its episodes as one batch of museums, every robot driven by the policy
(`engine.vector.run_policy`), into the same tables as the kernel's episodes; its batch finishes
all its episodes at once, so none is kept. `checked` builds a config's policy and probes it before
any episode runs.
"""

from __future__ import annotations

import datetime
import math
import shutil
import sys
import time
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..config.plugins import PluginError, resolve
from ..config.schema import METRIC_NAMES, MuseumConfig
from ..config.validate import ConfigError
from ..model.params import episode_seed, episode_seeds, pack
from . import records

LONG_JOB_S = 60.0
_PROBE_STEPS = 500  # of the first episode, timed to estimate a job's duration (by each of its pieces)
_KEPT = ".episodes-"  # + records.job_key: a job folder's finished episodes, until the job is written
_OUTPUTS = ("metrics", "visits", "memory", "traj_robots", "traj_targets", "traj_memory")  # of kernel.run_episode

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class Results:
    config: MuseumConfig
    episodes: "pd.DataFrame"  # one row per episode: episode, seed, every recorded metric
    summary: Dict[str, Dict[str, float]]  # metric -> mean, std, ci, level, n
    arrays: Dict[str, np.ndarray]  # visits/memory per episode, trajectory of the first episode
    wall_s: float
    cpu_s: float  # the episodes' CPU time: their wall time on an idle machine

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
    cpu_s: float  # of this thread, which runs the kernel (or waits for a plug-in's): not stretched by other processes


def t_quantile(p: float, df: float) -> float:
    """Student's t quantile: scipy.stats.t.ppf's own function, without importing scipy.stats (~0.6 s)."""
    from scipy.special import stdtrit

    return float(stdtrit(df, p))


def summarize(values: np.ndarray, level: float) -> Dict[str, float]:
    """Mean, sample std and the t-interval half-width (`ci`, at `level`) over the finite values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    mean = float(v.mean()) if n else math.nan
    std = float(v.std(ddof=1)) if n > 1 else math.nan
    ci = float(t_quantile(0.5 + level / 2, n - 1) * std / math.sqrt(n)) if n > 1 else math.nan
    return {"mean": mean, "std": std, "ci": ci, "level": level, "n": n}


def _progress(c: MuseumConfig):
    if c.progress and sys.stderr.isatty():
        from tqdm import tqdm

        return tqdm(total=c.episodes, desc=c.name, unit="ep", leave=False)
    return None


def _expected_s(c: MuseumConfig) -> float:
    """About how long the job takes: steps x episodes at the pace of the first _PROBE_STEPS steps
    of its first episode (timed after a 1-step call, which loads the compiled kernel). 0 for a job
    too small to take long, for which the probe would cost more than 1 % of the job."""
    if c.steps * c.episodes < 100 * _PROBE_STEPS:
        return 0.0
    e, steps = c.episode_offset, min(c.steps, _PROBE_STEPS)
    _episode(pack(replace(c, steps=1)), c, e)
    probe = pack(replace(c, steps=steps))
    t0 = time.perf_counter()
    _episode(probe, c, e)
    return (time.perf_counter() - t0) / steps * c.steps * c.episodes


def _episode(p, c: MuseumConfig, e: int) -> Tuple[np.ndarray, ...]:
    """Episode `e` of config `c` packed in `p` (or a shorter run of it): the kernel's outputs; a
    plug-in's failure says which episode."""
    from ..engine import kernel

    try:
        return kernel.run_episode(p, episode_seed(c.seed, e))
    except PluginError as err:
        raise PluginError(f"episode {e}: {err}") from None


def policy(c: MuseumConfig, first: int, count: int):
    """The spec of episodes [first, first + count) of the policy job `c` (its config narrowed to
    them) and the act its factory makes for them."""
    from ..engine import vector

    spec = vector.policy_spec(replace(c, episode_offset=first, episodes=count))
    return spec, resolve(c.policy.impl)(spec)


def _first_line(e: Exception) -> str:
    return (str(e).strip().splitlines() or [""])[0]


def checked(c: MuseumConfig) -> MuseumConfig:
    """`c`, once its policy (if it names one) was built and answered a probe observation (zeros,
    one museum) with actions of the action space; else a ConfigError naming policy.impl. Planning,
    a single run's preflight and `run` call it before any episode runs."""
    if c.policy.impl is None:
        return c
    from ..engine import vector

    def fail(what: str) -> None:
        raise ConfigError(f"policy.impl: {c.policy.impl}: {what}") from None

    try:
        spec, act = policy(c, c.episode_offset, 1)
    except Exception as e:  # noqa: BLE001  the factory is the user's code
        fail(f"its factory raised {type(e).__name__}: {_first_line(e)}")
    if not callable(act):
        fail(f"its factory returned {type(act).__name__}, not act(observations)")
    shape = (1, c.world.robots, spec.layout.size)
    try:
        vector.check_actions(act(np.zeros(shape)), shape[:2] + (2,), spec.action_limit,
                             [f"robot_{i}" for i in range(c.world.robots)])
    except Exception as e:  # noqa: BLE001  act is the user's code; ActionError: its answer is not an action
        fail(f"act on a probe observation (zeros of shape {shape}): {type(e).__name__}: {_first_line(e)}")
    return c


def _policy_episodes(c: MuseumConfig, first: int, count: int, bar) -> Episodes:
    """Episodes [first, first + count) of the policy job `c`, as one batch on one thread (the
    policy's Python act takes most of a step, and a pool's workers already use every core)."""
    from ..engine import vector

    t0, cpu0 = time.perf_counter(), time.thread_time()
    seeds = episode_seeds(c.seed, range(first, first + count))

    which = f"episode {first}" if count == 1 else f"episodes {first}-{first + count - 1}"

    def failed(e: Exception) -> PluginError:  # the policy is the user's code (`checked` probed it once)
        return PluginError(f"{which}: policy {c.policy.impl}: {type(e).__name__}: {_first_line(e)}")

    def act(obs: np.ndarray) -> np.ndarray:
        try:
            return acts(obs)
        except Exception as e:  # noqa: BLE001
            raise failed(e) from None

    try:
        spec, acts = policy(c, first, count)
    except Exception as e:  # noqa: BLE001
        raise failed(e) from None
    try:
        out = vector.run_policy(spec, seeds, act, threads=1)
    except vector.ActionError as e:  # an answer out of the action space
        raise failed(e) from None
    if bar is not None:
        bar.update(count)
    return Episodes(first, seeds, out.metrics, out.visits, out.memory, {}, time.perf_counter() - t0,
                    time.thread_time() - cpu0)


def discard_kept(job_dir: Path) -> None:
    """Remove the finished episodes kept in `job_dir` (once the job is written, or stale)."""
    for kept in Path(job_dir).glob(_KEPT + "*"):
        shutil.rmtree(kept, ignore_errors=True)


@dataclass(frozen=True)
class Kept:
    folder: Path  # the job folder's .episodes-<config hash>
    take_up: bool  # the episodes found there are taken up instead of run
    keep: bool  # the episodes run are saved there


def keeping(c: MuseumConfig, job_dir: Optional[Path], say: bool = True) -> Optional[Kept]:
    """How a job of `c` treats kept episodes in `job_dir` (None: no folder, nothing kept): taken up
    unless c.force, its own kept if it is long; episodes kept for another config or by other code
    are discarded. With `say`, a long job, a take-up and a discard are announced. A policy job's
    batch keeps nothing (None)."""
    if c.policy.impl is not None:
        return None
    expected = _expected_s(c)
    folder = None if job_dir is None else Path(job_dir) / f"{_KEPT}{records.job_key(c)}"
    if expected >= LONG_JOB_S and say:
        print(f"[{c.name}] a long job: about {datetime.timedelta(seconds=round(expected))} for {c.episodes} episodes "
              f"of {c.steps:,} steps{f'; finished episodes are kept in {folder}' if folder else ''}", flush=True)
    if folder is None:
        return None
    for other in Path(job_dir).glob(_KEPT + "*"):
        if other != folder:
            if say:
                print(f"[{c.name}] discarding {other}: episodes kept by other code or for another config",
                      flush=True)
            shutil.rmtree(other, ignore_errors=True)
    take_up = not c.force and folder.is_dir()
    if take_up and say:
        indices = range(c.episode_offset, c.episode_offset + c.episodes)
        print(f"[{c.name}] resuming: {sum((folder / f'{e}.npz').is_file() for e in indices)} of {c.episodes} "
              f"episodes were kept by an interrupted run in {folder}", flush=True)
    return Kept(folder, take_up, expected >= LONG_JOB_S)


def _taken_up(folder: Path, e: int) -> Optional[Tuple[np.ndarray, ...]]:
    try:
        with np.load(folder / f"{e}.npz", allow_pickle=False) as z:
            return tuple(z[k] for k in _OUTPUTS)
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):  # not kept, or not whole: run it
        return None


def episodes(c: MuseumConfig, first: int, count: int, bar=None, kept: Optional[Kept] = None) -> Episodes:
    """Run episodes [first, first + count) of the validated config `c`, taking up and keeping
    finished ones as `kept` says (a policy job: one batch, nothing kept)."""
    if c.policy.impl is not None:
        return _policy_episodes(c, first, count, bar)
    from ..engine.plugins import thread_time  # a plug-in's episodes run in threads of their own

    p = pack(c)
    t0, cpu0 = time.perf_counter(), thread_time()
    seeds, metrics, visits, memory = [], [], [], []
    trajectory: Dict[str, np.ndarray] = {}
    for e in range(first, first + count):
        seed = episode_seed(c.seed, e)
        out = _taken_up(kept.folder, e) if kept is not None and kept.take_up else None
        if out is None:
            out = _episode(p, c, e)
            if kept is not None and kept.keep:
                records.atomic_write(kept.folder / f"{e}.npz",
                                      lambda tmp: np.savez(open(tmp, "wb"), **dict(zip(_OUTPUTS, out))))
        m, v, mem, traj_r, traj_t, traj_g = out
        seeds.append(seed)
        metrics.append(m)
        visits.append(v)
        memory.append(mem)
        if not trajectory and traj_r.shape[0]:
            trajectory = {"traj_robots": traj_r, "traj_targets": traj_t, "traj_memory": traj_g}
        if bar is not None:
            bar.update()
    return Episodes(first, np.array(seeds, dtype=np.uint64), np.stack(metrics), np.stack(visits),
                    np.stack(memory), trajectory, time.perf_counter() - t0, thread_time() - cpu0)


def first_trajectories(configs: Sequence[MuseumConfig]) -> List[Dict[str, np.ndarray]]:
    """The frames each config's first episode (index episode_offset) records at its
    metrics.trajectory_every, as `episodes` stores them."""
    return [episodes(c, c.episode_offset, 1).trajectory for c in configs]


def piece(c: MuseumConfig, first: int, count: int, job_dir: Path) -> Episodes:
    """Episodes [first, first + count) of a job run in pieces (a pool worker's task): kept and
    taken up in `job_dir` as `run` keeps them; the job's first piece speaks for the job."""
    return episodes(c, first, count, kept=keeping(c, job_dir, say=first == c.episode_offset))


def load_table_libraries() -> None:
    """Import what `assemble` and `summarize` use (pandas, scipy: ~1 s), e.g. while workers start. In
    the main thread: importing scipy from two threads at once can deadlock on its module locks."""
    import pandas  # noqa: F401
    import scipy.special  # noqa: F401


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
    return Results(c, table, summary, arrays, sum(part.wall_s for part in parts), sum(part.cpu_s for part in parts))


def run(c: MuseumConfig, progress: Optional[bool] = None, job_dir: Optional[Path] = None) -> Results:
    """Run the episodes of the validated config `c`, return the tables. With `job_dir`, the
    episodes a killed run of the same config kept there are taken up (unless c.force), and a long
    job keeps its own there as they finish."""
    if not isinstance(c, MuseumConfig):  # the boundary (app, compose.load) validates; a DictConfig never was
        raise TypeError(f"run() takes a validated MuseumConfig, got {type(c).__name__}")
    if progress is not None:
        c = replace(c, progress=progress)
    kept = keeping(checked(c), job_dir)
    bar = _progress(c)
    part = episodes(c, c.episode_offset, c.episodes, bar, kept)
    if bar is not None:
        bar.close()
    return assemble(c, [part])
