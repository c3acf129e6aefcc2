"""Plug-in policies: a user's numba function named in YAML replaces a kernel rule."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from museum_lab.config import schema
from museum_lab.jobs import records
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


def test_plugins_from_yaml_and_the_cli_run_compiled_as_the_reference_each_changing_the_robots(tmp_path):
    """A tracker plug-in named by a YAML option on the search path and a search plug-in given as an
    override: the CLI's job runs both compiled and records them, its stored episode is the
    reference's with both bit for bit, and each plug-in changes the robots (the reference without
    it differs), the targets not. One process compiles the variant: a plug-in variant is never
    cached, so each process running one compiles it (~10 s)."""
    conf = tmp_path / "conf" / "tracker"
    conf.mkdir(parents=True)
    (conf / "proportional.yaml").write_text(
        "defaults:\n  - conditional\nname: proportional\nimpl: custom_rules:proportional_weight\n")
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "out"), PYTHONPATH=str(EXAMPLES))
    # config()'s world: doors, memory search and tracking both at work
    out = subprocess.run([sys.executable, "-m", "museum_lab", "name=plugins", "world=search", "targets=doors",
                          "targets.preference=0.4", "targets.absence_mean=100", "search_policy=local",
                          "search_policy.impl=custom_rules:recency_score", "tracker=proportional", "episodes=1",
                          "steps=3000", "metrics.trajectory_every=1", f"hydra.searchpath=[file://{tmp_path / 'conf'}]"],
                         env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    (job,) = (tmp_path / "out" / "plugins").iterdir()
    assert (job / "metrics.json").exists()
    stored_config = (job / ".hydra" / "config.yaml").read_text()
    assert "impl: custom_rules:proportional_weight" in stored_config and "impl: custom_rules:recency_score" in stored_config

    c = records.check(job).job.config
    assert (c.tracker.impl, c.search_policy.impl) == ("custom_rules:proportional_weight", "custom_rules:recency_score")
    seed = params.episode_seed(c.seed, 0)

    def reference_without(*hooks):
        d = copy.deepcopy(c)
        for group in hooks:
            getattr(d, group).impl = None
        return reference.run_episode(params.pack(d), seed)

    both = reference_without()
    with np.load(job / "arrays.npz", allow_pickle=False) as stored:
        for i, name in ((1, "visits"), (2, "memory"), (3, "traj_robots"), (4, "traj_targets")):
            a = stored[name][0] if i < 3 else stored[name]
            assert a.shape == both[i].shape and np.array_equal(a, both[i], equal_nan=True), name
    for hook in ("tracker", "search_policy"):
        without = reference_without(hook)
        assert not np.array_equal(without[3], both[3]), f"the {hook} plug-in made no difference to the robots"
        assert np.array_equal(without[4], both[4]), "targets must not depend on the robots' rules"
