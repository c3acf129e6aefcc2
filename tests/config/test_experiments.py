"""The paper's sweeps: every experiment composes, expands to the expected jobs, and a policy added
as a YAML file is picked up with no code change."""

from __future__ import annotations

import os
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from museum_lab.config import compose, schema
from museum_lab.config.validate import to_schema

EXPERIMENTS = {
    "search_memory": (18, {"search_policy": {"none", "local", "shared"},
                           "targets.preference": {"0.0", "0.1", "0.2", "0.35", "0.5", "0.7"}}),
    "tracking_algorithms": (4, {"tracker": {"pure", "weighted", "conditional", "parker"}}),
    "tracking_goodrange": (5, {"tracker.good_range": {"0.3", "0.35", "0.4", "0.45", "0.5"}}),
    "museum": (27, {"search_policy": {"none", "local", "shared"}, "tracker": {"pure", "weighted", "conditional"},
                    "targets.preference": {"0.0", "0.35", "0.7"}}),
    "evaluate": (6, {"scenario": {"tracking", "doors"},
                     "policy.impl": {f"museum_lab.policies\\:{p}" for p in ("pure", "weighted", "conditional")}}),
}


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_experiment_sweep_expands_to_the_paper_jobs(name):
    n_jobs, values = EXPERIMENTS[name]
    jobs = compose.sweep_jobs([f"+experiment={name}"])
    assert len(jobs) == n_jobs
    for key, expected in values.items():
        seen = {o.split("=", 1)[1] for job in jobs for o in job if o.startswith(key + "=")}
        assert seen == expected, key
    # Each job as the pool composes it (Hydra once per combination of group choices), one in full.
    with compose.session():
        sweep = compose.Sweep(compose.multirun_config([f"+experiment={name}"]))
        assert sweep.jobs == jobs
        configs = [to_schema(sweep.config(job)) for job in jobs]
    assert all(c.name == name for c in configs)
    assert compose.load(jobs[-1]) == configs[-1]


def test_paper_scale_settings_in_experiment_files():
    s = compose.load(["+experiment=search_memory"])
    t = compose.load(["+experiment=tracking_goodrange"])
    assert (s.world.robots, s.world.sensor_range, s.targets.count, s.steps, s.episodes) == (4, 0.8, 8, 30000, 50)
    assert s.targets.kind is schema.TargetKind.doors
    assert (t.world.robots, t.world.sensor_range, t.targets.count, t.steps, t.episodes) == (3, 0.5, 9, 45000, 40)
    assert (t.tracker.ro1, t.tracker.ro2, t.tracker.ro3, t.tracker.rr1, t.tracker.rr2) == (0.1, 0.3, 0.4, 0.2, 0.5)


@pytest.mark.parametrize("scenario, paper", [
    ("tracking", ["+experiment=tracking_algorithms"]),
    ("doors", ["+experiment=museum", "search_policy=shared", "targets.preference=0.35"]),
])
def test_the_evaluate_scenarios_are_the_papers_settings(scenario, paper):
    e, p = compose.load(["+experiment=evaluate", f"scenario={scenario}"]), compose.load(paper)
    for part in ("world", "targets", "search_policy", "tracker", "metrics", "env"):
        assert getattr(e, part) == getattr(p, part), part
    assert (e.episodes, e.steps, e.seed, e.episode_offset) == (p.episodes, p.steps, p.seed, p.episode_offset)
    assert e.policy.name == e.policy.impl == "museum_lab.policies:conditional"


@pytest.mark.xdist_group("conf_tracker")  # on one worker with the tests that list conf/tracker/ (pytest -n)
def test_new_tracker_yaml_is_picked_up_by_a_sweep_without_code_change(tmp_path):
    name = f"test_variant_{uuid.uuid4().hex[:8]}"
    path = Path(compose.CONF_DIR) / "tracker" / f"{name}.yaml"
    path.write_text(f"defaults:\n  - conditional\nname: {name}\nreduction_ratio: 0.5\ngood_range: 0.42\n")
    try:
        env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path))
        out = subprocess.run(
            [sys.executable, "-m", "museum_lab", "+experiment=tracking_algorithms", f"tracker=pure,{name}",
             "episodes=2", "steps=300", "hydra/launcher=basic", "-m"],
            env=env, capture_output=True, text=True, timeout=120)
    finally:
        path.unlink()
    assert out.returncode == 0, out.stderr
    job = tmp_path / "tracking_algorithms" / f"episodes=2,steps=300,tracker={name}"
    assert (job / "metrics.json").exists()
    config = (job / ".hydra" / "config.yaml").read_text()
    assert "reduction_ratio: 0.5" in config and "good_range: 0.42" in config
    assert (tmp_path / "tracking_algorithms" / "episodes=2,steps=300,tracker=pure" / "metrics.json").exists()
