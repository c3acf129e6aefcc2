"""Anchors for the environment benchmark: the speed, on the CPU, of the simulators a user could pick
instead of museum_lab's own environment, in env-steps per second (one environment advanced one
step; a vector call over N environments counts N). Only the step calls are timed, after a warm-up,
with random actions drawn beforehand. The peers are the optional extra `peers`; each is imported
only by its own function, so this module imports without them.

- `vmas_steps_per_s`: VMAS (torch, vectorized) on the museum of `vmas_museum` (3 robots, 9 walking
  targets, reward = targets within a robot's sensor radius). Written for this benchmark rather than
  VMAS's `discovery` (n_agents=3, n_targets=9), whose targets stand still and respawn once covered,
  whose reward asks for two robots per target and whose observations add 15 lidar rays per robot:
  it would time a different problem.
- `mpe2_steps_per_s`: MPE2's `simple_spread_v4` (3 agents, 3 landmarks, one environment, numpy)
  through PettingZoo's parallel API, reset whenever its agents are done. It is `simple_spread_v3`
  renamed in mpe2 1.2: only `terminate_on_success`, off here, ends an episode differently.
"""

from __future__ import annotations

import importlib
import time
from typing import Any, Callable, Dict, Sequence

PEERS = ("vmas", "mpe2")  # each peer is the module of its own name
NOT_INSTALLED = "not installed: pip install -e '.[peers]'"
WARMUP = 10  # untimed calls first: torch's first calls allocate and pick kernels
TORCH_THREADS = 2  # the benchmark machine's cores


def available() -> Dict[str, bool]:
    """Whether each peer imports (a missing one is reported with `NOT_INSTALLED`)."""
    def imports(name: str) -> bool:
        try:
            importlib.import_module(name)
        except ImportError:
            return False
        return True

    return {name: imports(name) for name in PEERS}


def vmas_steps_per_s(n_envs: int, steps: int) -> float:
    """Env-steps/s of `steps` calls on `n_envs` VMAS museums in one vector, on the CPU."""
    _check_counts(vmas_steps_per_s, n_envs=n_envs, steps=steps)
    import torch
    import vmas

    from .vmas_museum import Museum

    torch.set_num_threads(TORCH_THREADS)
    env = vmas.make_env(scenario=Museum(), num_envs=n_envs, device="cpu", continuous_actions=True)
    env.reset()
    # uniform over the agents' action range [-1, 1]: per call, one (n_envs, 2) tensor per agent
    draws = torch.rand(WARMUP + steps, env.n_agents, n_envs, 2, generator=torch.Generator().manual_seed(0))
    return _rate(env.step, [list(a) for a in draws * 2 - 1], n_envs)


def mpe2_steps_per_s(steps: int, max_cycles: int = 25) -> float:
    """Env-steps/s of one MPE2 `simple_spread` environment (N=3, continuous actions) over `steps`
    steps, episodes of `max_cycles` steps (MPE's default); the resets are not timed."""
    _check_counts(mpe2_steps_per_s, steps=steps, max_cycles=max_cycles)
    from mpe2 import simple_spread_v4

    env = simple_spread_v4.parallel_env(N=3, continuous_actions=True, max_cycles=max_cycles)
    env.reset(seed=0)
    spaces = {agent: env.action_space(agent) for agent in env.possible_agents}
    for i, space in enumerate(spaces.values()):
        space.seed(i)
    actions = [{agent: space.sample() for agent, space in spaces.items()} for _ in range(WARMUP + steps)]

    def reset_when_done() -> None:
        if not env.agents:  # the parallel API empties `agents` when the episode ends
            env.reset()

    return _rate(env.step, actions, 1, before=reset_when_done)


def _rate(step: Callable[[Any], Any], actions: Sequence[Any], envs: int,
          before: Callable[[], Any] = lambda: None) -> float:
    """`envs` x the timed calls per second of `step(a)` over `actions`, the first `WARMUP` untimed;
    `before()` runs untimed ahead of each call."""
    spent = 0.0
    for i, a in enumerate(actions):
        before()
        t0 = time.perf_counter()
        step(a)
        if i >= WARMUP:
            spent += time.perf_counter() - t0
    return envs * (len(actions) - WARMUP) / spent


def _check_counts(fn: Callable, **counts: int) -> None:
    for name, n in counts.items():
        if not (isinstance(n, int) and n >= 1):
            raise ValueError(f"{fn.__name__}: {name} must be an integer >= 1, got {n!r}")
