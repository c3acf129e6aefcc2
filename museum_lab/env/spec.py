"""What every environment of one config shares: the config checked for the environments, its
agents, spaces, reward scale and the engine's parameters, and the episode a reset starts.

The environments step museums of engine/vector.py, whose step runs the episode kernel's stages
with the default rules: a config a job runs with a plug-in rule, or recording a trajectory, has
no environment (rejected here, naming the key, before anything is built)."""

from __future__ import annotations

from typing import Any, Dict, NamedTuple, Optional, Tuple

import numpy as np
from gymnasium import spaces

from ..config.schema import METRIC_NAMES, MuseumConfig, ObservedMemory, Reward
from ..config.validate import ConfigError, to_schema
from ..engine import observe, vector
from ..engine.observe import ROBOT, SELF, TARGET, Layout
from ..model.params import KernelParams, pack

# Relative room above the bounds the geometry gives: clipping, an obstacle's rim and sums of
# steps' memory updates hold them up to a few roundings, which this leaves room for many times over.
SLACK = 1e-9


class EnvSpec(NamedTuple):
    config: MuseumConfig
    layout: Layout
    params: KernelParams
    op: np.ndarray  # the observation's integer parameters (observe.params)
    agents: Tuple[str, ...]
    action_limit: float
    reward_scale: float  # 1, or 1 / targets.count for env.reward=A
    low: np.ndarray  # (D,) the observation's bounds
    high: np.ndarray

    def observation_space(self) -> spaces.Box:
        return spaces.Box(self.low, self.high, dtype=np.float64)

    def action_space(self) -> spaces.Box:
        return spaces.Box(-self.action_limit, self.action_limit, (2,), dtype=np.float64)

    def metrics(self, row: np.ndarray) -> Dict[str, float]:
        """An episode's metrics row by name (config.schema.METRIC_NAMES)."""
        return dict(zip(METRIC_NAMES, row.tolist()))

    def museums(self, n: int) -> vector.Museums:
        return vector.Museums(self.params, self.layout, n)


def checked(cfg: Any) -> MuseumConfig:
    """A MuseumConfig or a composed DictConfig, validated as a job's is, and fit for an environment."""
    c = to_schema(cfg)
    compiled_in = "compiled into a variant of the episode kernel, which the environments do not step"
    unsupported = (("tracker.impl", c.tracker.impl, compiled_in),
                   ("search_policy.impl", c.search_policy.impl, compiled_in),
                   ("policy.impl", c.policy.impl, "step()'s actions drive the robots, and the configured rules "
                                                  "those given none"))
    for key, spec, why in unsupported:
        if spec is not None:
            raise ConfigError(f"{key}: {spec!r} is not supported in museum_lab.env ({why}); set it to null")
    if c.metrics.trajectory_every:
        raise ConfigError(f"metrics.trajectory_every: the environments record no trajectory (render_mode="
                          f"'rgb_array' draws frames); set it to 0, got {c.metrics.trajectory_every}")
    return c


def env_spec(cfg: Any) -> EnvSpec:
    c = checked(cfg)
    policy = vector.policy_spec(c)
    lay = policy.layout
    low, high = bounds(c, lay)
    return EnvSpec(config=c, layout=lay, params=pack(c), op=observe.params(lay),
                   agents=tuple(f"robot_{i}" for i in range(c.world.robots)), action_limit=policy.action_limit,
                   reward_scale=1.0 / c.targets.count if c.env.reward is Reward.A else 1.0, low=low, high=high)


def bounds(c: MuseumConfig, lay: Layout) -> Tuple[np.ndarray, np.ndarray]:
    """Bounds every observation lies within (engine/observe.py's slots): positions in the arena,
    a goal within the arena (or, for the random walk, a metre ahead of where the robot was),
    listed targets and robots within sensor range, at most every robot sensing a target, target
    indices, and a memory value within what `steps` updates of it can add or take away
    (|f1 f2 / t| <= |f1| each step: model/rules.py memory_update)."""
    L, s, R, T = c.world.size, c.world.sensor_range, c.world.robots, c.targets.count
    up = 1.0 + SLACK
    low, high = np.zeros(lay.size), np.zeros(lay.size)
    low[SELF.X] = low[SELF.Y] = -SLACK * L
    high[SELF.X] = high[SELF.Y] = L * up
    low[[SELF.COS, SELF.SIN]], high[[SELF.COS, SELF.SIN, SELF.TRACKING]] = -1.0, 1.0
    low[[SELF.GOAL_DX, SELF.GOAL_DY]], high[[SELF.GOAL_DX, SELF.GOAL_DY]] = -(L + 1.0) * up, (L + 1.0) * up
    for rows, slots, most in ((lay.target_rows, TARGET, {TARGET.SENSING: R, TARGET.DMIN: s * up, TARGET.INDEX: T - 1}),
                              (lay.robot_rows, ROBOT, {})):
        lo, hi = rows(low), rows(high)  # views of every listed target's (robot's) slots
        hi[:, slots.PRESENT], hi[:, slots.D] = 1.0, s * up
        lo[:, [slots.DX, slots.DY]], hi[:, [slots.DX, slots.DY]] = -s * up, s * up
        for slot, v in most.items():
            hi[:, slot] = v
    if lay.memory is not ObservedMemory.none:
        sp = c.search_policy
        low[lay.grid], high[lay.grid] = -c.steps * sp.preference_sub * up, c.steps * sp.preference_add * up
    return low, high


def start(seed: Optional[int], options: Optional[dict], seed_now: int, last: Optional[int]) -> Tuple[int, int]:
    """(master seed, episode index) of a reset: `seed` (None: `seed_now`'s, the one in use) and
    options["episode"] (default: 0 with a seed, else the episode after `last`, the one that ran;
    0 if none did). Other options keys are ignored (PettingZoo's API test passes one)."""
    for key, v in (("seed", seed), ("options['episode']", (options or {}).get("episode"))):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0):
            raise ValueError(f"reset: {key} must be an integer >= 0, got {v!r}")
    episode = (options or {}).get("episode")
    if episode is None:
        episode = 0 if seed is not None or last is None else last + 1
    return int(seed_now if seed is None else seed), int(episode)
