"""The parallel environment under other libraries' wrappers: SuperSuit's vector of agents (the
`dev` extra), and TorchRL's PettingZoo wrapper where TorchRL is installed."""

from __future__ import annotations

import numpy as np
import pytest
import supersuit
from pettingzoo.utils import BaseParallelWrapper

import museum_lab.env as menv

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

STEPS = 100


def test_supersuit_steps_the_robots_of_two_museums_as_one_vector():
    c = menv.setting("tracking", steps=STEPS)
    vec = supersuit.concat_vec_envs_v1(supersuit.pettingzoo_env_to_vec_env_v1(menv.make_env(c)), 2, num_cpus=0,
                                       base_class="gymnasium")
    R = c.world.robots
    obs, infos = vec.reset(seed=3)
    alone = menv.make_env(c)
    first = alone.reset(seed=3)[0]
    assert obs.shape == (2 * R, alone.observation_space("robot_0").shape[0])
    assert np.array_equal(obs[:R], np.stack([first[a] for a in alone.possible_agents]))  # episode 0 of seed 3
    truncated, rewarded, metrics = [], 0.0, []
    for t in range(2 * STEPS):
        obs, rewards, terminations, truncations, infos = vec.step(np.zeros((2 * R, 2)))  # robots standing still
        assert not terminations.any()
        truncated += [t] * int(truncations.sum())
        rewarded += rewards.sum()
        metrics += [i["metrics"] for i in infos if "metrics" in i]
    assert truncated == [STEPS - 1] * 2 * R + [2 * STEPS - 1] * 2 * R  # every robot of both, after each episode
    assert len(metrics) == 4 * R and rewarded > 0


class WithoutMetrics(BaseParallelWrapper):
    """TorchRL's wrapper takes an info's values as tensors with the keys the reset's infos have:
    the episode's metrics (a dict, in the infos at truncation only) are kept here instead."""

    def step(self, actions):
        *out, infos = self.env.step(actions)
        self.metrics = {a: i.pop("metrics") for a, i in infos.items() if "metrics" in i} or None
        return (*out, infos)


def test_torchrl_rolls_out_an_episode():
    pytest.importorskip("torchrl")  # not an extra of its own: torch is the `peers` extra's CPU build
    from torchrl.envs import PettingZooWrapper

    c = menv.setting("tracking", steps=STEPS)
    museum = WithoutMetrics(menv.make_env(c))
    env = PettingZooWrapper(museum, use_mask=False, categorical_actions=False, return_state=False)
    rollout = env.rollout(2 * STEPS)  # stops at the truncation
    assert rollout.batch_size == (STEPS,) and rollout["next", "robot", "truncated"][-1].all()
    assert rollout["robot", "observation"].shape == (STEPS, c.world.robots, museum.observation_space("robot_0").shape[0])
    assert museum.metrics["robot_0"]["P"] == rollout["robot", "info", "P_term"][:, 0].double().mean().item()
