"""The Hydra application: a thin `@hydra.main` around `run.run` (`execute`), the callback that
checks a whole sweep and warms the numba cache before any job starts, and the command lines. A
plain basic sweep on the default launcher runs on the pool (jobs/launch.py); every other command
line is Hydra's app."""

from __future__ import annotations

import functools
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, List, Optional, Sequence, Tuple

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from .config import compose, schema
from .config.compose import CONF_DIR
from .config.plugins import PluginError
from .config.validate import check_launcher, to_schema
from .jobs import batch, forking, launch, progress, records, run, tree
from .jobs.command import exit_if_user_error, guarded, or_exit
from .jobs.launch import (check_sweep, claimed, exit_if_dry_run, job_label, listed, makeable, multirun_overrides,
                          pool_plan, prestart, recall, run_sweeps, sweep_plans, sweep_summary)

schema.register()
OmegaConf.register_new_resolver("ml_outputs", lambda: launch.OUTPUTS_DIR, replace=True)
OmegaConf.register_new_resolver("ml_dirname", tree.job_dir_name, replace=True)


class Preflight(Callback):
    """Validate every job's config and compile the kernel once, before anything runs.

    Hydra turns exceptions raised in callbacks into warnings, so a bad config leaves through
    SystemExit: non-zero exit, the message naming the key, and no job directory created yet.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        makeable(Path(config.hydra.run.dir))
        job = or_exit(lambda: claimed(Path(config.hydra.run.dir), run.checked(to_schema(config))))
        exit_if_dry_run(config, [job])

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._t0 = time.time()
        makeable(Path(config.hydra.sweep.dir))
        exit_if_dry_run(config, or_exit(lambda: self._check_sweep(config)))
        # Launchers create it only when launching; the Optuna sweeper opens its sqlite study here first.
        or_exit(lambda: Path(config.hydra.sweep.dir).mkdir(parents=True, exist_ok=True))
        from .engine.warm import warm

        warm()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        print(f"[{config.name}] {sweep_summary(Path(config.hydra.sweep.dir), self._t0)}", flush=True)

    @staticmethod
    def _check_sweep(config: DictConfig) -> Optional[List[Tuple[Path, schema.MuseumConfig]]]:
        """The sweep's jobs (folder, config), each validated and claimed; None when the sweeper
        chooses them as it goes."""
        if "BasicSweeper" not in str(OmegaConf.select(config, "hydra.sweeper._target_")):
            check_launcher(config.hydra.launcher)
            run.checked(to_schema(config))  # other sweepers choose values as they go
            return None
        return list(listed(check_sweep(config).jobs))  # checks the launcher too


def execute(cfg: DictConfig) -> Optional[dict]:
    """One Hydra job: skip if complete for this exact config or being run by another process,
    else run and write atomically. Returns the summary, None when another process runs the job."""
    c = to_schema(cfg)
    job_dir = Path(HydraConfig.get().runtime.output_dir)
    label = job_label(c, HydraConfig.get().job.override_dirname)
    with records.lock(job_dir) as mine:
        verdict = batch.resume(job_dir, c, label, mine)
        if not verdict.run:
            if verdict.summary is not None:
                print(f"{label}: complete, skipped{_sweep_progress()}", flush=True)
            return verdict.summary
        t0 = time.perf_counter()
        res = run.run(c, job_dir=job_dir)
        print(f"{batch.record(job_dir, res, label, time.perf_counter() - t0)}{_sweep_progress()}", flush=True)
        return res.summary


def _sweep_progress() -> str:
    """"  [i/N, ETA h:mm:ss]" for a job of a grid sweep (jobs finish roughly in their order, so
    after job i the rest take about as long per job as the first i did), "" otherwise. The
    sweep's start and size come from the multirun.yaml Hydra writes first, under any launcher.
    Each job is a process of its own here, maybe on another machine, none seeing the others'
    episodes: so a line per job, and no shared bar as on the pool (jobs/progress.py)."""
    hc = HydraConfig.get()
    multirun = Path(hc.sweep.dir) / "multirun.yaml"
    if hc.mode != RunMode.MULTIRUN or "BasicSweeper" not in str(hc.sweeper.get("_target_")) or not multirun.exists():
        return ""
    i, n = hc.job.num + 1, _sweep_size(str(multirun), multirun.stat().st_mtime)
    return progress.job_counter(i, n, time.time() - multirun.stat().st_mtime)


@functools.lru_cache(maxsize=4)
def _sweep_size(multirun_yaml: str, mtime: float) -> int:
    """Jobs in the sweep (`mtime`: a new sweep writes a new file), once per worker process."""
    return len(compose.sweep_job_overrides(OmegaConf.load(multirun_yaml)))


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float:
    """Returns the headline metric's mean: the objective value sweepers such as Optuna optimise
    (the full summary is in the job's metrics.json); NaN when another process runs the job."""
    batch.stop_with_the_command()
    try:
        summary = execute(cfg)
    except PluginError as e:
        if HydraConfig.get().mode == RunMode.RUN:  # its one line, before Hydra's runner prints one of its own
            exit_if_user_error(e)
        raise
    if summary is None:
        return math.nan
    if HydraConfig.get().mode == RunMode.RUN:
        print(f"[{cfg.name}] results: {_shown(Path(HydraConfig.get().runtime.output_dir))}", flush=True)
    return summary[cfg.metrics.headline]["mean"]


def _shown(path: Path) -> str:
    """`path` as the user would type it: relative to the working directory when inside it."""
    path = path.resolve()
    return str(path.relative_to(Path.cwd())) if path.is_relative_to(Path.cwd()) else str(path)


def cli() -> int:
    """`python -m museum_lab`, its exit code: a plain basic sweep on the default launcher runs on
    the pool, all else (single runs, other launchers and sweepers, --cfg, --help, errors) is
    Hydra's app."""

    def command() -> Optional[int]:
        overrides = multirun_overrides(sys.argv[1:])
        plan = None if overrides is None else recall(overrides)
        if plan is None and overrides is not None:
            prestart(overrides)
            plan = pool_plan(overrides)
        if plan is None:
            forking.stop_server()
            main()
            return None
        return run_sweeps([plan])

    return guarded(command, exiting=True)


def sweeps_main(argv: Sequence[str], meanwhile: Optional[Callable[[], None]] = None, exiting: bool = False,
                keep_server: bool = False, taken: Optional[str] = None) -> int:
    """`python -m museum_lab.sweep +experiment=A +experiment=B ... [overrides]`: each experiment's
    sweep, as `python -m museum_lab +experiment=A [overrides] -m` runs it, all on one pool
    (`meanwhile`: see `batch.Pool.wait`; `exiting`: see `guarded`; `keep_server`: see
    `batch.Pool.close`; `taken`: see `jobs.command.user_error`)."""
    return guarded(lambda: run_sweeps(sweep_plans(argv, taken), meanwhile, keep_server), exiting)
