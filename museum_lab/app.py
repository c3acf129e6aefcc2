"""The Hydra application: a thin `@hydra.main` around `run.run`, plus the callback that checks a
whole sweep and warms the numba cache before any job starts.

A basic sweep on the default launcher (`python -m museum_lab ... -m`, and `python -m
museum_lab.sweep` for several) runs on `jobs.batch.Pool` instead of Hydra's launcher: the same
job folders and files, without Hydra composing and setting up every job in a worker. Each job is
composed by `compose.Sweep` and written at its start as the launcher and Hydra's `run_job` write
it (`_start`); every other command line is Hydra's app as before."""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import (Any, Callable, ContextManager, Dict, Iterable, Iterator, List, Optional, Sequence,
                    Tuple, Union)

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.errors import ConfigCompositionException, HydraException
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import OmegaConfBaseException

from .config import compose, schema
from .config.compose import CONF_DIR
from .config.plugins import PluginError
from .config.schema import MuseumConfig
from .config.validate import ConfigError, check_launcher, task_config, to_schema
from .jobs import batch, forking, plans, records, run, tree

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
        _makeable(Path(config.hydra.run.dir))
        job = _or_exit(lambda: _claimed(Path(config.hydra.run.dir), to_schema(config)))
        _dry_run(config, [job])

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._t0 = time.time()
        _makeable(Path(config.hydra.sweep.dir))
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
        if "BasicSweeper" not in str(OmegaConf.select(config, "hydra.sweeper._target_")):
            check_launcher(config.hydra.launcher)
            to_schema(config)  # other sweepers choose values as they go
            return None
        return list(_listed(_checked(config).jobs))  # checks the launcher too


@dataclass
class SweepJob:
    overrides: List[str]
    composed: DictConfig  # as the launcher composes it, `hydra` node included
    task: Union[Dict[str, Any], DictConfig]  # without it, as the job's config.yaml holds it (`task_config`)
    config: MuseumConfig  # validated
    dir: Path


def _sweep_job(overrides: List[str], cfg: DictConfig) -> SweepJob:
    """A composed job, validated (ConfigError otherwise)."""
    task = task_config(cfg)
    return SweepJob(overrides, cfg, task, to_schema(task), Path(cfg.hydra.sweep.dir) / str(cfg.hydra.sweep.subdir))


def sweep_jobs(sweep: compose.Sweep) -> Iterator[SweepJob]:
    """Every job of a basic sweep, composed and validated, one at a time; a ConfigError names the
    failing job."""
    with compose.session():
        for overrides in sweep.jobs:
            yield _composed(sweep, overrides)


def _composed(sweep: compose.Sweep, overrides: List[str]) -> SweepJob:
    """One job of the sweep, composed and validated (a ConfigError names it)."""
    try:
        return _sweep_job(overrides, sweep.config(overrides))
    except (ConfigError, ConfigCompositionException) as e:
        # Hydra's sweeper would fail on this job too, but only after writing multirun.yaml.
        raise ConfigError(f"{compose.error_message(e)}  [sweep job: {' '.join(overrides)}]") from None


KEEP_COMPOSED = 200  # jobs of a sweep kept composed from planning to their start (a job's ~0.2 MB)
PLANNING_EVERY_S = 3.0  # between the lines saying how far planning a long sweep has come


@dataclass
class _Checked:
    """A basic sweep's jobs, every one validated and allowed into its folder: their records (as a
    plan remembers them), the first KEEP_COMPOSED composed, and the sweep that composes the others
    again as they start (a job's composed config is kept only as long as it is needed)."""
    sweep: compose.Sweep
    jobs: plans.Jobs
    kept: Dict[int, SweepJob]


def _checked(master: DictConfig) -> _Checked:
    """A basic sweep's jobs, every one validated and allowed into its folder, before any runs; a
    line on stderr every PLANNING_EVERY_S says how far it has come."""
    check_launcher(master.hydra.launcher)
    checked = _Checked(compose.Sweep(master), plans.Jobs(), {})
    total, say_at = len(checked.sweep.jobs), time.monotonic() + PLANNING_EVERY_S
    for num, job in enumerate(sweep_jobs(checked.sweep)):
        records.claim(job.dir, job.config)
        checked.jobs.append({"dir": str(job.dir), "overrides": job.overrides, "config": records.config_dict(job.config),
                             "label": _label(job.config, job.composed.hydra.job.override_dirname)})
        if num < KEEP_COMPOSED and not master.dry_run:
            checked.kept[num] = job
        if time.monotonic() >= say_at:
            print(f"[{master.name}] planning: {num + 1:,} of {total:,} jobs", file=sys.stderr, flush=True)
            say_at = time.monotonic() + PLANNING_EVERY_S
    print(f"[{master.name}] {len(checked.jobs)} jobs validated", flush=True)
    return checked


def _listed(jobs: Iterable[dict]) -> Iterator[Tuple[Path, MuseumConfig]]:
    """The (folder, config) of each of a plan's jobs."""
    return ((Path(j["dir"]), records.config_from_dict(j["config"])) for j in jobs)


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
    return batch.summary_text(computed, skipped, running, failed, time.time() - t0)


def _or_exit(check, taken: Optional[str] = None):
    """Run the check and return what it returns; a user error leaves as one line on stderr and an
    exit code != 0 (raised in a callback, Hydra would only warn and go on). `taken`: see `_user_error`."""
    try:
        return check()
    except Exception as e:
        _exit_if_user_error(e, taken)
        raise


def _makeable(folder: Path) -> None:
    """Exit (1) when something that is no folder stands where `folder` or one above it would be
    (MUSEUM_LAB_OUTPUTS naming a file, say): the run could not make it, so a dry run says so as
    well, and both before anything is composed."""
    for above in (folder, *folder.parents):
        if os.path.isdir(above):
            return
        if os.path.lexists(above):
            _exit(f"cannot make {folder}: {above} is not a folder", 1)


def _claimed(job_dir: Path, c: schema.MuseumConfig) -> Tuple[Path, schema.MuseumConfig]:
    records.claim(job_dir, c)
    return job_dir, c


def _dry_run(config: DictConfig, jobs: Optional[Iterable[Tuple[Path, schema.MuseumConfig]]]) -> None:
    """With dry_run=true, list what each validated job would do (as `execute` decides) and exit
    before Hydra makes a single folder."""
    if not config.dry_run:
        return
    _list_jobs(config, jobs)
    raise SystemExit(0)


def _list_jobs(config: DictConfig, jobs: Optional[Iterable[Tuple[Path, schema.MuseumConfig]]]) -> None:
    """What each validated job would do, as `execute` and the pool decide: the dry run's listing."""
    todo = n = 0
    for n, (job_dir, c) in enumerate(jobs or [], 1):
        status = records.check(job_dir, c)
        todo += c.force or not status.complete
        if c.force:
            what = "would be recomputed (force=true)"
        elif status.complete:
            what = "complete, would be skipped"
        elif status.other_code:
            what = f"{status.reason}, would be recomputed"
        elif records.has_results(job_dir):
            what = f"incomplete ({status.reason}), would be recomputed"
        else:
            what = "would be computed"
        print(f"[{c.name}] {job_dir.name}: {what}", flush=True)
    if jobs is None:
        print(f"[{config.name}] dry run: the config is valid; this sweeper chooses its jobs as it runs, so "
              "none is listed. Nothing was run.", flush=True)
    else:
        print(f"[{config.name}] dry run: {n} jobs, {todo} to compute, {n - todo} to skip. "
              "Nothing was run.", flush=True)


def _exit(message: str, code: int = 2) -> None:
    print(f"museum_lab: {message}", file=sys.stderr, flush=True)
    raise SystemExit(code) from None


def _label(c: MuseumConfig, override_dirname: str) -> str:
    """How the console names a job."""
    return f"[{c.name}] {override_dirname or 'default'}"


def execute(cfg: DictConfig) -> Optional[dict]:
    """One Hydra job: skip if complete for this exact config or being run by another process,
    else run and write atomically. Returns the summary, None when another process runs the job."""
    c = to_schema(cfg)
    job_dir = Path(HydraConfig.get().runtime.output_dir)
    label = _label(c, HydraConfig.get().job.override_dirname)
    with records.lock(job_dir) as mine:
        verdict = batch.resume(job_dir, c, label, mine, _sweep_progress)
        if not verdict.run:
            return verdict.summary
        t0 = time.perf_counter()
        return batch.record(job_dir, run.run(c, job_dir=job_dir), label, time.perf_counter() - t0, _sweep_progress())


def _sweep_progress() -> str:
    """"  [i/N, ETA h:mm:ss]" for a job of a grid sweep (jobs finish roughly in their order, so
    after job i the rest take about as long per job as the first i did), "" otherwise. The
    sweep's start and size come from the multirun.yaml Hydra writes first, under any launcher."""
    hc = HydraConfig.get()
    multirun = Path(hc.sweep.dir) / "multirun.yaml"
    if hc.mode != RunMode.MULTIRUN or "BasicSweeper" not in str(hc.sweeper.get("_target_")) or not multirun.exists():
        return ""
    i, n = hc.job.num + 1, _sweep_size(str(multirun), multirun.stat().st_mtime)
    return batch.progress(i, n, time.time() - multirun.stat().st_mtime)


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
            _exit_if_user_error(e)
        raise
    return math.nan if summary is None else summary[cfg.metrics.headline]["mean"]


def _user_error(e: BaseException, taken: Optional[str] = None) -> Optional[tuple]:
    """(one line, exit code) for an error the user can fix or an interruption, None for a bug.
    `taken`: what replaces another config's results in a folder, said as the command line takes it,
    when it is not the override force=true that records.FolderTaken advises (`reproduce`)."""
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
        return (str(e) if taken is None else f"{e.what}; {taken}"), 2
    if isinstance(e, PluginError):  # at run time: validation compiled it
        return f"{e}; the job was not written", 1
    if isinstance(e, OSError):  # a read-only or full disk, a folder that cannot be made...
        where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
        return f"{e.strerror or e}{f': {where}' if where else ''} (HYDRA_FULL_ERROR=1 shows the traceback)", 1
    return None


def _exit_if_user_error(e: BaseException, taken: Optional[str] = None) -> None:
    said = _user_error(e, taken)
    if said is not None:
        _exit(*said)


# -- the pool path: basic sweeps on the default launcher, without Hydra's per-job set-up -----------
POOL_LAUNCHER = "parallel"  # conf/hydra/launcher/parallel.yaml, the default: joblib's settings, our pool


def on_pool(master: DictConfig) -> bool:
    """Whether a sweep (composed by `compose.multirun_config`) runs on the pool: a basic sweep on
    the default launcher that asks for nothing of Hydra's job set-up the pool does not do alike."""
    h = master.hydra
    return ("BasicSweeper" in str(h.sweeper._target_) and h.runtime.choices.get("hydra/launcher") == POOL_LAUNCHER
            and set(h.callbacks or {}) == {"preflight"} and not h.job.chdir and not h.job.env_set
            and not h.job.env_copy)


def _start(job: SweepJob, num: int) -> None:
    """What the joblib launcher and Hydra's `run_job` do before a job's task, in their order:
    number the job, set its output dir, configure its logging, save its configs and overrides.
    The job runs in another process, so this one's HydraConfig is not set: its copy of the hydra
    node (~15 ms a job) is what hydra.yaml holds, written here from the node itself."""
    from hydra.core.utils import configure_log

    cfg = job.composed
    with open_dict(cfg):
        cfg.hydra.job.id = f"{cfg.hydra.job.name}_{num}"
        cfg.hydra.job.num = num
        cfg.hydra.runtime.output_dir = os.path.abspath(job.dir)
    job.dir.mkdir(parents=True, exist_ok=True)
    configure_log(cfg.hydra.job_logging, cfg.hydra.verbose)
    if cfg.hydra.output_subdir is not None:
        out = job.dir / str(cfg.hydra.output_subdir)
        out.mkdir(parents=True, exist_ok=True)
        for name, node, under in (("config.yaml", job.task, None), ("hydra.yaml", cfg.hydra, "hydra"),
                                  ("overrides.yaml", cfg.hydra.overrides.task, None)):
            (out / name).write_text(_to_yaml(node, under), encoding="utf-8")


def _to_yaml(node, under: Optional[str] = None) -> str:
    """`OmegaConf.to_yaml` (what Hydra's job files hold) of a config node or of its plain container
    (`task_config`), or with `under` of {under: node}. Dumped an entry at a time (the hydra node's:
    one level down), each entry's text remembered by its content: a block mapping's text is its
    entries' texts one after another, and a sweep's jobs differ in a few entries (~75 % of the
    dumping saved; tests/app/test_sweeps.py holds it to OmegaConf's text)."""
    container = node if isinstance(node, (dict, list)) else OmegaConf.to_container(node, enum_to_str=True)
    if under is not None:
        if not container:
            return _dumped({under: container})
        return f"{under}:\n" + "".join(_entry({under: {k: v}})[len(under) + 2:] for k, v in container.items())
    if isinstance(container, dict) and container:
        return "".join(_entry({k: v}) for k, v in container.items())
    return _dumped(container)


_ENTRIES: Dict[str, str] = {}  # repr of a one-entry mapping -> its YAML (a pure function of it)


def _entry(one: dict) -> str:
    key = repr(one)  # tells 1, 1.0, "1" and True apart, and keeps the order
    if key not in _ENTRIES:
        if len(_ENTRIES) > 10_000:  # a huge sweep's paths and labels: start again
            _ENTRIES.clear()
        _ENTRIES[key] = _dumped(one)
    return _ENTRIES[key]


def _dumped(data) -> str:
    return OmegaConf.to_yaml(data)


@dataclass
class _Plan:
    """What the pool needs of one sweep."""
    name: str
    n_jobs: Any  # hydra.launcher.n_jobs
    jobs: Iterable[batch.Job]  # sized


class _Launched:
    """A sweep's jobs for the pool, each made from its record in the plan (`plans.Jobs`) as the pool
    comes to it: only the jobs running are held whole. `start(num, record)`: the job's start;
    `session`: what composing one as it starts needs, held while the pool takes the jobs."""

    def __init__(self, jobs: Sequence[dict], start: Callable[[int, dict], Callable[[], None]],
                 session: Callable[[], ContextManager] = contextlib.nullcontext) -> None:
        self._jobs, self._start, self._session = jobs, start, session

    def __len__(self) -> int:
        return len(self._jobs)

    def __iter__(self) -> Iterator[batch.Job]:
        with self._session():
            for num, j in enumerate(self._jobs):
                yield batch.Job(Path(j["dir"]), records.config_from_dict(j["config"]), j["label"], self._start(num, j))


def _planned(overrides: Sequence[str], master: DictConfig, taken: Optional[str] = None) -> _Plan:
    """A composed sweep's plan: every job validated and claimed, multirun.yaml written as Hydra's
    basic sweeper writes it, and the plan remembered for the next run of the same command line.
    A dry run lists the jobs instead and plans none: nothing is written, nothing remembered.
    `taken`: see `_user_error`."""
    _makeable(Path(master.hydra.sweep.dir))
    checked = _or_exit(lambda: _checked(master), taken)
    if master.dry_run:
        _list_jobs(master, _listed(checked.jobs))
        return _Plan(master.name, master.hydra.launcher.n_jobs, [])
    sweep_dir = Path(master.hydra.sweep.dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(master, sweep_dir / "multirun.yaml")
    _remember(overrides, master, checked.jobs)

    def start(num: int, job: dict) -> Callable[[], None]:
        if num in checked.kept:
            return functools.partial(_start, checked.kept[num], num)
        return functools.partial(_start_composed, checked.sweep, job["overrides"], num)

    every_kept = len(checked.kept) == len(checked.jobs)
    return _Plan(master.name, master.hydra.launcher.n_jobs,
                 _Launched(checked.jobs, start, contextlib.nullcontext if every_kept else compose.session))


def _start_composed(sweep: compose.Sweep, overrides: List[str], num: int) -> None:
    """Start a job of the sweep composed anew (it was not kept composed since planning)."""
    _start(_composed(sweep, overrides), num)


# -- remembered plans (jobs/plans.py): a sweep whose jobs are all complete and whose inputs are
# unchanged needs no Hydra composition (0.1-0.2 s per group combination) to be skipped.
def _remember(overrides: Sequence[str], master: DictConfig, jobs: plans.Jobs) -> None:
    plans.remember(overrides, OUTPUTS_DIR, {"name": master.name, "n_jobs": master.hydra.launcher.n_jobs, "jobs": jobs},
                   list(master.hydra.searchpath))


def _all_complete(plan: Optional[dict]) -> bool:
    """Whether every job of a remembered plan says it is complete for its config (each job's
    resume checks it in full; one found incomplete then is composed as it starts)."""
    try:
        for j in plan["jobs"]:
            c = records.config_from_dict(j["config"])
            # (a dry run is never remembered: it composes, to list its jobs as planned)
            if (not isinstance(j["label"], str) or not isinstance(j["overrides"], list) or c.force or c.dry_run
                    or not records.says_complete(Path(j["dir"]), c)):
                return False
        return True
    except (ValueError, KeyError, TypeError):  # None, or a plan edited by hand
        return False


def _recalled(overrides: Sequence[str]) -> Optional[_Plan]:
    """The remembered plan of this command line if its inputs are unchanged and every job says it
    is complete for its config (then nothing will run and nothing needs composing); else None."""
    plan = plans.recall(overrides, OUTPUTS_DIR)
    if not _all_complete(plan) or not {"name", "n_jobs"} <= plan.keys():
        return None
    name, n_jobs = plan["name"], plan["n_jobs"]
    print(f"[{name}] {len(plan['jobs'])} jobs validated (unchanged since they ran)", flush=True)
    return _Plan(name, n_jobs, _Launched(plan["jobs"], lambda num, j: functools.partial(
        _start_anew, overrides, j["overrides"], num)))


def _prestart(overrides: Sequence[str]) -> None:
    """Have the pool's fork server start while this sweep is composed (`python -m museum_lab`
    starts it before its imports), unless the sweep last composed to jobs that are all complete
    (say, after a code edit: most likely nothing runs): then none runs meanwhile."""
    if _all_complete(plans.last(overrides, OUTPUTS_DIR)):
        forking.stop_server()
    else:
        forking.prestart()


def _start_anew(overrides: Sequence[str], job: List[str], num: int) -> None:
    """A recalled job found incomplete when it came to run (changed within the last moments):
    compose it after all, and start it as a planned one."""
    with compose.session():
        _start_composed(compose.Sweep(compose.multirun_config(overrides)), job, num)


def run_sweeps(plans: Iterable[_Plan], meanwhile: Optional[Callable[[], None]] = None,
               keep_server: bool = False) -> int:
    """Run planned sweeps on one pool, in order: each is planned in full before its jobs are
    submitted, and the next is planned while they run (`meanwhile`: see `batch.Pool.wait`;
    `keep_server`: see `batch.Pool.close`). Exit code: 1 if a job failed."""
    pool = batch.Pool()
    handlers = logging.getLogger().handlers[:]
    try:
        for plan in plans:
            pool.add(plan.name, plan.jobs, plan.n_jobs)
        return 0 if pool.wait(meanwhile) else 1
    finally:
        pool.close(keep_server)
        if logging.getLogger().handlers != handlers:
            _end_job_logging()


def _end_job_logging() -> None:
    """Close the logging a job's start set up (`_start`, as Hydra's: the console and the job's
    log file), so that what this process does after its sweeps is not logged into the last job's."""
    root = logging.getLogger()
    for handler in root.handlers[:]:
        root.removeHandler(handler)
        handler.close()
    root.setLevel(logging.WARNING)


def _multirun_overrides(argv: Sequence[str]) -> Optional[List[str]]:
    """The overrides of a command line that is `-m` and overrides only, no other Hydra flag."""
    flags = [a for a in argv if a.startswith("-")]
    if not flags or any(f not in ("-m", "--multirun") for f in flags):
        return None
    return [a for a in argv if not a.startswith("-")]


def _pool_plan(overrides: Sequence[str]) -> Optional[_Plan]:
    """The plan of the sweep these overrides ask for, None if it does not compose (Hydra's app
    then raises and reports it alike, whatever it is) or is not `on_pool`."""
    with compose.session():
        try:
            master = compose.multirun_config(overrides)
        except Exception:
            return None
        return _planned(overrides, master) if on_pool(master) else None


def guarded(command: Callable[[], Optional[int]], exiting: bool = False) -> int:
    """Run a command line: every user error and Ctrl-C leaves as one line on stderr and an exit
    code != 0; tracebacks are for bugs, or for everything with HYDRA_FULL_ERROR=1. A launcher's
    worker processes (joblib's, submitit_local's) learn its pid, to die with it (the pool's workers
    and their fork server die with their parents, whenever they were started). `exiting`: the
    process ends with the command (a command line's own process), so once interrupted it ignores
    SIGINT from then on; otherwise (tests, a notebook) Ctrl-C works again after it returns."""
    before = {k: os.environ.get(k) for k in ("HYDRA_FULL_ERROR", batch.COMMAND_PID)}
    full_error = before["HYDRA_FULL_ERROR"] == "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra then raises instead of printing a stack trace itself
    os.environ[batch.COMMAND_PID] = str(os.getpid())
    main_thread = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGINT) if main_thread else None
    try:
        return command() or 0
    except (Exception, KeyboardInterrupt) as e:
        if isinstance(e, KeyboardInterrupt) and main_thread:
            # The command is ending: another SIGINT meanwhile (Ctrl-C pressed again) would
            # interrupt the exit itself, and the process die by SIGINT right after its one line.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        if isinstance(e, KeyboardInterrupt):
            # A KeyboardInterrupt raised inside code exec'd from a string (scipy's and dataclasses'
            # imports are) sets CPython's "unhandled Ctrl-C" flag, and a `python -m` process then
            # ends by SIGINT whatever exit code it chose (3.11). Running any string clears it.
            exec("")
        if not full_error:
            _exit_if_user_error(e)
        raise
    finally:  # as it was, for a caller in the same process (and what it starts later: SIG_IGN is inherited)
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        if not exiting and handler is not None:
            signal.signal(signal.SIGINT, handler)


def cli() -> int:
    """`python -m museum_lab`, its exit code: a plain basic sweep on the default launcher runs on
    the pool, all else (single runs, other launchers and sweepers, --cfg, --help, errors) is
    Hydra's app."""

    def command() -> Optional[int]:
        overrides = _multirun_overrides(sys.argv[1:])
        plan = None if overrides is None else _recalled(overrides)
        if plan is None and overrides is not None:
            _prestart(overrides)
            plan = _pool_plan(overrides)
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
    `batch.Pool.close`; `taken`: see `_user_error`)."""
    if any(a.startswith("-") for a in argv):
        _exit("usage: python -m museum_lab.sweep +experiment=NAME [+experiment=NAME ...] [overrides]")
    shared = [a for a in argv if not a.startswith("+experiment=")]
    experiments = [[a] for a in argv if a.startswith("+experiment=")] or [[]]

    def plans() -> Iterator[_Plan]:
        for experiment in experiments:
            overrides = [*experiment, *shared]
            recalled = _recalled(overrides)
            if recalled is not None:
                yield recalled
                continue
            _prestart(overrides)
            with compose.session():
                master = compose.multirun_config(overrides)  # an error: one line, by guarded
                if not on_pool(master):
                    _exit(f"{' '.join(overrides)}: not a basic sweep on the default launcher; run it with "
                          f"`python -m museum_lab {' '.join(overrides)} -m`")
                plan = _planned(overrides, master, taken)
            yield plan

    return guarded(lambda: run_sweeps(plans(), meanwhile, keep_server), exiting)
