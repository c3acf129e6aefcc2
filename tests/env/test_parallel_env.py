"""museum_lab.env.MuseumParallelEnv: PettingZoo's API and seed tests in the tracking and the door
world, with and without memory in the observation; an episode stepped with no actions is the
job's episode (metrics exactly), and robots given the action their rule would take change
nothing; rewards count what the observations list; bad input fails naming the agent and space;
`render()` draws the museum."""

from __future__ import annotations

import functools
import math
import re

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import museum_lab.env as menv
from museum_lab.config.schema import METRIC_NAMES
from museum_lab.engine.observe import SELF, TARGET
from museum_lab.engine.vector import ActionError
from museum_lab.jobs import run
from museum_lab.model.rules import goal_pull

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

# id -> (setting, overrides): the Fig. 4 world, and the Fig. 6 door world (its visitors coming and
# going within a short episode) observing no memory, the robot's own F (local memory) and the
# team's G (shared memory)
DOORS = {"steps": 600, "targets.stay_mean": 150, "targets.absence_mean": 100}
WORLDS = {
    "tracking": ("tracking", {"steps": 300}),
    "doors": ("doors", DOORS),
    "doors,own": ("doors", {**DOORS, "search_policy": "local", "env.memory": "own"}),
    "doors,team": ("doors", {**DOORS, "search_policy": "shared", "env.memory": "team"}),
}


@functools.lru_cache(maxsize=None)
def config(world: str, **more):
    name, overrides = WORLDS[world]
    return menv.setting(name, **{**overrides, **more})


def episode(env, seed, k, act=lambda obs: {}):
    """Episode k of master seed `seed`, each step's actions act(observations): the reset's infos
    and every step's (rewards, infos), and the last observations."""
    obs, first = env.reset(seed=seed, options={"episode": k})
    steps = []
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(act(obs))
        assert not any(terminations.values())
        steps.append((rewards, infos, truncations))
    return first, steps


@pytest.mark.parametrize("world", list(WORLDS))
def test_the_pettingzoo_api_holds_and_observations_lie_in_their_space(world):
    env = menv.make_env(config(world))
    parallel_api_test(env, num_cycles=1000)
    assert not env.agents  # the episode ran to its truncation
    space = env.observation_space("robot_0")
    obs, _ = env.reset(seed=1)
    seen = 0
    while env.agents:
        assert all(o in space for o in obs.values())
        seen += sum(int(o[TARGET.PRESENT + len(SELF)]) for o in obs.values())
        obs, *_ = env.step({"robot_0": env.action_space("robot_0").sample()})  # the others on their rules
    assert seen > 0, "no robot ever listed a target: the bounds of the target rows went unchecked"


@pytest.mark.parametrize("world", list(WORLDS))
def test_the_pettingzoo_seed_test_holds(world):
    # Its comparison has no NaN equality and an episode's metrics hold NaN where nothing was
    # counted (ss_exit without exits): it stops one step short of the truncation, whose metrics
    # the job equality below compares.
    c = config(world)
    parallel_seed_test(lambda: menv.make_env(c), num_cycles=(c.steps - 1) // c.world.robots)


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a.values(), b.values()))


@pytest.mark.parametrize("world", ["tracking", "doors,team"])
def test_stepping_with_no_actions_is_the_jobs_episode(world):
    """Episodes 2 and 3 of master seed 5, as a job with seed=5 runs them; P is the mean of the
    reset's and every step's but the last team count."""
    c = config(world, seed=5)
    job = run.episodes(c, 2, 2).metrics
    env = menv.make_env(c)
    P = []
    for k in (2, 3):
        first, steps = episode(env, 5, k)
        assert len(steps) == c.steps and first["robot_0"]["episode"] == k == env.episode
        metrics = steps[-1][1]["robot_1"]["metrics"]
        assert list(metrics) == list(METRIC_NAMES)
        assert _same(metrics, dict(zip(METRIC_NAMES, job[k - 2].tolist()))), k
        counts = [first["robot_0"]["P_term"]] + [infos["robot_0"]["P_term"] for _, infos, _ in steps[:-1]]
        assert sum(counts) / c.steps == metrics["P"]
        P.append(metrics["P"])
        assert all(all(t.values()) == (i == c.steps - 1) for i, (_, _, t) in enumerate(steps))
    assert P[0] != P[1] and max(P) > 0, "the episode index went unused, or nothing was seen"


def test_robots_given_the_action_their_rule_takes_run_the_jobs_episode():
    """A robot sensing nothing is pulled towards its search goal (model/rules.py goal_pull), which
    its observation gives: that pull as its action, and no action when it senses a target, is the
    job's episode; another action is not."""
    c = config("doors", seed=5)
    job = dict(zip(METRIC_NAMES, run.episodes(c, 0, 1).metrics[0].tolist()))
    given = []

    def rule(pull):
        def act(obs):
            out = {a: pull(o) for a, o in obs.items() if o[len(SELF) + TARGET.PRESENT] == 0.0}
            given.append(len(out))
            return out
        return act

    env = menv.make_env(c)
    _, steps = episode(env, 5, 0, rule(lambda o: goal_pull(o[SELF.GOAL_DX], o[SELF.GOAL_DY], 0.0, 0.0)))
    assert _same(steps[-1][1]["robot_0"]["metrics"], job)
    assert sum(given) > c.steps, "hardly any robot was given an action"
    _, steps = episode(env, 5, 0, rule(lambda o: np.zeros(2)))
    assert not _same(steps[-1][1]["robot_0"]["metrics"], job)


@pytest.mark.parametrize("reward", ["observed", "A"])
def test_rewards_count_the_targets_the_observations_list(reward):
    c = config("doors,team", **{"env.reward": reward})
    scale = 1.0 if reward == "observed" else 1.0 / c.targets.count
    env = menv.make_env(c)
    first = env.reset(seed=3)[1]
    lay = env.setup.layout
    rewarded = 0.0
    while env.agents:
        obs, rewards, _, _, infos = env.step({})
        assert all(infos[a].keys() - {"metrics"} == first[a].keys() for a in infos)  # as TorchRL needs them
        listed = {a: lay.target_rows(o)[lay.target_rows(o)[:, TARGET.PRESENT] == 1.0] for a, o in obs.items()}
        for a, rows in listed.items():
            assert rewards[a] == len(rows) * scale
            assert infos[a]["tracking"] == (obs[a][SELF.TRACKING] == 1.0)
        team = {int(j) for rows in listed.values() for j in rows[:, TARGET.INDEX]}
        assert infos["robot_0"]["team_reward"] == len(team) * scale and infos["robot_0"]["P_term"] == len(team)
        rewarded += sum(rewards.values())
    assert rewarded > 0


def test_bad_input_fails_naming_the_agent_and_the_space():
    env = menv.make_env(config("tracking"))
    box = "Box(-9, 9, (2,))"  # targets.count: the default limit
    with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
        env.step({})
    env.reset(seed=0)
    cases = {
        "shape": ({"robot_0": [1.0, 2.0, 3.0]}, r"robot_0: action has shape \(3,\), expected \(2,\).*Box\(-9.0, 9.0, \(2,\)"),
        "nan": ({"robot_0": [0.0, 0.0], "robot_1": [math.nan, 0.0]}, r"robot_1: action \[nan, 0.0\] is not in " + re.escape(box)),
        "inf": ({"robot_2": [0.0, -math.inf]}, r"robot_2: action \[0.0, -inf\] is not in " + re.escape(box)),
        "out of bounds": ({"robot_1": [9.5, 0.0]}, r"robot_1: action \[9.5, 0.0\] is not in " + re.escape(box)),
        "not numbers": ({"robot_0": "left"}, r"robot_0: action 'left' is not a drive force \(fx, fy\) of numbers"),
        "unknown agent": ({"robot_3": [0.0, 0.0]}, r"unknown agent 'robot_3' in actions; the agents are \['robot_0'"),
    }
    for case, (actions, message) in cases.items():
        with pytest.raises(ActionError, match=message):
            env.step(actions)
    with pytest.raises(TypeError, match="actions must be a dict agent -> drive force"):
        env.step([[0.0, 0.0]] * 3)
    assert env.step({})[0]  # nothing above stepped the museum: it still runs
    with pytest.raises(KeyError, match=r"unknown agent 'robot_7'; the agents are"):
        env.observation_space("robot_7")
    for seed, options, key in ((-1, None, "seed"), (1.5, None, "seed"), (0, {"episode": -2}, r"options\['episode'\]")):
        with pytest.raises(ValueError, match=rf"reset: {key} must be an integer >= 0, got"):
            env.reset(seed=seed, options=options)
    env.reset(seed=0)
    while env.agents:
        env.step({})
    with pytest.raises(RuntimeError, match=r"step\(\) after the episode ended \(truncated at step 300\): "
                                           r"call reset\(\) first"):
        env.step({})
    with pytest.raises(ValueError, match=r"render_mode: 'human' is not one of \['rgb_array'\] or None"):
        menv.make_env(config("tracking"), render_mode="human")


def test_a_reset_without_a_seed_starts_the_next_episode_of_the_seed_in_use():
    env, other = menv.make_env(config("tracking")), menv.make_env(config("tracking"))

    def same(a, b):
        return all(np.array_equal(a[0][k], b[0][k]) for k in a[0])

    first = env.reset()
    assert env.episode == 0 and same(first, other.reset(seed=config("tracking").seed))
    env.reset(seed=4, options={"episode": 6})
    assert same(env.reset(), other.reset(seed=4, options={"episode": 7})) and env.episode == 7
    assert not same(first, env.reset(seed=4))


@pytest.mark.parametrize("world", ["tracking", "doors,team"])
def test_render_draws_the_museum_as_it_moves(world):
    env = menv.make_env(config(world), render_mode="rgb_array")
    env.reset(seed=2)
    frames = [env.render()]
    for _ in range(3):
        for _ in range(config(world).steps // 3 - 1):
            obs = env.step({})[0]
        frames.append(env.render())
    assert all(f.shape == frames[0].shape and f.ndim == 3 and f.shape[2] == 3 and f.dtype == np.uint8 for f in frames)
    assert all(not np.array_equal(a, b) for a, b in zip(frames, frames[1:]))
    scene = env._frames.scene
    if world == "doors,team":  # the memory's colour scale grew with it
        memory = obs["robot_0"][env.setup.layout.grid]
        assert scene.heat.norm.vmin <= memory.min() and memory.max() <= scene.heat.norm.vmax
        assert scene.heat.norm.vmax > config(world).search_policy.preference_add
    assert menv.make_env(config(world)).render() is None  # no render_mode: a warning, no frame
