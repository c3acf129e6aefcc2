"""The processes a command line starts: however the command ends (SIGTERM, a hangup, Ctrl-C, a
SIGKILL that no handler sees), every one of them is gone within 2 s and nothing is written after;
and a worker's death (as by the OOM killer) costs the job whose piece it ran, no other. Processes
are named by their ids, listed from /proc while the command runs."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path
from typing import Dict, List, Tuple

import pytest

from museum_lab.jobs import batch, records

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="lists processes through /proc")

LONG = ["episodes=3", "steps=2000000"]  # jobs still running seconds after the workers start
NAME = lambda how: how.name  # noqa: E731  a test's id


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


def _workers_running(proc, timeout: float = 120) -> List[int]:
    """Once the command has two processes of its own working for it (the pool's workers,
    children of its fork server) and they are into their pieces: every process under it."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if len([p for p, depth in _descendants(proc.pid) if depth >= 2]) >= 2:
            break
        time.sleep(0.05)
    time.sleep(0.5)
    assert proc.poll() is None, "the command ended before it could be stopped"
    return [p for p, _ in _descendants(proc.pid)]


def _files(root: Path) -> Dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


def _stopped(proc, how: signal.Signals, outputs: Path) -> None:
    """Signal the command alone, as `kill -<how> <pid>` does: it and every process it started are
    gone within 2 s, nothing is written after, and a job with a metrics.json is complete."""
    started = _workers_running(proc)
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
    proc.communicate(timeout=30)


def test_sigterm_to_a_sweep_leaves_none_of_its_processes(start_cli, tmp_path):
    proc = start_cli(["-m", "+experiment=tracking_goodrange", *LONG], tmp_path)
    _stopped(proc, signal.SIGTERM, tmp_path)
    assert proc.returncode == -signal.SIGTERM


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGHUP, signal.SIGKILL], ids=NAME)
def test_a_hangup_or_sigkill_of_a_sweep_leaves_none_of_its_processes(start_cli, tmp_path, how):
    proc = start_cli(["-m", "+experiment=tracking_goodrange", *LONG], tmp_path)
    _stopped(proc, how, tmp_path)
    assert proc.returncode == -how


@pytest.mark.slow
def test_ctrl_c_of_a_sweep_alone_leaves_none_of_its_processes(start_cli, tmp_path):
    proc = start_cli(["-m", "+experiment=tracking_goodrange", *LONG], tmp_path,
                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler))
    _stopped(proc, signal.SIGINT, tmp_path)
    assert proc.returncode == 130


@pytest.mark.parametrize("how", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow)], ids=NAME)
def test_make_figures_stopped_leaves_none_of_its_processes(start_cli, tmp_path, how):
    proc = start_cli(["--episodes", "2", "--steps", "2000000"], tmp_path, module="museum_lab.reproduce")
    _stopped(proc, how, tmp_path)
    assert proc.returncode == -how


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL], ids=NAME)
def test_make_robustness_stopped_leaves_none_of_its_processes(start_cli, tmp_path, how):
    proc = start_cli(["+experiment=robustness_search", "+experiment=robustness_tracking", *LONG], tmp_path,
                     module="museum_lab.sweep")
    _stopped(proc, how, tmp_path)
    assert proc.returncode == -how
