"""The kernel's speed: median ns/step over several repeats of the same episode (same seed), for

- the tracking kernel at the paper's size (3 robots x 9 targets) for each tracker,
- the search kernel (4 x 8, doors, preference 0.3) for each search policy,
- the plain-Python reference model on the same configurations and random stream (shorter
  episodes; its outputs are checked bit for bit against the kernel's on those episodes),
- scaling over robots x targets at constant density (arena side 5 m * sqrt(robots / 3), doors
  scaled with it, memory grid kept at 10 x 10) and in the fixed 5 m arena, with the neighbour
  grid as chosen automatically and forced off/on.
"""

from __future__ import annotations

import copy
import math
import statistics
import time
from typing import Any, Dict, List, Tuple

import numpy as np

from ..config import compose as config_compose
from ..config.schema import MuseumConfig
from ..config.validate import validate
from ..engine import kernel, space
from ..model import reference
from ..model.params import I, KernelParams, episode_seed, pack
from ..report.paper import POLICY_ORDER, TRACKER_ORDER

SIZES = ((3, 9), (10, 30), (50, 150), (200, 600))
SEARCH_PREFERENCE = 0.3  # mid-range of the Fig. 3 sweep
SEED = episode_seed(0, 0)


# -- configurations (composed from the real YAML groups) -----------------------------------------
def compose(*overrides: str) -> MuseumConfig:
    return config_compose.load(overrides)


def tracking_config(tracker: str) -> MuseumConfig:
    return compose(f"tracker={tracker}")


def search_config(policy: str) -> MuseumConfig:
    return compose("+experiment=search_memory", f"search_policy={policy}",
                   f"targets.preference={SEARCH_PREFERENCE}")


def scaled(base: MuseumConfig, robots: int, targets: int, size: float) -> MuseumConfig:
    """`base` with this many robots and targets in a size x size arena (doors scaled along)."""
    c = copy.deepcopy(base)
    k = size / c.world.size
    c.world.robots, c.targets.count, c.world.size = robots, targets, size
    c.world.doors = [[x * k, y * k] for x, y in c.world.doors]
    validate(c)
    return c


def with_steps(c: MuseumConfig, steps: int) -> KernelParams:
    c = copy.deepcopy(c)
    c.steps = steps
    return pack(c)


# -- timing --------------------------------------------------------------------------------------
Case = Tuple[KernelParams, int]  # kernel parameters, neighbours mode


def time_kernels(cases: Dict[Any, Case], repeats: int) -> Dict[Any, Dict[str, float]]:
    """Median and best ns/step of `repeats` runs of each case's episode. Repeats go round-robin
    over the cases, so a burst of load on the shared machine costs every case one repeat instead
    of costing one case all of them. A first run per case (compile or cache load) is discarded."""
    times: Dict[Any, List[float]] = {key: [] for key in cases}
    for p, neighbours in cases.values():
        kernel.run_episode(p, SEED, neighbours)
    for _ in range(repeats):
        for key, (p, neighbours) in cases.items():
            t0 = time.perf_counter()
            kernel.run_episode(p, SEED, neighbours)
            times[key].append(time.perf_counter() - t0)
    out = {}
    for key, (p, _) in cases.items():
        steps = int(p.ip[I.STEPS])
        med = statistics.median(times[key]) / steps * 1e9
        out[key] = {"ns_per_step": med, "ns_per_step_best": min(times[key]) / steps * 1e9,
                    "robot_steps_per_s": int(p.ip[I.ROBOTS]) / (med * 1e-9), "steps": steps,
                    "repeats": repeats}
    return out


def time_reference(p: KernelParams, repeats: int) -> Dict[str, Any]:
    """Median ns/step of the reference model, and whether the kernel's outputs on this very
    episode are identical to its outputs."""
    steps = int(p.ip[I.STEPS])
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = reference.run_episode(p, SEED)
        times.append(time.perf_counter() - t0)
    ker = kernel.run_episode(p, SEED)
    identical = all(np.array_equal(a, b, equal_nan=True) for a, b in zip(ker, out))
    return {"ns_per_step": statistics.median(times) / steps * 1e9, "steps": steps,
            "repeats": repeats, "identical": identical}


# -- sections ------------------------------------------------------------------------------------
def bench_models(quick: bool) -> Dict[str, Any]:
    """Kernel and reference per tracker (3 x 9) and per search policy (4 x 8 doors)."""
    steps = {"tracking": 5000 if quick else 45000, "search": 5000 if quick else 30000}
    ref_steps = 300 if quick else 3000
    repeats, ref_repeats = (5, 1) if quick else (15, 3)
    configs = {("tracking", t): tracking_config(t) for t in TRACKER_ORDER}
    configs.update({("search", s): search_config(s) for s in POLICY_ORDER})
    kernels = time_kernels({key: (with_steps(c, steps[key[0]]), space.NEIGHBOURS_AUTO)
                            for key, c in configs.items()}, repeats)
    out: Dict[str, Any] = {}
    for (kind, name), c in configs.items():
        ker = kernels[kind, name]
        ref = time_reference(with_steps(c, ref_steps), ref_repeats)
        out.setdefault(kind, {})[name] = {
            "robots": c.world.robots, "targets": c.targets.count, "kernel": ker, "reference": ref,
            "speedup": ref["ns_per_step"] / ker["ns_per_step"]}
    return out


def bench_scaling(quick: bool) -> List[Dict[str, Any]]:
    """Tracking (conditional) over swarm sizes, at constant density and in the fixed arena; the
    neighbour grid automatic, and forced off and on where an arena allows one."""
    base = tracking_config("conditional")
    rows, cases = [], {}
    for robots, targets in SIZES:
        work = robots * (targets + robots)  # pair tests per step without a grid
        steps = max(50, int(3e5 / work)) if quick else max(200, min(100_000, int(3e6 / work)))
        for layout, size in (("density", 5.0 * math.sqrt(robots / 3.0)), ("fixed", 5.0)):
            p = with_steps(scaled(base, robots, targets, size), steps)
            row = {"robots": robots, "targets": targets, "layout": layout, "size_m": size,
                   "grid_cells": space.neighbour_grid_size(p.fp, p.ip, space.NEIGHBOURS_AUTO)}
            modes = {"auto": space.NEIGHBOURS_AUTO}
            if space.neighbour_grid_size(p.fp, p.ip, space.NEIGHBOURS_GRID) > 1:
                modes.update(all_pairs=space.NEIGHBOURS_ALL, grid=space.NEIGHBOURS_GRID)
            cases.update({(len(rows), mode): (p, n) for mode, n in modes.items()})
            rows.append(row)
    for (k, mode), timing in time_kernels(cases, 2 if quick else 5).items():
        rows[k][mode] = timing
    return rows
