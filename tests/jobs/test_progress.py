"""What a command on the pool says as its jobs run (jobs/progress.py): off a terminal one line per
computed job and the counts, on one a bar over all the command's episodes."""

from __future__ import annotations

import functools
import io
import re
import threading

import pytest

from museum_lab import app
from museum_lab.jobs import batch, progress

TWO_JOBS = ["+experiment=tracking_goodrange", "tracker.good_range=0.3,0.35", "episodes=2", "steps=200"]


@pytest.fixture
def on_pool(tmp_path, monkeypatch, InlineExecutor):
    """Run `python -m museum_lab.sweep`'s path on tmp_path in this process: a sweep named `first`
    and the same jobs named `second` (shared, jobs/twins.py)."""
    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))  # (app: its config resolvers)
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))

    def run() -> int:
        return app.launch.run_sweeps([app.launch.pool_plan([*TWO_JOBS, f"name={name}"]) for name in ("first", "second")])

    return run


def test_off_a_terminal_each_computed_job_has_a_line_and_the_rest_are_counted(on_pool, capsys):
    assert on_pool() == 0
    lines = capsys.readouterr().out.splitlines()
    computed = [line for line in lines if " P = " in line]
    assert len(computed) == 2 and all(line.startswith("[first] ") for line in computed), lines
    # Both sweeps' jobs are known from the start; each computed job's twin is shared once it is recorded.
    assert re.search(r" s  \[1/4 jobs, [23]/4 episodes, ETA \d+:\d\d:\d\d\]$", computed[0]), lines
    assert computed[1].endswith(" s  [3/4 jobs, 4/4 episodes]"), lines
    said = "\n".join(lines)
    assert "[first] sweep done: 2 jobs, 2 computed, 0 skipped" in said
    assert "[second] sweep done: 2 jobs, 0 computed, 0 skipped, 2 shared with the same job elsewhere" in said
    assert re.fullmatch(r"4 jobs: 2 computed, 2 shared, 0 skipped, [\d.]+ s", lines[-1]), lines
    assert not [line for line in lines if "results shared" in line], "a shared job is counted, not listed"

    assert on_pool() == 0
    lines = capsys.readouterr().out.splitlines()
    assert [re.sub(r", [\d.]+ s$", "", line) for line in lines] == [
        "[first] 2 jobs validated", "[second] 2 jobs validated",
        "[first] sweep done: 2 jobs, 0 computed, 2 skipped", "[second] sweep done: 2 jobs, 0 computed, 2 skipped",
        "4 jobs: 0 computed, 0 shared, 4 skipped"], "skipped jobs are counted, one line per sweep"


def test_on_a_terminal_one_bar_counts_every_sweeps_episodes_and_jobs(on_pool, monkeypatch):
    """... and leaves no thread behind: the figures stage forks next."""
    threads = threading.active_count()
    out, err = io.StringIO(), io.StringIO()
    terminal = functools.partial(progress.Display, bar=True, lines=False, out=out, err=err)
    monkeypatch.setattr(progress, "Display", terminal)
    assert on_pool() == 0
    bar = err.getvalue()
    assert re.search(r"episodes: 100%.* 4/4 \[[^]]*jobs 4/4\]", bar), bar  # the jobs of both sweeps
    said = out.getvalue()
    assert " P = " not in said and "[second] sweep done: 2 jobs, 0 computed, 0 skipped, 2 shared" in said
    assert said.splitlines()[-1].startswith("4 jobs: 2 computed, 2 shared, 0 skipped"), said
    assert threading.active_count() == threads


def test_the_eta_comes_from_the_episodes_done(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(progress.time, "time", lambda: now[0])
    out = io.StringIO()
    display = progress.Display(bar=False, lines=True, out=out, err=io.StringIO())
    sweep = display.sweep("s", 2)
    display.computing(5)  # a short job first...
    display.computing(15)  # ... then one three times as long
    now[0] = 110.0
    display.advance(5)
    display.finish(sweep, "computed", "[s] short: P = 1")
    # 5 episodes in 10 s: 15 to go take 30 s (the first job's time per job would say 10 s)
    assert out.getvalue() == "[s] short: P = 1  [1/2 jobs, 5/20 episodes, ETA 0:00:30]\n"


class _Pty(io.StringIO):
    """A terminal that reports no size (as a pty nobody sized): no bar can be drawn on it."""

    def isatty(self) -> bool:
        return True


def test_a_terminal_without_columns_gets_the_lines_instead_of_a_bar():
    out, err = _Pty(), _Pty()
    display = progress.Display(out=out, err=err)
    sweep = display.sweep("s", 1)
    display.computing(2)
    display.advance(2)
    display.finish(sweep, "computed", "[s] job: P = 1")
    display.close()
    assert out.getvalue().startswith("[s] job: P = 1  [1/1 jobs, 2/2 episodes]\n") and err.getvalue() == ""
