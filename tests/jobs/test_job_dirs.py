"""Job folders on the real CLI: a folder holding another config's complete results is refused
before anything is written, two runs of one job never both compute it, overrides too long for a
file name get a stable short folder name that resume finds again."""

from __future__ import annotations

from pathlib import Path
from typing import Dict

import pytest
import yaml

from museum_lab.config import compose
from museum_lab.jobs import records, run, tree

TINY = ["episodes=1", "steps=300"]


def files(job: Path) -> Dict[str, bytes]:
    return {p.name: p.read_bytes() for p in [job / ".hydra" / "config.yaml", *(job / f for f in records.RESULT_FILES)]}


def test_another_experiment_under_the_same_name_is_refused_naming_the_folder_unless_forced(finish_cli, start_cli, tmp_path):
    out = tmp_path / "outputs"
    job = out / "c" / "episodes=1,steps=300"  # the experiment is not part of the folder name
    first = finish_cli(start_cli(["+experiment=search_memory", "name=c", *TINY], out))
    assert first.returncode == 0, first.stderr
    kept = files(job)

    second = finish_cli(start_cli(["+experiment=tracking_goodrange", "name=c", *TINY], out))
    assert second.returncode == 2, second.stdout + second.stderr
    assert second.stderr.splitlines() == [second.stderr.strip()]  # one line
    assert f"{job} holds the complete results of another config" in second.stderr
    assert "force=true" in second.stderr
    assert files(job) == kept, "refused, yet something in the folder changed"

    forced = finish_cli(start_cli(["+experiment=tracking_goodrange", "name=c", *TINY, "force=true"], out))
    assert forced.returncode == 0, forced.stderr
    tracking = compose.load(["+experiment=tracking_goodrange", "name=c", *TINY])
    assert records.check(job).job.record["config_hash"] == records.config_hash(tracking)


def test_a_sweep_is_refused_before_any_job_starts_when_one_folder_holds_another_config(finish_cli, start_cli, tmp_path):
    out = tmp_path / "outputs"
    sweep = ["-m", "hydra/launcher=basic", "name=c", "seed=0,1", *TINY]
    first = finish_cli(start_cli(sweep, out))
    assert first.returncode == 0, first.stderr
    # Another config's complete results in the folder of job seed=1.
    taken = out / "c" / "episodes=1,seed=1,steps=300"
    other = compose.load(["name=c", "seed=1", *TINY, "world.robots=4"])
    res = run.run(other)
    (taken / ".hydra" / "config.yaml").write_text(yaml.safe_dump(records.config_dict(other)))
    records.write_job(taken, other, res.episodes, res.summary, res.arrays, res.wall_s)
    before = {j: files(j) | {"overrides": (j / ".hydra" / "overrides.yaml").stat().st_mtime_ns}
              for j in (out / "c").iterdir() if j.is_dir()}

    again = finish_cli(start_cli(sweep, out))
    assert again.returncode == 2, again.stdout + again.stderr
    assert f"{taken} holds the complete results of another config" in again.stderr
    after = {j: files(j) | {"overrides": (j / ".hydra" / "overrides.yaml").stat().st_mtime_ns} for j in before}
    assert after == before, "no job may start (Hydra rewrites .hydra/ at job start)"


def test_a_job_another_process_is_running_is_skipped_with_a_message(finish_cli, start_cli, tmp_path):
    out = tmp_path / "outputs"
    job = out / "single" / "episodes=1,steps=300"
    with records.lock(job) as mine:
        assert mine
        busy = finish_cli(start_cli(TINY, out))
    assert busy.returncode == 0, busy.stderr
    assert f"[single] episodes=1,steps=300: already running (another process holds {job / records.LOCK_FILE}), " \
           "skipped" in busy.stdout
    assert not records.has_results(job)

    free = finish_cli(start_cli(TINY, out))
    assert free.returncode == 0, free.stderr
    assert " P = " in free.stdout and records.check(job).complete


@pytest.mark.parametrize("name", ["", "seed=1", "a" * 255])
def test_names_that_fit_are_kept_as_they_are(name):
    assert tree.job_dir_name(name) == (name or "default")


def test_long_names_get_a_stable_readable_prefix_plus_hash_within_the_limit():
    long = "world.obstacles=[" + ",".join(f"[{x}.5,1.5,0.2]" for x in range(40)) + "]"
    other = long.replace("0.2]]", "0.3]]")
    short = tree.job_dir_name(long)
    assert len(short.encode()) <= tree.NAME_MAX and short.startswith("world.obstacles=[[0.5,1.5,0.2],")
    assert tree.job_dir_name(long) == short and tree.job_dir_name(other) != short
    wide = tree.job_dir_name("é" * 200)  # two bytes each: the cut must not split one
    assert len(wide.encode()) <= tree.NAME_MAX and wide.startswith("é" * 100)


def obstacles(radius: float) -> str:
    """A row of 18 small disjoint obstacles: about 270 bytes of override."""
    return "[" + ",".join(f"[{0.3 + 0.25 * i:.2f},2.5,{radius}]" for i in range(18)) + "]"


def test_a_sweep_over_long_overrides_runs_and_resumes(finish_cli, start_cli, tmp_path):
    out = tmp_path / "outputs"
    sweep = ["-m", "hydra/launcher=basic", "name=long", *TINY, f"world.obstacles={obstacles(0.1)},{obstacles(0.12)}"]
    first = finish_cli(start_cli(sweep, out))
    assert first.returncode == 0, first.stdout + first.stderr
    jobs = sorted(d for d in (out / "long").iterdir() if d.is_dir())
    assert len(jobs) == 2 and all(records.check(j).complete for j in jobs)
    assert all(len(j.name.encode()) <= tree.NAME_MAX and "__" in j.name for j in jobs), [j.name for j in jobs]

    again = finish_cli(start_cli(sweep, out))
    assert again.returncode == 0, again.stderr
    assert again.stdout.count("complete, skipped") == 2 and "sweep done: 2 jobs, 0 computed, 2 skipped" in again.stdout
