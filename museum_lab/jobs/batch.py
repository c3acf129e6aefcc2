"""Jobs on one pool of worker processes, kept for the whole process, and the resume decision every
path shares.

`resume` is what a job does first, under its lock, on any launcher: skip it (complete for this
config, or run by another process) or clear its old results and run it. `Pool` runs many jobs, of
several sweeps, on the same workers: each job's episodes are cut into pieces (`run.episodes`), so
a sweep of a few long jobs still keeps every worker busy to its end and a short job costs no
process start; the tables are put together (`run.assemble`) and recorded in this process as each
job's last piece comes in. The workers start only when a piece is submitted: a sweep whose jobs
are all complete starts none.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, NamedTuple, Optional, Sequence

from ..config.schema import MuseumConfig
from . import records, run

PIECES_PER_WORKER = 2  # per job: one job alone can occupy every worker, and the last pieces are short


class Verdict(NamedTuple):
    run: bool
    summary: Optional[dict] = None  # a complete job's summary; None when another process runs it


def resume(job_dir: Path, c: MuseumConfig, label: str, mine: bool) -> Verdict:
    """Decide, holding the job's lock if `mine`, whether this job runs, and say so: a job another
    process runs or that is complete for `c` is skipped; one that runs has its old results cleared."""
    if not mine:
        print(f"{label}: already running (another process holds {job_dir / records.LOCK_FILE}), skipped",
              flush=True)
        return Verdict(False)
    if not c.force:
        status = records.check(job_dir, c)
        if status.complete:
            print(f"{label}: complete, skipped", flush=True)
            return Verdict(False, status.job.record["summary"])
        if records.has_results(job_dir):
            print(f"{label}: incomplete ({status.reason}), recomputing", flush=True)
    records.clear_results(job_dir)
    return Verdict(True)


def record(job_dir: Path, res: run.Results, label: str, seconds: float) -> dict:
    """Write a job's results and print its headline."""
    records.write_job(job_dir, res.config, res.episodes, res.summary, res.arrays, res.wall_s)
    print(f"{label}: {res.headline()}  {seconds:.1f} s", flush=True)
    return res.summary


def summary_text(computed: int, skipped: int, running: int, failed: int, seconds: float) -> str:
    n = computed + skipped + running + failed
    return (f"sweep done: {n} jobs, {computed} computed, {skipped} skipped"
            f"{f', {running} running elsewhere' if running else ''}"
            f"{f', {failed} incomplete' if failed else ''}, {seconds:.1f} s")


@dataclass
class Job:
    dir: Path
    config: MuseumConfig  # validated
    label: str  # how the console names it
    start: Callable[[], None]  # once it is known to run, before its episodes: what a launcher writes first


@dataclass
class _Sweep:
    name: str
    t0: float
    left: int  # jobs not finished yet
    counts: Dict[str, int] = field(default_factory=lambda: dict(computed=0, skipped=0, running=0, failed=0))


@dataclass
class _Running:
    job: Job
    sweep: _Sweep
    lock: contextlib.ExitStack  # held until the job is recorded or has failed
    pieces: int
    done: List[run.Episodes] = field(default_factory=list)
    failed: bool = False


def pieces(episodes: int, workers: int) -> List[int]:
    """A job's episode counts per piece: as even as they can be, at most PIECES_PER_WORKER per worker."""
    n = max(1, min(episodes, PIECES_PER_WORKER * workers))
    return [episodes // n + (k < episodes % n) for k in range(n)]


class Pool:
    def __init__(self) -> None:
        self._executor = None
        self._futures: Dict[concurrent.futures.Future, _Running] = {}
        self.failed = 0

    def add(self, name: str, jobs: Sequence[Job], n_jobs: int) -> None:
        """Take each job's lock, decide whether it runs (`resume`) and submit the pieces of those
        that do, without waiting for any; `wait` collects them. `n_jobs` counts workers as joblib
        does (-1: one per CPU)."""
        sweep = _Sweep(name, time.time(), len(jobs))
        for job in jobs:
            lock = contextlib.ExitStack()
            verdict = resume(job.dir, job.config, job.label, lock.enter_context(records.lock(job.dir)))
            if not verdict.run:
                lock.close()
                self._finish(sweep, "skipped" if verdict.summary is not None else "running")
                continue
            from joblib import effective_n_jobs  # here: a sweep with nothing to run never imports joblib

            job.start()
            c = job.config
            workers = effective_n_jobs(n_jobs)
            counts = pieces(c.episodes, workers)
            running = _Running(job, sweep, lock, len(counts))
            self._executor = self._pool(workers)
            first = c.episode_offset
            for count in counts:
                self._futures[self._executor.submit(run.episodes, c, first, count)] = running
                first += count

    def wait(self) -> bool:
        """Record every job as its last piece comes in; True when none failed."""
        while self._futures:
            finished, _ = concurrent.futures.wait(self._futures, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                self._collect(self._futures.pop(future), future)
        return not self.failed

    def close(self) -> None:
        """Stop the workers, if any started. Idle ones are killed: ending them gracefully takes
        ~0.5 s (numba's teardown), and they hold nothing that a kill could lose."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, kill_workers=True)

    @staticmethod
    def _pool(workers: int):
        from joblib.externals.loky import get_reusable_executor

        # One executor per process, started at its first task; a sweep asking for another size resizes it.
        return get_reusable_executor(max_workers=workers)

    def _collect(self, running: _Running, future: concurrent.futures.Future) -> None:
        if running.failed:
            return
        error = future.exception()
        if error is not None:
            running.failed = True
            print(f"{running.job.label}: failed: {type(error).__name__}: {error}", file=sys.stderr, flush=True)
            for other, owner in self._futures.items():
                if owner is running:
                    other.cancel()
            self.failed += 1
            running.lock.close()
            self._finish(running.sweep, "failed")
            return
        running.done.append(future.result())
        if len(running.done) < running.pieces:
            return
        res = run.assemble(running.job.config, running.done)
        record(running.job.dir, res, running.job.label, res.wall_s)
        running.lock.close()
        self._finish(running.sweep, "computed")

    @staticmethod
    def _finish(sweep: _Sweep, outcome: str) -> None:
        sweep.counts[outcome] += 1
        sweep.left -= 1
        if not sweep.left:
            print(f"[{sweep.name}] {summary_text(**sweep.counts, seconds=time.time() - sweep.t0)}", flush=True)
