"""Crash safety and resume: a job killed at any point leaves nothing that looks complete, and
rerunning the same sweep command computes only what is missing.

`records` writes episodes.csv, arrays.npz and then metrics.json, each through a dot-prefixed temp
file (`.metrics.json.XXXX.tmp`) and a rename; a job counts as complete only through
`records.is_complete` (summary written last, hash of this config, row count).
"""

from __future__ import annotations

import os
import re
import signal
import stat
import time
import warnings
from pathlib import Path
from typing import List

import pytest
from conftest import finish_cli, start_cli

from museum_lab.config import schema
from museum_lab.jobs import records, run
from museum_lab.report import aggregate
from museum_lab.jobs.records import ARRAYS_FILE, EPISODES_FILE, SUMMARY_FILE

RESULT_FILES = (EPISODES_FILE, ARRAYS_FILE, SUMMARY_FILE)
TEMP_FILE = re.compile(r"^\.(episodes\.csv|arrays\.npz|metrics\.json)\..+\.tmp$")
HYDRA_FILES = {".hydra", "museum_lab.log"}


def job_dirs(sweep_dir: Path) -> List[Path]:
    """Jobs that started: Hydra writes `.hydra/config.yaml` before calling the task."""
    return sorted(p.parent.parent for p in sweep_dir.glob("*/.hydra/config.yaml"))


def complete(job: Path) -> bool:
    return records.is_complete(job, records.read_config(job))


def console(done, what: str) -> List[str]:
    return [line for line in done.stdout.splitlines() if what in line]


def assert_nothing_half_done_looks_complete(job: Path) -> None:
    """Every file is a job file or a dot-prefixed temp file; a summary, if any, is complete."""
    for p in job.iterdir():
        assert p.name in HYDRA_FILES or p.name in RESULT_FILES or TEMP_FILE.match(p.name), p
    if (job / SUMMARY_FILE).exists():
        assert complete(job), f"{job.name}: metrics.json present but the job is not complete"


# -- a killed write -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny():
    c = schema.MuseumConfig(episodes=2, steps=50, progress=False)
    return c, run.run(c)


@pytest.mark.parametrize("dying", RESULT_FILES)
def test_a_write_killed_after_its_temp_file_leaves_nothing_complete(tmp_path, monkeypatch, tiny, dying):
    c, res = tiny
    atomic_write = records._atomic_write

    def killed_after_temp_file(path, write):
        def write_then_die(tmp):
            write(tmp)
            raise KeyboardInterrupt(f"killed while writing {path.name}")  # a signal, not an error

        atomic_write(path, write_then_die if path.name == dying else write)

    monkeypatch.setattr(records, "_atomic_write", killed_after_temp_file)
    with pytest.raises(KeyboardInterrupt):
        records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert not records.is_complete(tmp_path, c)
    assert not (tmp_path / dying).exists() and not (tmp_path / SUMMARY_FILE).exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # temp file removed
    # Only the files before the dying one were written, each whole.
    written = RESULT_FILES[:RESULT_FILES.index(dying)]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(written)

    monkeypatch.undo()  # the rerun: clear and write again
    records.clear_results(tmp_path)
    records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert records.is_complete(tmp_path, c)


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077], ids=oct)
def test_result_files_get_the_mode_the_umask_gives_any_new_file(tmp_path, tiny, umask):
    c, res = tiny
    previous = os.umask(umask)
    try:
        records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    finally:
        os.umask(previous)
    assert {name: oct(stat.S_IMODE((tmp_path / name).stat().st_mode)) for name in RESULT_FILES} == \
        {name: oct(0o666 & ~umask) for name in RESULT_FILES}


DAMAGE = {
    "summary cut short": lambda d: (d / SUMMARY_FILE).write_text((d / SUMMARY_FILE).read_text()[:40]),
    "summary not complete": lambda d: (d / SUMMARY_FILE).write_text(
        (d / SUMMARY_FILE).read_text().replace('"complete": true', '"complete": false')),
    "summary of another config": lambda d: (d / SUMMARY_FILE).write_text(
        re.sub(r'"config_hash": "\w+"', '"config_hash": "0000000000000000"', (d / SUMMARY_FILE).read_text())),
    "episode table missing a row": lambda d: (d / EPISODES_FILE).write_text(
        "\n".join((d / EPISODES_FILE).read_text().splitlines()[:-1]) + "\n"),
    "episode table missing": lambda d: (d / EPISODES_FILE).unlink(),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_damaged_or_foreign_results_do_not_count_as_complete(tmp_path, tiny, damage):
    c, res = tiny
    records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert records.is_complete(tmp_path, c)
    DAMAGE[damage](tmp_path)
    assert not records.is_complete(tmp_path, c)


# -- resume through the CLI -----------------------------------------------------------------------
SWEEP = ["-m", "hydra/launcher=basic", "name=resume", "tracker.good_range=0.3,0.4,0.5",
         "episodes=2", "steps=300"]


def test_rerun_computes_only_missing_jobs_and_force_recomputes_all(tmp_path):
    out = tmp_path / "outputs"
    first = finish_cli(start_cli(SWEEP, out))
    assert first.returncode == 0, first.stderr
    jobs = job_dirs(out / "resume")
    assert len(jobs) == 3 and all(complete(j) for j in jobs)
    mtime = {j: (j / SUMMARY_FILE).stat().st_mtime_ns for j in jobs}
    table = {j: (j / EPISODES_FILE).read_text() for j in jobs}

    victim = jobs[1]
    (victim / SUMMARY_FILE).unlink()  # as if killed before its summary was written
    second = finish_cli(start_cli(SWEEP, out))
    assert second.returncode == 0, second.stderr
    skipped = console(second, "complete, skipped")
    assert sorted(line.split()[1].rstrip(":") for line in skipped) == sorted(j.name for j in jobs if j != victim)
    assert [line for line in console(second, " P = ")] and victim.name in console(second, " P = ")[0]
    assert all(complete(j) for j in jobs)
    for j in jobs:
        assert ((j / SUMMARY_FILE).stat().st_mtime_ns == mtime[j]) == (j != victim), j.name
        assert (j / EPISODES_FILE).read_text() == table[j]  # recomputed to the same numbers

    third = finish_cli(start_cli([*SWEEP, "force=true"], out))
    assert third.returncode == 0, third.stderr
    assert console(third, "complete, skipped") == [] and len(console(third, " P = ")) == 3
    assert job_dirs(out / "resume") == jobs  # force is not part of the job's directory name
    for j in jobs:
        assert (j / SUMMARY_FILE).stat().st_mtime_ns > mtime[j]
        assert complete(j) and (j / EPISODES_FILE).read_text() == table[j]


# -- SIGKILL a real sweep part-way, then rerun it ---------------------------------------------------
KILLED = ["-m", "hydra/launcher=basic", "+experiment=tracking_goodrange", "episodes=3", "steps=2000000"]


@pytest.mark.slow
def test_sigkilled_sweep_leaves_nothing_that_looks_complete_and_rerun_finishes_the_rest(tmp_path):
    out = tmp_path / "outputs"
    sweep = out / "tracking_goodrange"
    proc = start_cli(KILLED, out)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        jobs = job_dirs(sweep)
        done = [j for j in jobs if (j / SUMMARY_FILE).exists()]
        if done and len(jobs) > len(done):
            time.sleep(0.5)  # into the next job's episodes
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be killed part-way"
    proc.send_signal(signal.SIGKILL)
    proc.communicate()

    jobs = job_dirs(sweep)
    for j in jobs:
        assert_nothing_half_done_looks_complete(j)
    finished = sorted(j.name for j in jobs if complete(j))
    assert 1 <= len(finished) < 5 and len(jobs) > len(finished)

    rerun = finish_cli(start_cli(KILLED, out))
    assert rerun.returncode == 0, rerun.stderr
    skipped = sorted(line.split()[1].rstrip(":") for line in console(rerun, "complete, skipped"))
    assert skipped == finished  # only the missing jobs ran
    assert len(console(rerun, " P = ")) == 5 - len(finished)
    jobs = job_dirs(sweep)
    assert len(jobs) == 5 and all(complete(j) for j in jobs)
    with warnings.catch_warnings():
        warnings.simplefilter("error", aggregate.SkippedJobWarning)
        agg = aggregate.collect(out)
    assert sorted(agg.jobs["job_dir"]) == sorted(f"tracking_goodrange/{j.name}" for j in jobs)
    assert sorted(agg.jobs["tracker.good_range"]) == [0.30, 0.35, 0.40, 0.45, 0.50]
    assert len(agg.episodes) == 5 * 3
    assert not agg.episodes.duplicated(["job_dir", "episode"]).any()
