"""One learning robot as a Gymnasium environment: the parallel environment with every other
robot on its configured rule (given no action)."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium

from .parallel import MuseumParallelEnv


class SingleAgentEnv(gymnasium.Env):
    """Robot `agent` (an index) of the museum of `config` (a MuseumConfig or a composed Hydra
    config): its observation, action, reward and info as MuseumParallelEnv's for it."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, config: Any, agent: int = 0, render_mode: Optional[str] = None):
        self.museum = MuseumParallelEnv(config, render_mode)
        agents = self.museum.possible_agents
        if isinstance(agent, bool) or not isinstance(agent, int) or not 0 <= agent < len(agents):
            raise ValueError(f"agent must be a robot index in [0, {len(agents) - 1}] (world.robots="
                             f"{len(agents)}), got {agent!r}")
        self.agent = agents[agent]
        self.observation_space = self.museum.observation_space(self.agent)
        self.action_space = self.museum.action_space(self.agent)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.museum.metadata["render_fps"]}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """As MuseumParallelEnv.reset; `np_random` (Gymnasium's, which the museum does not draw
        from) is seeded by `seed` too, as Gymnasium's contract asks."""
        super().reset(seed=seed)
        obs, infos = self.museum.reset(seed=seed, options=options)
        return obs[self.agent], infos[self.agent]

    def step(self, action):
        obs, rewards, terminations, truncations, infos = self.museum.step({self.agent: action})
        a = self.agent
        return obs[a], rewards[a], terminations[a], truncations[a], infos[a]

    def render(self):
        return self.museum.render()

    def close(self) -> None:
        self.museum.close()
