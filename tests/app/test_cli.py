"""`python -m museum_lab` end to end: a short run exits 0, prints the headline line and where its
results went, and writes the job directory (per-episode table, arrays, summary last) under
MUSEUM_LAB_OUTPUTS only."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from museum_lab.config.schema import METRIC_NAMES

pytestmark = pytest.mark.xdist_group("test_cli")  # one worker: `short_run` (module scope) is made once


@pytest.fixture(scope="module")
def short_run(finish_cli, start_cli, tmp_path_factory):
    outputs = tmp_path_factory.mktemp("cli_outputs")
    return finish_cli(start_cli(["episodes=2", "steps=500"], outputs)), outputs


def test_short_run_exits_zero_and_prints_the_headline(short_run):
    done, _ = short_run
    assert done.returncode == 0, done.stderr
    assert "P = " in done.stdout and "(n=2)" in done.stdout


def test_short_run_ends_saying_where_its_results_went(short_run):
    done, outputs = short_run
    (job,) = {p.parent for p in outputs.rglob("metrics.json")}
    assert done.stdout.splitlines()[-1] == f"[single] results: {job.relative_to(outputs)}"  # run in `outputs`


def test_short_run_writes_episode_table_arrays_and_summary(short_run):
    done, outputs = short_run
    assert done.returncode == 0, done.stderr
    (job,) = {p.parent for p in outputs.rglob("metrics.json")}
    assert job.relative_to(outputs).parts[0] == "single"  # outputs/<name>/<overrides>

    episodes = pd.read_csv(job / "episodes.csv")
    assert len(episodes) == 2
    assert list(episodes.columns) == ["episode", "seed", *METRIC_NAMES]
    assert episodes["episode"].tolist() == [0, 1]
    assert episodes["P"].between(0, 9).all()

    summary = json.loads((job / "metrics.json").read_text())
    assert summary["complete"] is True and summary["n_episodes"] == 2
    assert summary["summary"]["P"]["n"] == 2
    assert summary["summary"]["P"]["mean"] == pytest.approx(episodes["P"].mean())

    with np.load(job / "arrays.npz", allow_pickle=False) as arrays:
        assert arrays["visits"].shape == (2, 100)
        # visits are target-steps inside the museum: 9 random targets x 500 steps per episode
        assert arrays["visits"].sum(axis=1).tolist() == [9 * 500] * 2
