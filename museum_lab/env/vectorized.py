"""N museums of one config stepped together: one compiled call per step (over `threads`
threads), every robot driven by the step's actions, each museum reset on its own.

Auto-reset as Gymnasium 1.x's NEXT_STEP mode: the call after museum k's truncation resets it
(ignoring its actions; rewards 0, nothing truncated) and returns its new episode's first
observation. Museum k's episodes are episodes k, k + N, k + 2N, ... (from options["episode"],
default 0) of the master seed, so museum k's metrics are those of the parallel environment reset
to the same seed and episode and given the same actions."""

from __future__ import annotations

import os
from typing import Any, Optional

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from ..config.schema import METRIC_NAMES
from ..engine.observe import SELF
from ..engine.vector import Status, check_actions
from ..model.params import episode_seeds
from .spec import env_spec, start


class MuseumVectorEnv:
    """`num_envs` museums of `config` (a MuseumConfig or a composed Hydra config). Arrays carry
    the museum first, then the robot: observations (N, R, D), actions (N, R, 2), rewards,
    terminations and truncations (N, R). Infos, MuseumParallelEnv's stacked: episode, team_reward
    and P_term (N,), tracking (N, R), and for the museums whose episode just ended metrics, a
    dict name -> (N,) (NaN elsewhere), with the mask `_metrics` (N,). A museum's rewards on the
    step that resets it are 0; its infos are its new episode's."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, config: Any, num_envs: int, threads: Optional[int] = None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                                    or threads < 1):
            raise ValueError(f"threads must be an integer >= 1 or None (every core), got {threads!r}")
        self.setup = env_spec(config)
        self.config = self.setup.config
        self.num_envs, self.threads = int(num_envs), (os.cpu_count() or 1) if threads is None else int(threads)
        n, R = self.num_envs, self.config.world.robots
        self.single_observation_space, self.single_action_space = self.setup.observation_space(), self.setup.action_space()
        self.observation_space = spaces.Box(np.broadcast_to(self.setup.low, (n, R, self.setup.layout.size)),
                                            np.broadcast_to(self.setup.high, (n, R, self.setup.layout.size)),
                                            dtype=np.float64)
        self.action_space = spaces.Box(-self.setup.action_limit, self.setup.action_limit, (n, R, 2), dtype=np.float64)
        self._museums = self.setup.museums(n)
        self._seed, self._episodes = self.config.seed, None

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        """Every museum anew: museum k at episode options["episode"] + k of master seed `seed`
        (None: the seed in use, first the config's `seed`; the episode by default 0 with a seed,
        else the one after the last begun)."""
        last = None if self._episodes is None else int(self._episodes.max())
        self._seed, first = start(seed, options, self._seed, last)
        self._episodes = first + np.arange(self.num_envs)
        m = self._museums
        m.reset(np.arange(self.num_envs), episode_seeds(self._seed, self._episodes.tolist()))
        m.step(self.setup.op, self.threads)
        return m.state.obs.rows.copy(), self._infos()

    def step(self, actions):
        if self._episodes is None:
            raise RuntimeError("step() before reset()")
        m, n = self._museums, self.num_envs
        a = check_actions(actions, (n, self.config.world.robots, 2), self.setup.action_limit, self.setup.agents)
        restart = np.flatnonzero(m.clock.status == Status.DONE)
        if restart.size:
            self._episodes[restart] += n
            m.reset(restart, episode_seeds(self._seed, self._episodes[restart].tolist()))
        m.state.rob.acting[:] = 1  # every robot (a reset cleared it)
        m.state.rob.ux[:], m.state.rob.uy[:] = a[..., 0], a[..., 1]
        m.step(self.setup.op, self.threads)
        rewards = m.state.obs.sensed * self.setup.reward_scale
        rewards[restart] = 0.0
        ended = m.clock.status == Status.DONE
        truncations = np.repeat(ended[:, None], self.config.world.robots, axis=1)
        infos = self._infos()
        if ended.any():
            metrics = np.where(ended[:, None], m.state.out.metrics, np.nan)
            infos["metrics"] = {name: metrics[:, j].copy() for j, name in enumerate(METRIC_NAMES)}
            infos["_metrics"] = ended
        return m.state.obs.rows.copy(), rewards, np.zeros_like(truncations), truncations, infos

    def _infos(self) -> dict:
        """The infos on the observations now, as MuseumParallelEnv's stacked (the same keys at reset
        and every step)."""
        ob = self._museums.state.obs
        return {"episode": self._episodes.copy(), "team_reward": ob.observed[:, 0] * self.setup.reward_scale,
                "P_term": ob.observed[:, 0].copy(), "tracking": ob.rows[:, :, SELF.TRACKING] == 1.0}

    def close(self) -> None:
        self._museums.close()
