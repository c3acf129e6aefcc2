"""Jobs on one pool of worker processes, kept for the whole process, and the resume decision every
path shares.

`resume` is what a job does first, under its lock, on any launcher: skip it (complete for this
config, or run by another process) or clear its old results and run it. `Pool` runs many jobs, of
several sweeps, on the same workers: each job's episodes are cut into pieces (`run.piece`), so
a sweep of a few long jobs still keeps every worker busy to its end and a short job costs no
process start; the tables are put together (`run.assemble`) and recorded in this process as each
job's last piece comes in. The workers start only when a piece is submitted: a sweep whose jobs
are all complete starts none. What it says meanwhile is its `progress.Display`'s.

The workers are forked from a fork server (multiprocessing's forkserver) that has the kernel
loaded from the numba cache (`jobs/server.py`): one interpreter start, import and cache load
(~1 s of CPU) for all of them, not one each, and `forking.prestart` starts it while the command
still starts and composes its sweep, on the core that doing so leaves free. A worker that dies
(say, by the OOM killer) costs the job whose piece it ran, no other (`Workers`).
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import os
import signal
import threading
from dataclasses import dataclass, field
from multiprocessing import connection
from pathlib import Path
from typing import Callable, Deque, Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple

from ..config.schema import MuseumConfig
from . import forking, progress, records, run, twins

PIECES_PER_WORKER = 2  # per job: one job alone can occupy every worker, and the last pieces are short
RUNNING_MAX = 256  # jobs submitted at once (each holds its lock and config); a larger sweep's wait their turn
COMMAND_PID = "MUSEUM_LAB_COMMAND_PID"  # set by the command line, inherited by the launcher's worker processes


def stop_with_the_command() -> None:
    """In a worker process of a launcher the command line started (joblib's loky workers,
    submitit_local): die with the command (`forking.die_with`), named by COMMAND_PID, and only in
    its children: not the command itself (basic launcher), nor a process another one started
    (SLURM, Ray). A plain `kill <pid>` of the command would otherwise leave them running, and
    writing jobs, on their own. (This pool's workers and their server die with the command by
    their own parents: `Pool._pool`, jobs/server.py.)"""
    command = os.environ.get(COMMAND_PID)
    if command is not None and os.getppid() == int(command):
        forking.die_with(int(command))


class Verdict(NamedTuple):
    run: bool
    summary: Optional[dict] = None  # a complete job's summary; None when another process runs it


def resume(job_dir: Path, c: MuseumConfig, label: str, mine: bool,
           say: Callable[[str], None] = progress.say) -> Verdict:
    """Decide, holding the job's lock if `mine`, whether this job runs: a job another process
    runs (said) or that is complete for `c` is skipped (the caller's to say or count); one that
    runs has its old results cleared (why, when there were any, said)."""
    if not mine:
        say(f"{label}: already running (another process holds {job_dir / records.LOCK_FILE}), skipped")
        return Verdict(False)
    if not c.force:
        status = records.check(job_dir, c)
        if status.complete:
            return Verdict(False, status.job.record["summary"])
        if status.other_code:
            say(f"{label}: {status.reason}, recomputing")
        elif records.has_results(job_dir):
            say(f"{label}: incomplete ({status.reason}), recomputing")
    records.clear_results(job_dir)
    return Verdict(True)


def record(job_dir: Path, res: run.Results, label: str, seconds: float) -> str:
    """Write a job's results (then drop the episodes it kept); its line: headline and time."""
    records.write_job(job_dir, res.config, res.episodes, res.summary, res.arrays, res.wall_s, res.cpu_s)
    run.discard_kept(job_dir)
    return f"{label}: {res.headline()}  {seconds:.1f} s"


@dataclass
class Job:
    dir: Path
    config: MuseumConfig  # validated
    label: str  # how the console names it
    start: Callable[[], None]  # once it is known to run, before its episodes: what a launcher writes first


@dataclass
class _Waiting:
    """A job whose twin (the same job key) this pool computes: it shares the twin's results."""
    job: Job
    sweep: progress.Sweep
    lock: contextlib.ExitStack  # held until it is filled
    n_jobs: int


@dataclass
class _Running:
    job: Job
    sweep: progress.Sweep
    lock: contextlib.ExitStack  # held until the job is recorded or has failed
    pieces: int
    key: str  # its job key (`twins.Twins.key`)
    done: List[run.Episodes] = field(default_factory=list)
    failed: bool = False
    twins: List[_Waiting] = field(default_factory=list)


def pieces(episodes: int, workers: int) -> List[int]:
    """A job's episode counts per piece: as even as they can be, at most PIECES_PER_WORKER per worker."""
    n = max(1, min(episodes, PIECES_PER_WORKER * workers))
    return [episodes // n + (k < episodes % n) for k in range(n)]


def _compile_first() -> None:
    """With no compiled kernel in the cache, compile it here before any worker starts (two
    processes, each compiling its half once: engine/warm.py) instead of in every worker at once."""
    if not forking.compiled():
        from ..engine.warm import warm

        warm()


def elsewhere(fn: Callable, *args):
    """`fn(*args)` in a process forked from the fork server, where the kernel is loaded already:
    say an episode re-run for a picture, ~0.1 s there against ~1.5 s of numba's import and cache
    load in a process of its own. A server this starts is stopped again after."""
    started = not forking.running()
    with forking.ctrl_c_for_this_process_only():  # the server's children inherit its blocked SIGINT
        executor = Pool._pool(1)
    try:
        with executor:
            return executor.submit(fn, *args).result()
    finally:
        if started:
            forking.stop_server()


class WorkerDied(Exception):
    """The worker process running a call ended before it answered: killed (the OOM killer's
    SIGKILL) or crashed."""

    def __init__(self, exitcode: Optional[int]):
        if exitcode is not None and exitcode < 0:
            number = -exitcode
            why = "out of memory?" if number == signal.SIGKILL else signal.strsignal(number) or "unknown"
            super().__init__(f"worker killed by signal {number} ({why})")
        else:
            super().__init__(f"worker exited with code {exitcode}")


def _work(conn, server: int) -> None:
    """A worker: calls from `conn`, one at a time, each answered (ok, result or exception)."""
    forking.die_with(server)  # a server gone already: its queued calls are the command's to report
    try:
        while True:
            fn, args = conn.recv()
            try:
                answer = (True, fn(*args))
            except Exception as e:  # noqa: BLE001  the caller's to report, with its job
                answer = (False, e)
            try:
                conn.send(answer)
            except OSError:  # the command is gone: below
                raise
            except Exception as e:  # noqa: BLE001  it does not pickle: said as what it is
                conn.send((False, RuntimeError(f"an answer that cannot be sent back: {e!r}")))
    except (EOFError, OSError):  # the command closed its end, or died (before its death kills this one)
        return


class Workers(concurrent.futures.Executor):
    """Up to `n` worker processes forked from the fork server, each running one call at a time:
    `submit` returns a Future, as concurrent.futures' ProcessPoolExecutor does. Unlike it, a worker
    that dies fails only the call it ran (`WorkerDied`, naming the signal), and the next call
    that needs a worker starts another: one worker's death costs one job's piece, not the pool. A
    thread hands the calls out and takes the answers (started at the first call)."""

    def __init__(self, n: int) -> None:
        self._n = n
        self._lock = threading.Lock()
        self._todo: collections.deque = collections.deque()  # (future, fn, args) not handed out yet
        self._workers: Dict = {}  # connection -> (process, its call's future or None when idle)
        self._wake_r, self._wake_w = connection.Pipe(duplex=False)
        self._thread: Optional[threading.Thread] = None
        self._closed = False

    def submit(self, fn: Callable, *args) -> concurrent.futures.Future:
        future: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("the workers are shut down")
            self._todo.append((future, fn, args))
            if self._thread is None:
                self._thread = threading.Thread(target=self._serve, name="museum_lab-workers", daemon=True)
                self._thread.start()
        self._wake_w.send_bytes(b"")
        return future

    def pids(self) -> List[int]:
        with self._lock:
            return [process.pid for process, _ in self._workers.values()]

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Kill the workers (they hold nothing a kill could lose; a graceful end takes ~0.5 s of
        numba's teardown); calls not handed out yet are cancelled."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for future, _, _ in self._todo:
                future.cancel()
            self._todo.clear()
        self._wake_w.send_bytes(b"")
        if self._thread is not None:
            self._thread.join()
        for conn, (process, _) in self._workers.items():
            process.kill()
            process.join()
            conn.close()
        self._workers.clear()
        self._wake_r.close()
        self._wake_w.close()

    def _serve(self) -> None:
        while True:
            with self._lock:
                if self._closed:
                    return
                self._hand_out()
                waiting = [self._wake_r, *self._workers]
            for ready in connection.wait(waiting):
                if ready is self._wake_r:
                    ready.recv_bytes()
                else:
                    self._answered(ready)

    def _answered(self, conn) -> None:
        process, future = self._workers[conn]
        try:
            ok, value = conn.recv()
        except (EOFError, OSError):  # it died
            process.join()
            conn.close()
            with self._lock:
                del self._workers[conn]
            if future is not None:
                future.set_exception(WorkerDied(process.exitcode))
            return
        except Exception as e:  # noqa: BLE001  an answer that does not unpickle here (all of it was read)
            ok, value = False, e
        with self._lock:
            self._workers[conn] = (process, None)
        if ok:
            future.set_result(value)
        else:
            future.set_exception(value)

    def _hand_out(self) -> None:
        """Each call waiting to an idle worker, starting workers up to `n` (under the lock)."""
        while self._todo:
            idle = next((conn for conn, (_, running) in self._workers.items() if running is None), None)
            if idle is None and len(self._workers) >= self._n:
                return
            future, fn, args = self._todo.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            try:
                if idle is None:
                    idle = self._start()
            except Exception as e:  # noqa: BLE001  no worker could start (the fork server): the call's error
                future.set_exception(e)
                continue
            process = self._workers[idle][0]
            self._workers[idle] = (process, future)
            try:
                idle.send((fn, args))
            except OSError:  # it died meanwhile: its end of the pipe says so next
                pass
            except Exception as e:  # noqa: BLE001  the call does not pickle (nothing was sent)
                self._workers[idle] = (process, None)
                future.set_exception(e)

    def _start(self):
        """A new idle worker. The server is the one running now: `Pool._pool` started it, from
        this process's main thread (it dies with the thread that started it)."""
        context, server = forking.server()
        ours, theirs = context.Pipe()
        process = context.Process(target=_work, args=(theirs, server), daemon=True)
        process.start()
        theirs.close()
        self._workers[ours] = (process, None)
        return ours


class Pool:
    def __init__(self, outputs: Optional[Path] = None) -> None:
        self._display = progress.Display()  # the command's: one pool runs all its sweeps
        self._twins = twins.Twins(outputs)  # complete jobs under `outputs` a job may share (None: none)
        self._computing: Dict[str, _Running] = {}  # job key -> the job computing it
        self._recorded: Dict[str, Path] = {}  # job key -> the folder this pool recorded it in
        self._executor = None
        self._workers = 0
        self._retired: list = []  # executors of another size, running the pieces they have until `close`
        self._futures: Dict[concurrent.futures.Future, Tuple[_Running, int]] = {}  # a piece: its job, episodes
        self._waiting: Deque[Tuple[progress.Sweep, Iterator[Job], int]] = collections.deque()  # jobs not taken yet
        self._running = 0  # jobs submitted and not yet recorded or failed
        self.failed = 0

    def add(self, name: str, jobs: Iterable[Job], n_jobs: int) -> None:
        """Queue a sweep's jobs (sized: `len(jobs)` is the sweep's), taken one at a time in order
        (`_take`): each job's lock taken, whether it runs decided (`resume`) and the pieces of
        those that do submitted, without waiting for any, up to RUNNING_MAX jobs submitted at
        once; `wait` collects them and takes the rest as they finish. `n_jobs` counts workers as joblib does (-1: one per CPU)."""
        self._waiting.append((self._display.sweep(name, len(jobs)), iter(jobs), n_jobs))
        self._take()

    def _take(self) -> None:
        while self._waiting and self._running < RUNNING_MAX:
            sweep, jobs, n_jobs = self._waiting[0]
            job = next(jobs, None)
            if job is None:
                self._waiting.popleft()
            else:
                self._launch(sweep, job, n_jobs)

    def _launch(self, sweep: progress.Sweep, job: Job, n_jobs: int) -> None:
        lock = contextlib.ExitStack()
        verdict = resume(job.dir, job.config, job.label, lock.enter_context(records.lock(job.dir)), self._display.say)
        if not verdict.run:
            lock.close()
            self._display.finish(sweep, "skipped" if verdict.summary is not None else "running")
            return
        c = job.config
        key = self._twins.key(c)
        if key in self._computing:  # filled once its twin is recorded
            self._computing[key].twins.append(_Waiting(job, sweep, lock, n_jobs))
            self._running += 1
            return
        # With force=true only what this command computed is taken up, not results from before.
        twin = self._recorded.get(key) or (None if c.force else self._twins.complete(job.dir, c))
        if twin is not None:
            self._share(job, sweep, lock, twin)
            return
        from joblib import effective_n_jobs  # here: a sweep with nothing to run never imports joblib

        job.start()
        workers = effective_n_jobs(n_jobs)
        counts = pieces(c.episodes, workers)
        running = self._computing[key] = _Running(job, sweep, lock, len(counts), key)
        self._display.computing(c.episodes)
        if self._executor is None:
            _compile_first()
        with forking.ctrl_c_for_this_process_only():
            if self._executor is not None and self._workers != workers:
                # Not shut down: that drops its handles on its workers, which `close` kills.
                self._retired.append(self._executor)
                self._executor = None
            if self._executor is None:
                self._executor, self._workers = self._pool(workers), workers
            first = c.episode_offset
            for count in counts:
                self._futures[self._executor.submit(run.piece, c, first, count, job.dir)] = running, count
                first += count
        self._running += 1

    def _share(self, job: Job, sweep: progress.Sweep, lock: contextlib.ExitStack, twin: Path) -> None:
        """Fill `job`'s folder with the results of its complete twin (counted: its sweep's line says how many)."""
        try:
            job.start()
            twins.share(twin, job.dir)
            run.discard_kept(job.dir)
        except OSError as e:
            self._display.say(f"{job.label}: failed: cannot share the results of {self._twins.name(twin)} ({e})",
                             err=True)
            self.failed += 1
            lock.close()
            self._display.finish(sweep, "failed")
            return
        lock.close()
        self._display.finish(sweep, "shared")

    def wait(self, meanwhile: Optional[Callable[[], None]] = None) -> bool:
        """Record every job as its last piece comes in; True when none failed. `meanwhile` runs
        once the workers have work, before the first job is back (e.g. imports of a next stage)."""
        if self._futures:  # while the workers start: the tables need these once the first job is back
            run.load_table_libraries()
            if meanwhile is not None:
                meanwhile()
        while self._futures:
            finished, _ = concurrent.futures.wait(self._futures, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                self._collect(*self._futures.pop(future), future)
            self._take()
        return not self.failed

    def close(self, keep_server: bool = False) -> None:
        """Close the display, stop the workers, if any started, and the fork server unless
        `keep_server` (for what this process does next: `elsewhere`). They are killed (`Workers.shutdown`)."""
        self._display.close()
        for executor in filter(None, [*self._retired, self._executor]):
            executor.shutdown(wait=True, cancel_futures=True)
        if not keep_server:
            forking.stop_server()

    @staticmethod
    def _pool(workers: int) -> Workers:
        # The server is started here, in the caller's (main) thread: Linux kills it when the
        # thread that started it ends. Its workers die with it (`_work`), which they name rather
        # than look up: one forked just before the server was killed would find init as its
        # parent and work on, orphaned.
        forking.server()
        return Workers(workers)

    def _collect(self, running: _Running, episodes: int, future: concurrent.futures.Future) -> None:
        if running.failed:
            return
        error = future.exception()
        if error is not None:
            running.failed = True
            said = error if isinstance(error, WorkerDied) else f"{type(error).__name__}: {error}"
            self._display.say(f"{running.job.label}: failed: {said}", err=True)
            for other, (owner, _) in self._futures.items():
                if owner is running:
                    other.cancel()
            self._display.uncomputed(running.job.config.episodes - sum(len(done.seeds) for done in running.done))
            self.failed += 1
            self._running -= 1
            running.lock.close()
            self._display.finish(running.sweep, "failed")
            del self._computing[running.key]
            for waiting in running.twins:  # each computed after all (the first; the others share it)
                waiting.lock.close()
                self._running -= 1
                self._launch(waiting.sweep, waiting.job, waiting.n_jobs)
            return
        running.done.append(future.result())
        self._display.advance(episodes)
        if len(running.done) < running.pieces:
            return
        res = run.assemble(running.job.config, running.done)
        line = record(running.job.dir, res, running.job.label, res.wall_s)
        self._running -= 1
        running.lock.close()
        self._display.finish(running.sweep, "computed", line)
        del self._computing[running.key]
        self._recorded[running.key] = running.job.dir
        for waiting in running.twins:
            self._running -= 1
            self._share(waiting.job, waiting.sweep, waiting.lock, running.job.dir)
