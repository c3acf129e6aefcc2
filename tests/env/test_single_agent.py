"""museum_lab.env.SingleAgentEnv: Gymnasium's environment checker passes, and the learning robot
is the parallel environment's robot with the others on their rules."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import museum_lab.env as menv

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

DOORS = {"steps": 300, "targets.stay_mean": 150, "targets.absence_mean": 100, "search_policy": "shared",
         "env.memory": "team"}


@pytest.mark.parametrize("name, overrides", [("tracking", {"steps": 200}), ("doors", DOORS)], ids=["tracking", "doors"])
def test_gymnasiums_checker_passes(name, overrides):
    """With no warning but two by design: the action is a drive force up to env.action_limit (not
    [-1, 1]), and the environment is made without Gymnasium's registry (no spec). Its passive
    checks (an observation outside its space, a reward not a number) only warn."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(menv.SingleAgentEnv(menv.setting(name, **overrides), agent=1, render_mode="rgb_array"))
    expected = ("we recommend using a symmetric and normalized space", "the environment not having a spec")
    assert [str(w.message) for w in caught if not any(e in str(w.message) for e in expected)] == []


def test_the_learning_robot_acts_among_robots_on_their_rules():
    c = menv.setting("doors", **DOORS)
    single, parallel = menv.SingleAgentEnv(c, agent=2), menv.make_env(c)
    obs, info = single.reset(seed=4)
    assert np.array_equal(obs, parallel.reset(seed=4)[0]["robot_2"]) and info["episode"] == 0
    rng = np.random.default_rng(1)
    truncated, steps = False, 0
    while not truncated:
        action = single.action_space.sample() if rng.random() < 0.5 else rng.uniform(-0.1, 0.1, 2)
        obs, reward, terminated, truncated, info = single.step(action)
        o, r, _, t, i = parallel.step({"robot_2": action})
        assert np.array_equal(obs, o["robot_2"]) and reward == r["robot_2"] and truncated == t["robot_2"]
        assert not terminated and isinstance(reward, float)
        steps += 1
    assert steps == c.steps and info["metrics"].keys() == i["robot_2"]["metrics"].keys()
    assert np.array_equal(list(info["metrics"].values()), list(i["robot_2"]["metrics"].values()), equal_nan=True)
    with pytest.raises(ValueError, match=r"agent must be a robot index in \[0, 3\] \(world.robots=4\), got 4"):
        menv.SingleAgentEnv(c, agent=4)
