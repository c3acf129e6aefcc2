"""Robots: sensing (target by target, each target's Eq. 2 inputs complete before its terms are
added), the drive force of Eq. 2 and the conditional rule, robot-robot repulsion.
"""

from __future__ import annotations

import math

import numpy as np

from ..config.schema import EndsOn, Memory
from ..model.params import A, F, I, Mode, Where
from .jit import leaf, stage
from .rules import eq2_term, goal_pull, note_sensed, repulsion, tracking_drive, weight, within_good_range
from .space import axis_cell, grid_cell


@stage
def locate(j, x, y, cell, g, tgt, mem):
    """The memory grid of target j at (x, y), recomputed only when it crossed a grid line."""
    if not (tgt.x0[j] <= x < tgt.x1[j] and tgt.y0[j] <= y < tgt.y1[j]):
        col, tgt.x0[j], tgt.x1[j] = axis_cell(x, cell, g, mem.inv_cell, mem.edges)
        row, tgt.y0[j], tgt.y1[j] = axis_cell(y, cell, g, mem.inv_cell, mem.edges)
        tgt.cell[j] = row * g + col
    return tgt.cell[j]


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
    terms go to its robots once dmin_j and n_j are known, and a target with n_j = 1 to its robot's
    `sole` count. The step sums over targets (P, inside, sensed pairs, visits) are taken in the
    same pass; the robot-pair ones in `robot_pairs`. `ends` counts each robot's targets that may
    end a search: all, or under `ends_on: unwatched` those no robot tracking before the switch senses."""
    sensor2, cell, g = fp[F.SENSOR2], fp[F.CELL], ip[I.GRID]
    n_obs, n_in, n_sensed = 0, 0, 0
    stamp = ip[I.MEMORY] != Memory.none
    for i in range(rob.x.shape[0]):
        rob.nsensed[i], rob.sole[i], rob.ends[i], rob.good[i], rob.fresh[i] = 0, 0, 0, 0, 0
        rob.near_d[i], rob.ax[i], rob.ay[i] = np.inf, 0.0, 0.0
    for j in range(tgt.x.shape[0]):
        if tgt.state[j] == Where.OUTSIDE:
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
            note_sensed(i, j, t, rob.mode, rob.phase, rob.saw_step, rob.saw_phase, rob.fresh)
            if stamp:
                mem.seen[i, c] = t
        if n == 1:
            rob.sole[tgt.who[0]] += 1
        watched = False
        if ip[I.ENDS_ON] == EndsOn.unwatched:
            for s in range(n):
                watched = watched or rob.mode[tgt.who[s]] == Mode.TRACK
        if not watched:
            for s in range(n):
                rob.ends[tgt.who[s]] += 1
        n_in += 1
        mem.visits[c] += 1
        if n > 0:
            n_obs += 1
            n_sensed += n
    acc[A.OBSERVED] += n_obs
    acc[A.INSIDE] += n_in
    acc[A.SENSED] += n_sensed


@stage
def attract(i, d, dx, dy, dmin, n_sensing, fp, ip, rob):
    """Add one sensed target to robot i's Eq. 2 sum and to what the conditional rule needs."""
    rob.nsensed[i] += 1
    if within_good_range(d, fp[F.GOOD2]):
        rob.good[i] = 1
    if d < rob.near_d[i]:
        rob.near_d[i], rob.near_dx[i], rob.near_dy[i] = d, dx, dy
    if d > 0.0:
        w = weight(d, dmin, n_sensing, ip[I.WEIGHTING], fp[F.RATIO])
        tx, ty = eq2_term(d, dx, dy, w, fp[F.RO1], fp[F.RO2], fp[F.RO3], fp[F.SENSOR], fp[F.EDGE])
        rob.ax[i] += tx
        rob.ay[i] += ty


@stage
def drive_force(i, fp, ip, rob):
    """The tracking drive (model/rules.py) from what `sense` gathered, or for a searching robot
    (nothing sensed, or nothing that may end its search) the unit pull towards the search goal."""
    if rob.mode[i] == Mode.TRACK:
        return tracking_drive(ip[I.CONDITIONAL], rob.good[i] == 1, rob.ax[i], rob.ay[i], rob.near_d[i],
                              rob.near_dx[i], rob.near_dy[i], fp[F.RO1], fp[F.RO2], fp[F.RO3], fp[F.SENSOR],
                              fp[F.EDGE])
    return goal_pull(rob.gx[i], rob.gy[i], rob.x[i], rob.y[i])


@stage
def robot_pair(i, k, with_stats, fp, rob, acc, min_d2):
    """Robot k's repulsion on robot i, and the pair's statistics once (i < k)."""
    if i == k:
        return
    dx, dy = rob.x[i] - rob.x[k], rob.y[i] - rob.y[k]
    d2 = dx * dx + dy * dy
    if with_stats and i < k:
        if d2 < min_d2[0]:
            min_d2[0] = d2
        if d2 < fp[F.DIAM2]:
            acc[A.CLOSE] += 1
    rr2 = fp[F.RR2]
    if 0.0 < d2 < rr2 * rr2:
        d = math.sqrt(d2)
        r = repulsion(d, fp[F.RR1], rr2)
        rob.fx[i] += r * dx / d
        rob.fy[i] += r * dy / d


@stage
def robot_pairs(fp, nb, rob, acc, min_d2):
    """Add robot-robot repulsion to every robot's force partner by partner (index order, as the
    reference sums it), and take `account`'s pair statistics from the same distances."""
    if nb.n == 1:
        R = rob.x.shape[0]
        for k in range(R):
            for i in range(R):
                robot_pair(i, k, True, fp, rob, acc, min_d2)
    else:
        robot_pairs_grid(fp, nb, rob, acc, min_d2)


@leaf  # large swarms only, where one call per step is noise: compiled once, not into the step
def robot_pairs_grid(fp, nb, rob, acc, min_d2):
    R = rob.x.shape[0]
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
                if d2 < fp[F.DIAM2]:
                    acc[A.CLOSE] += 1
    for k in range(R):
        c = nb.cell[k]
        cx, cy = c % nb.n, c // nb.n
        for row in range(max(0, cy - 1), min(nb.n, cy + 2)):
            for col in range(max(0, cx - 1), min(nb.n, cx + 2)):
                cc = row * nb.n + col
                for q in range(nb.start[cc], nb.start[cc + 1]):
                    robot_pair(nb.order[q], k, stats_here, fp, rob, acc, min_d2)
