"""The museum as a PettingZoo parallel environment: every robot an agent, one museum of
engine/vector.py stepped per `step`.

An episode is a job's: `reset(seed=s, options={"episode": k})` starts episode k of master seed s
(generator seed params.episode_seed(s, k)), and a robot given no action in a step keeps its
configured tracker/search rule for it, so `step({})` throughout is that job's episode and the
metrics in the infos at truncation are its metrics, exactly."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Dict, Optional

import numpy as np
from gymnasium import logger
from pettingzoo import ParallelEnv

from ..engine.observe import SELF
from ..engine.vector import ActionError, Status, check_actions
from ..model.params import episode_seeds
from .render import Frames
from .spec import env_spec, start


class MuseumParallelEnv(ParallelEnv):
    """`config`: a MuseumConfig or a composed Hydra config (museum_lab.env.setting composes one).

    Observations: each robot's row of engine/observe.py (float64, `observation_space`). Actions:
    a drive force (fx, fy) in Box(-limit, limit, (2,)), limit = env.action_limit (null:
    targets.count); it replaces only the robot's drive force (speed law, kinematics and repulsion
    stay the world's). Reward: the targets the robot senses after the step (env.reward=A: over
    targets.count). infos[agent], at reset and every step: episode (its index), team_reward (the
    targets sensed by at least one robot, scaled as the reward), P_term (that count: P is the mean
    of the reset's and every step's but the last), tracking (the robot's mode); at truncation,
    after `steps` steps, also metrics (the episode's, by name). Targets leaving are no
    terminations: every agent is truncated together. `setup` holds what the spaces are made of
    (env/spec.py: the observation's layout, the action limit, the bounds)."""

    metadata = {"name": "museum_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, config: Any, render_mode: Optional[str] = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']} or None")
        self.setup = env_spec(config)
        c = self.config = self.setup.config
        self.metadata = {**self.metadata, "render_fps": round(1.0 / c.world.dt)}
        self.render_mode = render_mode
        self.possible_agents = list(self.setup.agents)
        self.agents = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._observation_spaces = {a: self.setup.observation_space() for a in self.possible_agents}
        self._action_spaces = {a: self.setup.action_space() for a in self.possible_agents}
        self._museums = self.setup.museums(1)
        self._seed, self._episode = c.seed, None
        self._frames = Frames(c, self._museums) if render_mode else None

    def _known(self, agent: str) -> str:
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; the agents are {self.possible_agents}")
        return agent

    def observation_space(self, agent: str):
        return self._observation_spaces[self._known(agent)]

    def action_space(self, agent: str):
        return self._action_spaces[self._known(agent)]

    @property
    def episode(self) -> Optional[int]:
        """The index of the episode under way (or just ended) among its master seed's."""
        return self._episode

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Episode options["episode"] of master seed `seed`; without a seed, of the seed in use
        (first: the config's `seed`), by default the episode after the last one."""
        self._seed, self._episode = start(seed, options, self._seed, self._episode)
        m = self._museums
        m.reset(np.zeros(1, np.int64), episode_seeds(self._seed, [self._episode]))
        m.state.rob.acting[:] = 0
        m.step(self.setup.op)  # places robots and targets, perceives step 0
        self.agents = list(self.possible_agents)
        if self._frames is not None:
            self._frames.clear()
            self._frames.record()
        return self._observations(), self._infos()

    def step(self, actions: Dict[str, Any]):
        m = self._museums
        if not self.agents:
            raise RuntimeError("step() before reset()" if self._episode is None else
                               f"step() after the episode ended (truncated at step {self.config.steps}): "
                               "call reset() first")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict agent -> drive force (fx, fy), got {type(actions).__name__}")
        given = {}
        for agent, a in actions.items():
            if agent not in self._index:
                raise ActionError(f"unknown agent {agent!r} in actions; the agents are {self.possible_agents}")
            space = self._action_spaces[agent]
            try:
                a = np.asarray(a, dtype=np.float64)
            except (TypeError, ValueError):
                raise ActionError(f"{agent}: action {a!r} is not a drive force (fx, fy) of numbers in {space}") from None
            if a.shape != (2,):
                raise ActionError(f"{agent}: action has shape {a.shape}, expected (2,): a drive force (fx, fy) in {space}")
            given[self._index[agent]] = a
        if given:
            check_actions(np.stack(list(given.values())), (len(given), 2), self.setup.action_limit,
                          [self.possible_agents[i] for i in given])
        m.state.rob.acting[0] = 0
        for i, a in given.items():
            m.state.rob.acting[0, i], m.state.rob.ux[0, i], m.state.rob.uy[0, i] = 1, a[0], a[1]
        m.step(self.setup.op)
        if self._frames is not None:
            self._frames.record()
        rewards = {a: float(m.state.obs.sensed[0, i]) * self.setup.reward_scale for a, i in self._index.items()}
        infos = self._infos()
        done = bool(m.clock.status[0] == Status.DONE)
        if done:
            for info in infos.values():
                info["metrics"] = self.setup.metrics(m.state.out.metrics[0])
        terminations = {a: False for a in self.agents}
        truncations = {a: done for a in self.agents}
        observations = self._observations()
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self) -> Dict[str, np.ndarray]:
        rows = self._museums.state.obs.rows[0]
        return {a: rows[i].copy() for a, i in self._index.items()}

    def _infos(self) -> Dict[str, dict]:
        """Each agent's info on the observations now (the same keys at reset and every step)."""
        ob = self._museums.state.obs
        team = int(ob.observed[0, 0])
        return {a: {"episode": self._episode, "team_reward": team * self.setup.reward_scale, "P_term": team,
                    "tracking": bool(ob.rows[0, i, SELF.TRACKING] == 1.0)} for a, i in self._index.items()}

    def render(self) -> Optional[np.ndarray]:
        """The museum now as an (H, W, 3) uint8 image (render_mode="rgb_array"): the animation's frame."""
        if self._frames is None:
            logger.warn("render() without render_mode: make the environment with render_mode='rgb_array'")
            return None
        if self._episode is None:
            raise RuntimeError("render() before reset()")
        return self._frames.rgb()

    def close(self) -> None:
        self._museums.close()
