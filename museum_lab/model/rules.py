"""The paper's rules as pure functions: Fig. 1 force magnitudes, the Eq. 2 weight and term, the
conditional rule of Section 1.3, the memory update of Section 1.2.1 and its readings, the selection
score of 1.2.2, Eq. 1 and the argmax with its tie rule; beyond the paper, whether a message
between robots arrives (comm).

Plain Python on purpose: the reference model calls them directly and the engine compiles the very
same source (engine/jit.py), so each rule of the paper is written down exactly once.
"""

from __future__ import annotations

import math

from ..config.schema import Credit, Found, Update, Weighting
from .params import Mode, Reading
from .stream import u01


def attraction(d: float, ro1: float, ro2: float, ro3: float, sensor: float, edge: float) -> float:
    """Fig. 1a (piecewise linear): -1 -> 0 on [0, Ro1] (too close pushes away), 0 -> 1 on
    [Ro1, Ro2], 1 on [Ro2, Ro3], then linear from 1 at Ro3 to `edge` at the sensor edge (the
    figure is missing: 0 is Parker's taper, 1 holds the pull to the edge), 0 beyond."""
    if d <= ro1:
        return d / ro1 - 1.0
    if d <= ro2:
        return (d - ro1) / (ro2 - ro1)
    if d <= ro3:
        return 1.0
    if d <= sensor:
        return (sensor - d) / (sensor - ro3) * (1.0 - edge) + edge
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
    if rule == Weighting.farther and d > dmin:
        return ratio
    if rule == Weighting.nearby and n_sensing >= 2:
        return ratio
    return 1.0


def eq2_term(d: float, dx: float, dy: float, w: float, ro1: float, ro2: float, ro3: float, sensor: float,
             edge: float):
    """One sensed target's term of Eq. 2, at distance d > 0 and offset (dx, dy) from the robot:
    w times Fig. 1a's attraction, along the unit vector towards the target."""
    a = attraction(d, ro1, ro2, ro3, sensor, edge)
    return w * a * dx / d, w * a * dy / d


def within_good_range(d: float, good2: float) -> bool:
    """The conditional rule's test of one sensed target (good2: the good range squared)."""
    return d * d <= good2


def tracking_drive(conditional: int, good: bool, ax: float, ay: float, near_d: float, near_dx: float,
                   near_dy: float, ro1: float, ro2: float, ro3: float, sensor: float, edge: float):
    """The drive of a robot sensing targets (Section 1.3): the Eq. 2 sum (ax, ay) over them; under
    the conditional rule with none within good range (`good` false) the nearest one alone, at
    weight 1 (what avoids "hesitation" between opposite targets)."""
    if conditional == 1 and not good:
        if near_d > 0.0:
            fx, fy = eq2_term(near_d, near_dx, near_dy, 1.0, ro1, ro2, ro3, sensor, edge)
            return 0.0 + fx, 0.0 + fy  # 0.0 + : the sum the stages always made (no -0.0)
        return 0.0, 0.0
    return ax, ay


def memory_update(f1: float, f2: float, found: bool, add: float, sub: float, tau: float) -> float:
    """Section 1.2.1, one observable grid: f1 <- (+add if a target is found there, else -sub)
    + f1 * f2 / t; the caller then sets f2 <- t."""
    return (add if found else -sub) + f1 * f2 / tau


def memory_reading(mode: int, tracking_since: int, t: int, nsensed: int, found: int, update: int,
                   credit: int) -> int:
    """How a robot updates F at step t (a params.Reading), under the readings search_policy.found,
    update and credit: `mode` and `tracking_since` are its state after this step's switch, so a
    robot in search mode senses nothing (under `ends_on: unwatched`, or only targets it passes by)
    and `tracking_since == t` is the step its search ended."""
    if update == Update.searching and mode != Mode.SEARCH:
        return Reading.SKIP
    if nsensed == 0 or (credit == Credit.search_find and tracking_since != t):
        return Reading.EMPTY
    return Reading.EVERY if found == Found.any else Reading.TARGETS


def grid_found(reading: int, target_there: bool) -> bool:
    """Whether one observable grid counts as "target is found" for a robot updating by `reading`
    (`target_there`: a target the robot senses is in the grid)."""
    return reading == Reading.EVERY or (reading == Reading.TARGETS and target_there)


def eq1(F1, F2, c: int) -> float:
    """Eq. 1: g = sum f1*f2 / sum f2 over robots; never-observed grids (sum f2 = 0) are 0."""
    num, den = 0.0, 0.0
    for r in range(len(F1)):
        num += F1[r, c] * F2[r, c]
        den += F2[r, c]
    return num / den if den > 0.0 else 0.0


def message_arrives(dx: float, dy: float, range2: float, loss: float, rng) -> bool:
    """Whether a message reaches a teammate at offset (dx, dy) from its sender when it was sent:
    strictly within comm.range (range2: its square, inf = unlimited) and not lost. The loss draw
    comes from the robots' stream only when 0 < loss < 1, so a link that always or never delivers
    leaves the stream as it was."""
    if not dx * dx + dy * dy < range2:
        return False
    if loss <= 0.0 or loss >= 1.0:
        return loss <= 0.0
    return u01(rng) >= loss


def argmax_cell(score, refx: float, refy: float, cell: float, g: int, nearest: bool) -> int:
    """The grid with the largest score; ties by the nearest grid centre to (refx, refy), then the
    lowest index (with `nearest` off: the lowest index)."""
    best, best_c, best_d2 = -math.inf, 0, math.inf
    for c in range(len(score)):
        v = score[c]
        if v > best or (nearest and v == best):
            dx = (c % g + 0.5) * cell - refx
            dy = (c // g + 0.5) * cell - refy
            d2 = dx * dx + dy * dy
            if v > best or d2 < best_d2:
                best, best_c, best_d2 = v, c, d2
    return best_c


def goal_pull(gx: float, gy: float, x: float, y: float):
    """A searching robot's drive: a unit pull from (x, y) towards its goal (none at the goal)."""
    dx, dy = gx - x, gy - y
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        return 0.0 + dx / d, 0.0 + dy / d  # 0.0 + : the sums the stages always made (no -0.0)
    return 0.0, 0.0
