"""Plug-in policies: a user's numba function named in YAML replaces a kernel rule."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from museum_lab.config import schema
from museum_lab.jobs import records
from museum_lab.engine import kernel
from museum_lab.model import params, reference
from museum_lab.config.validate import ConfigError, validate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(autouse=True)
def examples_importable(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))


def config(**changes) -> schema.MuseumConfig:
    c = schema.MuseumConfig(steps=3000, episodes=1, progress=False)
    c.world.robots, c.world.sensor_range = 4, 0.8
    c.targets.kind, c.targets.count, c.targets.preference = schema.TargetKind.doors, 8, 0.4
    c.targets.absence_mean = 100.0
    c.search_policy.memory = schema.Memory.local
    for key, value in changes.items():
        group, field = key.split("__")
        setattr(getattr(c, group), field, value)
    return c


# The tracker hook's compiled variant is checked against the reference on the CLI's job below: a
# plug-in variant is never cached, so each process running one compiles it (~10 s), and that test's
# CLI process has to anyway.
@pytest.mark.parametrize("hook", ["search_policy__impl"])
def test_plugin_changes_the_result_and_kernel_matches_reference(hook):
    spec = {"tracker__impl": "custom_rules:proportional_weight",
            "search_policy__impl": "custom_rules:recency_score"}[hook]
    c = config(**{hook: spec}, metrics__trajectory_every=1)
    p = params.pack(c)
    seed = params.episode_seed(0, 0)
    k, r = kernel.run_episode(p, seed), reference.run_episode(p, seed)
    for a, b in zip(k, r):
        assert np.array_equal(a, b, equal_nan=True)
    builtin = kernel.run_episode(params.pack(config(metrics__trajectory_every=1)), seed)
    assert not np.array_equal(builtin[3], k[3]), "the plug-in rule made no difference to the robots"
    assert np.array_equal(builtin[4], k[4]), "targets must not depend on the robots' rule"


@pytest.mark.parametrize("spec, message", [
    ("custom_rules:no_such_rule", "cannot load plug-in"),
    ("no_such_module:rule", "cannot load plug-in"),
    ("custom_rules", "module:function"),
])
def test_bad_plugin_is_rejected_naming_the_key(spec, message):
    with pytest.raises(ConfigError, match=rf"tracker.impl: .*{message}"):
        validate(config(tracker__impl=spec))


def test_score_plugin_needs_local_memory():
    with pytest.raises(ConfigError, match="search_policy.impl: .*memory=local"):
        validate(config(search_policy__impl="custom_rules:recency_score", search_policy__memory=schema.Memory.shared))


def test_plugin_selected_from_a_yaml_file_on_the_cli(tmp_path):
    """The YAML option names the tracker plug-in; the CLI's job runs it compiled, recording it, and
    its stored episode is the reference's with the plug-in bit for bit: robots changed by it,
    targets not."""
    conf = tmp_path / "conf" / "tracker"
    conf.mkdir(parents=True)
    (conf / "proportional.yaml").write_text(
        "defaults:\n  - conditional\nname: proportional\nimpl: custom_rules:proportional_weight\n")
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "out"), PYTHONPATH=str(EXAMPLES))
    out = subprocess.run([sys.executable, "-m", "museum_lab", "tracker=proportional", "episodes=1", "steps=3000",
                          "world.robots=4", "world.sensor_range=0.8", "metrics.trajectory_every=1", f"hydra.searchpath=[file://{tmp_path / 'conf'}]"],
                         env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    job = tmp_path / "out" / "single" / ("episodes=1,metrics.trajectory_every=1,steps=3000,tracker=proportional,"
                                         "world.robots=4,world.sensor_range=0.8")
    assert (job / "metrics.json").exists()
    assert "impl: custom_rules:proportional_weight" in (job / ".hydra" / "config.yaml").read_text()

    c = records.check(job).job.config
    assert c.tracker.impl == "custom_rules:proportional_weight"
    seed = params.episode_seed(c.seed, 0)
    ref = reference.run_episode(params.pack(c), seed)
    with np.load(job / "arrays.npz", allow_pickle=False) as stored:
        assert np.array_equal(stored["visits"][0], ref[1])
        for i, name in ((3, "traj_robots"), (4, "traj_targets")):
            assert stored[name].shape == ref[i].shape and np.array_equal(stored[name], ref[i], equal_nan=True), name
        c.tracker.impl = None
        builtin = kernel.run_episode(params.pack(c), seed)
        assert not np.array_equal(builtin[3], stored["traj_robots"]), "the plug-in rule made no difference to the robots"
        assert np.array_equal(builtin[4], stored["traj_targets"]), "targets must not depend on the robots' rule"
