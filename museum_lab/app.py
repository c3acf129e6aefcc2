"""The Hydra application: a thin `@hydra.main` around `run.run`, plus the callback that checks a
whole sweep and warms the numba cache before any job starts."""

from __future__ import annotations

import ctypes
import datetime
import functools
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, List, Optional, Tuple

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.errors import ConfigCompositionException, HydraException
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from .config import compose, schema
from .config.compose import CONF_DIR
from .config.validate import ConfigError, check_launcher, to_schema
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
        job = _or_exit(lambda: _claimed(Path(config.hydra.run.dir), to_schema(config)))
        _dry_run(config, [job])

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._t0 = time.time()
        _dry_run(config, _or_exit(lambda: self._check_sweep(config)))
        # Launchers create it only when launching; the Optuna sweeper opens its sqlite study here first.
        _or_exit(lambda: Path(config.hydra.sweep.dir).mkdir(parents=True, exist_ok=True))
        from .engine.warm import warm

        warm()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        print(f"[{config.name}] {sweep_summary(Path(config.hydra.sweep.dir), self._t0)}", flush=True)

    @staticmethod
    def _check_sweep(config: DictConfig) -> Optional[List[Tuple[Path, schema.MuseumConfig]]]:
        """The sweep's jobs (folder, config), each validated and claimed; None when the sweeper
        chooses them as it goes."""
        check_launcher(config.hydra.launcher)
        if "BasicSweeper" not in str(OmegaConf.select(config, "hydra.sweeper._target_")):
            to_schema(config)  # other sweepers choose values as they go
            return None
        jobs = compose.sweep_job_overrides(config)
        claimed = []
        for overrides in jobs:
            try:
                job = compose.compose(overrides, hydra_config=True)
                c = to_schema(job)
            except (ConfigError, ConfigCompositionException) as e:
                # Hydra's sweeper would fail on this job too, but only after writing multirun.yaml.
                raise ConfigError(f"{compose.error_message(e)}  [sweep job: {' '.join(overrides)}]") from None
            claimed.append(_claimed(Path(job.hydra.sweep.dir) / str(job.hydra.sweep.subdir), c))
        print(f"[{config.name}] {len(jobs)} jobs validated", flush=True)
        return claimed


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


def _or_exit(check):
    """Run the check and return what it returns; a user error leaves as one line on stderr and an
    exit code != 0 (raised in a callback, Hydra would only warn and go on)."""
    try:
        return check()
    except Exception as e:
        _exit_if_user_error(e)
        raise


def _claimed(job_dir: Path, c: schema.MuseumConfig) -> Tuple[Path, schema.MuseumConfig]:
    records.claim(job_dir, c)
    return job_dir, c


def _dry_run(config: DictConfig, jobs: Optional[List[Tuple[Path, schema.MuseumConfig]]]) -> None:
    """With dry_run=true, list what each validated job would do (as `execute` decides) and exit
    before Hydra makes a single folder."""
    if not config.dry_run:
        return
    todo = 0
    for job_dir, c in jobs or []:
        status = records.check(job_dir, c)
        todo += c.force or not status.complete
        if c.force:
            what = "would be recomputed (force=true)"
        elif status.complete:
            what = "complete, would be skipped"
        elif records.has_results(job_dir):
            what = f"incomplete ({status.reason}), would be recomputed"
        else:
            what = "would be computed"
        print(f"[{c.name}] {job_dir.name}: {what}", flush=True)
    if jobs is None:
        print(f"[{config.name}] dry run: the config is valid; this sweeper chooses its jobs as it runs, so "
              "none is listed. Nothing was run.", flush=True)
    else:
        print(f"[{config.name}] dry run: {len(jobs)} jobs, {todo} to compute, {len(jobs) - todo} to skip. "
              "Nothing was run.", flush=True)
    raise SystemExit(0)


def _exit(message: str, code: int = 2) -> None:
    print(f"museum_lab: {message}", file=sys.stderr, flush=True)
    raise SystemExit(code) from None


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
                print(f"{label}: complete, skipped{_sweep_progress()}", flush=True)
                return status.job.record["summary"]
            if records.has_results(job_dir):
                print(f"{label}: incomplete ({status.reason}), recomputing", flush=True)
        from .jobs.run import discard_kept, run  # numba/scipy/pandas load only for jobs that run: config errors stay fast

        records.clear_results(job_dir)
        t0 = time.perf_counter()
        res = run(c, job_dir=job_dir)
        records.write_job(job_dir, c, res.episodes, res.summary, res.arrays, res.wall_s)
        discard_kept(job_dir)
        print(f"{label}: {res.headline()}  {time.perf_counter() - t0:.1f} s{_sweep_progress()}", flush=True)
        return res.summary


def _sweep_progress() -> str:
    """"  [i/N, ETA h:mm:ss]" for a job of a grid sweep (jobs finish roughly in their order, so
    after job i the rest take about as long per job as the first i did), "" otherwise. The
    sweep's start and size come from the multirun.yaml Hydra writes first, under any launcher."""
    hc = HydraConfig.get()
    multirun = Path(hc.sweep.dir) / "multirun.yaml"
    if hc.mode != RunMode.MULTIRUN or "BasicSweeper" not in str(hc.sweeper.get("_target_")) or not multirun.exists():
        return ""
    i, n = hc.job.num + 1, _sweep_size(str(multirun), multirun.stat().st_mtime)
    if i >= n:
        return f"  [{i}/{n}]"
    eta = (time.time() - multirun.stat().st_mtime) / i * (n - i)
    return f"  [{i}/{n}, ETA {datetime.timedelta(seconds=round(eta))}]"


@functools.lru_cache(maxsize=4)
def _sweep_size(multirun_yaml: str, mtime: float) -> int:
    """Jobs in the sweep (`mtime`: a new sweep writes a new file), once per worker process."""
    return len(compose.sweep_job_overrides(OmegaConf.load(multirun_yaml)))


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float:
    """Returns the headline metric's mean: the objective value sweepers such as Optuna optimise
    (the full summary is in the job's metrics.json); NaN when another process runs the job."""
    _stop_with_the_command()
    summary = execute(cfg)
    return math.nan if summary is None else summary[cfg.metrics.headline]["mean"]


_COMMAND_PID = "MUSEUM_LAB_COMMAND_PID"  # set by cli(), inherited by the launcher's worker processes
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _stop_with_the_command() -> None:
    """In a worker process the command started (joblib's loky workers, submitit_local): ask Linux
    to kill it when the command dies. A plain `kill <pid>` of the command would otherwise leave
    the workers running, and writing jobs, on their own. SIGKILL, as if killed with it: the
    results written so far stay and a job half done never looks complete (metrics.json is last).
    Not the command itself (basic launcher), nor a process another one started (SLURM, Ray)."""
    command = os.environ.get(_COMMAND_PID)
    if command is None or not sys.platform.startswith("linux") or os.getppid() != int(command):
        return
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != int(command):  # it died before the request took effect
        os._exit(1)


def _user_error(e: BaseException) -> Optional[tuple]:
    """(one line, exit code) for an error the user can fix or an interruption, None for a bug."""
    if isinstance(e, KeyboardInterrupt):
        return "interrupted; complete jobs are kept, the same command resumes the rest", 130
    if isinstance(e, yaml.MarkedYAMLError) and e.problem_mark is not None:
        mark = e.problem_mark
        return f"YAML error in {mark.name}, line {mark.line + 1}: {': '.join(filter(None, (e.context, e.problem)))}", 2
    if isinstance(e, (HydraException, OmegaConfBaseException)):
        return compose.error_message(e), 2
    if isinstance(e, ConfigError):
        return f"invalid config: {e}", 2
    if isinstance(e, records.FolderTaken):
        return str(e), 2
    if isinstance(e, OSError):  # a read-only or full disk, a folder that cannot be made...
        where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
        return f"{e.strerror or e}{f': {where}' if where else ''} (HYDRA_FULL_ERROR=1 shows the traceback)", 1
    return None


def _exit_if_user_error(e: BaseException) -> None:
    said = _user_error(e)
    if said is not None:
        _exit(*said)


def cli() -> None:
    """`python -m museum_lab`: every user error and Ctrl-C leaves as one line on stderr and an exit
    code != 0; tracebacks are for bugs, or for everything with HYDRA_FULL_ERROR=1."""
    full_error = os.environ.get("HYDRA_FULL_ERROR") == "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra then raises instead of printing a stack trace itself
    os.environ[_COMMAND_PID] = str(os.getpid())
    try:
        main()
    except (Exception, KeyboardInterrupt) as e:
        if not full_error:
            _exit_if_user_error(e)
        raise
