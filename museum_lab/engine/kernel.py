"""The numba kernel: one compiled call runs a whole episode in arrays allocated by `run_episode`.

Stages mirror `reference` one for one (sense, account, switch modes, update memory, select goals,
sum forces, move robots, move targets) with the same floating-point expressions added in the same
order, so both produce identical bits on the same SplitMix64 stream. No fastmath (it would break
bit-identity), no prange (streams must reproduce). docs/performance.md has the measurements; the
structure in short:

- `run_episode` allocates the whole state (grouped in named tuples of arrays) and makes one
  compiled call. That call allocates nothing, so it is compiled without numba's reference counting
  (atomic increments and decrements on every array handed between stages were most of the run
  time before), and the per-step stages are inlined into it, so a step makes no calls.
- Sensing runs target by target: each target's Eq. 2 inputs (dmin_j, n_j) are complete before its
  terms are added, and each robot still receives its targets in index order. Robot-robot repulsion
  runs partner by partner for the same reason. In large arenas with many robots both take their
  candidates from a grid of robots with cells one interaction reach wide, which changes which
  pairs are tested but not a single addition; small swarms loop over every robot.
- Squared distances before any sqrt; target headings drawn only at leg changes; memory updated only
  in the grids a robot observes (kept while the robot cannot have changed them); Eq. 1 recomputed
  only for grids whose F changed, and only when a shared-memory goal is chosen; grid indices by a
  multiply checked against exact grid-line thresholds instead of a division.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np

from ..model import rules as forces
from .cache import recover
from ..model.params import (
    EXITING, F_ABSENCE, F_ADD, F_ARRIVE2, F_CELL, F_DIAM2, F_GOOD2, F_PREF, F_PX0, F_PX1, F_PY0, F_PY1,
    F_RATIO, F_RO1, F_RO2, F_RO3, F_RR1, F_RR2, F_SENSOR, F_SENSOR2, F_SIZE, F_SPREAD, F_STAY,
    F_SUB, F_TSPEED, F_TURN, F_VMAX, I_CONDITIONAL, I_DOORS_ON, I_GRID, I_MEMORY, I_PC0, I_PC1,
    I_PR0, I_PR1, I_RESELECT, I_ROBOTS, I_STEPS, I_TARGETS, I_TIE, I_TIMEDIST, I_TRAJ_EVERY,
    I_WEIGHTING, INSIDE, M_A, M_CENSORED_MEAN, M_CLOSE, M_INSIDE, M_MIN_DIST, M_NCENSORED,
    M_NSEARCH, M_P, M_PER_ROBOT, M_PF, M_SS, M_TRACK_FRAC, N_METRICS, OUTSIDE, SEARCH, TRACK,
    TARGET_STREAM, KernelParams, n_frames,
)

_PACKAGE = Path(__file__).resolve().parent.parent
_SOURCES = sorted((_PACKAGE / "engine").glob("*.py")) + sorted((_PACKAGE / "model").glob("*.py"))


def _cache_dir() -> str:
    """numba keys its cache on each file's timestamp only, so an edit to a model rule would load a
    stale kernel. A directory named by the hash of every engine and model source cannot."""
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in _SOURCES)).hexdigest()[:16]
    root = os.environ.get("MUSEUM_LAB_CACHE_DIR") or str(_PACKAGE / ".numba_cache")
    return os.path.join(root, digest)


numba.config.CACHE_DIR = _cache_dir()

# Nothing below allocates, so none of it needs reference counting (`_nrt=False`).
_OPTS = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)
leaf = numba.njit(**_OPTS)  # scalar helpers: small enough for LLVM to inline
stage = numba.njit(inline="always", **_OPTS)  # take the state tuples: inlined as numba IR

attraction = leaf(forces.attraction)
repulsion = leaf(forces.repulsion)
weight = leaf(forces.weight)
local_score = leaf(forces.local_score)
rim_normal = leaf(forces.rim_normal)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_BIG = 1 << 62
_TWO_PI = 2.0 * math.pi

# Neighbour grid: one cell (every robot a candidate) unless the arena is at least this many
# interaction reaches wide and the swarm this large; measured in docs/performance.md.
NEIGHBOURS_AUTO, NEIGHBOURS_ALL, NEIGHBOURS_GRID = -1, 0, 1
_GRID_MIN_CELLS = 4  # per side
_GRID_MIN_ROBOTS = 12


class Robots(NamedTuple):
    x: np.ndarray
    y: np.ndarray
    gx: np.ndarray  # search goal
    gy: np.ndarray
    mode: np.ndarray  # SEARCH / TRACK
    search_start: np.ndarray
    next_select: np.ndarray
    nsensed: np.ndarray  # targets sensed this step
    good: np.ndarray  # 1 if one of them is within good range (conditional rule)
    near_d: np.ndarray  # the nearest of them (the first of equals): distance and offset
    near_dx: np.ndarray
    near_dy: np.ndarray
    ax: np.ndarray  # Eq. 2 weighted attraction, summed over sensed targets in index order
    ay: np.ndarray
    fx: np.ndarray  # total force
    fy: np.ndarray
    due: np.ndarray  # scratch: robots choosing a goal this step


class Targets(NamedTuple):
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    state: np.ndarray  # OUTSIDE / INSIDE / EXITING
    leg_end: np.ndarray
    life_end: np.ndarray
    cell: np.ndarray  # memory grid the target is in, valid while x0 <= x < x1 and y0 <= y < y1
    x0: np.ndarray
    x1: np.ndarray
    y0: np.ndarray
    y1: np.ndarray
    who: np.ndarray  # scratch, one target at a time: robots sensing it, distance, offset
    wd: np.ndarray
    wdx: np.ndarray
    wdy: np.ndarray


class Memory(NamedTuple):
    F1: np.ndarray  # (R, C) each robot's table (Section 1.2.1)
    F2: np.ndarray
    seen: np.ndarray  # (R, C) last step the robot sensed a target in the grid
    G: np.ndarray  # (C,) shared table (Eq. 1), current except in the stale grids
    stale: np.ndarray  # (C,) 1 = F changed since G was computed
    stale_list: np.ndarray  # the stale grids, n_stale[0] of them
    n_stale: np.ndarray
    obs_cells: np.ndarray  # (R, K) each robot's observable grids, n_obs of them, as seen from
    n_obs: np.ndarray  # (obs_x, obs_y) and valid within squared distance obs_r2 of it
    obs_x: np.ndarray
    obs_y: np.ndarray
    obs_r2: np.ndarray
    score: np.ndarray  # scratch for local-memory goal selection
    visits: np.ndarray  # target-steps per grid
    inv_cell: float  # 1 / cell
    edges: np.ndarray  # edges[k] = smallest float v with v / cell >= k


class Neighbours(NamedTuple):
    n: int  # cells per side (1 = a single cell: every robot is everyone's candidate)
    inv: float  # cells per metre
    reach2: float  # squared interaction reach: farther pairs never interact
    start: np.ndarray  # (n * n + 1,) cell c holds robots order[start[c]:start[c + 1]]
    order: np.ndarray  # robots sorted by cell (counting sort: index order within a cell)
    cell: np.ndarray  # each robot's cell


class Outputs(NamedTuple):
    metrics: np.ndarray
    visits: np.ndarray
    memory: np.ndarray
    traj_robots: np.ndarray
    traj_targets: np.ndarray
    traj_memory: np.ndarray
    acc: np.ndarray  # P, inside, sensed, track, close, ss sum, completed searches
    min_d2: np.ndarray


@leaf
def u01(rng):
    """SplitMix64 -> float in [0, 1) with 53 random bits (reference.SplitMix64 is the twin)."""
    x = rng[0] + _GOLDEN
    rng[0] = x
    z = (x ^ (x >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return np.float64(z >> _S11) * (1.0 / 9007199254740992.0)


@leaf
def free_point(rng, L, obstacles):
    x, y = 0.0, 0.0
    for _ in range(1000):
        x = L * u01(rng)
        y = L * u01(rng)
        inside = False
        for o in range(obstacles.shape[0]):
            dx, dy = x - obstacles[o, 0], y - obstacles[o, 1]
            if dx * dx + dy * dy < obstacles[o, 2] * obstacles[o, 2]:
                inside = True
        if not inside:
            break
    return x, y


@leaf
def duration(rng, mean, dist, spread):
    if dist == 0:
        x = mean
    elif dist == 1:
        x = mean * (1.0 - spread + 2.0 * spread * u01(rng))
    else:
        x = -mean * math.log(1.0 - u01(rng))
    return max(1, int(math.ceil(x)))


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


@stage
def locate(j, x, y, cell, g, tgt, mem):
    """The memory grid of target j at (x, y), recomputed only when it crossed a grid line."""
    if not (tgt.x0[j] <= x < tgt.x1[j] and tgt.y0[j] <= y < tgt.y1[j]):
        col, tgt.x0[j], tgt.x1[j] = axis_cell(x, cell, g, mem.inv_cell, mem.edges)
        row, tgt.y0[j], tgt.y1[j] = axis_cell(y, cell, g, mem.inv_cell, mem.edges)
        tgt.cell[j] = row * g + col
    return tgt.cell[j]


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
def neighbour_grid_size(fp: np.ndarray, ip: np.ndarray, mode: int = NEIGHBOURS_AUTO) -> int:
    """Cells per side of the robot grid. A cell is at least the largest interaction reach
    (sensor, repulsion, robot diameter) wide, plus a margin for rounding, so every pair that can
    interact lies in the same or adjacent cells."""
    reach = max(fp[F_SENSOR], fp[F_RR2], math.sqrt(fp[F_DIAM2]))
    n = int(fp[F_SIZE] / (reach * (1.0 + 1e-9)))
    if mode == NEIGHBOURS_ALL or n < 3:
        return 1
    if mode == NEIGHBOURS_AUTO and (n < _GRID_MIN_CELLS or ip[I_ROBOTS] < _GRID_MIN_ROBOTS):
        return 1
    return n


@leaf
def grid_cell(x, n, inv):
    return min(n - 1, max(0, int(x * inv)))


@stage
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


# -- targets --------------------------------------------------------------------------------------
@leaf
def leg_to(j, wx, wy, now, speed, tx, ty, tvx, tvy, leg_end):
    dx, dy = wx - tx[j], wy - ty[j]
    d = math.sqrt(dx * dx + dy * dy)
    n = 1
    if d > 0.0:
        tvx[j] = speed * dx / d
        tvy[j] = speed * dy / d
        n = int(math.ceil(d / speed))
    else:
        tvx[j] = 0.0
        tvy[j] = 0.0
    leg_end[j] = now + max(1, n)


@leaf
def new_leg(j, now, fp, rng, tx, ty, tvx, tvy, leg_end):
    if u01(rng) < fp[F_PREF]:
        wx = fp[F_PX0] + u01(rng) * (fp[F_PX1] - fp[F_PX0])
        wy = fp[F_PY0] + u01(rng) * (fp[F_PY1] - fp[F_PY0])
        leg_to(j, wx, wy, now, fp[F_TSPEED], tx, ty, tvx, tvy, leg_end)
    else:
        theta = _TWO_PI * u01(rng)
        tvx[j] = fp[F_TSPEED] * math.cos(theta)
        tvy[j] = fp[F_TSPEED] * math.sin(theta)
        n = int(math.ceil(-math.log(1.0 - u01(rng)) / fp[F_TURN]))
        leg_end[j] = now + max(1, n)


@stage
def place_targets(fp, ip, obstacles, rng, tgt):
    now = np.int64(0)  # not a literal 0, which would get its own compiled new_leg
    for j in range(tgt.x.shape[0]):
        if ip[I_DOORS_ON] == 1:
            tgt.life_end[j] = int(math.ceil(u01(rng) * fp[F_ABSENCE]))
        else:
            tgt.x[j], tgt.y[j] = free_point(rng, fp[F_SIZE], obstacles)
            tgt.state[j] = INSIDE
            tgt.life_end[j] = _BIG
            new_leg(j, now, fp, rng, tgt.x, tgt.y, tgt.vx, tgt.vy, tgt.leg_end)


@stage
def move_targets(now, fp, ip, doors, obstacles, rng, tgt):
    L = fp[F_SIZE]
    tx, ty, tvx, tvy, state = tgt.x, tgt.y, tgt.vx, tgt.vy, tgt.state
    for j in range(tx.shape[0]):
        if state[j] == OUTSIDE:
            if now >= tgt.life_end[j]:
                k = int(u01(rng) * doors.shape[0])
                tx[j] = doors[k, 0]
                ty[j] = doors[k, 1]
                state[j] = INSIDE
                tgt.life_end[j] = now + duration(rng, fp[F_STAY], ip[I_TIMEDIST], fp[F_SPREAD])
                new_leg(j, now, fp, rng, tx, ty, tvx, tvy, tgt.leg_end)
            continue
        x, y = tx[j] + tvx[j], ty[j] + tvy[j]
        if x < 0.0:
            x, tvx[j] = -x, -tvx[j]
        elif x > L:
            x, tvx[j] = 2.0 * L - x, -tvx[j]
        if y < 0.0:
            y, tvy[j] = -y, -tvy[j]
        elif y > L:
            y, tvy[j] = 2.0 * L - y, -tvy[j]
        for o in range(obstacles.shape[0]):
            ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
            nx, ny = rim_normal(x, y, ox, oy, orad)
            if nx != 0.0 or ny != 0.0:
                x, y = ox + nx * orad, oy + ny * orad
                vdot = tvx[j] * nx + tvy[j] * ny
                if vdot < 0.0:
                    tvx[j] = tvx[j] - 2.0 * vdot * nx
                    tvy[j] = tvy[j] - 2.0 * vdot * ny
        tx[j], ty[j] = x, y
        if state[j] == INSIDE and now >= tgt.life_end[j]:
            k = int(u01(rng) * doors.shape[0])
            leg_to(j, doors[k, 0], doors[k, 1], now, fp[F_TSPEED], tx, ty, tvx, tvy, tgt.leg_end)
            state[j] = EXITING
        elif now >= tgt.leg_end[j]:
            if state[j] == EXITING:
                state[j] = OUTSIDE
                tgt.life_end[j] = now + duration(rng, fp[F_ABSENCE], ip[I_TIMEDIST], fp[F_SPREAD])
            else:
                new_leg(j, now, fp, rng, tx, ty, tvx, tvy, tgt.leg_end)


# -- robots ---------------------------------------------------------------------------------------
@stage
def sense_pair(i, x, y, n, dmin, sensor2, rob, tgt):
    """Robot i senses the target at (x, y)? Then it is the target's robot n: return n + 1 and
    the updated smallest distance."""
    dx, dy = x - rob.x[i], y - rob.y[i]
    d2 = dx * dx + dy * dy
    if d2 <= sensor2:
        d = math.sqrt(d2)
        tgt.who[n], tgt.wd[n], tgt.wdx[n], tgt.wdy[n] = i, d, dx, dy
        return n + 1, min(d, dmin)
    return n, dmin


@stage
def sense(t, fp, ip, nb, rob, tgt, mem, acc):
    """Which robots sense which targets, target by target in index order; each target's Eq. 2
    terms go to its robots once dmin_j and n_j are known. The reference's `account` sums over
    targets (P, inside, sensed, visits) are taken in the same pass; the robot-pair ones in
    `robot_pairs`."""
    sensor2, cell, g = fp[F_SENSOR2], fp[F_CELL], ip[I_GRID]
    n_obs, n_in, n_sensed = 0, 0, 0
    stamp = ip[I_MEMORY] > 0
    for i in range(rob.x.shape[0]):
        rob.nsensed[i], rob.good[i] = 0, 0
        rob.near_d[i], rob.ax[i], rob.ay[i] = np.inf, 0.0, 0.0
    for j in range(tgt.x.shape[0]):
        if tgt.state[j] == OUTSIDE:
            continue
        x, y = tgt.x[j], tgt.y[j]
        c = locate(j, x, y, cell, g, tgt, mem)
        n, dmin = np.int64(0), np.inf  # np.int64: a literal 0 would get its own compiled attract
        if nb.n == 1:
            for i in range(rob.x.shape[0]):
                n, dmin = sense_pair(i, x, y, n, dmin, sensor2, rob, tgt)
        else:
            cx, cy = grid_cell(x, nb.n, nb.inv), grid_cell(y, nb.n, nb.inv)
            for row in range(max(0, cy - 1), min(nb.n, cy + 2)):
                for col in range(max(0, cx - 1), min(nb.n, cx + 2)):
                    cc = row * nb.n + col
                    for q in range(nb.start[cc], nb.start[cc + 1]):
                        n, dmin = sense_pair(nb.order[q], x, y, n, dmin, sensor2, rob, tgt)
        for s in range(n):
            i = tgt.who[s]
            attract(i, tgt.wd[s], tgt.wdx[s], tgt.wdy[s], dmin, n, fp, ip, rob)
            if stamp:
                mem.seen[i, c] = t
        n_in += 1
        mem.visits[c] += 1
        if n > 0:
            n_obs += 1
            n_sensed += n
    acc[0] += n_obs
    acc[1] += n_in
    acc[2] += n_sensed


@stage
def attract(i, d, dx, dy, dmin, n_sensing, fp, ip, rob):
    """Add one sensed target to robot i's Eq. 2 sum and to what the conditional rule needs."""
    rob.nsensed[i] += 1
    if d * d <= fp[F_GOOD2]:
        rob.good[i] = 1
    if d < rob.near_d[i]:
        rob.near_d[i], rob.near_dx[i], rob.near_dy[i] = d, dx, dy
    if d > 0.0:
        w = weight(d, dmin, n_sensing, ip[I_WEIGHTING], fp[F_RATIO])
        a = attraction(d, fp[F_RO1], fp[F_RO2], fp[F_RO3], fp[F_SENSOR])
        rob.ax[i] += w * a * dx / d
        rob.ay[i] += w * a * dy / d


@stage
def switch_modes(t, rob, acc):
    for i in range(rob.mode.shape[0]):
        if rob.nsensed[i] > 0:
            if rob.mode[i] == SEARCH:
                acc[5] += t - rob.search_start[i]
                acc[6] += 1
                rob.mode[i] = TRACK
        elif rob.mode[i] == TRACK:
            rob.mode[i] = SEARCH
            rob.search_start[i] = t
            rob.next_select[i] = t
        if rob.mode[i] == TRACK:
            acc[3] += 1


@leaf
def eq1(F1, F2, c):
    """Eq. 1: g = sum f1*f2 / sum f2 over robots; never-observed grids (sum f2 = 0) are 0."""
    num, den = 0.0, 0.0
    for r in range(F1.shape[0]):
        num += F1[r, c] * F2[r, c]
        den += F2[r, c]
    return num / den if den > 0.0 else 0.0


@stage
def observe(i, x, y, fp, ip, mem):
    """Robot i's observable grids from (x, y) (centre within sensor range, box order as in the
    reference), and how far it may move before that set can change: less than every box grid's
    distance from the sensor edge (and half a grid: the box), minus a rounding margin."""
    sensor2, rs, cell, g = fp[F_SENSOR2], fp[F_SENSOR], fp[F_CELL], ip[I_GRID]
    r0, r1, c0, c1 = cell_box(x, y, rs, cell, g, mem.inv_cell, mem.edges)
    n, slack = 0, 0.5 * cell
    for row in range(r0, r1 + 1):
        dy = (row + 0.5) * cell - y
        for col in range(c0, c1 + 1):
            dx = (col + 0.5) * cell - x
            d2 = dx * dx + dy * dy
            if d2 <= sensor2:
                mem.obs_cells[i, n] = row * g + col
                n += 1
            slack = min(slack, abs(math.sqrt(d2) - rs))
    slack -= 1e-9
    mem.n_obs[i] = n
    mem.obs_x[i], mem.obs_y[i] = x, y
    mem.obs_r2[i] = slack * slack if slack > 0.0 else -1.0


@stage
def update_memory(t, fp, ip, rob, mem):
    """Section 1.2.1 on each robot's observable grids only (kept from step to step while the
    robot cannot have changed them). With shared memory the grids whose F changed are marked:
    G, a function of F alone, is brought up to date when it is read."""
    tau = float(t + 1)
    add, sub = fp[F_ADD], fp[F_SUB]
    shared = ip[I_MEMORY] == 2
    F1, F2 = mem.F1, mem.F2
    for i in range(rob.x.shape[0]):
        x, y = rob.x[i], rob.y[i]
        dx, dy = x - mem.obs_x[i], y - mem.obs_y[i]
        if not dx * dx + dy * dy < mem.obs_r2[i]:
            observe(i, x, y, fp, ip, mem)
        for k in range(mem.n_obs[i]):
            c = mem.obs_cells[i, k]
            f1, f2 = F1[i, c], F2[i, c]
            F1[i, c] = (add if mem.seen[i, c] == t else -sub) + f1 * f2 / tau
            F2[i, c] = tau
            if shared and mem.stale[c] == 0:
                mem.stale[c] = 1
                mem.stale_list[mem.n_stale[0]] = c
                mem.n_stale[0] += 1


@stage
def refresh_shared(mem):
    """Eq. 1 for the grids whose F changed since G was last read."""
    for k in range(mem.n_stale[0]):
        c = mem.stale_list[k]
        mem.G[c] = eq1(mem.F1, mem.F2, c)
        mem.stale[c] = 0
    mem.n_stale[0] = 0


@leaf
def argmax_cell(score, refx, refy, cell, g, nearest):
    """Largest score; ties by nearest grid centre to (refx, refy), then lowest index."""
    best, best_c, best_d2 = -np.inf, 0, np.inf
    for c in range(score.shape[0]):
        v = score[c]
        if v > best or (nearest and v == best):
            dx = (c % g + 0.5) * cell - refx
            dy = (c // g + 0.5) * cell - refy
            d2 = dx * dx + dy * dy
            if v > best or d2 < best_d2:
                best, best_c, best_d2 = v, c, d2
    return best_c


@stage
def select_goals(t, fp, ip, rng, rob, mem):
    memory, L, cell, g = ip[I_MEMORY], fp[F_SIZE], fp[F_CELL], ip[I_GRID]
    nearest = ip[I_TIE] == 0
    due = rob.due
    n_due = 0
    for i in range(rob.x.shape[0]):
        if rob.mode[i] != SEARCH:
            continue
        dx, dy = rob.gx[i] - rob.x[i], rob.gy[i] - rob.y[i]
        if t >= rob.next_select[i] or dx * dx + dy * dy < fp[F_ARRIVE2]:
            due[n_due] = i
            n_due += 1
    if n_due == 0:
        return
    c = 0
    if memory == 2:
        # Shared memory: every searching robot goes to the one most promising grid.
        n_due, cx, cy = 0, 0.0, 0.0
        for i in range(rob.x.shape[0]):
            if rob.mode[i] == SEARCH:
                due[n_due] = i
                n_due += 1
                cx += rob.x[i]
                cy += rob.y[i]
        refresh_shared(mem)
        c = argmax_cell(mem.G, cx / n_due, cy / n_due, cell, g, nearest)
    tau = float(t + 1)
    for k in range(n_due):
        i = due[k]
        if memory == 0:
            rob.gx[i] = L * u01(rng)
            rob.gy[i] = L * u01(rng)
        else:
            if memory == 1:
                for q in range(mem.score.shape[0]):
                    mem.score[q] = local_score(mem.F1[i, q], mem.F2[i, q], tau)
                c = argmax_cell(mem.score, rob.x[i], rob.y[i], cell, g, nearest)
            rob.gx[i] = (c % g + 0.5) * cell
            rob.gy[i] = (c // g + 0.5) * cell
        rob.next_select[i] = t + ip[I_RESELECT]


@stage
def drive_force(i, fp, ip, rob):
    """Eq. 2 as summed in `sense`, or under the conditional rule with no target within good
    range the nearest target alone (weight 1: what avoids "hesitation" between opposite
    targets), or with nothing sensed the unit pull towards the search goal."""
    fx, fy = 0.0, 0.0
    if rob.nsensed[i] > 0:
        if ip[I_CONDITIONAL] == 1 and rob.good[i] == 0:
            d = rob.near_d[i]
            if d > 0.0:
                a = attraction(d, fp[F_RO1], fp[F_RO2], fp[F_RO3], fp[F_SENSOR])
                fx += 1.0 * a * rob.near_dx[i] / d
                fy += 1.0 * a * rob.near_dy[i] / d
        else:
            fx, fy = rob.ax[i], rob.ay[i]
    else:
        dx, dy = rob.gx[i] - rob.x[i], rob.gy[i] - rob.y[i]
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:
            fx += dx / d
            fy += dy / d
    return fx, fy


@stage
def robot_pair(i, k, with_stats, fp, rob, acc, min_d2):
    """Robot k's repulsion on robot i, and the pair's `account` statistics once (i < k)."""
    if i == k:
        return
    dx, dy = rob.x[i] - rob.x[k], rob.y[i] - rob.y[k]
    d2 = dx * dx + dy * dy
    if with_stats and i < k:
        if d2 < min_d2[0]:
            min_d2[0] = d2
        if d2 < fp[F_DIAM2]:
            acc[4] += 1
    rr2 = fp[F_RR2]
    if 0.0 < d2 < rr2 * rr2:
        d = math.sqrt(d2)
        r = repulsion(d, fp[F_RR1], rr2)
        rob.fx[i] += r * dx / d
        rob.fy[i] += r * dy / d


@stage
def robot_pairs(fp, nb, rob, acc, min_d2):
    """Add robot-robot repulsion to every robot's force partner by partner (index order, as the
    reference sums it), and take `account`'s pair statistics from the same distances."""
    R = rob.x.shape[0]
    if nb.n == 1:
        for k in range(R):
            for i in range(R):
                robot_pair(i, k, True, fp, rob, acc, min_d2)
        return
    # Grid: pairs in non-adjacent cells are beyond every interaction, and beyond the closest
    # pair so far once that is within the reach; until then the statistics see all pairs.
    stats_here = min_d2[0] <= nb.reach2
    if not stats_here:
        for i in range(R):
            for k in range(i + 1, R):
                dx, dy = rob.x[i] - rob.x[k], rob.y[i] - rob.y[k]
                d2 = dx * dx + dy * dy
                if d2 < min_d2[0]:
                    min_d2[0] = d2
                if d2 < fp[F_DIAM2]:
                    acc[4] += 1
    for k in range(R):
        c = nb.cell[k]
        cx, cy = c % nb.n, c // nb.n
        for row in range(max(0, cy - 1), min(nb.n, cy + 2)):
            for col in range(max(0, cx - 1), min(nb.n, cx + 2)):
                cc = row * nb.n + col
                for q in range(nb.start[cc], nb.start[cc + 1]):
                    robot_pair(nb.order[q], k, stats_here, fp, rob, acc, min_d2)


@stage
def boundary_force(i, fp, obstacles, rob):
    """Repulsion from the four walls and from the obstacles, added to robot i's force."""
    rr1, rr2, L = fp[F_RR1], fp[F_RR2], fp[F_SIZE]
    x, y = rob.x[i], rob.y[i]
    fx, fy = rob.fx[i], rob.fy[i]
    fx += repulsion(x, rr1, rr2)
    fx -= repulsion(L - x, rr1, rr2)
    fy += repulsion(y, rr1, rr2)
    fy -= repulsion(L - y, rr1, rr2)
    for o in range(obstacles.shape[0]):
        ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
        dx, dy = x - ox, y - oy
        dc = math.sqrt(dx * dx + dy * dy)
        if dc > 0.0 and dc - orad < rr2:
            r = repulsion(dc - orad, rr1, rr2)
            fx += r * dx / dc
            fy += r * dy / dc
    rob.fx[i], rob.fy[i] = fx, fy


@stage
def move_robot(i, fp, obstacles, rob):
    vmax, L = fp[F_VMAX], fp[F_SIZE]
    fx, fy = rob.fx[i], rob.fy[i]
    mag = math.sqrt(fx * fx + fy * fy)
    if mag > 0.0:
        m1 = mag if mag < 1.0 else 1.0
        s = vmax * m1 / mag
        x, y = rob.x[i] + fx * s, rob.y[i] + fy * s
        x = 0.0 if x < 0.0 else (L if x > L else x)
        y = 0.0 if y < 0.0 else (L if y > L else y)
        for o in range(obstacles.shape[0]):
            ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
            nx, ny = rim_normal(x, y, ox, oy, orad)
            if nx != 0.0 or ny != 0.0:
                x, y = ox + nx * orad, oy + ny * orad
        rob.x[i], rob.y[i] = x, y


@leaf
def team_memory(F1, F2, out):
    for c in range(out.shape[0]):
        out[c] = eq1(F1, F2, c)


@stage
def record(f, ip, rob, tgt, mem, out):
    for i in range(rob.x.shape[0]):
        out.traj_robots[f, i, 0], out.traj_robots[f, i, 1] = rob.x[i], rob.y[i]
        out.traj_robots[f, i, 2] = rob.mode[i]
    for j in range(tgt.x.shape[0]):
        out.traj_targets[f, j, 0], out.traj_targets[f, j, 1] = tgt.x[j], tgt.y[j]
        out.traj_targets[f, j, 2] = tgt.state[j]
    if ip[I_MEMORY] > 0:
        team_memory(mem.F1, mem.F2, out.traj_memory[f])


@stage
def finish(ip, rob, mem, out):
    R, T, g, steps = ip[I_ROBOTS], ip[I_TARGETS], ip[I_GRID], ip[I_STEPS]
    acc, m = out.acc, out.metrics
    m[M_P] = acc[0] / steps
    m[M_A] = m[M_P] / T
    m[M_INSIDE] = acc[1] / steps
    m[M_PER_ROBOT] = acc[2] / (steps * R)
    m[M_TRACK_FRAC] = acc[3] / (steps * R)
    if R > 1:
        m[M_MIN_DIST] = math.sqrt(out.min_d2[0])
    m[M_CLOSE] = acc[4]
    if acc[6] > 0:
        m[M_SS] = acc[5] / acc[6]
    m[M_NSEARCH] = acc[6]
    n_open, open_sum = 0, 0
    for i in range(R):
        if rob.mode[i] == SEARCH:
            n_open += 1
            open_sum += steps - rob.search_start[i]
    m[M_NCENSORED] = n_open
    if n_open > 0:
        m[M_CENSORED_MEAN] = open_sum / n_open
    total = 0
    for c in range(g * g):
        out.visits[c] = mem.visits[c]
        total += mem.visits[c]
    if total > 0:
        pref = 0
        for r in range(ip[I_PR0], ip[I_PR1] + 1):
            for c in range(ip[I_PC0], ip[I_PC1] + 1):
                pref += mem.visits[r * g + c]
        npref = (ip[I_PR1] - ip[I_PR0] + 1) * (ip[I_PC1] - ip[I_PC0] + 1)
        m[M_PF] = pref / (npref * (total / (g * g)))
    if ip[I_MEMORY] > 0:
        team_memory(mem.F1, mem.F2, out.memory)


@numba.njit(**_OPTS)
def simulate_episode(fp, ip, doors, obstacles, starts, rng, trng, nb, rob, tgt, mem, out):
    """Run one episode in the given state (fresh from `new_state`), writing `out`. Robots draw
    from `rng`, targets from `trng` (params.TARGET_STREAM)."""
    L, every = fp[F_SIZE], ip[I_TRAJ_EVERY]
    for i in range(rob.x.shape[0]):
        if starts.shape[0] > 0:
            rob.x[i], rob.y[i] = starts[i, 0], starts[i, 1]
        else:
            rob.x[i], rob.y[i] = free_point(rng, L, obstacles)
        rob.gx[i], rob.gy[i] = rob.x[i], rob.y[i]
    place_targets(fp, ip, obstacles, trng, tgt)
    for t in range(ip[I_STEPS]):
        if nb.n > 1:
            bin_robots(rob, nb)
        sense(t, fp, ip, nb, rob, tgt, mem, out.acc)
        switch_modes(t, rob, out.acc)
        if every > 0 and t % every == 0:
            record(t // every, ip, rob, tgt, mem, out)
        if ip[I_MEMORY] > 0:
            update_memory(t, fp, ip, rob, mem)
        select_goals(t, fp, ip, rng, rob, mem)
        for i in range(rob.x.shape[0]):
            rob.fx[i], rob.fy[i] = drive_force(i, fp, ip, rob)
        robot_pairs(fp, nb, rob, out.acc, out.min_d2)
        for i in range(rob.x.shape[0]):
            boundary_force(i, fp, obstacles, rob)
            move_robot(i, fp, obstacles, rob)
        move_targets(t + 1, fp, ip, doors, obstacles, trng, tgt)
    finish(ip, rob, mem, out)


def new_state(p: KernelParams, seed: int, neighbours: int = NEIGHBOURS_AUTO):
    """Every array an episode touches, allocated once: (rng, trng, nb, rob, tgt, mem, out)."""
    R, T, g = int(p.ip[I_ROBOTS]), int(p.ip[I_TARGETS]), int(p.ip[I_GRID])
    C, cell, nf = g * g, float(p.fp[F_CELL]), n_frames(p)

    def f(n=R):
        return np.zeros(n)

    def i(n=R, value=0):
        return np.full(n, value, np.int64)

    def index(n=R):  # unsigned: numba skips the negative-index wrap-around on these
        return np.zeros(n, np.uint64)

    rng = np.array([seed], np.uint64)
    trng = np.array([seed ^ TARGET_STREAM], np.uint64)
    n = neighbour_grid_size(p.fp, p.ip, neighbours)
    reach = max(p.fp[F_SENSOR], p.fp[F_RR2], math.sqrt(p.fp[F_DIAM2]))
    nb = Neighbours(n=n, inv=n / float(p.fp[F_SIZE]), reach2=float(reach * reach),
                    start=np.array([0] * (n * n) + [R], np.int64), order=np.arange(R, dtype=np.uint64),
                    cell=i())
    rob = Robots(x=f(), y=f(), gx=f(), gy=f(), mode=i(value=SEARCH), search_start=i(),
                 next_select=i(), nsensed=i(), good=i(), near_d=f(), near_dx=f(), near_dy=f(),
                 ax=f(), ay=f(), fx=f(), fy=f(), due=i())
    tgt = Targets(x=f(T), y=f(T), vx=f(T), vy=f(T), state=i(T, OUTSIDE), leg_end=i(T),
                  life_end=i(T), cell=index(T), x0=np.full(T, np.inf), x1=f(T),
                  y0=f(T), y1=f(T), who=index(), wd=f(), wdx=f(), wdy=f())
    # Quotients up to the far side of a sensor box come from the table; beyond it floor_div divides.
    n_edges = g + int(p.fp[F_SENSOR] / cell) + 3
    mem = Memory(F1=np.zeros((R, C)), F2=np.zeros((R, C)), seen=np.full((R, C), -1, np.int64),
                 G=f(C), stale=i(C), stale_list=index(C), n_stale=i(1),
                 obs_cells=index((R, (2 * int(p.fp[F_SENSOR] / cell) + 3) ** 2)),
                 n_obs=i(), obs_x=f(), obs_y=f(), obs_r2=np.full(R, -1.0), score=f(C), visits=i(C),
                 inv_cell=1.0 / cell, edges=grid_edges(cell, n_edges))
    out = Outputs(metrics=np.full(N_METRICS, np.nan), visits=i(C), memory=f(C),
                  traj_robots=np.zeros((nf, R, 3)), traj_targets=np.zeros((nf, T, 3)),
                  traj_memory=np.zeros((nf, C)), acc=i(7), min_d2=np.full(1, np.inf))
    return rng, trng, nb, rob, tgt, mem, out


@recover(numba.config.CACHE_DIR)  # a damaged cache entry: warn, delete, recompile
def run_episode(p: KernelParams, seed: int, neighbours: int = NEIGHBOURS_AUTO):
    """Same outputs as reference.run_episode: (metrics, visits, memory, traj_robots, traj_targets,
    traj_memory). `neighbours` forces the robot grid on (NEIGHBOURS_GRID, where the arena allows
    one) or off (NEIGHBOURS_ALL); the results are identical either way."""
    simulate = simulate_episode
    if any(p.plugins):
        from .plugins import variant

        simulate = variant(tuple(p.plugins))
    state = new_state(p, seed, neighbours)
    simulate(p.fp, p.ip, p.doors, p.obstacles, p.starts, *state)
    out = state[-1]
    return out.metrics, out.visits, out.memory, out.traj_robots, out.traj_targets, out.traj_memory
