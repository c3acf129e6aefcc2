"""The processes a command line starts: however the command ends (SIGTERM, a hangup, Ctrl-C, a
SIGKILL that no handler sees), every one of them is gone within 2 s and nothing is written after;
and a worker's death (as by the OOM killer) costs the job whose piece it ran, no other. Processes
are named by their ids, listed from /proc while the command runs."""

from __future__ import annotations

import os
import re
import shutil
import signal
import time
from pathlib import Path
from typing import Dict, List, Tuple

import pytest

from museum_lab.jobs import batch, records, tree

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="lists processes through /proc")

LONG = ["episodes=3", "steps=2000000"]  # jobs still running seconds after the workers start


def _name(how: signal.Signals) -> str:
    return how.name  # a test's id


def _processes() -> Dict[int, Tuple[str, int]]:
    """Every process: pid -> (state, parent pid)."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        out[int(stat.parent.name)] = (fields[0], int(fields[1]))
    return out


def _descendants(pid: int) -> List[Tuple[int, int]]:
    """(pid, depth) of the live processes under `pid`: its children 1, theirs 2, ..."""
    table, found, level, depth = _processes(), [], [pid], 0
    while level:
        depth += 1
        level = [p for p, (state, parent) in table.items() if parent in level and state != "Z"]
        found += [(p, depth) for p in level]
    return found


def _alive(pids) -> List[int]:
    table = _processes()
    return [p for p in pids if p in table and table[p][0] != "Z"]


def _workers_running(proc, timeout: float = 120, depth: int = 2, n: int = 2) -> List[int]:
    """Once the command has `n` processes `depth` generations under it (by default the pool's
    workers, children of its fork server) and they are into their work: every process under it."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if len([p for p, d in _descendants(proc.pid) if d == depth]) >= n:
            break
        time.sleep(0.05)
    time.sleep(0.5)
    assert proc.poll() is None, "the command ended before it could be stopped"
    return [p for p, _ in _descendants(proc.pid)]


def _files(root: Path) -> Dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def _stopped(proc, how: signal.Signals, outputs: Path, **running) -> None:
    """Signal the command alone, as `kill -<how> <pid>` does, once `_workers_running(**running)`:
    it and every process it started are gone within 2 s, nothing is written after, and a job
    with a metrics.json is complete."""
    started = _workers_running(proc, **running)
    assert len(started) >= 4, started  # the resource tracker, the fork server, two workers at least
    proc.send_signal(how)
    t0 = time.monotonic()
    while _alive([proc.pid, *started]) and time.monotonic() - t0 < 2:
        time.sleep(0.05)
    left = _alive([proc.pid, *started])
    try:
        assert left == [], f"alive 2 s after {how.name}: {left}"
        written = _files(outputs)
        time.sleep(1)
        assert _files(outputs) == written, "written after the command died"
        for summary in outputs.rglob(records.SUMMARY_FILE):
            assert records.check(summary.parent).complete, summary.parent
    finally:
        for pid in _alive(started):  # a failing run must not leave them computing
            os.kill(pid, signal.SIGKILL)
    err = proc.communicate(timeout=30)[1]
    assert "Traceback" not in err, err  # nor did any say anything on its way out


def test_sigterm_to_a_sweep_leaves_none_of_its_processes(start_cli, tmp_path):
    proc = start_cli(["-m", "+experiment=tracking_goodrange", *LONG], tmp_path)
    _stopped(proc, signal.SIGTERM, tmp_path)
    assert proc.returncode == -signal.SIGTERM


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGHUP, signal.SIGKILL], ids=_name)
def test_a_hangup_or_sigkill_of_a_sweep_leaves_none_of_its_processes(start_cli, tmp_path, how):
    proc = start_cli(["-m", "+experiment=tracking_goodrange", *LONG], tmp_path)
    _stopped(proc, how, tmp_path)
    assert proc.returncode == -how


@pytest.mark.slow
def test_ctrl_c_of_a_sweep_alone_leaves_none_of_its_processes(start_cli, tmp_path):
    # Python's own Ctrl-C handler, as in a terminal: a suite started in the background has SIGINT ignored
    proc = start_cli(["-m", "+experiment=tracking_goodrange", *LONG], tmp_path,
                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _stopped(proc, signal.SIGINT, tmp_path)
    assert proc.returncode == 130


@pytest.mark.parametrize("how", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow)], ids=_name)
def test_make_figures_stopped_leaves_none_of_its_processes(start_cli, tmp_path, how):
    proc = start_cli(["--episodes", "2", "--steps", "2000000"], tmp_path, module="museum_lab.reproduce")
    _stopped(proc, how, tmp_path)
    assert proc.returncode == -how


@pytest.mark.slow
def test_make_figures_stopped_while_drawing_leaves_none_of_its_processes(start_cli, finish_cli, tmp_path):
    """The figures' processes (forked from the command) and the animation's (forked from one of
    them), once the sweeps are done."""
    quick = ["--episodes", "2", "--steps", "3000"]
    assert finish_cli(start_cli(quick, tmp_path, module="museum_lab.reproduce")).returncode == 0
    shutil.rmtree(tree.figures_dir(tmp_path, 2, 3000))
    proc = start_cli(quick, tmp_path, module="museum_lab.reproduce")
    # The tracker, the fork server kept for the pictures, six of the figures' processes.
    _stopped(proc, signal.SIGTERM, tmp_path, depth=1, n=8)
    assert proc.returncode == -signal.SIGTERM


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL], ids=_name)
def test_make_robustness_stopped_leaves_none_of_its_processes(start_cli, tmp_path, how):
    proc = start_cli(["+experiment=robustness_search", "+experiment=robustness_tracking", *LONG], tmp_path,
                     module="museum_lab.sweep")
    _stopped(proc, how, tmp_path)
    assert proc.returncode == -how


# -- a worker's death --------------------------------------------------------------------------------
def test_a_worker_killed_mid_job_costs_that_job_alone_and_is_replaced(start_cli, finish_cli, tmp_path):
    """As the OOM killer would: SIGKILL of one pool worker fails the job whose piece it ran,
    saying why, and leaves it incomplete; a new worker takes the rest, and every other job
    finishes complete; the exit code says a job failed."""
    proc = start_cli(["-m", "+experiment=tracking_goodrange", "episodes=4", "steps=1500000"], tmp_path)
    _workers_running(proc, timeout=120)
    victim = next(p for p, depth in _descendants(proc.pid) if depth == 2)
    os.kill(victim, signal.SIGKILL)
    done = finish_cli(proc)
    failed = re.findall(r"^\[tracking_goodrange\] (\S+): failed: (.*)$", done.stderr, re.M)
    assert len(failed) == 1 and failed[0][1] == "worker killed by signal 9 (out of memory?)", done.stderr
    assert "BrokenProcessPool" not in done.stderr
    assert "sweep done: 5 jobs, 4 computed, 0 skipped, 1 incomplete" in done.stdout
    assert done.returncode == 1
    jobs = {d.name: d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir()}
    assert len(jobs) == 5
    assert not (jobs[failed[0][0]] / records.SUMMARY_FILE).exists()
    assert all(records.check(d).complete for name, d in jobs.items() if name != failed[0][0])


def _crash(how: int) -> None:
    os.kill(os.getpid(), how)


def _unpicklable():
    return lambda: None


class _Odd(Exception):
    def __init__(self, a, b):  # pickled with its args (a,) only: it does not unpickle
        super().__init__(a)


def _odd():
    raise _Odd(1, 2)


def test_a_dead_workers_call_fails_with_its_cause_and_the_next_call_gets_a_new_worker():
    from museum_lab.jobs import forking

    workers = batch.Pool._pool(1)
    try:
        first = workers.submit(os.getpid).result(timeout=60)
        for how, said in ((signal.SIGKILL, "worker killed by signal 9 (out of memory?)"),
                          (signal.SIGSEGV, "worker killed by signal 11 (Segmentation fault)")):
            with pytest.raises(batch.WorkerDied, match=re.escape(said)):
                workers.submit(_crash, how).result(timeout=60)
        assert workers.submit(os.getpid).result(timeout=60) not in (first, os.getpid())
        with pytest.raises(ZeroDivisionError):  # an error is the call's, not a death
            workers.submit(divmod, 1, 0).result(timeout=60)
        with pytest.raises(RuntimeError, match="an answer that cannot be sent back"):
            workers.submit(_unpicklable).result(timeout=60)
        with pytest.raises(TypeError):  # an answer that cannot be read here
            workers.submit(_odd).result(timeout=60)
        (last,) = workers.pids()
        assert workers.submit(os.getpid).result(timeout=60) == last
    finally:
        workers.shutdown()
        forking.stop_server()
    workers.shutdown()  # again: nothing left to do
    assert workers.pids() == [] and not _alive([last])
    with pytest.raises(RuntimeError, match="shut down"):
        workers.submit(os.getpid)
