"""Launchers are config only: the same tiny sweep under submitit_local gives byte-identical episode
tables to the default launcher's (the pool's, which writes joblib's) and resumes the same way; the
SLURM launcher config composes against the plugin's schema. (Ray and Optuna need their own venv: tests/report/test_cluster.py, `make test-cluster`.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from museum_lab import app
from museum_lab.config import compose

pytestmark = pytest.mark.xdist_group("test_launchers")  # one worker: `sweeps` (module scope) is made once



def sweep(good_ranges: str = "0.2,0.45", *extra: str) -> list:
    return ["+experiment=tracking_goodrange", "episodes=2", "steps=300", f"tracker.good_range={good_ranges}",
            *extra, "-m"]


def episode_tables(outputs: Path) -> dict:
    return {p.parent.name: p.read_bytes() for p in (outputs / "tracking_goodrange").glob("*/episodes.csv")}


@pytest.fixture(scope="module")
def sweeps(finish_cli, start_cli, sweep_in_process, tmp_path_factory):
    """The sweep under submitit_local on the CLI and, while it runs, on the default launcher's path
    (the pool) in this process: test_sweeps.py checks the pool against joblib's and the basic
    launcher's folders byte for byte."""
    root = tmp_path_factory.mktemp("launchers")
    submitit = start_cli(sweep("0.2,0.45", "hydra/launcher=submitit_local"), root / "submitit")
    sweep_in_process(sweep("0.2,0.45")[:-1], root / "pool")
    return root, {"submitit": finish_cli(submitit)}


def test_submitit_local_matches_joblib(sweeps):
    root, done = sweeps
    for d in done.values():
        assert d.returncode == 0, d.stderr
    joblib, submitit = episode_tables(root / "pool"), episode_tables(root / "submitit")
    assert len(joblib) == 2
    assert submitit == joblib
    assert "sweep done: 2 jobs, 2 computed, 0 skipped" in done["submitit"].stdout


def test_submitit_local_resumes_and_prints_a_summary(finish_cli, start_cli, sweeps):
    root, _ = sweeps
    before = episode_tables(root / "submitit")
    again = finish_cli(start_cli(sweep("0.2,0.45,0.5", "hydra/launcher=submitit_local"), root / "submitit"))
    assert again.returncode == 0, again.stderr
    assert "sweep done: 3 jobs, 1 computed, 2 skipped" in again.stdout
    after = episode_tables(root / "submitit")
    assert {k: after[k] for k in before} == before and len(after) == 3


def test_slurm_launcher_config_composes():
    cfg = compose.compose(["hydra/launcher=slurm", "hydra.launcher.partition=gpu"], hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert launcher.partition == "gpu"
    assert launcher.timeout_min > 0 and launcher.cpus_per_task >= 1 and launcher.array_parallelism >= 1
