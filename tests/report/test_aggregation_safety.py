"""Aggregation safety: output directories are data, never code. YAML goes through a safe loader, no
reader unpickles anything found there, a directory that cannot be trusted is skipped with a
warning naming it, reading writes nothing (not in outputs, not in the working directory), and a
hostile file (huge, endless, a bomb, a link to /) costs seconds, not the machine."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

import museum_lab
from museum_lab.config import schema
from museum_lab.jobs import records, run
from museum_lab.report import aggregate, pictures, trajectory

pytestmark = pytest.mark.xdist_group("test_aggregation_safety")  # one worker: `a_job` (module scope) is made once


class Planted:
    """Unpickling this creates the marker file: proof that someone loaded a pickle."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return open, (str(self.marker), "w")


def write_job(job: Path, **metrics) -> schema.MuseumConfig:
    c = schema.MuseumConfig(episodes=2, steps=50, progress=False)
    c.metrics.trajectory_every = metrics.get("trajectory_every", 0)
    res = run.run(c)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump(records.config_dict(c)))
    records.write_job(job, c, res.episodes, res.summary, res.arrays, res.wall_s)
    return c


def tree(root: Path) -> list:
    return sorted((str(p.relative_to(root)), p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*"))


def test_yaml_tags_are_not_executed_and_the_directory_is_skipped_naming_it(tmp_path):
    out, marker = tmp_path / "outputs", tmp_path / "yaml_was_executed"
    write_job(out / "exp" / "good")
    write_job(out / "exp" / "evil")
    (out / "exp" / "evil" / ".hydra" / "config.yaml").write_text(
        f"!!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.warns(aggregate.SkippedJobWarning, match=r"skipped exp/evil: unreadable \.hydra/config\.yaml"):
        agg = aggregate.collect(out)
    assert not marker.exists()
    assert list(agg.jobs["job_dir"]) == ["exp/good"]


def test_no_reader_of_an_output_directory_unpickles_its_arrays(tmp_path):
    out, marker = tmp_path / "outputs", tmp_path / "pickle_was_loaded"
    job = out / "exp" / "job"
    write_job(job, trajectory_every=10)
    planted = np.array([Planted(marker)], dtype=object)
    with open(job / records.ARRAYS_FILE, "wb") as f:  # saving object arrays pickles them
        np.savez(f, visits=planted, memory=planted, traj_robots=planted, traj_targets=planted,
                 traj_memory=planted)
    aggregate.collect(out)  # the tables never need the arrays
    with pytest.raises(ValueError, match="allow_pickle"):
        pictures.memory_vs_visits(job, tmp_path / "figure.png")
    with pytest.raises(ValueError, match="allow_pickle"):
        trajectory.from_job(job)
    assert not marker.exists()


# The one unpickling allowed: config.compose._copy, of bytes the process pickled itself (planning's
# copies of configs, never written anywhere), and only there.
PLANNING_COPY = ("compose.py", "return pickle.loads(pickled)")


def test_the_package_has_no_unsafe_loader_at_all():
    """A source scan, so a new reader cannot quietly load pickles or run YAML tags (`exec("")`, a
    constant that runs nothing, is app.guarded's reset of CPython's Ctrl-C flag)."""
    unsafe = re.compile(r"\bpickle\.loads?\(|read_pickle|yaml\.(unsafe_|full_)?load\(|allow_pickle=True"
                        r"|torch\.load|joblib\.load|\beval\(|\bexec\((?!\"\"\))")
    allowed = 0
    for src in Path(museum_lab.__file__).parent.rglob("*.py"):  # every layer, not just the top
        for line in src.read_text().splitlines():
            if (src.name, line.strip()) == PLANNING_COPY:
                allowed += 1
                continue
            assert not unsafe.search(line), f"{src.name}: {unsafe.search(line).group()}"
        text = src.read_text()
        for call in re.findall(r"np\.load\(.*", text):  # one call per line
            assert "allow_pickle=False" in call, f"{src.name}: {call}"
    assert allowed == 1


def test_collecting_writes_nothing_in_outputs_or_the_working_directory(tmp_path, monkeypatch):
    out, cwd = tmp_path / "outputs", tmp_path / "cwd"
    write_job(out / "exp" / "good")
    write_job(out / "exp" / "partial")
    (out / "exp" / "partial" / records.SUMMARY_FILE).unlink()
    (out / "exp" / "foreign").mkdir()
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    before = tree(out)
    with pytest.warns(aggregate.SkippedJobWarning) as caught:
        agg = aggregate.collect(out)
    assert sorted(str(w.message).split(":")[0] for w in caught) == ["skipped exp/foreign", "skipped exp/partial"]
    assert list(agg.jobs["job_dir"]) == ["exp/good"]
    assert tree(out) == before
    assert os.listdir(cwd) == []


# -- hostile files: reading stays bounded in time and memory ---------------------------------------
BILLION_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 10)}]\n" for i in range(9))


def sparse_episodes(job: Path) -> str:
    with open(job / records.EPISODES_FILE, "r+b") as f:
        f.truncate(10 << 30)  # 10 GB of holes: instant to make, zeros to whoever reads it
    return "exp/job: episodes.csv is 10737418240 bytes, more than the"


def laughing_config(job: Path) -> str:
    (job / ".hydra" / "config.yaml").write_text(BILLION_LAUGHS)  # 10**10 x's once expanded
    return "exp/job: unreadable .hydra/config.yaml (alias *a refused)"


def fifo_summary(job: Path) -> str:
    (job / records.SUMMARY_FILE).unlink()
    os.mkfifo(job / records.SUMMARY_FILE)  # no writer: reading it would wait forever
    return "exp/job: metrics.json is not a regular file"


def episodes_from_dev_zero(job: Path) -> str:
    (job / records.EPISODES_FILE).unlink()
    (job / records.EPISODES_FILE).symlink_to("/dev/zero")  # size 0, endless zeros
    return "exp/job: episodes.csv is a symbolic link out of the job folder"


def zip_bomb(job: Path) -> str:
    with zipfile.ZipFile(job / records.ARRAYS_FILE, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("memory.npy", b"")
        with z.open("visits.npy", "w", force_zip64=True) as member:  # 256 MB of zeros, 250 kB on disk
            for _ in range(256):
                member.write(bytes(1 << 20))
    return "exp/job: arrays.npz unpacks to 268435456 bytes, more than the"


def root_as_experiment(job: Path) -> str:
    shutil.rmtree(job)
    (job.parents[1] / "everything").symlink_to("/")  # walked, it would be the whole file system
    return "skipped everything: a symbolic link to /, outside"


def root_as_job(job: Path) -> str:
    shutil.rmtree(job)
    job.symlink_to("/")
    return "exp/job: foreign directory"


HOSTILE = [sparse_episodes, laughing_config, fifo_summary, episodes_from_dev_zero, zip_bomb, root_as_experiment,
           root_as_job]


@pytest.fixture(scope="module")
def a_job(tmp_path_factory) -> Path:
    job = tmp_path_factory.mktemp("complete") / "job"
    write_job(job)
    return job


def _limit_memory() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # a reader that slurps fails, not the machine


@pytest.mark.parametrize("plant", HOSTILE, ids=[f.__name__ for f in HOSTILE])
def test_a_hostile_file_is_skipped_in_seconds_with_a_warning_naming_it(tmp_path, a_job, plant):
    out = tmp_path / "outputs"
    shutil.copytree(a_job, out / "exp" / "good")
    shutil.copytree(a_job, out / "exp" / "job")
    said = plant(out / "exp" / "job")
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "museum_lab.aggregate", "--outputs", str(out)], capture_output=True,
                          text=True, timeout=120, preexec_fn=_limit_memory)
    assert done.returncode == 0, done.stderr
    assert time.monotonic() - t0 < 60, "bounded, generously: a clean run takes about two seconds"
    assert said in done.stderr
    assert done.stdout.startswith("1 jobs, 2 episodes, ") and "exp/good" in done.stdout
