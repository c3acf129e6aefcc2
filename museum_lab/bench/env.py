"""The environment benchmark (`python -m museum_lab.bench --env`): env-steps per second of
museum_lab's vector environment and of its PettingZoo parallel environment, with the simulators a
user would pick instead (bench/peers.py) measured in the same run, and the ratios.

An env-step is one museum advanced one step with every robot's observation built; a vector call
over N museums counts N. The setting is the tracking world (3 robots, 9 targets), every robot driven
by a random action drawn beforehand; episodes are long enough that no reset is timed.
"""

from __future__ import annotations

import os
import time
from typing import Any, Callable, Dict, Sequence

import numpy as np

from . import peers

SIZES = (1, 64, 1024)
CALLS = {1: 20000, 64: 2000, 1024: 200}  # vector calls timed per size (about a second each; others: 200)
PARALLEL_STEPS = 5000
WARMUP = 10


def _setting(steps: int):
    from ..env import setting

    return setting("tracking", steps=steps)


def _seconds(step: Callable[[Any], Any], actions: Sequence[Any]) -> float:
    """Wall seconds of `step(a)` over `actions` after the first WARMUP (untimed)."""
    for a in actions[:WARMUP]:
        step(a)
    t0 = time.perf_counter()
    for a in actions[WARMUP:]:
        step(a)
    return time.perf_counter() - t0


def vector_steps_per_s(n: int, calls: int, threads: int) -> float:
    from ..env import MuseumVectorEnv

    env = MuseumVectorEnv(_setting(WARMUP + calls + 1), n, threads=threads)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (WARMUP + calls, n, env.config.world.robots, 2))
    spent = _seconds(env.step, actions)
    env.close()
    return n * calls / spent


def parallel_steps_per_s(steps: int) -> float:
    from ..env import make_env

    env = make_env(_setting(WARMUP + steps + 1))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [{agent: rng.uniform(-1.0, 1.0, 2) for agent in env.possible_agents} for _ in range(WARMUP + steps)]
    spent = _seconds(env.step, actions)
    env.close()
    return steps / spent


def bench_env(quick: bool = False, sizes: Sequence[int] = SIZES) -> Dict[str, Any]:
    """museum_lab's rates, the peers' where installed, and museum_lab's over theirs."""
    scale = 10 if quick else 1
    threads = os.cpu_count() or 1
    res: Dict[str, Any] = {"threads": threads, "vector": {}, "vmas": {}}
    for n in sizes:
        res["vector"][str(n)] = {"1 thread": vector_steps_per_s(n, CALLS.get(n, 200) // scale, 1),
                            f"{threads} threads": vector_steps_per_s(n, CALLS.get(n, 200) // scale, threads)}
    res["parallel"] = parallel_steps_per_s(PARALLEL_STEPS // scale)
    have = peers.available()
    res["peers"] = {name: (True if ok else peers.NOT_INSTALLED) for name, ok in have.items()}
    if have["vmas"]:
        for n in sizes:
            res["vmas"][str(n)] = peers.vmas_steps_per_s(n, CALLS.get(n, 200) // scale)
    if have["mpe2"]:
        res["mpe2"] = peers.mpe2_steps_per_s(PARALLEL_STEPS // scale)
    best = {n: max(v.values()) for n, v in res["vector"].items()}
    res["ratio_vs_vmas"] = {n: best[n] / res["vmas"][n] for n in res["vmas"]}
    if "mpe2" in res:
        res["ratio_parallel_vs_mpe2"] = res["parallel"] / res["mpe2"]
    return res


def env_table(full: Dict[str, Any]) -> str:
    """The benchmark as a markdown table: one row per environment and size."""
    m, res = full["machine"], full["env"]
    t = res["threads"]
    rows = [f"museum_lab environment benchmark: {m['cpus']} CPUs, load {m['load_avg_start']:.1f} -> "
            f"{m['load_avg_end']:.1f}{' (quick)' if full['quick'] else ''}", "",
            "| environment | N | env-steps/s | vs anchor |", "|---|---:|---:|---:|"]
    for n, v in res["vector"].items():
        ratio = res["ratio_vs_vmas"].get(n)
        rows.append(f"| museum_lab MuseumVectorEnv (1 / {t} threads) | {n} | "
                    f"{v['1 thread']:,.0f} / {v[f'{t} threads']:,.0f} | "
                    f"{'' if ratio is None else f'{ratio:.2f}x VMAS'} |")
    for n, v in res["vmas"].items():
        rows.append(f"| VMAS (CPU, torch {t} threads) museum scenario | {n} | {v:,.0f} | |")
    ratio = res.get("ratio_parallel_vs_mpe2")
    rows.append(f"| museum_lab MuseumParallelEnv (PettingZoo API) | 1 | {res['parallel']:,.0f} | "
                f"{'' if ratio is None else f'{ratio:.2f}x MPE2'} |")
    if "mpe2" in res:
        rows.append(f"| MPE2 simple_spread (PettingZoo parallel API) | 1 | {res['mpe2']:,.0f} | |")
    missing = [name for name, v in res["peers"].items() if v is not True]
    note = f"\n\n{', '.join(missing)}: {peers.NOT_INSTALLED}" if missing else ""
    return "\n".join(rows) + note
