"""Plain-Python reference model of one episode: the test oracle for the engine.

Written for reading, not speed: Python lists and floats, one method per stage of the paper's step,
named as the engine's stages (sense, switch_modes, record, look, update_memory, select_goals,
drive_force, robot_pairs, boundary_force, step_robot, move_targets, finish). The rules themselves
(model/rules, stream, motion, metrics) are the very functions the engine compiles; what the
reference states plainly is what the engine does cleverly: sensing robot by robot rather than
target by target through a neighbour grid, every robot's observable grids recomputed every step,
G recomputed eagerly, grid indices by division. On the same random streams the two agree bit
for bit (tests/engine/test_kernel_vs_reference.py).
"""

from __future__ import annotations

import math
from collections import Counter
from types import SimpleNamespace

import numpy as np

from ..config.schema import Baseline, EndsOn, Goals, Memory, Occupied, TieBreak
from . import metrics, motion
from .params import (A, F, HOOKS, I, N_ACC, N_METRICS, TARGET_STREAM, KernelParams, Loss, Mode, Reading, Where,
                     n_frames)
from .rules import (argmax_cell, eq1, eq2_term, goal_pull, grid_found, local_score, memory_reading, memory_update,
                    message_arrives, repulsion, tracking_drive, weight, within_good_range)
from .stream import MASK, u01


class Episode:
    def __init__(self, p: KernelParams, seed: int):
        self.fp = [float(v) for v in p.fp]
        self.ip = [int(v) for v in p.ip]
        self.doors, self.obstacles = p.doors, p.obstacles
        fp, ip = self.fp, self.ip
        self.rng = [seed & MASK]  # robots
        self.trng = [(seed ^ TARGET_STREAM) & MASK]  # targets: the same for every policy
        self.weight, self.local_score = weight, local_score
        if any(p.plugins):
            from ..config.plugins import resolve

            for name, spec in zip(HOOKS, p.plugins):
                if spec:
                    fn = resolve(spec)
                    setattr(self, name, getattr(fn, "py_func", fn))  # plain Python: no compiled code
        self.R, self.T, self.grid = ip[I.ROBOTS], ip[I.TARGETS], ip[I.GRID]
        self.C = self.grid * self.grid
        R, T, C = self.R, self.T, self.C

        self.rx, self.ry, self.th = [0.0] * R, [0.0] * R, [0.0] * R
        motion.place_robots(ip, p.starts, fp[F.SIZE], self.obstacles, self.rng, self.rx, self.ry, self.th)
        self.mode = [Mode.SEARCH] * R
        self.search_start = [0] * R
        self.next_select = [0] * R
        self.gx, self.gy = list(self.rx), list(self.ry)
        self.hx, self.hy = [0.0] * R, [0.0] * R
        # what the search metrics count (model/metrics.py)
        self.fresh, self.phase, self.phase_start = [0] * R, [0] * R, [0] * R
        self.cause, self.first_find = [Loss.START] * R, [-1] * R
        self.saw_step, self.saw_phase = np.full((R, T), -1, np.int64), np.full((R, T), -1, np.int64)
        self.in_range = [set() for _ in range(R)]  # each robot's observable grids at the last step
        self.looked = [[-1] * C for _ in range(R)]  # the last step a grid was in it before it left
        self.trail = [set() for _ in range(R)]  # grids of the targets it sensed since its last track phase began
        self.speed = [0.0]  # searching robots' speeds / v_max, summed

        self.tgt = SimpleNamespace(x=[0.0] * T, y=[0.0] * T, vx=[0.0] * T, vy=[0.0] * T,
                                   state=[Where.OUTSIDE] * T, leg_end=[0] * T, life_end=[0] * T,
                                   paused=[0] * T)
        motion.place_targets(fp, ip, self.obstacles, self.trng, self.tgt)

        self.F1, self.F2 = np.zeros((R, C)), np.zeros((R, C))  # each robot's table (Section 1.2.1)
        self.G = [0.0] * C  # shared table (Eq. 1), recomputed every step for the grids observed
        self.g_stamp = [-1] * C
        # comm: each robot's copies of the tables (its own and the last received of each teammate),
        # the messages still travelling by the step they were sent, who has heard a teammate
        self.H1, self.H2 = np.zeros((R, R, C)), np.zeros((R, R, C))
        self.sent, self.heard = {}, [False] * R
        self.visits = [0] * C
        self.acc = [0] * N_ACC
        self.min_d2 = math.inf
        self.actions = {}  # robot -> (fx, fy): its drive force this step, an environment's action

    def locate(self, x: float, y: float) -> int:
        """The memory grid holding (x, y): row-major, the far walls in the last row/column."""
        g, cell = self.grid, self.fp[F.CELL]
        return min(g - 1, int(y / cell)) * g + min(g - 1, int(x / cell))

    # -- the step's stages -------------------------------------------------------------------
    def sense(self, t: int):
        """sensed[i] = [(j, d, dx, dy)] in target order; per target: robots sensing it and their
        smallest distance. Also the step sums over targets (P, inside, sensed pairs, visits)."""
        sensed = [[] for _ in range(self.R)]
        count, dmin = [0] * self.T, [math.inf] * self.T
        tgt = self.tgt
        self.fresh = [0] * self.R
        for i in range(self.R):
            for j in range(self.T):
                if tgt.state[j] == Where.OUTSIDE:
                    continue
                dx, dy = tgt.x[j] - self.rx[i], tgt.y[j] - self.ry[i]
                d2 = dx * dx + dy * dy
                if d2 <= self.fp[F.SENSOR2]:
                    d = math.sqrt(d2)
                    sensed[i].append((j, d, dx, dy))
                    metrics.note_sensed(i, j, t, self.mode, self.phase, self.saw_step, self.saw_phase, self.fresh)
                    count[j] += 1
                    dmin[j] = min(d, dmin[j])
        acc = self.acc
        acc[A.OBSERVED] += sum(1 for c in count if c > 0)
        acc[A.SENSED] += sum(len(s) for s in sensed)
        for j in range(self.T):
            if tgt.state[j] != Where.OUTSIDE:
                acc[A.INSIDE] += 1
                self.visits[self.locate(tgt.x[j], tgt.y[j])] += 1
        return sensed, count, dmin

    def switch_modes(self, t: int, sensed) -> None:
        """The mode switch (model/metrics.py), with each robot's targets no other robot senses and
        those that may end its search; a robot's trail gains the grids of the targets it senses, a new
        track phase starts a new trail."""
        robots_of = Counter(j for mine in sensed for j, _, _, _ in mine)
        sole = [sum(1 for j, _, _, _ in mine if robots_of[j] == 1) for mine in sensed]
        watched = {j for i, mine in enumerate(sensed) if self.mode[i] == Mode.TRACK for j, _, _, _ in mine}
        ends = [sum(1 for j, _, _, _ in mine if self.ip[I.ENDS_ON] == EndsOn.any or j not in watched)
                for mine in sensed]
        metrics.switch_modes(t, [len(s) for s in sensed], sole, ends, self.fresh, self.mode, self.search_start,
                             self.next_select, self.phase, self.phase_start, self.cause, self.first_find,
                             self.saw_step, self.saw_phase, self.tgt.state, self.acc)
        for i in range(self.R):
            if self.mode[i] == Mode.TRACK and self.phase_start[i] == t:
                self.trail[i] = set()
            self.trail[i].update(self.locate(self.tgt.x[j], self.tgt.y[j]) for j, _, _, _ in sensed[i])

    def look(self, t: int) -> None:
        """The grids entering each robot's range this step (fresh ground: model/metrics.entered)
        and the last step of those that left it."""
        for i in range(self.R):
            now = set(self.observable_cells(i))
            for c in now - self.in_range[i]:
                metrics.entered(t, self.looked[i][c], self.mode[i] == Mode.SEARCH, self.ip[I.FRESH_AFTER], self.acc)
            for c in self.in_range[i] - now:
                self.looked[i][c] = t - 1
            self.in_range[i] = now

    def record(self, frame: int, traj_r, traj_t, traj_g) -> None:
        tgt = self.tgt
        for i in range(self.R):
            traj_r[frame, i] = (self.rx[i], self.ry[i], self.mode[i])
        for j in range(self.T):
            traj_t[frame, j] = (tgt.x[j], tgt.y[j], tgt.state[j])
        if self.ip[I.MEMORY] != Memory.none:
            for c in range(self.C):
                traj_g[frame, c] = eq1(self.F1, self.F2, c)

    def observable_cells(self, i: int):
        """Grid cells whose centre lies within robot i's sensor range (its bounding box only)."""
        fp, g = self.fp, self.grid
        cell, rs = fp[F.CELL], fp[F.SENSOR]
        x, y = self.rx[i], self.ry[i]
        c0, c1 = max(0, int(math.floor((x - rs) / cell))), min(g - 1, int(math.floor((x + rs) / cell)))
        r0, r1 = max(0, int(math.floor((y - rs) / cell))), min(g - 1, int(math.floor((y + rs) / cell)))
        for row in range(r0, r1 + 1):
            dy = (row + 0.5) * cell - y
            for col in range(c0, c1 + 1):
                dx = (col + 0.5) * cell - x
                if dx * dx + dy * dy <= fp[F.SENSOR2]:
                    yield row * g + col

    def update_memory(self, t: int, sensed) -> None:
        """Section 1.2.1 for every robot that updates (under the configured reading) and each of its
        observable grids; then Eq. 1 on the grids touched."""
        tau = float(t + 1)
        add, sub, ip = self.fp[F.ADD], self.fp[F.SUB], self.ip
        readings = [memory_reading(self.mode[i], self.phase_start[i], t, len(sensed[i]), ip[I.FOUND], ip[I.UPDATE],
                                   ip[I.CREDIT]) for i in range(self.R)]
        updating = [i for i in range(self.R) if readings[i] != Reading.SKIP]
        for i in updating:
            there = [self.locate(self.tgt.x[j], self.tgt.y[j]) for j, _, _, _ in sensed[i]]
            for c in self.observable_cells(i):
                found = grid_found(readings[i], c in there)
                self.F1[i, c] = memory_update(self.F1[i, c], self.F2[i, c], found, add, sub, tau)
                self.F2[i, c] = tau
        if self.ip[I.MEMORY] == Memory.shared:
            for i in updating:
                for c in self.observable_cells(i):
                    if self.g_stamp[c] != t:
                        self.g_stamp[c] = t
                        self.G[c] = eq1(self.F1, self.F2, c)

    def argmax_cell(self, score, refx: float, refy: float) -> int:
        return argmax_cell(score, refx, refy, self.fp[F.CELL], self.grid, self.ip[I.TIE] == TieBreak.nearest)

    def select_goals(self, t: int) -> None:
        """Searching robots due for a goal (re-selection time or arrival) choose one: a uniform
        random point (no memory), their own argmax p (local), or together the argmax g (shared)."""
        fp, ip = self.fp, self.ip
        memory, L = ip[I.MEMORY], fp[F.SIZE]
        if memory == Memory.none and ip[I.BASELINE] == Baseline.walk:
            for i in range(self.R):
                if self.mode[i] == Mode.SEARCH:
                    motion.walk(t, i, fp, self.rng, self.rx[i], self.ry[i], self.hx, self.hy, self.next_select)
                    self.gx[i], self.gy[i] = self.rx[i] + self.hx[i], self.ry[i] + self.hy[i]
            return
        due = []
        for i in range(self.R):
            if self.mode[i] != Mode.SEARCH:
                continue
            dx, dy = self.gx[i] - self.rx[i], self.gy[i] - self.ry[i]
            if t >= self.next_select[i] or dx * dx + dy * dy < fp[F.ARRIVE2]:
                due.append(i)
        if ip[I.COMM]:
            self.converse(t, due)  # every step: messages travel with or without a goal due
            return
        if not due:
            return
        c = 0
        if memory == Memory.shared:
            # Shared memory: every searching robot goes to the one most promising grid.
            due = [i for i in range(self.R) if self.mode[i] == Mode.SEARCH]
            cx = sum(self.rx[i] for i in due) / len(due)
            cy = sum(self.ry[i] for i in due) / len(due)
            if ip[I.SHARED_GOALS] != Goals.team or ip[I.OCCUPIED] != Occupied.ignore:
                self.designed_goals(t, due, cx, cy)
                return
            c = self.argmax_cell(self.G, cx, cy)
        tau = float(t + 1)
        for i in due:
            if memory == Memory.none:
                self.gx[i] = L * u01(self.rng)
                self.gy[i] = L * u01(self.rng)
                self.next_select[i] = t + ip[I.RESELECT]
            else:
                self.set_goal(t, i, self.own_goal(i, tau) if memory == Memory.local else c)

    def designed_goals(self, t: int, searching, cx: float, cy: float) -> None:
        """Shared memory's goals under the designs beyond the paper (the engine's `designed_goals`):
        grids tracking robots observe taken out (occupied=avoid); one goal for all, or each robot
        the best grid left (goals=spread)."""
        score = list(self.G)
        if self.ip[I.OCCUPIED] == Occupied.avoid:
            for i in range(self.R):
                if self.mode[i] == Mode.TRACK:
                    for c in self.observable_cells(i):
                        score[c] = -math.inf
        c = self.argmax_cell(score, cx, cy)
        for i in searching:
            if self.ip[I.SHARED_GOALS] == Goals.spread:
                c = self.argmax_cell(score, self.rx[i], self.ry[i])
                score[c] = -math.inf
            self.set_goal(t, i, c)

    def own_goal(self, i: int, tau: float) -> int:
        """Local memory's choice (Section 1.2.2): robot i's argmax p over its own F."""
        score = [self.local_score(self.F1[i, q], self.F2[i, q], tau) for q in range(self.C)]
        return self.argmax_cell(score, self.rx[i], self.ry[i])

    def set_goal(self, t: int, i: int, c: int) -> None:
        g, cell = self.grid, self.fp[F.CELL]
        self.gx[i] = (c % g + 0.5) * cell
        self.gy[i] = (c // g + 0.5) * cell
        metrics.chose_goal(c in self.trail[i], self.acc)
        self.next_select[i] = t + self.ip[I.RESELECT]

    def converse(self, t: int, due) -> None:
        """Shared memory over imperfect communication (comm; the engine's `converse` says what it
        models): this step's messages are sent, those of `delay` steps ago arrive, and the robots
        due or called by a teammate they hear choose their goals from the tables they hold."""
        fp, R = self.fp, self.R
        self.sent[t] = SimpleNamespace(F1=self.F1.copy(), F2=self.F2.copy(), x=list(self.rx), y=list(self.ry),
                                       search=[m == Mode.SEARCH for m in self.mode], due=[i in due for i in range(R)])
        msg = self.sent.pop(t - self.ip[I.DELAY], None)  # the messages arriving now (none in the first steps)
        for i in range(R):
            self.H1[i, i], self.H2[i, i] = self.F1[i], self.F2[i]  # its own table, current
        got = [[False] * R for _ in range(R)]
        if msg is not None:
            for j in range(R):
                for i in range(R):
                    if i != j and message_arrives(msg.x[i] - msg.x[j], msg.y[i] - msg.y[j], fp[F.COMM_RANGE2],
                                                  fp[F.COMM_LOSS], self.rng):
                        got[i][j] = self.heard[i] = True
                        self.H1[i, j], self.H2[i, j] = msg.F1[j], msg.F2[j]
        tau = float(t + 1)
        for i in range(R):
            team = [j for j in range(R) if j == i or (got[i][j] and msg.search[j])]  # itself, the searchers it heard
            if self.mode[i] != Mode.SEARCH or not (i in due or any(msg.due[j] for j in team if j != i)):
                continue
            if not self.heard[i]:
                self.set_goal(t, i, self.own_goal(i, tau))
                continue
            cx = sum(self.rx[i] if j == i else msg.x[j] for j in team) / len(team)
            cy = sum(self.ry[i] if j == i else msg.y[j] for j in team) / len(team)
            self.set_goal(t, i, self.argmax_cell([eq1(self.H1[i], self.H2[i], q) for q in range(self.C)], cx, cy))

    def drive_force(self, i: int, sensed, count, dmin):
        """The tracking drive (model/rules.py) from the Eq. 2 sum over the sensed targets (in target
        order), whether one is within good range, and the nearest; for a searching robot (nothing
        sensed, or nothing that may end its search) the unit pull towards the search goal."""
        fp, ip = self.fp, self.ip
        mine = sensed[i]
        if self.mode[i] == Mode.SEARCH:  # nothing sensed, or only targets that may not end its search
            return goal_pull(self.gx[i], self.gy[i], self.rx[i], self.ry[i])
        shape = (fp[F.RO1], fp[F.RO2], fp[F.RO3], fp[F.SENSOR], fp[F.EDGE])
        ax, ay = 0.0, 0.0
        good = any(within_good_range(d, fp[F.GOOD2]) for _, d, _, _ in mine)
        _, near_d, near_dx, near_dy = min(mine, key=lambda s: s[1])  # the first of the nearest
        for j, d, dx, dy in mine:
            if d > 0.0:
                tx, ty = eq2_term(d, dx, dy, self.weight(d, dmin[j], count[j], ip[I.WEIGHTING], fp[F.RATIO]), *shape)
                ax += tx
                ay += ty
        return tracking_drive(ip[I.CONDITIONAL], good, ax, ay, near_d, near_dx, near_dy, *shape)

    def robot_pairs(self, forces) -> None:
        """Add robot-robot repulsion (Fig. 1b) to each robot's force, partner by partner in index
        order, and the pair statistics (closest distance, pairs closer than a diameter)."""
        rr1, rr2 = self.fp[F.RR1], self.fp[F.RR2]
        for i in range(self.R):
            fx, fy = forces[i]
            for k in range(self.R):
                if k == i:
                    continue
                dx, dy = self.rx[i] - self.rx[k], self.ry[i] - self.ry[k]
                d2 = dx * dx + dy * dy
                if i < k:
                    self.min_d2 = min(self.min_d2, d2)
                    if d2 < self.fp[F.DIAM2]:
                        self.acc[A.CLOSE] += 1
                if 0.0 < d2 < rr2 * rr2:
                    d = math.sqrt(d2)
                    r = repulsion(d, rr1, rr2)
                    fx += r * dx / d
                    fy += r * dy / d
            forces[i] = (fx, fy)

    def forces(self, sensed, count, dmin):
        """Every robot's total force: drive, robot pairs, walls and obstacles."""
        forces = [self.actions[i] if i in self.actions else self.drive_force(i, sensed, count, dmin)
                  for i in range(self.R)]
        self.robot_pairs(forces)
        fp = self.fp
        return [motion.boundary_force(self.rx[i], self.ry[i], fx, fy, fp[F.RR1], fp[F.RR2], fp[F.SIZE],
                                      self.obstacles) for i, (fx, fy) in enumerate(forces)]

    def step_robots(self, forces) -> None:
        """Every robot's move; a searching robot's is counted (model/metrics.search_step)."""
        fp = self.fp
        for i, (fx, fy) in enumerate(forces):
            x, y = self.rx[i], self.ry[i]
            self.rx[i], self.ry[i], self.th[i] = motion.step_robot(x, y, self.th[i], fx, fy, self.ip, fp,
                                                                   self.obstacles)
            if self.mode[i] == Mode.SEARCH:
                metrics.search_step(x, y, self.rx[i], self.ry[i], fp[F.SIZE], fp[F.VMAX], self.doors, self.acc,
                                    self.speed)

    def perceive(self, t: int, traj=None) -> None:
        """Step t up to the forces (what the engine's `perceive` does)."""
        self.sensed = self.sense(t)
        self.switch_modes(t, self.sensed[0])
        every = self.ip[I.TRAJ_EVERY]
        if traj is not None and every > 0 and t % every == 0:
            self.record(t // every, *traj)
        self.look(t)
        if self.ip[I.MEMORY] != Memory.none:
            self.update_memory(t, self.sensed[0])
        self.select_goals(t)

    def act(self, t: int) -> None:
        """The rest of step t: forces (with `actions` in place of the drives they name), the move."""
        self.step_robots(self.forces(*self.sensed))
        motion.move_targets(t + 1, self.fp, self.ip, self.doors, self.obstacles, self.trng, self.tgt)

    def step(self, t: int, traj=None) -> None:
        self.perceive(t, traj)
        self.act(t)

    def finish(self) -> np.ndarray:
        out = np.full(N_METRICS, np.nan)
        metrics.finish(self.ip, self.acc, self.min_d2, self.speed, self.mode, self.search_start, self.first_find,
                       self.visits, out)
        return out


def run_episode(p: KernelParams, seed: int):
    """Same outputs as engine.kernel.run_episode: (metrics, visits, memory, traj_r, traj_t, traj_g)."""
    ep = Episode(p, seed)
    nf = n_frames(p)
    traj = (np.zeros((nf, ep.R, 3)), np.zeros((nf, ep.T, 3)), np.zeros((nf, ep.C)))
    for t in range(ep.ip[I.STEPS]):
        ep.step(t, traj)
    memory = np.array([eq1(ep.F1, ep.F2, c) for c in range(ep.C)]) if ep.ip[I.MEMORY] != Memory.none \
        else np.zeros(ep.C)
    return (ep.finish(), np.array(ep.visits, dtype=np.int64), memory) + traj
