"""The numba kernel: one compiled call runs a whole episode from plain arrays.

Stages mirror `reference` one for one (sense, account, switch modes, update memory, select goals,
sum forces, move robots, move targets) with the same floating-point expressions, so both produce
identical bits on the same SplitMix64 stream. Speed comes from structure, not tricks: squared
distances before any sqrt, target headings drawn only at leg changes (time to the next event is
drawn, not tested every step), memory updated only in the grids a robot observes, and G recomputed
only where F changed. No fastmath (it would break bit-identity), no prange (streams must reproduce).
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

import numba
import numpy as np

from . import forces
from .params import (
    EXITING, F_ABSENCE, F_ADD, F_ARRIVE2, F_CELL, F_DIAM2, F_GOOD2, F_PREF, F_PX0, F_PX1, F_PY0, F_PY1,
    F_RATIO, F_RO1, F_RO2, F_RO3, F_RR1, F_RR2, F_SENSOR, F_SENSOR2, F_SIZE, F_SPREAD, F_STAY, F_SUB,
    F_TSPEED, F_TURN, F_VMAX, I_CONDITIONAL, I_DOORS_ON, I_GRID, I_MEMORY, I_PC0, I_PC1, I_PR0,
    I_PR1, I_RESELECT, I_ROBOTS, I_STEPS, I_TARGETS, I_TIE, I_TIMEDIST, I_TRAJ_EVERY, I_WEIGHTING,
    INSIDE, M_A, M_CENSORED_MEAN, M_CLOSE, M_INSIDE, M_MIN_DIST, M_NCENSORED, M_NSEARCH, M_P,
    M_PER_ROBOT, M_PF, M_SS, M_TRACK_FRAC, N_METRICS, OUTSIDE, SEARCH, TRACK, KernelParams,
)

_SOURCES = ("kernel.py", "forces.py", "params.py")


def _cache_dir() -> str:
    """numba keys its cache on this file's timestamp only, so edits to forces.py or params.py
    would load a stale kernel. A directory named by the hash of all kernel sources cannot."""
    here = Path(__file__).parent
    digest = hashlib.sha256(b"".join((here / f).read_bytes() for f in _SOURCES)).hexdigest()[:16]
    root = os.environ.get("MUSEUM_LAB_CACHE_DIR") or str(here / ".numba_cache")
    return os.path.join(root, digest)


numba.config.CACHE_DIR = _cache_dir()

jit = numba.njit(cache=True, nogil=True, error_model="numpy")
inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")

attraction = inline(forces.attraction)
repulsion = inline(forces.repulsion)
weight = inline(forces.weight)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_BIG = 1 << 62
_TWO_PI = 2.0 * math.pi


@inline
def u01(rng):
    """SplitMix64 -> float in [0, 1) with 53 random bits (reference.SplitMix64 is the twin)."""
    x = rng[0] + _GOLDEN
    rng[0] = x
    z = (x ^ (x >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return np.float64(z >> _S11) * (1.0 / 9007199254740992.0)


@jit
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


@jit
def duration(rng, mean, dist, spread):
    if dist == 0:
        x = mean
    elif dist == 1:
        x = mean * (1.0 - spread + 2.0 * spread * u01(rng))
    else:
        x = -mean * math.log(1.0 - u01(rng))
    return max(1, int(math.ceil(x)))


@inline
def cell_of(x, y, cell, g):
    col = min(g - 1, int(x / cell))
    row = min(g - 1, int(y / cell))
    return row * g + col


# -- targets ----------------------------------------------------------------------------------
@jit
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


@jit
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


@jit
def move_targets(now, fp, ip, doors, obstacles, rng, tx, ty, tvx, tvy, state, leg_end, life_end):
    L = fp[F_SIZE]
    for j in range(tx.shape[0]):
        if state[j] == OUTSIDE:
            if now >= life_end[j]:
                k = int(u01(rng) * doors.shape[0])
                tx[j] = doors[k, 0]
                ty[j] = doors[k, 1]
                state[j] = INSIDE
                life_end[j] = now + duration(rng, fp[F_STAY], ip[I_TIMEDIST], fp[F_SPREAD])
                new_leg(j, now, fp, rng, tx, ty, tvx, tvy, leg_end)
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
            dx, dy = x - ox, y - oy
            d2 = dx * dx + dy * dy
            if d2 < orad * orad:
                d = math.sqrt(d2)
                if d > 0.0:
                    nx, ny = dx / d, dy / d
                    x, y = ox + nx * orad, oy + ny * orad
                    vdot = tvx[j] * nx + tvy[j] * ny
                    if vdot < 0.0:
                        tvx[j] = tvx[j] - 2.0 * vdot * nx
                        tvy[j] = tvy[j] - 2.0 * vdot * ny
        tx[j], ty[j] = x, y
        if state[j] == INSIDE and now >= life_end[j]:
            k = int(u01(rng) * doors.shape[0])
            leg_to(j, doors[k, 0], doors[k, 1], now, fp[F_TSPEED], tx, ty, tvx, tvy, leg_end)
            state[j] = EXITING
        elif now >= leg_end[j]:
            if state[j] == EXITING:
                state[j] = OUTSIDE
                life_end[j] = now + duration(rng, fp[F_ABSENCE], ip[I_TIMEDIST], fp[F_SPREAD])
            else:
                new_leg(j, now, fp, rng, tx, ty, tvx, tvy, leg_end)


# -- robots -----------------------------------------------------------------------------------
@jit
def sense(fp, ip, rx, ry, tx, ty, state, slist, sd, sdx, sdy, nsensed, count, dmin, tcell):
    """slist[i, :nsensed[i]] = targets robot i senses (target order) with distance and offset."""
    sensor2, cell, g = fp[F_SENSOR2], fp[F_CELL], ip[I_GRID]
    for j in range(tx.shape[0]):
        count[j] = 0
        dmin[j] = np.inf
        tcell[j] = cell_of(tx[j], ty[j], cell, g)
    for i in range(rx.shape[0]):
        n = 0
        for j in range(tx.shape[0]):
            if state[j] == OUTSIDE:
                continue
            dx, dy = tx[j] - rx[i], ty[j] - ry[i]
            d2 = dx * dx + dy * dy
            if d2 <= sensor2:
                d = math.sqrt(d2)
                slist[i, n] = j
                sd[i, n] = d
                sdx[i, n] = dx
                sdy[i, n] = dy
                n += 1
                count[j] += 1
                if d < dmin[j]:
                    dmin[j] = d
        nsensed[i] = n


@jit
def account(fp, rx, ry, state, nsensed, count, tcell, visits, acc, min_d2):
    n_obs = 0
    for j in range(count.shape[0]):
        if count[j] > 0:
            n_obs += 1
        if state[j] != OUTSIDE:
            acc[1] += 1
            visits[tcell[j]] += 1
    acc[0] += n_obs
    acc[2] += nsensed.sum()
    R = rx.shape[0]
    for i in range(R):
        for k in range(i + 1, R):
            dx, dy = rx[i] - rx[k], ry[i] - ry[k]
            d2 = dx * dx + dy * dy
            if d2 < min_d2[0]:
                min_d2[0] = d2
            if d2 < fp[F_DIAM2]:
                acc[4] += 1


@jit
def switch_modes(t, nsensed, mode, search_start, next_select, acc):
    for i in range(mode.shape[0]):
        if nsensed[i] > 0:
            if mode[i] == SEARCH:
                acc[5] += t - search_start[i]
                acc[6] += 1
                mode[i] = TRACK
        elif mode[i] == TRACK:
            mode[i] = SEARCH
            search_start[i] = t
            next_select[i] = t
        if mode[i] == TRACK:
            acc[3] += 1


@inline
def cell_box(x, y, rs, cell, g):
    c0 = max(0, int(math.floor((x - rs) / cell)))
    c1 = min(g - 1, int(math.floor((x + rs) / cell)))
    r0 = max(0, int(math.floor((y - rs) / cell)))
    r1 = min(g - 1, int(math.floor((y + rs) / cell)))
    return r0, r1, c0, c1


@inline
def eq1(F1, F2, c):
    """Eq. 1: g = sum f1*f2 / sum f2 over robots; never-observed grids (sum f2 = 0) are 0."""
    num, den = 0.0, 0.0
    for r in range(F1.shape[0]):
        num += F1[r, c] * F2[r, c]
        den += F2[r, c]
    return num / den if den > 0.0 else 0.0


@jit
def update_memory(t, fp, ip, rx, ry, slist, nsensed, tcell, F1, F2, G, g_stamp):
    """Section 1.2.1 on each robot's observable grids only; Eq. 1 only on the grids touched."""
    tau = float(t + 1)
    add, sub, sensor2, rs = fp[F_ADD], fp[F_SUB], fp[F_SENSOR2], fp[F_SENSOR]
    cell, g = fp[F_CELL], ip[I_GRID]
    shared = ip[I_MEMORY] == 2
    for i in range(rx.shape[0]):
        x, y = rx[i], ry[i]
        r0, r1, c0, c1 = cell_box(x, y, rs, cell, g)
        for row in range(r0, r1 + 1):
            dy = (row + 0.5) * cell - y
            for col in range(c0, c1 + 1):
                dx = (col + 0.5) * cell - x
                if dx * dx + dy * dy <= sensor2:
                    c = row * g + col
                    found = False
                    for s in range(nsensed[i]):
                        if tcell[slist[i, s]] == c:
                            found = True
                    f1, f2 = F1[i, c], F2[i, c]
                    F1[i, c] = (add if found else -sub) + f1 * f2 / tau
                    F2[i, c] = tau
    if shared:
        for i in range(rx.shape[0]):
            x, y = rx[i], ry[i]
            r0, r1, c0, c1 = cell_box(x, y, rs, cell, g)
            for row in range(r0, r1 + 1):
                dy = (row + 0.5) * cell - y
                for col in range(c0, c1 + 1):
                    dx = (col + 0.5) * cell - x
                    c = row * g + col
                    if dx * dx + dy * dy <= sensor2 and g_stamp[c] != t:
                        g_stamp[c] = t
                        G[c] = eq1(F1, F2, c)


@jit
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


@jit
def select_goals(t, fp, ip, rng, rx, ry, mode, gx, gy, next_select, F1, F2, G, due, score):
    memory, L, cell, g = ip[I_MEMORY], fp[F_SIZE], fp[F_CELL], ip[I_GRID]
    nearest = ip[I_TIE] == 0
    n_due = 0
    for i in range(rx.shape[0]):
        if mode[i] != SEARCH:
            continue
        dx, dy = gx[i] - rx[i], gy[i] - ry[i]
        if t >= next_select[i] or dx * dx + dy * dy < fp[F_ARRIVE2]:
            due[n_due] = i
            n_due += 1
    if n_due == 0:
        return
    c = 0
    if memory == 2:
        # Shared memory: every searching robot goes to the one most promising grid.
        n_due, cx, cy = 0, 0.0, 0.0
        for i in range(rx.shape[0]):
            if mode[i] == SEARCH:
                due[n_due] = i
                n_due += 1
                cx += rx[i]
                cy += ry[i]
        c = argmax_cell(G, cx / n_due, cy / n_due, cell, g, nearest)
    tau = float(t + 1)
    for k in range(n_due):
        i = due[k]
        if memory == 0:
            gx[i] = L * u01(rng)
            gy[i] = L * u01(rng)
        else:
            if memory == 1:
                for q in range(score.shape[0]):
                    score[q] = F1[i, q] * F2[i, q] / tau
                c = argmax_cell(score, rx[i], ry[i], cell, g, nearest)
            gx[i] = (c % g + 0.5) * cell
            gy[i] = (c // g + 0.5) * cell
        next_select[i] = t + ip[I_RESELECT]


@jit
def robot_force(i, fp, ip, rx, ry, gx, gy, obstacles, slist, sd, sdx, sdy, nsensed, count, dmin):
    """Eq. 2 with the conditional rule, plus repulsion from robots, walls and obstacles."""
    fx, fy = 0.0, 0.0
    n = nsensed[i]
    if n > 0:
        # Conditional rule: with no target within good range, follow the nearest one only
        # (weight 1), which is what avoids "hesitation" between opposite targets.
        follow_nearest = False
        if ip[I_CONDITIONAL] == 1:
            follow_nearest = True
            for s in range(n):
                if sd[i, s] * sd[i, s] <= fp[F_GOOD2]:
                    follow_nearest = False
        lo, hi = 0, n
        if follow_nearest:
            near = 0
            for s in range(n):
                if sd[i, s] < sd[i, near]:
                    near = s
            lo, hi = near, near + 1
        for s in range(lo, hi):
            d = sd[i, s]
            if d > 0.0:
                j = slist[i, s]
                w = 1.0 if follow_nearest else weight(d, dmin[j], count[j], ip[I_WEIGHTING], fp[F_RATIO])
                a = attraction(d, fp[F_RO1], fp[F_RO2], fp[F_RO3], fp[F_SENSOR])
                fx += w * a * sdx[i, s] / d
                fy += w * a * sdy[i, s] / d
    else:
        dx, dy = gx[i] - rx[i], gy[i] - ry[i]
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:
            fx += dx / d
            fy += dy / d
    rr1, rr2, L = fp[F_RR1], fp[F_RR2], fp[F_SIZE]
    x, y = rx[i], ry[i]
    for k in range(rx.shape[0]):
        if k == i:
            continue
        dx, dy = x - rx[k], y - ry[k]
        d2 = dx * dx + dy * dy
        if 0.0 < d2 < rr2 * rr2:
            d = math.sqrt(d2)
            r = repulsion(d, rr1, rr2)
            fx += r * dx / d
            fy += r * dy / d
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
    return fx, fy


@jit
def move_robot(i, fx, fy, fp, obstacles, rx, ry):
    vmax, L = fp[F_VMAX], fp[F_SIZE]
    mag = math.sqrt(fx * fx + fy * fy)
    if mag > 0.0:
        m1 = mag if mag < 1.0 else 1.0
        s = vmax * m1 / mag
        x, y = rx[i] + fx * s, ry[i] + fy * s
        x = 0.0 if x < 0.0 else (L if x > L else x)
        y = 0.0 if y < 0.0 else (L if y > L else y)
        for o in range(obstacles.shape[0]):
            ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
            dx, dy = x - ox, y - oy
            d2 = dx * dx + dy * dy
            if d2 < orad * orad:
                d = math.sqrt(d2)
                if d > 0.0:
                    x, y = ox + dx * orad / d, oy + dy * orad / d
        rx[i], ry[i] = x, y


@jit
def team_memory(F1, F2, out):
    for c in range(out.shape[0]):
        out[c] = eq1(F1, F2, c)


@jit
def finish(ip, steps, acc, min_d2, mode, search_start, visits):
    R, T, g = ip[I_ROBOTS], ip[I_TARGETS], ip[I_GRID]
    out = np.full(N_METRICS, np.nan)
    out[M_P] = acc[0] / steps
    out[M_A] = out[M_P] / T
    out[M_INSIDE] = acc[1] / steps
    out[M_PER_ROBOT] = acc[2] / (steps * R)
    out[M_TRACK_FRAC] = acc[3] / (steps * R)
    if R > 1:
        out[M_MIN_DIST] = math.sqrt(min_d2[0])
    out[M_CLOSE] = acc[4]
    if acc[6] > 0:
        out[M_SS] = acc[5] / acc[6]
    out[M_NSEARCH] = acc[6]
    n_open, open_sum = 0, 0
    for i in range(R):
        if mode[i] == SEARCH:
            n_open += 1
            open_sum += steps - search_start[i]
    out[M_NCENSORED] = n_open
    if n_open > 0:
        out[M_CENSORED_MEAN] = open_sum / n_open
    total = visits.sum()
    if total > 0:
        pref = 0
        for r in range(ip[I_PR0], ip[I_PR1] + 1):
            for c in range(ip[I_PC0], ip[I_PC1] + 1):
                pref += visits[r * g + c]
        npref = (ip[I_PR1] - ip[I_PR0] + 1) * (ip[I_PC1] - ip[I_PC0] + 1)
        out[M_PF] = pref / (npref * (total / (g * g)))
    return out


@jit
def simulate_episode(fp, ip, doors, obstacles, starts, seed):
    """Run one episode. Returns (metrics, visits, memory, traj_robots, traj_targets, traj_memory)."""
    R, T, g, steps = ip[I_ROBOTS], ip[I_TARGETS], ip[I_GRID], ip[I_STEPS]
    C, L, every = g * g, fp[F_SIZE], ip[I_TRAJ_EVERY]
    rng = np.empty(1, np.uint64)
    rng[0] = seed

    rx, ry = np.empty(R), np.empty(R)
    for i in range(R):
        if starts.shape[0] > 0:
            rx[i], ry[i] = starts[i, 0], starts[i, 1]
        else:
            rx[i], ry[i] = free_point(rng, L, obstacles)
    mode = np.full(R, SEARCH, np.int64)
    search_start = np.zeros(R, np.int64)
    next_select = np.zeros(R, np.int64)
    gx, gy = rx.copy(), ry.copy()

    tx, ty, tvx, tvy = np.zeros(T), np.zeros(T), np.zeros(T), np.zeros(T)
    state = np.full(T, OUTSIDE, np.int64)
    leg_end, life_end = np.zeros(T, np.int64), np.zeros(T, np.int64)
    for j in range(T):
        if ip[I_DOORS_ON] == 1:
            life_end[j] = int(math.ceil(u01(rng) * fp[F_ABSENCE]))
        else:
            tx[j], ty[j] = free_point(rng, L, obstacles)
            state[j] = INSIDE
            life_end[j] = _BIG
            new_leg(j, 0, fp, rng, tx, ty, tvx, tvy, leg_end)

    F1, F2 = np.zeros((R, C)), np.zeros((R, C))
    G, score = np.zeros(C), np.zeros(C)
    g_stamp = np.full(C, -1, np.int64)
    visits = np.zeros(C, np.int64)
    slist = np.zeros((R, T), np.int64)
    sd, sdx, sdy = np.zeros((R, T)), np.zeros((R, T)), np.zeros((R, T))
    nsensed, count, tcell = np.zeros(R, np.int64), np.zeros(T, np.int64), np.zeros(T, np.int64)
    dmin = np.zeros(T)
    due = np.zeros(R, np.int64)
    fxs, fys = np.zeros(R), np.zeros(R)
    acc = np.zeros(7, np.int64)  # P, inside, sensed, track, close, ss sum, completed searches
    min_d2 = np.full(1, np.inf)

    nf = 0 if every == 0 else (steps - 1) // every + 1
    traj_r, traj_t, traj_g = np.zeros((nf, R, 3)), np.zeros((nf, T, 3)), np.zeros((nf, C))

    for t in range(steps):
        sense(fp, ip, rx, ry, tx, ty, state, slist, sd, sdx, sdy, nsensed, count, dmin, tcell)
        account(fp, rx, ry, state, nsensed, count, tcell, visits, acc, min_d2)
        switch_modes(t, nsensed, mode, search_start, next_select, acc)
        if every > 0 and t % every == 0:
            f = t // every
            for i in range(R):
                traj_r[f, i, 0], traj_r[f, i, 1], traj_r[f, i, 2] = rx[i], ry[i], mode[i]
            for j in range(T):
                traj_t[f, j, 0], traj_t[f, j, 1], traj_t[f, j, 2] = tx[j], ty[j], state[j]
            if ip[I_MEMORY] > 0:
                team_memory(F1, F2, traj_g[f])
        if ip[I_MEMORY] > 0:
            update_memory(t, fp, ip, rx, ry, slist, nsensed, tcell, F1, F2, G, g_stamp)
        select_goals(t, fp, ip, rng, rx, ry, mode, gx, gy, next_select, F1, F2, G, due, score)
        for i in range(R):
            fxs[i], fys[i] = robot_force(i, fp, ip, rx, ry, gx, gy, obstacles, slist, sd, sdx, sdy,
                                         nsensed, count, dmin)
        for i in range(R):
            move_robot(i, fxs[i], fys[i], fp, obstacles, rx, ry)
        move_targets(t + 1, fp, ip, doors, obstacles, rng, tx, ty, tvx, tvy, state, leg_end, life_end)

    memory = np.zeros(C)
    if ip[I_MEMORY] > 0:
        team_memory(F1, F2, memory)
    metrics = finish(ip, steps, acc, min_d2, mode, search_start, visits)
    return metrics, visits, memory, traj_r, traj_t, traj_g


def run_episode(p: KernelParams, seed: int):
    """Python entry: same outputs as reference.run_episode."""
    return simulate_episode(p.fp, p.ip, p.doors, p.obstacles, p.starts, np.uint64(seed))
