"""Compile (or load from cache) the kernel once, so parallel workers find a warm cache.

With an empty cache a second process compiles, into the same on-disk cache, the entry's ordinary
callees that its type inference reaches last (`tail`), while this process compiles the entry: numba
looks a callee up in the disk cache when the entry first needs it, so each half is compiled once,
on its own core (docs/performance.md, "Cold compile").

`python -m museum_lab.engine.warm` prints how long that took.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from .cachedir import compiled


def params():
    """One small episode that reaches every compiled path's types (they do not depend on values)."""
    from ..config.schema import Memory, MuseumConfig, TargetKind
    from ..model.params import pack

    c = MuseumConfig(steps=2)
    c.targets.kind, c.search_policy.memory = TargetKind.doors, Memory.shared
    return pack(c)


def tail(p, state):
    """(compiled function, arguments) of the callees `simulate_episode`'s type inference reaches
    last, last first, with the argument types of its calls (tests/engine/test_compile.py holds them
    to that): about what a second process, after its start-up, compiles before the entry needs it."""
    from ..model.params import F
    from . import memory, robots, rules

    rng, trng, nb, rob, tgt, mem, out = state
    fp, ip, obstacles = p.fp, p.ip, p.obstacles
    v = float(fp[F.SIZE])  # any float
    return [(rules.finish, (ip, out.acc, v, out.speed, rob.mode, rob.search_start, rob.first_find, mem.visits,
                            out.metrics)),
            (rules.duration, (trng, v, 0, v)),
            (rules.step_robot, (v, v, v, v, v, ip, fp, obstacles)),
            (rules.boundary_force, (v, v, v, v, v, v, v, obstacles)),
            (robots.robot_pairs_grid, (fp, nb, rob, out.acc, out.min_d2)),
            (rules.goal_pull, (v, v, v, v)),
            (rules.local_score, (v, v, v)),
            (rules.argmax_cell, (mem.G, v, v, v, 0, True)),
            (memory.refresh_shared, (mem,)),
            (rules.walk, (0, 0, fp, rng, v, v, rob.hx, rob.hy, rob.next_select))]


def _compile_tail() -> None:
    """Compile `tail` into the disk cache, until a function is found there: the entry's compile
    got there first, and the rest is done too."""
    import numba

    from .state import new_state

    p = params()
    for fn, args in tail(p, new_state(p, 1)):
        sig = tuple(numba.typeof(a) for a in args)
        fn.compile(sig)
        if fn.stats.cache_hits[sig]:
            break


def _cold() -> bool:
    """No compiled entry in a cache this process can write: worth a second process."""
    from .cache import _unwritable
    from .jit import numba  # its CACHE_DIR set

    return not compiled(numba.config.CACHE_DIR) and _unwritable(numba.config.CACHE_DIR) is None


def warm() -> float:
    """Compile or load the kernel; the seconds it took."""
    t0 = time.perf_counter()
    helper = None
    if _cold():
        root = str(Path(__file__).resolve().parents[2])  # this very package, whatever sys.path the child gets
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
        helper = subprocess.Popen([sys.executable, "-m", "museum_lab.engine.warm", "--tail"], env=env,
                                  stdout=subprocess.DEVNULL)
    try:
        from . import kernel

        kernel.run_episode(params(), 1)
    finally:
        if helper is not None:
            helper.wait()
    return time.perf_counter() - t0


if __name__ == "__main__":
    if sys.argv[1:] == ["--tail"]:
        try:
            _compile_tail()
        except KeyboardInterrupt:  # Ctrl-C reaches this process too; the one that started it says so
            sys.exit(130)
    else:
        print(f"numba kernel ready in {warm():.2f} s")
