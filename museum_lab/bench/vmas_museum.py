"""The museum as a VMAS scenario (public `BaseScenario` API), the peer `peers.vmas_steps_per_s` times.

Sizes and speeds are the schema's defaults (`WorldConfig`, `TargetsConfig`): 3 robots and 9 targets
in a 5 m square, sensor radius 0.5 m. Robots are VMAS agents (holonomic, force actions in [-1, 1],
capped at the robot speed, colliding with each other); targets are landmarks walking at constant
speed, turning to a new random heading at the schema's Poisson rate and reflected by the walls.
Reward, shared by the robots: the number of targets within the sensor radius of any robot.
Observation of a robot: its position and velocity, then every target's position relative to it.
"""

from __future__ import annotations

import math
from typing import Optional

import torch
from vmas.simulator.core import Agent, Landmark, Sphere, World
from vmas.simulator.scenario import BaseScenario
from vmas.simulator.utils import ScenarioUtils

from ..config.schema import TargetsConfig, WorldConfig

TARGET_RADIUS = 0.05  # m, drawn only: targets do not collide


class Museum(BaseScenario):
    def make_world(self, batch_dim: int, device: torch.device, **kwargs) -> World:
        w, t = WorldConfig(), TargetsConfig()
        robots = kwargs.pop("n_robots", w.robots)
        targets = kwargs.pop("n_targets", t.count)
        ScenarioUtils.check_kwargs_consumed(kwargs)
        self.half, self.sensor_range, self.target_speed = w.size / 2, w.sensor_range, t.speed
        self.robot_radius = w.robot_radius
        self.turn_prob = t.turn_rate * w.dt  # Poisson rate x step: the chance of a new heading per step
        world = World(batch_dim, device, dt=w.dt, x_semidim=self.half, y_semidim=self.half)
        for i in range(robots):
            world.add_agent(Agent(name=f"robot_{i}", shape=Sphere(self.robot_radius), max_speed=w.robot_speed))
        for j in range(targets):
            world.add_landmark(Landmark(name=f"target_{j}", shape=Sphere(TARGET_RADIUS), collide=False,
                                        movable=False))
        self.target_pos = torch.zeros(batch_dim, targets, 2, device=device)
        self.target_vel = torch.zeros_like(self.target_pos)
        self.observed = torch.zeros(batch_dim, device=device)
        return world

    def reset_world_at(self, env_index: Optional[int] = None) -> None:
        envs = slice(None) if env_index is None else slice(env_index, env_index + 1)
        n = self.target_pos[envs].shape[0]
        ScenarioUtils.spawn_entities_randomly(self.world.agents, self.world, env_index,
                                              min_dist_between_entities=2 * self.robot_radius,
                                              x_bounds=(-self.half, self.half), y_bounds=(-self.half, self.half))
        self.target_pos[envs] = self._uniform(n, len(self.world.landmarks))
        self.target_vel[envs] = self._headings(n)
        self._place_targets()

    def post_step(self) -> None:
        turn = torch.rand(self.target_vel.shape[:2] + (1,), device=self.world.device) < self.turn_prob
        vel = torch.where(turn, self._headings(self.world.batch_dim), self.target_vel)
        pos = self.target_pos + vel * self.world.dt
        # a wall mirrors the overshoot and reverses that component of the velocity
        out = pos.abs() > self.half
        self.target_pos = torch.where(out, pos.sign() * 2 * self.half - pos, pos)
        self.target_vel = torch.where(out, -vel, vel)
        self._place_targets()
        robots = torch.stack([a.state.pos for a in self.world.agents], dim=1)
        self.observed = (torch.cdist(robots, self.target_pos) < self.sensor_range).any(dim=1).sum(dim=-1).float()

    def reward(self, agent: Agent) -> torch.Tensor:
        return self.observed

    def observation(self, agent: Agent) -> torch.Tensor:
        relative = self.target_pos - agent.state.pos.unsqueeze(1)
        return torch.cat([agent.state.pos, agent.state.vel, relative.flatten(1)], dim=-1)

    def _uniform(self, n: int, k: int) -> torch.Tensor:
        return (torch.rand(n, k, 2, device=self.world.device) * 2 - 1) * self.half

    def _headings(self, n: int) -> torch.Tensor:
        angle = torch.rand(n, len(self.world.landmarks), device=self.world.device) * (2 * math.pi)
        return self.target_speed * torch.stack([angle.cos(), angle.sin()], dim=-1)

    def _place_targets(self) -> None:
        for j, target in enumerate(self.world.landmarks):
            target.state.pos = self.target_pos[:, j]
