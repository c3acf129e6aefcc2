"""Crash safety and resume: a job killed at any point leaves nothing that looks complete, and
rerunning the same sweep command computes only what is missing.

`records` writes episodes.csv, arrays.npz and then metrics.json, each through a dot-prefixed temp
file (`.metrics.json.XXXX.tmp`) and a rename; a job counts as complete only through
`records.check`, which resume, aggregation, pictures and the sweep summary all ask.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import stat
import time
import warnings
from pathlib import Path
from typing import List

import pandas as pd
import pytest

from museum_lab import app
from museum_lab.config import schema
from museum_lab.engine import kernel
from museum_lab.model import params
from museum_lab.jobs import records, run, tree
from museum_lab.report import aggregate
from museum_lab.jobs.records import ARRAYS_FILE, EPISODES_FILE, SUMMARY_FILE

pytestmark = pytest.mark.xdist_group("test_resume")  # one worker: `tiny` (module scope) is made once

RESULT_FILES = (EPISODES_FILE, ARRAYS_FILE, SUMMARY_FILE)
TEMP_FILE = re.compile(r"^\.(episodes\.csv|arrays\.npz|metrics\.json)\..+\.tmp$")
HYDRA_FILES = {".hydra", "museum_lab.log", records.LOCK_FILE}
KEPT_EPISODES = re.compile(r"^\.episodes-[0-9a-f]{16}$")  # a long job's finished episodes (jobs.run)


def job_dirs(sweep_dir: Path) -> List[Path]:
    """Jobs that started: Hydra writes `.hydra/config.yaml` before calling the task."""
    return sorted(p.parent.parent for p in sweep_dir.glob("*/.hydra/config.yaml"))


def complete(job: Path) -> bool:
    return records.check(job).complete


def console(done, what: str) -> List[str]:
    return [line for line in done.stdout.splitlines() if what in line]


def assert_nothing_half_done_looks_complete(job: Path) -> None:
    """Every file is a job file or a dot-prefixed temp file; a summary, if any, is complete."""
    for p in job.iterdir():
        assert p.name in HYDRA_FILES or p.name in RESULT_FILES or TEMP_FILE.match(p.name) or KEPT_EPISODES.match(p.name), p
    if (job / SUMMARY_FILE).exists():
        assert complete(job), f"{job.name}: metrics.json present but the job is not complete"


# -- a killed write -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny():
    c = schema.MuseumConfig(episodes=2, steps=50, progress=False)
    return c, run.run(c)


def test_run_takes_a_validated_config_not_a_raw_dictconfig(compose_cfg):
    with pytest.raises(TypeError, match="validated MuseumConfig"):
        run.run(compose_cfg("episodes=1", "steps=10"))


@pytest.mark.parametrize("dying", RESULT_FILES)
def test_a_write_killed_after_its_temp_file_leaves_nothing_complete(tmp_path, monkeypatch, tiny, dying):
    c, res = tiny
    atomic_write = records.atomic_write

    def killed_after_temp_file(path, write):
        def write_then_die(tmp):
            write(tmp)
            raise KeyboardInterrupt(f"killed while writing {path.name}")  # a signal, not an error

        atomic_write(path, write_then_die if path.name == dying else write)

    monkeypatch.setattr(records, "atomic_write", killed_after_temp_file)
    with pytest.raises(KeyboardInterrupt):
        records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert not records.check(tmp_path, c).complete
    assert not (tmp_path / dying).exists() and not (tmp_path / SUMMARY_FILE).exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # temp file removed
    # Only the files before the dying one were written, each whole.
    written = RESULT_FILES[:RESULT_FILES.index(dying)]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(written)

    monkeypatch.undo()  # the rerun: clear and write again
    records.clear_results(tmp_path)
    records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert records.check(tmp_path, c).complete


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


def cut(path: Path, n_bytes: int) -> None:
    path.write_bytes(path.read_bytes()[:-n_bytes])


def edit_summary(job: Path, edit) -> None:
    record = json.loads((job / SUMMARY_FILE).read_text())
    edit(record)
    (job / SUMMARY_FILE).write_text(json.dumps(record))


def edit_episodes(job: Path, edit) -> None:
    table = pd.read_csv(job / EPISODES_FILE, dtype={"seed": str})
    edit(table)
    table.to_csv(job / EPISODES_FILE, index=False)


def add_one_to_the_first_p(table: pd.DataFrame) -> None:
    table.loc[0, "P"] += 1.0


# damage -> (what it does to a complete job directory, what the verdict must name)
DAMAGE = {
    "summary missing": (lambda d: (d / SUMMARY_FILE).unlink(), "no metrics.json"),
    "summary cut short": (lambda d: cut(d / SUMMARY_FILE, 40), "corrupted metrics.json"),
    "summary not complete": (lambda d: edit_summary(d, lambda r: r.update(complete=False)), "complete=true"),
    "summary of another config": (
        lambda d: edit_summary(d, lambda r: r.update(config_hash="0000000000000000")), "stale results"),
    "summary mean edited": (lambda d: edit_summary(d, lambda r: r["summary"]["P"].update(mean=9.0)),
                            "episodes.csv disagrees with metrics.json on 'P'"),
    "episode table cut by a few bytes": (lambda d: cut(d / EPISODES_FILE, 3), "episodes.csv is cut off"),
    "episode table missing its last line": (lambda d: (d / EPISODES_FILE).write_text(
        "\n".join((d / EPISODES_FILE).read_text().splitlines()[:-1]) + "\n"), "row count mismatch"),
    "episode value edited": (lambda d: edit_episodes(d, add_one_to_the_first_p),
                             "episodes.csv disagrees with metrics.json on 'P'"),
    "episode table missing": (lambda d: (d / EPISODES_FILE).unlink(), "missing or corrupted episodes.csv"),
    "arrays cut short": (lambda d: cut(d / ARRAYS_FILE, 10), "missing or corrupted arrays.npz"),
    "arrays missing": (lambda d: (d / ARRAYS_FILE).unlink(), "missing or corrupted arrays.npz"),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_damaged_or_foreign_results_do_not_count_as_complete(tmp_path, tiny, damage):
    c, res = tiny
    records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert records.check(tmp_path, c).complete
    spoil, named = DAMAGE[damage]
    spoil(tmp_path)
    status = records.check(tmp_path, c)
    assert not status.complete and named in status.reason, status


# -- a long job keeps its finished episodes --------------------------------------------------------
def test_a_long_job_killed_part_way_keeps_its_finished_episodes_and_a_rerun_takes_them_up(tmp_path, monkeypatch,
                                                                                           capsys):
    c = schema.MuseumConfig(episodes=4, steps=60000, progress=False)  # enough steps to be timed
    whole = run.run(c)
    monkeypatch.setattr(run, "LONG_JOB_S", 0.0)  # so that this one counts as long
    episode = kernel.run_episode
    ran, kill_at = [], [3]

    def counted(p, seed):
        if p.ip[params.I.STEPS] == c.steps:  # not the duration probe
            ran.append(seed)
            if len(ran) in kill_at:
                raise KeyboardInterrupt("killed")
        return episode(p, seed)

    monkeypatch.setattr(kernel, "run_episode", counted)
    with pytest.raises(KeyboardInterrupt):
        run.run(c, job_dir=tmp_path)
    said = capsys.readouterr().out
    assert re.search(r"^\[single\] a long job: about \d+:\d\d:\d\d for 4 episodes of 60,000 steps; finished "
                     r"episodes are kept in ", said, re.M), said
    (kept,) = tmp_path.glob(".episodes-*")
    assert sorted(f.name for f in kept.iterdir()) == ["0.npz", "1.npz"]

    ran.clear()
    kill_at.clear()
    again = run.run(c, job_dir=tmp_path)
    assert f"[single] resuming: 2 of 4 episodes were kept by an interrupted run in {kept}" in capsys.readouterr().out
    assert len(ran) == 2  # only the episodes that were lost
    pd.testing.assert_frame_equal(again.episodes, whole.episodes)
    assert again.summary == whole.summary
    assert all((again.arrays[k] == whole.arrays[k]).all() for k in whole.arrays)

    ran.clear()
    run.run(dataclasses.replace(c, force=True), job_dir=tmp_path)
    assert len(ran) == 4  # force=true takes nothing up
    run.discard_kept(tmp_path)
    assert list(tmp_path.iterdir()) == []


# -- resume through the CLI -----------------------------------------------------------------------
SWEEP = ["-m", "hydra/launcher=basic", "name=resume", "tracker.good_range=0.3,0.4,0.5",
         "episodes=2", "steps=300"]


def first_run(sweep_in_process, sweep, out: Path) -> None:
    """The sweep's first run, on the pool's path in this process (its job folders are the basic
    launcher's byte for byte: tests/app/test_sweeps.py); the reruns under test go through the CLI."""
    sweep_in_process([a for a in sweep if a not in ("-m", "hydra/launcher=basic")], out)


def test_rerun_computes_only_missing_jobs_and_force_recomputes_all(finish_cli, start_cli, sweep_in_process, tmp_path):
    out = tmp_path / "outputs"
    first_run(sweep_in_process, SWEEP, out)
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


# -- one verdict: resume, aggregation, pictures and the sweep summary agree on every damage --------
# One damage per file (each is checked in-process above; a CLI job costs a second or so).
SPOILED = {k: DAMAGE[k] for k in ("summary missing", "summary mean edited", "episode table cut by a few bytes",
                                  "episode table missing its last line", "arrays cut short")}
VERDICT = ["-m", "hydra/launcher=basic", "name=verdict", "episodes=2", "steps=300",
           "seed=" + ",".join(str(s) for s in range(len(SPOILED) + 1))]


def test_every_reader_gives_the_same_verdict_and_resume_recomputes_what_is_not_complete(finish_cli, start_cli,
                                                                                      sweep_in_process, tmp_path):
    out = tmp_path / "outputs"
    first_run(sweep_in_process, VERDICT, out)
    jobs = job_dirs(out / "verdict")
    *damaged, intact = jobs
    tables = {j: (j / EPISODES_FILE).read_bytes() for j in jobs}
    t0 = time.time()
    for job, (spoil, _) in zip(damaged, SPOILED.values()):
        spoil(job)
    verdicts = {j.name: records.check(j).reason for j in damaged}
    assert all(named in verdicts[j.name] for j, (_, named) in zip(damaged, SPOILED.values())), verdicts

    with pytest.warns(aggregate.SkippedJobWarning):
        agg = aggregate.collect(out)
    assert dict(agg.skipped) == {f"verdict/{name}": reason for name, reason in verdicts.items()}
    assert list(agg.jobs["job_dir"]) == [f"verdict/{intact.name}"]
    assert [j.dir for j in tree.complete_jobs(out / "verdict")] == [intact]
    for stamp in (out / "verdict").glob("*/.hydra/overrides.yaml"):
        os.utime(stamp)  # as a rerun's job start does
    assert app.launch.sweep_summary(out / "verdict", t0).startswith(
        f"sweep done: {len(jobs)} jobs, 0 computed, 1 skipped, {len(damaged)} incomplete")

    rerun = finish_cli(start_cli(VERDICT, out))
    assert rerun.returncode == 0, rerun.stderr
    said = dict(re.findall(r"^\[verdict\] (\S+): incomplete \((.*)\), recomputing$", rerun.stdout, re.M))
    assert said == verdicts
    assert [line.split("  [")[0] for line in console(rerun, "complete, skipped")] == \
        [f"[verdict] {intact.name}: complete, skipped"]  # then the sweep's counter
    assert f"sweep done: {len(jobs)} jobs, {len(damaged)} computed, 1 skipped," in rerun.stdout
    with warnings.catch_warnings():
        warnings.simplefilter("error", aggregate.SkippedJobWarning)
        assert len(aggregate.collect(out).jobs) == len(jobs)
    assert {j: (j / EPISODES_FILE).read_bytes() for j in jobs} == tables  # the same numbers again


# -- SIGKILL a real sweep part-way, then rerun it ---------------------------------------------------
KILLED = ["-m", "hydra/launcher=basic", "+experiment=tracking_goodrange", "episodes=3", "steps=2000000"]


@pytest.mark.slow
def test_sigkilled_sweep_leaves_nothing_that_looks_complete_and_rerun_finishes_the_rest(finish_cli, start_cli, tmp_path):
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


# -- SIGTERM to the parent only, as a supervisor's plain `kill <pid>` -----------------------------
def session(pgid: int) -> List[int]:
    """The live (not zombie) processes of a process group."""
    pids = []
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat_file.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(stat_file.parent.name))
    return pids


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="lists processes through /proc")
def test_sigterm_to_the_parent_alone_stops_its_joblib_workers_and_no_job_completes_after(start_cli, tmp_path):
    out = tmp_path / "outputs"
    sweep = out / "tracking_goodrange"
    proc = start_cli(["-m", "+experiment=tracking_goodrange", "episodes=3", "steps=2000000"], out,
                     start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while proc.poll() is None and time.monotonic() < deadline and len(job_dirs(sweep)) < 2:
            time.sleep(0.1)
        time.sleep(1)  # both workers into their first episodes
        assert proc.poll() is None, "the sweep ended before it could be stopped"
        workers = [pid for pid in session(proc.pid) if pid != proc.pid]
        assert len(workers) >= 2, workers
        proc.send_signal(signal.SIGTERM)  # the parent only, not its group
        proc.wait(timeout=60)  # not communicate(): orphaned workers would hold its pipes open
        deadline = time.monotonic() + 10
        while session(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert session(proc.pid) == [], "workers outlived their parent"
        finished = {j for j in job_dirs(sweep) if (j / SUMMARY_FILE).exists()}
        time.sleep(3)
        assert {j for j in job_dirs(sweep) if (j / SUMMARY_FILE).exists()} == finished
        for j in job_dirs(sweep):
            assert_nothing_half_done_looks_complete(j)
    finally:
        for pid in session(proc.pid):  # a failed run must not leave them computing
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.parametrize("sweep", [[], ["-m"]], ids=["job", "pool"])  # -m: in pieces on the pool's workers
def test_a_long_cli_job_killed_after_an_episode_resumes_from_it(start_cli, tmp_path, sweep):
    out = tmp_path / "outputs"
    job = ["name=long", "episodes=4", "steps=150000000", *sweep]  # some 2 min here: over run.LONG_JOB_S on any machine
    first = start_cli(job, out)
    deadline = time.monotonic() + 600
    while first.poll() is None and time.monotonic() < deadline and not list(out.glob("long/*/.episodes-*/0.npz")):
        time.sleep(0.2)
    assert first.poll() is None, "the job ended before it could be killed part-way"
    first.send_signal(signal.SIGKILL)
    said = first.communicate()[0]
    assert re.search(r"^\[long\] a long job: about \d+:\d\d:\d\d for 4 episodes of 150,000,000 steps; finished "
                     r"episodes are kept in ", said, re.M), said
    (job_dir,) = out.glob("long/*/")
    assert not (job_dir / SUMMARY_FILE).exists()
    (kept,) = job_dir.glob(".episodes-*")
    n_kept = len(list(kept.glob("*.npz")))  # on the pool, both workers' first episodes may have finished

    rerun = start_cli(job, out)
    lines = []
    while rerun.poll() is None and time.monotonic() < deadline and not any("resuming" in line for line in lines):
        lines.append(rerun.stdout.readline())
    rerun.send_signal(signal.SIGKILL)
    rerun.communicate()
    assert [line for line in lines if "resuming" in line] == [
        f"[long] resuming: {n_kept} of 4 episodes were kept by an interrupted run in {kept}\n"]
    assert_nothing_half_done_looks_complete(job_dir)
