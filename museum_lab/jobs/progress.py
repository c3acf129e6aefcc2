"""What a command says while its jobs run, in one place.

On the pool path (`batch.Pool`: every sweep of a command on one pool of workers) a `Display`
covers all the command's sweeps together: on a terminal (stderr) one live tqdm bar over the
episodes of the jobs that are computed, advanced as each piece of episodes comes back, its ETA
from the episodes done, the jobs done out of all in its postfix; the per-job lines are left out
there (a sweep of a hundred jobs would push the bar's context off the screen). Where stdout is
no terminal (a log, CI, `make figures > log`), or no bar can be seen, each computed job gets one
line, its `[experiment]` label first, with the command's `[i/N jobs, E/T episodes, ETA ...]`.
Skipped and shared jobs are counted, not listed: each sweep ends with one line of its counts, the
command with one of all of them. Errors go to stderr at once.

On the Hydra-app path (other launchers: each job in a process of its own, maybe on another
machine) no process sees the others' episodes, so there is no shared bar: each job's line
carries its sweep's `job_counter`, from the jobs done.

`say` is how anything else printed meanwhile keeps clear of the bar.
"""

from __future__ import annotations

import collections
import datetime
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, Optional, TextIO

from tqdm import tqdm

OUTCOMES = ("computed", "skipped", "shared", "running", "failed")


class _Bar(tqdm):
    # No monitor thread: after the sweeps the figures stage forks its drawing processes, and a
    # fork copies no other thread, only the locks it may hold.
    monitor_interval = 0


def say(line: str, err: bool = False) -> None:
    """Print a line on stdout (stderr with `err`) above any live bar."""
    _write(line, sys.stderr if err else sys.stdout)


def _write(line: str, file: TextIO) -> None:
    _Bar.write(line, file=file)
    file.flush()


def _terminal(f: TextIO) -> bool:
    """A terminal a bar can be drawn on: tqdm draws nothing on one that reports no columns (a pty
    nobody sized, as `script` makes)."""
    try:
        return f.isatty() and os.get_terminal_size(f.fileno()).columns > 0
    except (OSError, ValueError):  # no file descriptor (a StringIO), or not a terminal after all
        return False


def _eta(seconds: float) -> str:
    return str(datetime.timedelta(seconds=round(seconds)))


def job_counter(i: int, n: int, elapsed_s: float) -> str:
    """"  [i/N, ETA h:mm:ss]" after the i-th of a sweep's n jobs finished `elapsed_s` after its
    start (the Hydra-app path): the rest take about as long per job as the first i did."""
    if i >= n:
        return f"  [{i}/{n}]"
    return f"  [{i}/{n}, ETA {_eta(elapsed_s / i * (n - i))}]"


def summary_text(computed: int, skipped: int, running: int, failed: int, seconds: float, shared: int = 0) -> str:
    n = computed + skipped + running + failed + shared
    return (f"sweep done: {n} jobs, {computed} computed, {skipped} skipped"
            f"{f', {shared} shared with the same job elsewhere' if shared else ''}"
            f"{f', {running} running elsewhere' if running else ''}"
            f"{f', {failed} incomplete' if failed else ''}, {seconds:.1f} s")


@dataclass
class Sweep:
    name: str
    t0: float
    left: int  # jobs not finished yet
    counts: Dict[str, int] = field(default_factory=lambda: dict.fromkeys(OUTCOMES, 0))


class Display:
    """One command's progress over all its sweeps (see the module's docstring). `bar`: show the
    live bar (default: stderr is a terminal); `lines`: one line per computed job (default: stdout
    is no terminal); `out`/`err`: where lines go (default: stdout/stderr, the bar on `err`)."""

    def __init__(self, bar: Optional[bool] = None, lines: Optional[bool] = None,
                 out: Optional[TextIO] = None, err: Optional[TextIO] = None) -> None:
        self._out, self._err = out or sys.stdout, err or sys.stderr
        self._want_bar = _terminal(self._err) if bar is None else bar
        # Lines wherever the bar is not seen: into a log, or on a terminal when there is no bar.
        self._lines = (not _terminal(self._out) or not self._want_bar) if lines is None else lines
        self._bar: Optional[_Bar] = None
        self._t0 = time.time()
        self._computing_since: Optional[float] = None  # the first job to compute was submitted
        self._sweeps = 0
        self._jobs = self._finished = 0
        self._episodes = self._episodes_done = 0  # of the jobs computed
        self._counts: Dict[str, int] = collections.Counter()

    def say(self, line: str, err: bool = False) -> None:
        _write(line, self._err if err else self._out)

    def sweep(self, name: str, n_jobs: int) -> Sweep:
        """A sweep of `n_jobs` jobs joins the command."""
        self._sweeps += 1
        self._jobs += n_jobs
        self._postfix()
        return Sweep(name, time.time(), n_jobs)

    def computing(self, episodes: int) -> None:
        """A job of `episodes` episodes is submitted to be computed."""
        self._episodes += episodes
        if self._computing_since is None:
            self._computing_since = time.time()
            if self._want_bar:  # smoothing=0: the rate of all episodes so far, as `_counter`'s
                self._bar = _Bar(total=self._episodes, file=self._err, desc="episodes", unit="ep", smoothing=0,
                                 dynamic_ncols=True)
        elif self._bar is not None:
            self._bar.total = self._episodes
        self._postfix()

    def advance(self, episodes: int) -> None:
        """`episodes` of a job came back (one piece)."""
        self._episodes_done += episodes
        if self._bar is not None:
            self._bar.update(episodes)

    def uncomputed(self, episodes: int) -> None:
        """`episodes` will not come back after all (their job failed)."""
        self._episodes -= episodes
        if self._bar is not None:
            self._bar.total = self._episodes
            self._bar.refresh()

    def finish(self, sweep: Sweep, outcome: str, line: Optional[str] = None) -> None:
        """A job of `sweep` ended with `outcome` (one of OUTCOMES); `line` is a computed job's."""
        sweep.counts[outcome] += 1
        sweep.left -= 1
        self._counts[outcome] += 1
        self._finished += 1
        if line is not None and self._lines:
            self.say(f"{line}{self._counter()}")
        self._postfix()
        if not sweep.left:
            self.say(f"[{sweep.name}] {summary_text(**sweep.counts, seconds=time.time() - sweep.t0)}")

    def _counter(self) -> str:
        """"  [i/N jobs, E/T episodes, ETA h:mm:ss]": the command's jobs finished and known, its
        episodes computed and to compute, the rest at the rate of those done so far."""
        text = f"  [{self._finished}/{self._jobs} jobs, {self._episodes_done:,}/{self._episodes:,} episodes"
        if self._episodes_done and self._episodes_done < self._episodes:
            elapsed = time.time() - self._computing_since
            text += f", ETA {_eta(elapsed / self._episodes_done * (self._episodes - self._episodes_done))}"
        return text + "]"

    def close(self) -> None:
        """Close the bar; with several sweeps all done, one line of all their counts."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._sweeps > 1 and self._finished == self._jobs:
            c = self._counts
            elsewhere = "".join(f", {c[k]} {what}" for k, what in (("running", "running elsewhere"),
                                                                   ("failed", "incomplete")) if c[k])
            self.say(f"{self._finished} jobs: {c['computed']} computed, {c['shared']} shared, {c['skipped']} "
                     f"skipped{elsewhere}, {time.time() - self._t0:.1f} s")

    def _postfix(self) -> None:
        if self._bar is not None:
            self._bar.set_postfix_str(f"jobs {self._finished}/{self._jobs}")
