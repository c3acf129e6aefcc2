"""museum_lab.env.MuseumVectorEnv: N museums stepped together are N parallel environments reset to
the same seed and episodes and given the same actions, step for step, across an auto-reset
(Gymnasium's NEXT_STEP: the call after a truncation resets, ignoring its actions), on one thread
or two; bad actions fail naming the museum and the robot."""

from __future__ import annotations

import math

import numpy as np
import pytest

import museum_lab.env as menv
from museum_lab.config.schema import METRIC_NAMES
from museum_lab.engine.vector import ActionError

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

N = 3
WORLDS = {"tracking": ("tracking", {"steps": 200}),
          "doors,team": ("doors", {"steps": 300, "targets.stay_mean": 150, "targets.absence_mean": 100,
                                   "search_policy": "shared", "env.memory": "team"})}


def stacked(d: dict, agents) -> np.ndarray:
    return np.stack([d[a] for a in agents])


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("world", list(WORLDS))
def test_n_museums_are_n_parallel_environments_across_an_auto_reset(world, threads):
    name, overrides = WORLDS[world]
    c = menv.setting(name, **overrides)
    vec = menv.MuseumVectorEnv(c, N, threads=threads)
    singles = [menv.make_env(c) for _ in range(N)]
    agents = singles[0].possible_agents
    rng = np.random.default_rng(0)
    limit = vec.setup.action_limit
    obs, infos = vec.reset(seed=9, options={"episode": 4})
    assert obs.shape == (N, len(agents), vec.setup.layout.size) and obs in vec.observation_space
    assert list(infos["episode"]) == [4, 5, 6]
    for k, env in enumerate(singles):
        assert np.array_equal(obs[k], stacked(env.reset(seed=9, options={"episode": 4 + k})[0], agents))
    finished = []
    for call in range(2 * c.steps + 1):
        actions = rng.uniform(-limit, limit, (N, len(agents), 2))
        obs, rewards, terminations, truncations, infos = vec.step(actions)
        assert rewards.shape == terminations.shape == truncations.shape == (N, len(agents)) and not terminations.any()
        if call == c.steps:  # the auto-reset: the next episodes, k + N, start; the actions went nowhere
            assert not truncations.any() and not rewards.any() and list(infos["episode"]) == [7, 8, 9]
            for k, env in enumerate(singles):
                o, i = env.reset(seed=9, options={"episode": 7 + k})
                assert np.array_equal(obs[k], stacked(o, agents)) and infos["team_reward"][k] == i["robot_0"]["team_reward"]
            continue
        for k, env in enumerate(singles):
            o, r, _, t, i = env.step({a: actions[k, j] for j, a in enumerate(agents)})
            assert np.array_equal(obs[k], stacked(o, agents)) and np.array_equal(rewards[k], stacked(r, agents))
            assert infos["team_reward"][k] == i["robot_0"]["team_reward"] and infos["P_term"][k] == i["robot_0"]["P_term"]
            assert list(truncations[k]) == [t[a] for a in agents]
            if "metrics" in i["robot_0"]:
                assert infos["_metrics"][k]
                got = {m: infos["metrics"][m][k] for m in METRIC_NAMES}
                assert all(v == w or (math.isnan(v) and math.isnan(w))
                           for v, w in zip(got.values(), i["robot_0"]["metrics"].values()))
                finished.append((call, k))
            else:
                assert "_metrics" not in infos or not infos["_metrics"][k]
    vec.close()
    assert finished == [(c.steps - 1, k) for k in range(N)] + [(2 * c.steps, k) for k in range(N)]


def test_bad_actions_name_the_museum_and_the_robot():
    vec = menv.MuseumVectorEnv(menv.setting("tracking", steps=50), N, threads=1)
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
        vec.step(np.zeros((N, 3, 2)))
    vec.reset(seed=0)
    with pytest.raises(ActionError, match=r"actions have shape \(3, 2\), expected \(3, 3, 2\)"):
        vec.step(np.zeros((3, 2)))
    bad = np.zeros((N, 3, 2))
    bad[2, 1, 0] = math.nan
    with pytest.raises(ActionError, match=r"museum 2, robot_1: action \[nan, 0.0\] is not in Box\(-9, 9, \(2,\)\)"):
        vec.step(bad)
    for n, threads, key in ((0, 1, "num_envs"), (2, 0, "threads")):
        with pytest.raises(ValueError, match=f"{key} must be an integer >= 1"):
            menv.MuseumVectorEnv(menv.setting("tracking", steps=50), n, threads=threads)
