"""Plain-Python reference model of one episode: the test oracle for `kernel`.

Written for reading, not speed: Python lists and floats, one function per stage of the paper's
step (sense, account, switch mode, update memory, choose search goals, sum forces, move robots,
move targets). The numba kernel follows the same stages and the same floating-point expressions,
so on the same random stream the two agree bit for bit (tests/test_kernel_vs_reference.py).
"""

from __future__ import annotations

import math

import numpy as np

from . import params as P
from .rules import attraction, local_score, repulsion, rim_normal, weight

MASK = (1 << 64) - 1
BIG = 1 << 62  # "never": life end of targets that do not use doors
TWO_PI = 2.0 * math.pi



class SplitMix64:
    """The episode's random stream (same constants and float conversion as kernel.next_u01)."""

    def __init__(self, seed: int):
        self.x = seed & MASK

    def u01(self) -> float:
        self.x = (self.x + 0x9E3779B97F4A7C15) & MASK
        z = self.x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z = z ^ (z >> 31)
        return (z >> 11) * (1.0 / 9007199254740992.0)


class Episode:
    def __init__(self, p: P.KernelParams, seed: int):
        self.fp = [float(v) for v in p.fp]
        self.ip = [int(v) for v in p.ip]
        self.doors = [list(map(float, d)) for d in p.doors]
        self.obstacles = [list(map(float, o)) for o in p.obstacles]
        fp, ip = self.fp, self.ip
        self.rng = SplitMix64(seed)  # robots
        self.trng = SplitMix64(seed ^ P.TARGET_STREAM)  # targets: the same for every policy
        self.weight, self.local_score = weight, local_score
        if any(p.plugins):
            from ..config.plugins import resolve
            from .params import HOOKS

            for name, spec in zip(HOOKS, p.plugins):
                if spec:
                    fn = resolve(spec)
                    setattr(self, name, getattr(fn, "py_func", fn))  # plain Python: no compiled code
        self.R, self.T, self.grid = ip[P.I_ROBOTS], ip[P.I_TARGETS], ip[P.I_GRID]
        self.C = self.grid * self.grid
        R, T, C = self.R, self.T, self.C
        L = fp[P.F_SIZE]

        self.rx, self.ry = [0.0] * R, [0.0] * R
        for i in range(R):
            if len(p.starts) > 0:
                self.rx[i], self.ry[i] = float(p.starts[i, 0]), float(p.starts[i, 1])
            else:
                self.rx[i], self.ry[i] = self.free_point(L, self.rng)
        self.mode = [P.SEARCH] * R
        self.search_start = [0] * R
        self.next_select = [0] * R
        self.gx, self.gy = list(self.rx), list(self.ry)

        self.tx, self.ty, self.tvx, self.tvy = [0.0] * T, [0.0] * T, [0.0] * T, [0.0] * T
        self.state, self.leg_end, self.life_end = [P.OUTSIDE] * T, [0] * T, [0] * T
        for j in range(T):
            if ip[P.I_DOORS_ON]:
                self.life_end[j] = int(math.ceil(self.trng.u01() * fp[P.F_ABSENCE]))
            else:
                self.tx[j], self.ty[j] = self.free_point(L, self.trng)
                self.state[j] = P.INSIDE
                self.life_end[j] = BIG
                self.new_leg(j, 0)

        self.F1 = [[0.0] * C for _ in range(R)]
        self.F2 = [[0.0] * C for _ in range(R)]
        self.G = [0.0] * C
        self.g_stamp = [-1] * C
        self.visits = [0] * C
        self.sums = dict(P=0, inside=0, sensed=0, track=0, close=0, ss=0, n_ss=0)
        self.min_d2 = math.inf

    # -- random draws -------------------------------------------------------------------------
    def free_point(self, L: float, rng: SplitMix64):
        for _ in range(1000):
            x, y = L * rng.u01(), L * rng.u01()
            if not any((x - o[0]) * (x - o[0]) + (y - o[1]) * (y - o[1]) < o[2] * o[2] for o in self.obstacles):
                break
        return x, y

    def duration(self, mean: float) -> int:
        dist = self.ip[P.I_TIMEDIST]
        if dist == 0:
            x = mean
        elif dist == 1:
            s = self.fp[P.F_SPREAD]
            x = mean * (1.0 - s + 2.0 * s * self.trng.u01())
        else:
            x = -mean * math.log(1.0 - self.trng.u01())
        return max(1, int(math.ceil(x)))

    # -- targets ------------------------------------------------------------------------------
    def leg_to(self, j: int, wx: float, wy: float, now: int) -> None:
        speed = self.fp[P.F_TSPEED]
        dx, dy = wx - self.tx[j], wy - self.ty[j]
        d = math.sqrt(dx * dx + dy * dy)
        n = 1
        if d > 0.0:
            self.tvx[j], self.tvy[j] = speed * dx / d, speed * dy / d
            n = int(math.ceil(d / speed))
        else:
            self.tvx[j], self.tvy[j] = 0.0, 0.0
        self.leg_end[j] = now + max(1, n)

    def new_leg(self, j: int, now: int) -> None:
        fp, rng = self.fp, self.trng
        if rng.u01() < fp[P.F_PREF]:
            wx = fp[P.F_PX0] + rng.u01() * (fp[P.F_PX1] - fp[P.F_PX0])
            wy = fp[P.F_PY0] + rng.u01() * (fp[P.F_PY1] - fp[P.F_PY0])
            self.leg_to(j, wx, wy, now)
        else:
            theta = TWO_PI * rng.u01()
            self.tvx[j] = fp[P.F_TSPEED] * math.cos(theta)
            self.tvy[j] = fp[P.F_TSPEED] * math.sin(theta)
            n = int(math.ceil(-math.log(1.0 - rng.u01()) / fp[P.F_TURN]))
            self.leg_end[j] = now + max(1, n)

    def move_targets(self, now: int) -> None:
        L = self.fp[P.F_SIZE]
        for j in range(self.T):
            if self.state[j] == P.OUTSIDE:
                if now >= self.life_end[j]:
                    k = int(self.trng.u01() * len(self.doors))
                    self.tx[j], self.ty[j] = self.doors[k][0], self.doors[k][1]
                    self.state[j] = P.INSIDE
                    self.life_end[j] = now + self.duration(self.fp[P.F_STAY])
                    self.new_leg(j, now)
                continue
            x, y = self.tx[j] + self.tvx[j], self.ty[j] + self.tvy[j]
            if x < 0.0:
                x, self.tvx[j] = -x, -self.tvx[j]
            elif x > L:
                x, self.tvx[j] = 2.0 * L - x, -self.tvx[j]
            if y < 0.0:
                y, self.tvy[j] = -y, -self.tvy[j]
            elif y > L:
                y, self.tvy[j] = 2.0 * L - y, -self.tvy[j]
            for ox, oy, orad in self.obstacles:
                nx, ny = rim_normal(x, y, ox, oy, orad)
                if nx != 0.0 or ny != 0.0:
                    x, y = ox + nx * orad, oy + ny * orad
                    vdot = self.tvx[j] * nx + self.tvy[j] * ny
                    if vdot < 0.0:
                        self.tvx[j] = self.tvx[j] - 2.0 * vdot * nx
                        self.tvy[j] = self.tvy[j] - 2.0 * vdot * ny
            self.tx[j], self.ty[j] = x, y
            if self.state[j] == P.INSIDE and now >= self.life_end[j]:
                k = int(self.trng.u01() * len(self.doors))
                self.leg_to(j, self.doors[k][0], self.doors[k][1], now)
                self.state[j] = P.EXITING
            elif now >= self.leg_end[j]:
                if self.state[j] == P.EXITING:
                    self.state[j] = P.OUTSIDE
                    self.life_end[j] = now + self.duration(self.fp[P.F_ABSENCE])
                else:
                    self.new_leg(j, now)

    def cell_of(self, x: float, y: float) -> int:
        g, cell = self.grid, self.fp[P.F_CELL]
        col = min(g - 1, int(x / cell))
        row = min(g - 1, int(y / cell))
        return row * g + col

    # -- robots -------------------------------------------------------------------------------
    def sense(self):
        """sensed[i] = [(j, d, dx, dy)] in target order; per target: robots sensing, min distance."""
        fp = self.fp
        sensed = [[] for _ in range(self.R)]
        count, dmin = [0] * self.T, [math.inf] * self.T
        for i in range(self.R):
            for j in range(self.T):
                if self.state[j] == P.OUTSIDE:
                    continue
                dx, dy = self.tx[j] - self.rx[i], self.ty[j] - self.ry[i]
                d2 = dx * dx + dy * dy
                if d2 <= fp[P.F_SENSOR2]:
                    d = math.sqrt(d2)
                    sensed[i].append((j, d, dx, dy))
                    count[j] += 1
                    if d < dmin[j]:
                        dmin[j] = d
        return sensed, count, dmin

    def account(self, t: int, sensed, count) -> None:
        s = self.sums
        s["P"] += sum(1 for c in count if c > 0)
        s["sensed"] += sum(len(x) for x in sensed)
        for j in range(self.T):
            if self.state[j] != P.OUTSIDE:
                s["inside"] += 1
                self.visits[self.cell_of(self.tx[j], self.ty[j])] += 1
        for i in range(self.R):
            for k in range(i + 1, self.R):
                dx, dy = self.rx[i] - self.rx[k], self.ry[i] - self.ry[k]
                d2 = dx * dx + dy * dy
                if d2 < self.min_d2:
                    self.min_d2 = d2
                if d2 < self.fp[P.F_DIAM2]:
                    s["close"] += 1

    def switch_modes(self, t: int, sensed) -> None:
        for i in range(self.R):
            if sensed[i]:
                if self.mode[i] == P.SEARCH:
                    self.sums["ss"] += t - self.search_start[i]
                    self.sums["n_ss"] += 1
                    self.mode[i] = P.TRACK
            elif self.mode[i] == P.TRACK:
                self.mode[i] = P.SEARCH
                self.search_start[i] = t
                self.next_select[i] = t
        self.sums["track"] += sum(1 for m in self.mode if m == P.TRACK)

    def observable_cells(self, i: int):
        """Grid cells whose centre lies within robot i's sensor range (its bounding box only)."""
        fp, g = self.fp, self.grid
        cell, rs = fp[P.F_CELL], fp[P.F_SENSOR]
        x, y = self.rx[i], self.ry[i]
        c0, c1 = max(0, int(math.floor((x - rs) / cell))), min(g - 1, int(math.floor((x + rs) / cell)))
        r0, r1 = max(0, int(math.floor((y - rs) / cell))), min(g - 1, int(math.floor((y + rs) / cell)))
        for row in range(r0, r1 + 1):
            dy = (row + 0.5) * cell - y
            for col in range(c0, c1 + 1):
                dx = (col + 0.5) * cell - x
                if dx * dx + dy * dy <= fp[P.F_SENSOR2]:
                    yield row * g + col

    def update_memory(self, t: int, sensed) -> None:
        """Section 1.2.1 for every robot and observable grid; then Eq. 1 on the grids touched."""
        tau = float(t + 1)
        add, sub = self.fp[P.F_ADD], self.fp[P.F_SUB]
        for i in range(self.R):
            found_cells = [self.cell_of(self.tx[j], self.ty[j]) for j, _, _, _ in sensed[i]]
            for c in self.observable_cells(i):
                f1, f2 = self.F1[i][c], self.F2[i][c]
                self.F1[i][c] = (add if c in found_cells else -sub) + f1 * f2 / tau
                self.F2[i][c] = tau
        if self.ip[P.I_MEMORY] == 2:
            for i in range(self.R):
                for c in self.observable_cells(i):
                    if self.g_stamp[c] != t:
                        self.g_stamp[c] = t
                        self.G[c] = self.eq1(c)

    def eq1(self, c: int) -> float:
        num, den = 0.0, 0.0
        for r in range(self.R):
            num += self.F1[r][c] * self.F2[r][c]
            den += self.F2[r][c]
        return num / den if den > 0.0 else 0.0

    def argmax_cell(self, score, refx: float, refy: float) -> int:
        """Largest score; ties by nearest centre to (refx, refy) then lowest index (or index only)."""
        g, cell, nearest = self.grid, self.fp[P.F_CELL], self.ip[P.I_TIE] == 0
        best, best_c, best_d2 = -math.inf, 0, math.inf
        for c in range(self.C):
            v = score(c)
            if v > best or (nearest and v == best):
                dx = (c % g + 0.5) * cell - refx
                dy = (c // g + 0.5) * cell - refy
                d2 = dx * dx + dy * dy
                if v > best or d2 < best_d2:
                    best, best_c, best_d2 = v, c, d2
        return best_c

    def set_goal_cell(self, i: int, c: int) -> None:
        cell = self.fp[P.F_CELL]
        self.gx[i] = (c % self.grid + 0.5) * cell
        self.gy[i] = (c // self.grid + 0.5) * cell

    def select_goals(self, t: int) -> None:
        fp, ip = self.fp, self.ip
        memory, L = ip[P.I_MEMORY], fp[P.F_SIZE]
        due = []
        for i in range(self.R):
            if self.mode[i] != P.SEARCH:
                continue
            dx, dy = self.gx[i] - self.rx[i], self.gy[i] - self.ry[i]
            if t >= self.next_select[i] or dx * dx + dy * dy < fp[P.F_ARRIVE2]:
                due.append(i)
        if not due:
            return
        if memory == 2:
            # Shared memory: every searching robot goes to the one most promising grid.
            due = [i for i in range(self.R) if self.mode[i] == P.SEARCH]
            cx = sum(self.rx[i] for i in due) / len(due)
            cy = sum(self.ry[i] for i in due) / len(due)
            c = self.argmax_cell(lambda c: self.G[c], cx, cy)
        tau = float(t + 1)
        for i in due:
            if memory == 0:
                self.gx[i] = L * self.rng.u01()
                self.gy[i] = L * self.rng.u01()
            else:
                if memory == 1:
                    F1, F2 = self.F1[i], self.F2[i]
                    c = self.argmax_cell(lambda c: self.local_score(F1[c], F2[c], tau), self.rx[i], self.ry[i])
                self.set_goal_cell(i, c)
            self.next_select[i] = t + ip[P.I_RESELECT]

    def robot_force(self, i: int, sensed, count, dmin):
        """Eq. 2 with the conditional rule, plus repulsion from robots, walls and obstacles."""
        fp, ip = self.fp, self.ip
        fx, fy = 0.0, 0.0
        mine = sensed[i]
        if mine:
            # Conditional rule: with no target within good range, follow the nearest one only
            # (weight 1), which is what avoids "hesitation" between opposite targets.
            follow_nearest = ip[P.I_CONDITIONAL] and not any(d * d <= fp[P.F_GOOD2] for _, d, _, _ in mine)
            use = mine
            if follow_nearest:
                near = mine[0]
                for s in mine:
                    if s[1] < near[1]:
                        near = s
                use = [near]
            for j, d, dx, dy in use:
                if d > 0.0:
                    w = 1.0 if follow_nearest else self.weight(d, dmin[j], count[j], ip[P.I_WEIGHTING], fp[P.F_RATIO])
                    a = attraction(d, fp[P.F_RO1], fp[P.F_RO2], fp[P.F_RO3], fp[P.F_SENSOR])
                    fx += w * a * dx / d
                    fy += w * a * dy / d
        else:
            dx, dy = self.gx[i] - self.rx[i], self.gy[i] - self.ry[i]
            d = math.sqrt(dx * dx + dy * dy)
            if d > 0.0:
                fx += dx / d
                fy += dy / d
        rr1, rr2 = fp[P.F_RR1], fp[P.F_RR2]
        x, y, L = self.rx[i], self.ry[i], fp[P.F_SIZE]
        for k in range(self.R):
            if k == i:
                continue
            dx, dy = x - self.rx[k], y - self.ry[k]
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
        for ox, oy, orad in self.obstacles:
            dx, dy = x - ox, y - oy
            dc = math.sqrt(dx * dx + dy * dy)
            if dc > 0.0 and dc - orad < rr2:
                r = repulsion(dc - orad, rr1, rr2)
                fx += r * dx / dc
                fy += r * dy / dc
        return fx, fy

    def move_robots(self, forces) -> None:
        vmax, L = self.fp[P.F_VMAX], self.fp[P.F_SIZE]
        for i, (fx, fy) in enumerate(forces):
            mag = math.sqrt(fx * fx + fy * fy)
            if mag > 0.0:
                m1 = mag if mag < 1.0 else 1.0
                s = vmax * m1 / mag
                x, y = self.rx[i] + fx * s, self.ry[i] + fy * s
                x = 0.0 if x < 0.0 else (L if x > L else x)
                y = 0.0 if y < 0.0 else (L if y > L else y)
                for ox, oy, orad in self.obstacles:
                    nx, ny = rim_normal(x, y, ox, oy, orad)
                    if nx != 0.0 or ny != 0.0:
                        x, y = ox + nx * orad, oy + ny * orad
                self.rx[i], self.ry[i] = x, y

    # -- the episode --------------------------------------------------------------------------
    def record(self, frame: int, traj_r, traj_t, traj_g) -> None:
        for i in range(self.R):
            traj_r[frame, i] = (self.rx[i], self.ry[i], self.mode[i])
        for j in range(self.T):
            traj_t[frame, j] = (self.tx[j], self.ty[j], self.state[j])
        if self.ip[P.I_MEMORY] > 0:
            for c in range(self.C):
                traj_g[frame, c] = self.eq1(c)

    def step(self, t: int, traj=None) -> None:
        sensed, count, dmin = self.sense()
        self.account(t, sensed, count)
        self.switch_modes(t, sensed)
        every = self.ip[P.I_TRAJ_EVERY]
        if traj is not None and every > 0 and t % every == 0:
            self.record(t // every, *traj)
        if self.ip[P.I_MEMORY] > 0:
            self.update_memory(t, sensed)
        self.select_goals(t)
        forces = [self.robot_force(i, sensed, count, dmin) for i in range(self.R)]
        self.move_robots(forces)
        self.move_targets(t + 1)

    def results(self, steps: int) -> np.ndarray:
        s, out = self.sums, np.full(P.N_METRICS, np.nan)
        ip = self.ip
        out[P.M_P] = s["P"] / steps
        out[P.M_A] = out[P.M_P] / self.T
        out[P.M_INSIDE] = s["inside"] / steps
        out[P.M_PER_ROBOT] = s["sensed"] / (steps * self.R)
        out[P.M_TRACK_FRAC] = s["track"] / (steps * self.R)
        if self.R > 1:
            out[P.M_MIN_DIST] = math.sqrt(self.min_d2)
        out[P.M_CLOSE] = s["close"]
        if s["n_ss"] > 0:
            out[P.M_SS] = s["ss"] / s["n_ss"]
        out[P.M_NSEARCH] = s["n_ss"]
        open_ = [steps - self.search_start[i] for i in range(self.R) if self.mode[i] == P.SEARCH]
        out[P.M_NCENSORED] = len(open_)
        if open_:
            out[P.M_CENSORED_MEAN] = sum(open_) / len(open_)
        total = sum(self.visits)
        if total > 0:
            g = self.grid
            pref = sum(self.visits[r * g + c] for r in range(ip[P.I_PR0], ip[P.I_PR1] + 1)
                       for c in range(ip[P.I_PC0], ip[P.I_PC1] + 1))
            npref = (ip[P.I_PR1] - ip[P.I_PR0] + 1) * (ip[P.I_PC1] - ip[P.I_PC0] + 1)
            out[P.M_PF] = pref / (npref * (total / self.C))
        return out


def run_episode(p: P.KernelParams, seed: int):
    """Same outputs as kernel.simulate_episode: (metrics, visits, memory, traj_r, traj_t, traj_g)."""
    ep = Episode(p, seed)
    steps = int(p.ip[P.I_STEPS])
    nf = P.n_frames(p)
    traj = (np.zeros((nf, ep.R, 3)), np.zeros((nf, ep.T, 3)), np.zeros((nf, ep.C)))
    for t in range(steps):
        ep.step(t, traj)
    memory = np.array([ep.eq1(c) for c in range(ep.C)]) if ep.ip[P.I_MEMORY] > 0 else np.zeros(ep.C)
    return (ep.results(steps), np.array(ep.visits, dtype=np.int64), memory) + traj
