"""Ray launcher and Optuna sweeper, which need extras kept out of .venv (ray pins cloudpickle<3):
`make test-cluster` builds .venv-cluster with `.[dev,ray,tune]` and runs these. Elsewhere they
skip."""

from __future__ import annotations

import pytest

from museum_lab.report import tune

pytestmark = pytest.mark.cluster

SWEEP = ["+experiment=tracking_goodrange", "episodes=2", "steps=300", "tracker.good_range=0.2,0.45"]


def test_ray_launcher_matches_joblib(finish_cli, start_cli, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_ray_launcher", reason="needs .[ray]: make test-cluster")
    ray = start_cli(SWEEP + ["hydra/launcher=ray", "+hydra.launcher.ray.init.num_cpus=2",
                             "+hydra.launcher.ray.init.include_dashboard=false", "-m"], tmp_path / "ray")
    joblib = start_cli(SWEEP + ["-m"], tmp_path / "joblib")
    for d in (finish_cli(ray), finish_cli(joblib)):
        assert d.returncode == 0, d.stderr
    tables = [{p.parent.name: p.read_bytes() for p in (tmp_path / k / "tracking_goodrange").glob("*/episodes.csv")}
              for k in ("ray", "joblib")]
    assert len(tables[1]) == 2 and tables[0] == tables[1]


def test_optuna_study_persists_resumes_and_reports(finish_cli, start_cli, tmp_path):
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper", reason="needs .[tune]: make test-cluster")
    optuna = pytest.importorskip("optuna")
    args = ["+experiment=tune_goodrange", "episodes=2", "steps=300", "hydra.sweeper.n_trials=4", "-m"]
    for _ in range(2):  # the second run loads the same study and adds its trials
        done = finish_cli(start_cli(args, tmp_path))
        assert done.returncode == 0, done.stderr
    exp = tmp_path / tune.NAME
    study = optuna.load_study(study_name=tune.NAME, storage=f"sqlite:///{exp / 'optuna.db'}")
    values = [t.value for t in study.trials if t.value is not None]
    assert len(values) == 8
    r = tune.report(exp)
    assert r["best"]["mean"] == pytest.approx(study.best_value)
    assert 0.05 <= r["best"]["good_range"] <= 0.5
