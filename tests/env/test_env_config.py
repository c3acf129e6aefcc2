"""The environments' configs: the paper's settings composed through conf/ with Hydra overrides,
a job's composed config taken as it is, and what an environment cannot run rejected naming the
key before anything is built."""

from __future__ import annotations

import textwrap

import pytest

import museum_lab.env as menv
from museum_lab.config.schema import Memory, TargetKind
from museum_lab.config.validate import ConfigError

pytestmark = pytest.mark.xdist_group("env")


def test_the_settings_are_the_papers_worlds_with_overrides():
    tracking = menv.setting("tracking")
    assert (tracking.targets.kind, tracking.targets.count, tracking.world.robots, tracking.tracker.name,
            tracking.world.sensor_range) == (TargetKind.random, 9, 3, "conditional", 0.5)
    doors = menv.setting("doors", search_policy="shared", steps=3000, **{"targets.preference": 0.5, "env.max_targets": 2})
    assert (doors.targets.kind, doors.world.robots, doors.search_policy.memory, doors.steps, doors.targets.preference,
            doors.env.max_targets) == (TargetKind.doors, 4, Memory.shared, 3000, 0.5, 2)
    assert menv.setting("doors").search_policy.memory is Memory.none  # Fig. 6's own default


def test_make_env_takes_a_jobs_composed_config(compose_cfg):
    env = menv.make_env(compose_cfg("world=search", "targets=doors", "steps=50"))
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2", "robot_3"] and env.config.steps == 50


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "env_rules.py").write_text(textwrap.dedent("""
        def weight(d, dmin, n_sensing, rule, ratio):
            return 1.0

        def score(f1, f2, tau):
            return f1
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    return "env_rules"


BAD = {  # id -> (setting, overrides, the message's start)
    "unknown setting": ("search", {}, "unknown setting 'search'; the settings are ['tracking', 'doors']"),
    "unknown group option": ("doors", {"search_policy": "bogus"}, "unknown option search_policy/bogus; search_policy has"),
    "not a number": ("doors", {"steps": "many"}, "Error merging override steps=many"),
    "out of range": ("doors", {"env.max_targets": -1}, "env.max_targets: must be >= 0"),
    "trajectory": ("tracking", {"metrics": "trajectory"}, "metrics.trajectory_every: the environments record no "
                   "trajectory (render_mode='rgb_array' draws frames); set it to 0, got 50"),
    "policy plug-in": ("tracking", {"policy": "random"}, "policy.impl: 'museum_lab.policies:random' is not "
                       "supported in museum_lab.env (step()'s actions drive the robots"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_what_an_environment_cannot_run_is_rejected_naming_the_key(case):
    name, overrides, message = BAD[case]
    with pytest.raises((ConfigError, ValueError)) as info:
        menv.make(name, **overrides)
    assert str(info.value).startswith(message), str(info.value)


@pytest.mark.parametrize("key, rule", [("tracker.impl", "weight"), ("search_policy.impl", "score")])
def test_plug_in_rules_are_rejected(plugin, key, rule):
    more = {"search_policy": "local"} if key.startswith("search") else {}
    with pytest.raises(ConfigError, match=rf"^{key}: '{plugin}:{rule}' is not supported in museum_lab.env "
                                          r"\(compiled into a variant of the episode kernel"):
        menv.make("doors", **more, **{key: f"{plugin}:{rule}"})
