"""The pool path: a basic sweep on the default launcher (`python -m museum_lab ... -m`, and
`python -m museum_lab.sweep` for several) run on `jobs.batch.Pool` instead of Hydra's launcher:
the same job folders and files, without Hydra composing and setting up every job in a worker.
Each job is composed by `compose.Sweep`, validated and claimed as the sweep is planned (a job at
a time: `check_sweep`), and written at its start as Hydra's launcher and `run_job` write it
(`write_job_files`); a sweep whose jobs are all complete and whose inputs are unchanged is
recalled from its remembered plan (jobs/plans.py) without composing."""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ContextManager, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple, Union

from hydra.errors import ConfigCompositionException
from omegaconf import DictConfig, OmegaConf, open_dict

from ..config import compose
from ..config.schema import MuseumConfig
from ..config.validate import ConfigError, check_launcher, task_config, to_schema
from . import batch, forking, plans, progress, records, run
from .command import fail, or_exit
from .twins import Twins

OUTPUTS_DIR = str(records.outputs_root())  # the outputs root of this process's commands (tests set it)


@dataclass
class SweepJob:
    overrides: List[str]
    composed: DictConfig  # as the launcher composes it, `hydra` node included
    task: Union[Dict[str, Any], DictConfig]  # without it, as the job's config.yaml holds it (`task_config`)
    config: MuseumConfig  # validated
    dir: Path


def _sweep_job(overrides: List[str], cfg: DictConfig) -> SweepJob:
    """A composed job, validated, its policy probed (ConfigError otherwise)."""
    task = task_config(cfg)
    return SweepJob(overrides, cfg, task, run.checked(to_schema(task)),
                    Path(cfg.hydra.sweep.dir) / str(cfg.hydra.sweep.subdir))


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


def check_sweep(master: DictConfig) -> _Checked:
    """A basic sweep's jobs, every one validated and allowed into its folder, before any runs; a
    line on stderr every PLANNING_EVERY_S says how far it has come."""
    check_launcher(master.hydra.launcher)
    checked = _Checked(compose.Sweep(master), plans.Jobs(), {})
    total, say_at = len(checked.sweep.jobs), time.monotonic() + PLANNING_EVERY_S
    for num, job in enumerate(sweep_jobs(checked.sweep)):
        records.claim(job.dir, job.config)
        checked.jobs.append({"dir": str(job.dir), "overrides": job.overrides, "config": records.config_dict(job.config),
                             "label": job_label(job.config, job.composed.hydra.job.override_dirname)})
        if num < KEEP_COMPOSED and not master.dry_run:
            checked.kept[num] = job
        if time.monotonic() >= say_at:
            progress.say(f"[{master.name}] planning: {num + 1:,} of {total:,} jobs", err=True)
            say_at = time.monotonic() + PLANNING_EVERY_S
    progress.say(f"[{master.name}] {len(checked.jobs)} jobs validated")
    return checked


def listed(jobs: Iterable[dict]) -> Iterator[Tuple[Path, MuseumConfig]]:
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
    return progress.summary_text(computed, skipped, running, failed, time.time() - t0)


def makeable(folder: Path) -> None:
    """Exit (1) when something that is no folder stands where `folder` or one above it would be
    (MUSEUM_LAB_OUTPUTS naming a file, say): the run could not make it, so a dry run says so as
    well, and both before anything is composed."""
    for above in (folder, *folder.parents):
        if os.path.isdir(above):
            return
        if os.path.lexists(above):
            fail(f"cannot make {folder}: {above} is not a folder", 1)


def claimed(job_dir: Path, c: MuseumConfig) -> Tuple[Path, MuseumConfig]:
    records.claim(job_dir, c)
    return job_dir, c


def exit_if_dry_run(config: DictConfig, jobs: Optional[Iterable[Tuple[Path, MuseumConfig]]]) -> None:
    """With dry_run=true, list what each validated job would do (as `execute` decides) and exit
    before Hydra makes a single folder."""
    if not config.dry_run:
        return
    list_jobs(config, jobs)
    raise SystemExit(0)


def list_jobs(config: DictConfig, jobs: Optional[Iterable[Tuple[Path, MuseumConfig]]],
              twins: Optional[Twins] = None) -> None:
    """What each validated job would do, as `execute` and the pool decide: the dry run's listing.
    With `twins` (the pool's), a job that would run shares a twin's results as the pool does:
    one complete from before, or one this command (its earlier sweeps too) plans to compute."""
    todo = shared = n = 0
    for n, (job_dir, c) in enumerate(jobs or [], 1):
        status = records.check(job_dir, c)
        runs = c.force or not status.complete
        twin = None
        if runs and twins is not None:
            key = twins.key(c)
            twin = twins.planned.get(key) or (None if c.force else twins.complete(job_dir, c))
            if twin is None:
                twins.planned[key] = job_dir
        shared += twin is not None
        todo += runs and twin is None
        if twin is not None:
            what = f"same as {twins.name(twin)}: would share its results"
        elif c.force:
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
        share = f", {shared} to share with the same job elsewhere" if shared else ""
        print(f"[{config.name}] dry run: {n} jobs, {todo} to compute{share}, {n - todo - shared} to skip. "
              "Nothing was run.", flush=True)


def job_label(c: MuseumConfig, override_dirname: str) -> str:
    """How the console names a job."""
    return f"[{c.name}] {override_dirname or 'default'}"


# -- the pool path: basic sweeps on the default launcher, without Hydra's per-job set-up -----------
POOL_LAUNCHER = "parallel"  # conf/hydra/launcher/parallel.yaml, the default: joblib's settings, our pool


def on_pool(master: DictConfig) -> bool:
    """Whether a sweep (composed by `compose.multirun_config`) runs on the pool: a basic sweep on
    the default launcher that asks for nothing of Hydra's job set-up the pool does not do alike."""
    h = master.hydra
    return ("BasicSweeper" in str(h.sweeper._target_) and h.runtime.choices.get("hydra/launcher") == POOL_LAUNCHER
            and set(h.callbacks or {}) == {"preflight"} and not h.job.chdir and not h.job.env_set
            and not h.job.env_copy)


def write_job_files(job: SweepJob, num: int) -> None:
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
            (out / name).write_text(to_yaml(node, under), encoding="utf-8")


def to_yaml(node, under: Optional[str] = None) -> str:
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
class Plan:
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


def plan_sweep(overrides: Sequence[str], master: DictConfig, taken: Optional[str] = None,
               twins: Optional[Twins] = None) -> Plan:
    """A composed sweep's plan: every job validated and claimed, multirun.yaml written as Hydra's
    basic sweeper writes it, and the plan remembered for the next run of the same command line.
    A dry run lists the jobs instead and plans none: nothing is written, nothing remembered.
    `taken`: see `user_error`; `twins`: the command's, shared by its sweeps' dry runs (`list_jobs`)."""
    makeable(Path(master.hydra.sweep.dir))
    checked = or_exit(lambda: check_sweep(master), taken)
    if master.dry_run:
        list_jobs(master, listed(checked.jobs), twins or Twins(Path(OUTPUTS_DIR)))
        return Plan(master.name, master.hydra.launcher.n_jobs, [])
    sweep_dir = Path(master.hydra.sweep.dir)
    sweep_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(master, sweep_dir / "multirun.yaml")
    _remember(overrides, master, checked.jobs)

    def start(num: int, job: dict) -> Callable[[], None]:
        if num in checked.kept:
            return functools.partial(write_job_files, checked.kept[num], num)
        return functools.partial(_start_composed, checked.sweep, job["overrides"], num)

    every_kept = len(checked.kept) == len(checked.jobs)
    return Plan(master.name, master.hydra.launcher.n_jobs,
                 _Launched(checked.jobs, start, contextlib.nullcontext if every_kept else compose.session))


def _start_composed(sweep: compose.Sweep, overrides: List[str], num: int) -> None:
    """Start a job of the sweep composed anew (it was not kept composed since planning)."""
    write_job_files(_composed(sweep, overrides), num)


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


def recall(overrides: Sequence[str]) -> Optional[Plan]:
    """The remembered plan of this command line if its inputs are unchanged and every job says it
    is complete for its config (then nothing will run and nothing needs composing); else None."""
    plan = plans.recall(overrides, OUTPUTS_DIR)
    if not _all_complete(plan) or not {"name", "n_jobs"} <= plan.keys():
        return None
    name, n_jobs = plan["name"], plan["n_jobs"]
    progress.say(f"[{name}] {len(plan['jobs'])} jobs validated (unchanged since they ran)")
    return Plan(name, n_jobs, _Launched(plan["jobs"], lambda num, j: functools.partial(
        _start_anew, overrides, j["overrides"], num)))


def prestart(overrides: Sequence[str]) -> None:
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


def run_sweeps(plans: Iterable[Plan], meanwhile: Optional[Callable[[], None]] = None,
               keep_server: bool = False) -> int:
    """Run planned sweeps on one pool, in order: each is planned in full before its jobs are
    submitted, and the next is planned while they run (`meanwhile`: see `batch.Pool.wait`;
    `keep_server`: see `batch.Pool.close`). Exit code: 1 if a job failed."""
    pool = batch.Pool(Path(OUTPUTS_DIR))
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
    """Close the logging a job's start set up (`write_job_files`, as Hydra's: the console and the job's
    log file), so that what this process does after its sweeps is not logged into the last job's."""
    root = logging.getLogger()
    for handler in root.handlers[:]:
        root.removeHandler(handler)
        handler.close()
    root.setLevel(logging.WARNING)


def multirun_overrides(argv: Sequence[str]) -> Optional[List[str]]:
    """The overrides of a command line that is `-m` and overrides only, no other Hydra flag."""
    flags = [a for a in argv if a.startswith("-")]
    if not flags or any(f not in ("-m", "--multirun") for f in flags):
        return None
    return [a for a in argv if not a.startswith("-")]


def pool_plan(overrides: Sequence[str]) -> Optional[Plan]:
    """The plan of the sweep these overrides ask for, None if it does not compose (Hydra's app
    then raises and reports it alike, whatever it is) or is not `on_pool`."""
    with compose.session():
        try:
            master = compose.multirun_config(overrides)
        except Exception:
            return None
        return plan_sweep(overrides, master) if on_pool(master) else None


def sweep_plans(argv: Sequence[str], taken: Optional[str] = None) -> Iterator[Plan]:
    """The plans of `python -m museum_lab.sweep +experiment=A +experiment=B ... [overrides]`, one
    after another: each experiment's sweep as `python -m museum_lab +experiment=A [overrides] -m`
    plans it (`taken`: see `command.user_error`)."""
    if any(a.startswith("-") for a in argv):
        fail("usage: python -m museum_lab.sweep +experiment=NAME [+experiment=NAME ...] [overrides]")
    shared = [a for a in argv if not a.startswith("+experiment=")]
    twins = Twins(Path(OUTPUTS_DIR))  # a dry run's: a job shared with an earlier sweep's is listed so
    for experiment in [[a] for a in argv if a.startswith("+experiment=")] or [[]]:
        overrides = [*experiment, *shared]
        recalled = recall(overrides)
        if recalled is not None:
            yield recalled
            continue
        prestart(overrides)
        with compose.session():
            master = compose.multirun_config(overrides)  # an error: one line, by command.guarded
            if not on_pool(master):
                fail(f"{' '.join(overrides)}: not a basic sweep on the default launcher; run it with "
                     f"`python -m museum_lab {' '.join(overrides)} -m`")
            plan = plan_sweep(overrides, master, taken, twins)
        yield plan
