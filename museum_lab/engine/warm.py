"""Compile (or load from cache) the kernel once, so parallel workers find a warm cache.

`python -m museum_lab.warm` prints how long that took.
"""

from __future__ import annotations

import time


def warm() -> float:
    t0 = time.perf_counter()
    from . import kernel
    from ..config.schema import Memory, MuseumConfig, TargetKind
    from ..model.params import pack

    c = MuseumConfig(steps=2)
    c.targets.kind, c.search_policy.memory = TargetKind.doors, Memory.shared
    kernel.run_episode(pack(c), 1)
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"numba kernel ready in {warm():.2f} s")
