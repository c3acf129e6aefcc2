"""The Hydra application: a thin `@hydra.main` around `run.run`, plus the callback that checks a
whole sweep and warms the numba cache before any job starts."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.errors import ConfigCompositionException
from omegaconf import DictConfig, OmegaConf

from .config import compose, schema
from .config.compose import CONF_DIR
from .config.schema import MuseumConfig
from .config.validate import ConfigError, to_schema
from .jobs import records, tree

OUTPUTS_DIR = str(records.outputs_root())

schema.register()
OmegaConf.register_new_resolver("ml_outputs", lambda: OUTPUTS_DIR, replace=True)
OmegaConf.register_new_resolver("ml_dirname", tree.job_dir_name, replace=True)


class Preflight(Callback):
    """Validate every job's config and compile the kernel once, before anything runs.

    Hydra turns exceptions raised in callbacks into warnings, so a bad config leaves through
    SystemExit: non-zero exit, the message naming the key, and no job directory created yet.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        _or_exit(lambda: records.claim(Path(config.hydra.run.dir), to_schema(config)))

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._t0 = time.time()
        _or_exit(lambda: self._check_sweep(config))
        # Launchers create it only when launching; the Optuna sweeper opens its sqlite study here first.
        Path(config.hydra.sweep.dir).mkdir(parents=True, exist_ok=True)
        from .engine.warm import warm

        warm()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        print(f"[{config.name}] {sweep_summary(Path(config.hydra.sweep.dir), self._t0)}", flush=True)

    @staticmethod
    def _check_sweep(config: DictConfig) -> None:
        if "BasicSweeper" not in str(OmegaConf.select(config, "hydra.sweeper._target_")):
            to_schema(config)  # other sweepers choose values as they go
            return
        jobs = sweep_jobs(config)
        for job in jobs:
            records.claim(job.dir, job.config)
        print(f"[{config.name}] {len(jobs)} jobs validated", flush=True)


@dataclass
class SweepJob:
    overrides: List[str]
    composed: DictConfig  # as the launcher composes it, `hydra` node included
    config: MuseumConfig  # validated
    dir: Path


def sweep_jobs(master: DictConfig) -> List[SweepJob]:
    """Every job of a basic sweep, composed and validated; a ConfigError names the failing job."""
    sweep = compose.Sweep(master)
    out = []
    with compose.session():
        for overrides in sweep.jobs:
            try:
                job = sweep.config(overrides)
                c = to_schema(job)
            except (ConfigError, ConfigCompositionException) as e:
                # Hydra's sweeper would fail on this job too, but only after writing multirun.yaml.
                raise ConfigError(f"{_compose_error(e)}  [sweep job: {' '.join(overrides)}]") from None
            out.append(SweepJob(overrides, job, c, Path(job.hydra.sweep.dir) / str(job.hydra.sweep.subdir)))
    return out


def _compose_error(e: Exception) -> str:
    """Hydra's message (names the override, lists group options) plus its OmegaConf cause (the type)."""
    text = str(e).split("Config search path")[0].strip()
    if e.__cause__ is not None:
        text += "\n" + str(e.__cause__).splitlines()[0]
    return text


def sweep_summary(sweep_dir: Path, t0: float) -> str:
    """Count the job directories this sweep touched (Hydra rewrites `.hydra/` in each at job start,
    under any launcher) by whether their result was written now, kept from before, is being
    written by another process, or is missing."""
    computed = skipped = running = failed = 0
    for stamp in sweep_dir.glob("*/.hydra/overrides.yaml"):
        if stamp.stat().st_mtime < t0:
            continue
        job_dir = stamp.parent.parent
        if not records.check(job_dir).complete:
            with records.lock(job_dir) as free:  # this sweep's own jobs are over: a holder is someone else
                running += not free
                failed += free
        elif (job_dir / records.SUMMARY_FILE).stat().st_mtime >= t0:
            computed += 1
        else:
            skipped += 1
    n = computed + skipped + running + failed
    return (f"sweep done: {n} jobs, {computed} computed, {skipped} skipped"
            f"{f', {running} running elsewhere' if running else ''}"
            f"{f', {failed} incomplete' if failed else ''}, {time.time() - t0:.1f} s")


def _or_exit(check) -> None:
    """Run the check; a user error leaves as one line on stderr and exit code 2."""
    try:
        check()
    except ConfigError as e:
        _exit(f"invalid config: {e}")
    except records.FolderTaken as e:
        _exit(str(e))


def _exit(message: str) -> None:
    print(f"museum_lab: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2) from None


def execute(cfg: DictConfig) -> Optional[dict]:
    """One Hydra job: skip if complete for this exact config or being run by another process,
    else run and write atomically. Returns the summary, None when another process runs the job."""
    c = to_schema(cfg)
    job_dir = Path(HydraConfig.get().runtime.output_dir)
    label = f"[{c.name}] {HydraConfig.get().job.override_dirname or 'default'}"
    with records.lock(job_dir) as mine:
        if not mine:
            print(f"{label}: already running (another process holds {job_dir / records.LOCK_FILE}), skipped",
                  flush=True)
            return None
        if not c.force:
            status = records.check(job_dir, c)
            if status.complete:
                print(f"{label}: complete, skipped", flush=True)
                return status.job.record["summary"]
            if records.has_results(job_dir):
                print(f"{label}: incomplete ({status.reason}), recomputing", flush=True)
        from .jobs.run import run  # numba/scipy/pandas load only for jobs that run: config errors stay fast

        records.clear_results(job_dir)
        t0 = time.perf_counter()
        res = run(c)
        records.write_job(job_dir, c, res.episodes, res.summary, res.arrays, res.wall_s)
        print(f"{label}: {res.headline()}  {time.perf_counter() - t0:.1f} s", flush=True)
        return res.summary


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float:
    """Returns the headline metric's mean: the objective value sweepers such as Optuna optimise
    (the full summary is in the job's metrics.json); NaN when another process runs the job."""
    summary = execute(cfg)
    return math.nan if summary is None else summary[cfg.metrics.headline]["mean"]


def cli() -> None:
    main()
