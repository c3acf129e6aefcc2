"""The engine's episode state: named tuples of arrays, allocated once per episode by `new_state`.

Grouped by what they describe (robots, targets, memory, the neighbour grid, outputs) so a stage
takes the tuples it reads and writes; nothing here allocates during the episode.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..model.params import F, I, N_ACC, N_METRICS, TARGET_STREAM, KernelParams, Loss, Mode, Where, n_frames
from .space import grid_edges, neighbour_grid_size, NEIGHBOURS_AUTO


class Robots(NamedTuple):
    x: np.ndarray
    y: np.ndarray
    gx: np.ndarray  # search goal
    gy: np.ndarray
    mode: np.ndarray  # Mode.SEARCH / Mode.TRACK
    search_start: np.ndarray
    next_select: np.ndarray
    nsensed: np.ndarray  # targets sensed this step
    sole: np.ndarray  # of them, those no other robot senses
    ends: np.ndarray  # of them, those that may end a search (search_policy.ends_on)
    good: np.ndarray  # 1 if one of them is within good range (conditional rule)
    near_d: np.ndarray  # the nearest of them (the first of equals): distance and offset
    near_dx: np.ndarray
    near_dy: np.ndarray
    ax: np.ndarray  # Eq. 2 weighted attraction, summed over sensed targets in index order
    ay: np.ndarray
    fx: np.ndarray  # total force
    fy: np.ndarray
    due: np.ndarray  # scratch: robots choosing a goal this step
    th: np.ndarray  # heading (differential drive)
    hx: np.ndarray  # random-walk search direction (search_policy.baseline = walk)
    hy: np.ndarray
    fresh: np.ndarray  # 1 if a target sensed this step was not tracked in the last track phase
    phase: np.ndarray  # track phases begun
    phase_start: np.ndarray  # step the current track phase began
    cause: np.ndarray  # params.Loss: why the current search began
    first_find: np.ndarray  # step of the first sensed target (-1: none yet)
    saw_step: np.ndarray  # (R, T) last step the robot sensed the target
    saw_phase: np.ndarray  # (R, T) the track phase in which it last sensed it
    # what fresh_rate counts (engine/memory.py: reobserve); kept out of Tables, which leaf calls copy
    looked: np.ndarray  # (R, C) last step the grid was in the robot's range before it left (-1: never)
    held: np.ndarray  # (R, C) the robot's recomputation of its observable grids that last held the grid
    obs_gen: np.ndarray  # (R,) recomputations of its observable grids so far
    was_obs: np.ndarray  # scratch: a robot's observable grids before they are recomputed
    acting: np.ndarray  # 1 = the drive force is (ux, uy), an environment's action (0 in a job's episode)
    ux: np.ndarray
    uy: np.ndarray


class Targets(NamedTuple):
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    state: np.ndarray  # Where.OUTSIDE / Where.INSIDE / Where.EXITING
    leg_end: np.ndarray
    life_end: np.ndarray
    cell: np.ndarray  # memory grid the target is in, valid while x0 <= x < x1 and y0 <= y < y1
    x0: np.ndarray
    x1: np.ndarray
    y0: np.ndarray
    y1: np.ndarray
    paused: np.ndarray  # 1 while pausing at the end of a leg (stop-and-go visitors)
    who: np.ndarray  # scratch, one target at a time: robots sensing it, distance, offset
    wd: np.ndarray
    wdx: np.ndarray
    wdy: np.ndarray


class Tables(NamedTuple):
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
    # comm (engine/memory.py: converse), empty with perfect communication
    H1: np.ndarray  # (R, R, C) robot i's copy of robot j's table: its own, and the last received
    H2: np.ndarray
    sent_F1: np.ndarray  # (S, R, C) what each robot sent in the last S = delay + 1 steps: its table,
    sent_F2: np.ndarray
    sent_x: np.ndarray  # (S, R) its position,
    sent_y: np.ndarray
    sent_search: np.ndarray  # (S, R) 1 if it was searching,
    sent_due: np.ndarray  # (S, R) 1 if it was due for a goal
    got: np.ndarray  # (R, R) 1 = robot i received robot j's message this step
    heard: np.ndarray  # (R,) 1 = the robot has received a teammate's message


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
    acc: np.ndarray  # step sums, slots params.A
    speed: np.ndarray  # (1,) searching robots' speeds / v_max, summed
    min_d2: np.ndarray


def new_state(p: KernelParams, seed: int, neighbours: int = NEIGHBOURS_AUTO):
    """Every array an episode touches, allocated once: (rng, trng, nb, rob, tgt, mem, out)."""
    R, T, g = int(p.ip[I.ROBOTS]), int(p.ip[I.TARGETS]), int(p.ip[I.GRID])
    C, cell, nf = g * g, float(p.fp[F.CELL]), n_frames(p)

    def f(n=R):
        return np.zeros(n)

    def i(n=R, value=0):
        return np.full(n, value, np.int64)

    def index(n=R):  # unsigned: numba skips the negative-index wrap-around on these
        return np.zeros(n, np.uint64)

    rng = np.array([seed], np.uint64)  # robots' stream
    trng = np.array([seed ^ TARGET_STREAM], np.uint64)  # targets' stream: the same for every policy
    n = neighbour_grid_size(p.fp, p.ip, neighbours)
    reach = max(p.fp[F.SENSOR], p.fp[F.RR2], math.sqrt(p.fp[F.DIAM2]))
    nb = Neighbours(n=n, inv=n / float(p.fp[F.SIZE]), reach2=float(reach * reach),
                    start=np.array([0] * (n * n) + [R], np.int64), order=np.arange(R, dtype=np.uint64),
                    cell=i())
    K = (2 * int(p.fp[F.SENSOR] / cell) + 3) ** 2  # observable grids at most: the sensor's box
    rob = Robots(x=f(), y=f(), gx=f(), gy=f(), mode=i(value=Mode.SEARCH), search_start=i(),
                 next_select=i(), nsensed=i(), sole=i(), ends=i(), good=i(), near_d=f(), near_dx=f(), near_dy=f(),
                 ax=f(), ay=f(), fx=f(), fy=f(), due=i(), th=f(), hx=f(), hy=f(), fresh=i(), phase=i(),
                 phase_start=i(), cause=i(value=Loss.START), first_find=i(value=-1),
                 saw_step=np.full((R, T), -1, np.int64), saw_phase=np.full((R, T), -1, np.int64),
                 looked=np.full((R, C), -1, np.int64), held=np.full((R, C), -1, np.int64), obs_gen=i(),
                 was_obs=index(K), acting=i(), ux=f(), uy=f())
    tgt = Targets(x=f(T), y=f(T), vx=f(T), vy=f(T), state=i(T, Where.OUTSIDE), leg_end=i(T),
                  life_end=i(T), cell=index(T), x0=np.full(T, np.inf), x1=f(T),
                  y0=f(T), y1=f(T), paused=i(T), who=index(), wd=f(), wdx=f(), wdy=f())
    # Quotients up to the far side of a sensor box come from the table; beyond it floor_div divides.
    n_edges = g + int(p.fp[F.SENSOR] / cell) + 3
    Rc, S = (R, int(p.ip[I.DELAY]) + 1) if p.ip[I.COMM] else (0, 0)  # Rc robots, S steps of messages
    mem = Tables(F1=np.zeros((R, C)), F2=np.zeros((R, C)), seen=np.full((R, C), -1, np.int64),
                 G=f(C), stale=i(C), stale_list=index(C), n_stale=i(1),
                 obs_cells=index((R, K)), n_obs=i(), obs_x=f(), obs_y=f(), obs_r2=np.full(R, -1.0),
                 score=f(C), visits=i(C), inv_cell=1.0 / cell, edges=grid_edges(cell, n_edges),
                 H1=np.zeros((Rc, Rc, C)), H2=np.zeros((Rc, Rc, C)), sent_F1=np.zeros((S, Rc, C)),
                 sent_F2=np.zeros((S, Rc, C)), sent_x=np.zeros((S, Rc)), sent_y=np.zeros((S, Rc)),
                 sent_search=np.zeros((S, Rc), np.int64), sent_due=np.zeros((S, Rc), np.int64),
                 got=np.zeros((Rc, Rc), np.int64), heard=i(Rc))
    out = Outputs(metrics=np.full(N_METRICS, np.nan), visits=i(C), memory=f(C),
                  traj_robots=np.zeros((nf, R, 3)), traj_targets=np.zeros((nf, T, 3)),
                  traj_memory=np.zeros((nf, C)), acc=i(N_ACC), speed=f(1), min_d2=np.full(1, np.inf))
    return rng, trng, nb, rob, tgt, mem, out
