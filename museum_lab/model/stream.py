"""The episode's random streams and the draws made from them.

A stream is a one-element sequence holding SplitMix64's 64-bit state: a Python list in the
reference, a uint64 array in the engine. The constants are Python ints above 2**63, which numba
types as uint64, and the masks are no-ops there, so the same source gives the same bits in both.
"""

from __future__ import annotations

import math

from ..config.schema import TimeDistribution

MASK = (1 << 64) - 1
GOLDEN, MIX1, MIX2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


def u01(rng) -> float:
    """SplitMix64 -> a float in [0, 1) with 53 random bits."""
    x = (rng[0] + GOLDEN) & MASK
    rng[0] = x
    z = ((x ^ (x >> 30)) * MIX1) & MASK
    z = ((z ^ (z >> 27)) * MIX2) & MASK
    z = z ^ (z >> 31)
    return (z >> 11) * TO_UNIT


def free_point(rng, L: float, obstacles):
    """A uniform point of the arena outside every obstacle (the last try after 1000)."""
    x, y = 0.0, 0.0
    for _ in range(1000):
        x = L * u01(rng)
        y = L * u01(rng)
        inside = False
        for o in range(len(obstacles)):
            dx, dy = x - obstacles[o, 0], y - obstacles[o, 1]
            if dx * dx + dy * dy < obstacles[o, 2] * obstacles[o, 2]:
                inside = True
        if not inside:
            break
    return x, y


def duration(rng, mean: float, dist: int, spread: float) -> int:
    """A stay or absence in whole steps (at least 1): fixed, mean * U[1 - spread, 1 + spread], or
    exponential."""
    if dist == TimeDistribution.fixed:
        x = mean
    elif dist == TimeDistribution.uniform:
        x = mean * (1.0 - spread + 2.0 * spread * u01(rng))
    else:
        x = -mean * math.log(1.0 - u01(rng))
    return max(1, int(math.ceil(x)))
