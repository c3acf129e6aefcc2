"""The paper's scalar rules: Fig. 1 force magnitudes, the Eq. 2 weight and the Section 1.2.2
selection score, as pure functions.

Plain Python on purpose: the reference model calls them directly and the kernel compiles the very
same source (`numba.njit(inline="always")`), so the paper's rule is written down exactly once.
"""

from __future__ import annotations

import math

WEIGHT_NONE, WEIGHT_FARTHER, WEIGHT_NEARBY = 0, 1, 2


def attraction(d: float, ro1: float, ro2: float, ro3: float, sensor: float) -> float:
    """Fig. 1a (Parker's piecewise-linear form): -1 -> 0 on [0, Ro1] (too close pushes away),
    0 -> 1 on [Ro1, Ro2], 1 on [Ro2, Ro3], 1 -> 0 on [Ro3, sensor range], 0 beyond."""
    if d <= ro1:
        return d / ro1 - 1.0
    if d <= ro2:
        return (d - ro1) / (ro2 - ro1)
    if d <= ro3:
        return 1.0
    if d <= sensor:
        return (sensor - d) / (sensor - ro3)
    return 0.0


def rim_normal(x: float, y: float, ox: float, oy: float, orad: float):
    """Outward unit normal of the obstacle circle (ox, oy, orad) when (x, y) lies inside it (not at
    its centre), else (0, 0). Robots and targets found inside are put back on the rim along it."""
    dx, dy = x - ox, y - oy
    d2 = dx * dx + dy * dy
    if d2 < orad * orad:
        d = math.sqrt(d2)
        if d > 0.0:
            return dx / d, dy / d
    return 0.0, 0.0


def repulsion(d: float, rr1: float, rr2: float) -> float:
    """Fig. 1b: 1 on [0, Rr1], 1 -> 0 on [Rr1, Rr2], 0 beyond (robots, walls and obstacles)."""
    if d <= rr1:
        return 1.0
    if d < rr2:
        return (rr2 - d) / (rr2 - rr1)
    return 0.0


def local_score(f1: float, f2: float, tau: float) -> float:
    """Section 1.2.2: p_ij = f1 * f2 / t_current; a searching robot goes to the largest."""
    return f1 * f2 / tau


def weight(d: float, dmin: float, n_sensing: int, rule: int, ratio: float) -> float:
    """Eq. 2 weight w_ij of robot i's attraction to target j.

    d: robot i's distance to j; dmin: smallest distance to j over all robots sensing it;
    n_sensing: how many robots sense j (i included).
    farther (paper): reduced only if another robot is strictly closer to j (d > dmin).
    nearby (Parker): reduced whenever another robot also senses j.
    """
    if rule == WEIGHT_FARTHER and d > dmin:
        return ratio
    if rule == WEIGHT_NEARBY and n_sensing >= 2:
        return ratio
    return 1.0
