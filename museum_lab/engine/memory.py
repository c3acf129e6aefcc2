"""Memory search: each robot's observable grids (kept while it cannot have changed them), the
Section 1.2.1 update, Eq. 1 brought up to date only where F changed, and the goal choice (over
imperfect communication: `converse`).
"""

from __future__ import annotations

import math

import numpy as np

from ..config.schema import Baseline, Goals, Memory, Occupied, TieBreak
from ..model.params import F, I, Mode, Reading
from .jit import leaf, stage
from .rules import (argmax_cell, chose_goal, entered, eq1, grid_found, local_score, memory_reading,
                    memory_update, message_arrives, u01, walk)
from .space import cell_box


@stage
def observe(i, x, y, fp, ip, mem):
    """Robot i's observable grids from (x, y) (centre within sensor range, box order as in the
    reference), and how far it may move before that set can change: less than every box grid's
    distance from the sensor edge (and half a grid: the box), minus a rounding margin."""
    sensor2, rs, cell, g = fp[F.SENSOR2], fp[F.SENSOR], fp[F.CELL], ip[I.GRID]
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
def reobserve(t, i, x, y, fp, ip, rob, mem, acc):
    """Robot i's observable grids recomputed at step t: the grids that left its range were last
    in it at t - 1; those that entered are counted as fresh ground (model/metrics.entered).
    held[i, c] = the recomputation in which c was last observable: the set differences in one
    pass over each list, not one search of a list per grid."""
    n_was = mem.n_obs[i]
    for k in range(n_was):
        rob.was_obs[k] = mem.obs_cells[i, k]
    observe(i, x, y, fp, ip, mem)
    rob.obs_gen[i] += 1
    now = rob.obs_gen[i]
    for k in range(mem.n_obs[i]):
        c = mem.obs_cells[i, k]
        if rob.held[i, c] != now - 1:
            entered(t, rob.looked[i, c], rob.mode[i] == Mode.SEARCH, ip[I.FRESH_AFTER], acc)
        rob.held[i, c] = now
    for k in range(n_was):
        c = rob.was_obs[k]
        if rob.held[i, c] != now:
            rob.looked[i, c] = t - 1


@stage
def look(t, fp, ip, rob, mem, acc):
    """Keep every robot's observable grids current (what `update_memory` reads), counting the
    grids entering its range; recomputed only once the robot may have changed them."""
    for i in range(rob.x.shape[0]):
        x, y = rob.x[i], rob.y[i]
        dx, dy = x - mem.obs_x[i], y - mem.obs_y[i]
        if not dx * dx + dy * dy < mem.obs_r2[i]:
            reobserve(t, i, x, y, fp, ip, rob, mem, acc)


@stage
def update_memory(t, fp, ip, rob, mem):
    """Section 1.2.1 on each robot's observable grids only (`look` has brought them up to date
    this step). With shared memory the grids whose F changed are marked: G, a function of F
    alone, is brought up to date when it is read. The reading of the rule (memory_reading) is
    decided per robot, so the grid loop only applies it."""
    tau = float(t + 1)
    add, sub = fp[F.ADD], fp[F.SUB]
    shared = ip[I.MEMORY] == Memory.shared
    F1, F2 = mem.F1, mem.F2
    for i in range(rob.x.shape[0]):
        reading = memory_reading(rob.mode[i], rob.phase_start[i], t, rob.nsensed[i], ip[I.FOUND], ip[I.UPDATE],
                                 ip[I.CREDIT])
        if reading == Reading.SKIP:
            continue
        for k in range(mem.n_obs[i]):
            c = mem.obs_cells[i, k]
            f1, f2 = F1[i, c], F2[i, c]
            F1[i, c] = memory_update(f1, f2, grid_found(reading, mem.seen[i, c] == t), add, sub, tau)
            F2[i, c] = tau
            if shared and mem.stale[c] == 0:
                mem.stale[c] = 1
                mem.stale_list[mem.n_stale[0]] = c
                mem.n_stale[0] += 1


@leaf
def refresh_shared(mem):
    """Eq. 1 for the grids whose F changed since G was last read."""
    for k in range(mem.n_stale[0]):
        c = mem.stale_list[k]
        mem.G[c] = eq1(mem.F1, mem.F2, c)
        mem.stale[c] = 0
    mem.n_stale[0] = 0


@stage
def own_goal(i, tau, fp, ip, rob, mem):
    """Local memory's choice (Section 1.2.2): robot i's argmax p over its own F."""
    for q in range(mem.score.shape[0]):
        mem.score[q] = local_score(mem.F1[i, q], mem.F2[i, q], tau)
    return argmax_cell(mem.score, rob.x[i], rob.y[i], fp[F.CELL], ip[I.GRID], ip[I.TIE] == TieBreak.nearest)


@stage
def set_goal(t, i, c, fp, ip, rob, mem, acc):
    """Robot i's goal becomes grid c's centre until its next re-selection."""
    cell, g = fp[F.CELL], ip[I.GRID]
    rob.gx[i] = (c % g + 0.5) * cell
    rob.gy[i] = (c // g + 0.5) * cell
    # the last step it sensed a target in c falls in its last track phase: a trail grid
    chose_goal(mem.seen[i, c] >= rob.phase_start[i], acc)
    rob.next_select[i] = t + ip[I.RESELECT]


@stage
def mark_due(t, fp, rob):
    """The searching robots due for a goal (re-selection time or arrival) into rob.due; how many."""
    n_due = 0
    for i in range(rob.x.shape[0]):
        if rob.mode[i] != Mode.SEARCH:
            continue
        dx, dy = rob.gx[i] - rob.x[i], rob.gy[i] - rob.y[i]
        if t >= rob.next_select[i] or dx * dx + dy * dy < fp[F.ARRIVE2]:
            rob.due[n_due] = i
            n_due += 1
    return n_due


@stage
def select_goals(t, fp, ip, rng, rob, mem, acc):
    memory, L = ip[I.MEMORY], fp[F.SIZE]
    if memory == Memory.none and ip[I.BASELINE] == Baseline.walk:
        for i in range(rob.x.shape[0]):
            if rob.mode[i] == Mode.SEARCH:
                walk(t, i, fp, rng, rob.x[i], rob.y[i], rob.hx, rob.hy, rob.next_select)
                rob.gx[i], rob.gy[i] = rob.x[i] + rob.hx[i], rob.y[i] + rob.hy[i]
        return
    if ip[I.COMM] == 1:
        converse(t, fp, ip, rng, rob, mem, acc)  # every step: messages travel with or without a goal due
        return
    due = rob.due
    n_due = mark_due(t, fp, rob)
    if n_due == 0:
        return
    c = 0
    if memory == Memory.shared:
        # Shared memory: every searching robot goes to the one most promising grid.
        n_due, cx, cy = 0, 0.0, 0.0
        for i in range(rob.x.shape[0]):
            if rob.mode[i] == Mode.SEARCH:
                due[n_due] = i
                n_due += 1
                cx += rob.x[i]
                cy += rob.y[i]
        refresh_shared(mem)
        if ip[I.SHARED_GOALS] != Goals.team or ip[I.OCCUPIED] != Occupied.ignore:
            designed_goals(t, fp, ip, rob, mem, acc, cx / n_due, cy / n_due)
            return
        c = argmax_cell(mem.G, cx / n_due, cy / n_due, fp[F.CELL], ip[I.GRID], ip[I.TIE] == TieBreak.nearest)
    tau = float(t + 1)
    for k in range(n_due):
        i = due[k]
        if memory == Memory.none:
            rob.gx[i] = L * u01(rng)
            rob.gy[i] = L * u01(rng)
            rob.next_select[i] = t + ip[I.RESELECT]
        else:
            if memory == Memory.local:
                c = own_goal(i, tau, fp, ip, rob, mem)
            set_goal(t, i, c, fp, ip, rob, mem, acc)


@leaf
def designed_goals(t, fp, ip, rob, mem, acc, cx, cy):
    """Shared memory's goals under the designs beyond the paper, for every searching robot (as
    the team re-selects): with occupied=avoid no grid a tracking robot observes is a goal; with
    goals=spread each robot, in index order, takes the most promising grid no earlier one took
    (ties by its own position), else all take the one most promising (ties by the centroid
    (cx, cy), as the paper's team)."""
    nearest = ip[I.TIE] == TieBreak.nearest
    for c in range(mem.G.shape[0]):
        mem.score[c] = mem.G[c]
    if ip[I.OCCUPIED] == Occupied.avoid:
        for i in range(rob.x.shape[0]):
            if rob.mode[i] == Mode.TRACK:
                for k in range(mem.n_obs[i]):
                    mem.score[mem.obs_cells[i, k]] = -math.inf
    c = argmax_cell(mem.score, cx, cy, fp[F.CELL], ip[I.GRID], nearest)
    for i in range(rob.x.shape[0]):
        if rob.mode[i] != Mode.SEARCH:
            continue
        if ip[I.SHARED_GOALS] == Goals.spread:
            c = argmax_cell(mem.score, rob.x[i], rob.y[i], fp[F.CELL], ip[I.GRID], nearest)
            mem.score[c] = -math.inf
        set_goal(t, i, c, fp, ip, rob, mem, acc)


@leaf
def converse(t, fp, ip, rng, rob, mem, acc):
    """Shared memory over imperfect communication (comm). Every robot sends its F, position, mode
    and whether it is due for a goal to each teammate; the messages sent delay steps ago
    arrive, each to the teammates in comm.range of the sender then, unless lost. A searching robot
    re-selects when due or called by a due searching teammate it hears, as shared memory's team
    does; it goes to the argmax of Eq. 1 over the tables it holds (its own and the last of each
    teammate), ties by the centroid of itself and the searching robots it heard. A robot that has
    heard no teammate yet chooses as local memory does: "if intercommunication is not available,
    they still function". With every message arriving at once this is shared memory exactly."""
    R, C, S = rob.x.shape[0], mem.F1.shape[1], mem.sent_x.shape[0]
    n_due = mark_due(t, fp, rob)
    now = t % S
    for j in range(R):
        mem.sent_x[now, j], mem.sent_y[now, j] = rob.x[j], rob.y[j]
        mem.sent_search[now, j] = 1 if rob.mode[j] == Mode.SEARCH else 0
        mem.sent_due[now, j] = 0
        for c in range(C):
            mem.sent_F1[now, j, c], mem.sent_F2[now, j, c] = mem.F1[j, c], mem.F2[j, c]
            mem.H1[j, j, c], mem.H2[j, j, c] = mem.F1[j, c], mem.F2[j, c]
    for k in range(n_due):
        mem.sent_due[now, rob.due[k]] = 1
    for i in range(R):
        for j in range(R):
            mem.got[i, j] = 0
    s = t - ip[I.DELAY]
    m = s % S if s >= 0 else now  # the messages arriving: none before the first delay has passed
    for j in range(R if s >= 0 else 0):
        for i in range(R):
            if i != j and message_arrives(mem.sent_x[m, i] - mem.sent_x[m, j], mem.sent_y[m, i] - mem.sent_y[m, j],
                                          fp[F.COMM_RANGE2], fp[F.COMM_LOSS], rng):
                mem.got[i, j], mem.heard[i] = 1, 1
                for c in range(C):
                    mem.H1[i, j, c], mem.H2[i, j, c] = mem.sent_F1[m, j, c], mem.sent_F2[m, j, c]
    tau = float(t + 1)
    for i in range(R):
        if rob.mode[i] != Mode.SEARCH:
            continue
        called = mem.sent_due[now, i] == 1
        for j in range(R):
            called = called or (mem.got[i, j] == 1 and mem.sent_search[m, j] == 1 and mem.sent_due[m, j] == 1)
        if not called:
            continue
        if mem.heard[i] == 0:
            set_goal(t, i, own_goal(i, tau, fp, ip, rob, mem), fp, ip, rob, mem, acc)
            continue
        n, cx, cy = 0, 0.0, 0.0
        for j in range(R):
            if j == i or (mem.got[i, j] == 1 and mem.sent_search[m, j] == 1):
                n += 1
                cx += rob.x[i] if j == i else mem.sent_x[m, j]
                cy += rob.y[i] if j == i else mem.sent_y[m, j]
        for c in range(C):
            mem.score[c] = eq1(mem.H1[i], mem.H2[i], np.uint64(c))  # as refresh_shared: one compiled eq1
        c = argmax_cell(mem.score, cx / n, cy / n, fp[F.CELL], ip[I.GRID], ip[I.TIE] == TieBreak.nearest)
        set_goal(t, i, c, fp, ip, rob, mem, acc)


@leaf
def team_memory(F1, F2, out):
    for c in range(out.shape[0]):
        out[c] = eq1(F1, F2, np.uint64(c))  # the grid index type refresh_shared has: one compiled eq1
