"""Aggregation safety: output directories are data, never code. YAML goes through a safe loader, no
reader unpickles anything found there, a directory that cannot be trusted is skipped with a
warning naming it, and reading writes nothing (not in outputs, not in the working directory)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

import museum_lab
from museum_lab.config import schema
from museum_lab.jobs import records, run
from museum_lab.report import aggregate, pictures, trajectory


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


def test_the_package_has_no_unsafe_loader_at_all():
    """A source scan, so a new reader cannot quietly load pickles or run YAML tags."""
    unsafe = re.compile(r"\bpickle\.loads?\(|read_pickle|yaml\.(unsafe_|full_)?load\(|allow_pickle=True"
                        r"|torch\.load|joblib\.load|\beval\(|\bexec\(")
    for src in Path(museum_lab.__file__).parent.rglob("*.py"):  # every layer, not just the top
        text = src.read_text()
        assert not unsafe.search(text), f"{src.name}: {unsafe.search(text).group()}"
        for call in re.findall(r"np\.load\(.*", text):  # one call per line
            assert "allow_pickle=False" in call, f"{src.name}: {call}"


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
