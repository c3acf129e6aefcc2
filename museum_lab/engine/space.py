"""Space: the memory grid's cell arithmetic (bit for bit the reference's divisions, without
dividing) and the neighbour grid of robots for large swarms.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.params import F, I
from .jit import leaf


# -- memory grid indices --------------------------------------------------------------------------
def grid_edges(cell: float, n: int) -> np.ndarray:
    """edges[k] = the smallest float v with v / cell >= k, for k < n (edges[0] = 0)."""
    edges = np.zeros(n)
    for k in range(1, n):
        v = k * cell
        while v / cell >= k:
            v = math.nextafter(v, -math.inf)
        while v / cell < k:
            v = math.nextafter(v, math.inf)
        edges[k] = v
    return edges


@leaf
def floor_div(v, cell, inv, edges):
    """math.floor(v / cell) bit for bit. Within the edges table the multiply by 1/cell is off by
    at most one near a grid line, and one comparison with the exact threshold fixes it."""
    n = edges.shape[0] - 1
    if 0.0 <= v < edges[n]:
        k = min(int(v * inv), n - 1)
        if v < edges[k]:
            k -= 1
        elif v >= edges[k + 1]:
            k += 1
        return k
    return int(math.floor(v / cell))


@leaf
def axis_cell(v, cell, g, inv, edges):
    """The reference's min(g - 1, int(v / cell)) and the interval [lo, hi) of v where it holds
    (empty for v < 0, where int() truncating towards zero differs from floor: a target an
    obstacle pushed out of the arena)."""
    if v < 0.0:
        return int(v / cell), np.inf, -np.inf
    k = floor_div(v, cell, inv, edges)
    if k >= g - 1:
        return g - 1, edges[g - 1], np.inf
    return k, edges[k], edges[k + 1]


@leaf
def cell_box(x, y, rs, cell, g, inv, edges):
    """The grids within reach rs of (x, y), as the reference's max(0, floor((x - rs) / cell))
    ... min(g - 1, floor((x + rs) / cell)) per axis."""
    c0 = 0 if x - rs < 0.0 else floor_div(x - rs, cell, inv, edges)
    c1 = min(g - 1, floor_div(x + rs, cell, inv, edges))
    r0 = 0 if y - rs < 0.0 else floor_div(y - rs, cell, inv, edges)
    r1 = min(g - 1, floor_div(y + rs, cell, inv, edges))
    return r0, r1, c0, c1


# -- neighbour grid -------------------------------------------------------------------------------
# Neighbour grid: one cell (every robot a candidate) unless the arena is at least this many
# interaction reaches wide and the swarm this large; measured in docs/performance.md.
NEIGHBOURS_AUTO, NEIGHBOURS_ALL, NEIGHBOURS_GRID = -1, 0, 1
_GRID_MIN_CELLS = 4  # per side
_GRID_MIN_ROBOTS = 12


def neighbour_grid_size(fp: np.ndarray, ip: np.ndarray, mode: int = NEIGHBOURS_AUTO) -> int:
    """Cells per side of the robot grid. A cell is at least the largest interaction reach
    (sensor, repulsion, robot diameter) wide, plus a margin for rounding, so every pair that can
    interact lies in the same or adjacent cells."""
    reach = max(fp[F.SENSOR], fp[F.RR2], math.sqrt(fp[F.DIAM2]))
    n = int(fp[F.SIZE] / (reach * (1.0 + 1e-9)))
    if mode == NEIGHBOURS_ALL or n < 3:
        return 1
    if mode == NEIGHBOURS_AUTO and (n < _GRID_MIN_CELLS or ip[I.ROBOTS] < _GRID_MIN_ROBOTS):
        return 1
    return n


@leaf
def grid_cell(x, n, inv):
    return min(n - 1, max(0, int(x * inv)))


@leaf  # grid only (large swarms): one call per step is noise there
def bin_robots(rob, nb):
    """Counting sort of the robots by grid cell (grid only: a single cell keeps order 0..R-1)."""
    start = nb.start
    for c in range(start.shape[0]):
        start[c] = 0
    for i in range(rob.x.shape[0]):
        c = grid_cell(rob.y[i], nb.n, nb.inv) * nb.n + grid_cell(rob.x[i], nb.n, nb.inv)
        nb.cell[i] = c
        start[c + 1] += 1
    for c in range(1, start.shape[0]):
        start[c] += start[c - 1]
    for i in range(rob.x.shape[0]):
        c = nb.cell[i]
        nb.order[start[c]] = i
        start[c] += 1
    for c in range(start.shape[0] - 1, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0
