"""What a robot observes at a step, as one fixed-size row of float64s (museum_lab.env's observation).

Only what the paper's robot has: its own pose and the goal its configured search rule chose, the
targets within its sensor range with what Eq. 2 takes from the team about each (how many robots
sense it, the smallest of their distances), the robots within its sensor range, and optionally a
memory table (its own F, or the team's G where memory is shared over communication). Targets and
robots are listed nearest first (equals by index) up to a cap, each row flagged present; offsets
and distances are computed exactly as `sense` computes them, so a policy given this row can apply
the paper's rules bit for bit (museum_lab.policies).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from ..config.schema import MuseumConfig, ObservedMemory
from ..model.params import F, I, Mode, Where
from .jit import stage
from .memory import team_memory

SELF = IntEnum("SELF", "X Y COS SIN TRACKING GOAL_DX GOAL_DY", start=0)  # the robot's own slots
TARGET = IntEnum("TARGET", "PRESENT DX DY D SENSING DMIN INDEX", start=0)  # one listed target's slots
ROBOT = IntEnum("ROBOT", "PRESENT DX DY D", start=0)  # one listed robot's slots
OP = IntEnum("OP", "MAX_TARGETS MAX_ROBOTS MEMORY", start=0)  # the observation's integer parameters
N_SELF, N_TARGET, N_ROBOT = len(SELF), len(TARGET), len(ROBOT)


class Layout(NamedTuple):
    """Where each part sits in a robot's row (Python side: spaces, policies, tests)."""
    max_targets: int
    max_robots: int
    memory: ObservedMemory
    cells: int

    @property
    def targets(self) -> slice:
        start = N_SELF
        return slice(start, start + self.max_targets * N_TARGET)

    @property
    def robots(self) -> slice:
        start = self.targets.stop
        return slice(start, start + self.max_robots * N_ROBOT)

    @property
    def grid(self) -> slice:
        start = self.robots.stop
        return slice(start, start + (self.cells if self.memory != ObservedMemory.none else 0))

    @property
    def size(self) -> int:
        return self.grid.stop

    def target_rows(self, row: np.ndarray) -> np.ndarray:
        return row[..., self.targets].reshape(row.shape[:-1] + (self.max_targets, N_TARGET))

    def robot_rows(self, row: np.ndarray) -> np.ndarray:
        return row[..., self.robots].reshape(row.shape[:-1] + (self.max_robots, N_ROBOT))


def layout(c: MuseumConfig) -> Layout:
    e = c.env
    return Layout(max_targets=c.targets.count if e.max_targets is None else e.max_targets,
                  max_robots=c.world.robots - 1 if e.max_robots is None else e.max_robots,
                  memory=e.memory, cells=c.world.grid * c.world.grid)


def params(lay: Layout) -> np.ndarray:
    op = np.zeros(len(OP), np.int64)
    op[OP.MAX_TARGETS], op[OP.MAX_ROBOTS], op[OP.MEMORY] = lay.max_targets, lay.max_robots, lay.memory
    return op


class Observations(NamedTuple):
    rows: np.ndarray  # (R, Layout.size)
    sensed: np.ndarray  # (R,) targets each robot senses (all of them, whatever the cap)
    observed: np.ndarray  # (1,) targets sensed by at least one robot: P's per-step term
    count: np.ndarray  # scratch (T,): robots sensing each target
    dmin: np.ndarray  # scratch (T,): their smallest distance
    near_d: np.ndarray  # scratch: the nearest-first list being built
    near_k: np.ndarray


def new_observations(p, lay: Layout) -> Observations:
    R, T = int(p.ip[I.ROBOTS]), int(p.ip[I.TARGETS])
    k = max(lay.max_targets, lay.max_robots, 1)
    return Observations(rows=np.zeros((R, lay.size)), sensed=np.zeros(R, np.int64), observed=np.zeros(1, np.int64),
                        count=np.zeros(T, np.int64), dmin=np.zeros(T), near_d=np.zeros(k),
                        near_k=np.zeros(k, np.int64))


@stage
def keep_nearest(n, cap, d, k, ob):
    """Insert candidate k at distance d into the nearest-first list of n (<= cap) entries, after
    its equals (candidates come in index order); returns the new length."""
    if cap == 0 or (n == cap and d >= ob.near_d[n - 1]):
        return n
    p = n if n < cap else cap - 1
    while p > 0 and ob.near_d[p - 1] > d:
        ob.near_d[p], ob.near_k[p] = ob.near_d[p - 1], ob.near_k[p - 1]
        p -= 1
    ob.near_d[p], ob.near_k[p] = d, k
    return n + 1 if n < cap else n


@stage
def observe(fp, ip, op, rob, tgt, mem, ob):
    """Every robot's row, its sensed count and the team's, at the robots' and targets' positions now."""
    R, T, sensor2 = rob.x.shape[0], tgt.x.shape[0], fp[F.SENSOR2]
    nt, nr = op[OP.MAX_TARGETS], op[OP.MAX_ROBOTS]
    t0, r0 = N_SELF, N_SELF + nt * N_TARGET
    g0 = r0 + nr * N_ROBOT
    ob.observed[0] = 0
    for j in range(T):  # first what the team knows of each target: Eq. 2's n_j and dmin_j
        ob.count[j], ob.dmin[j] = 0, np.inf
        if tgt.state[j] != Where.OUTSIDE:
            for i in range(R):
                dx, dy = tgt.x[j] - rob.x[i], tgt.y[j] - rob.y[i]
                d2 = dx * dx + dy * dy
                if d2 <= sensor2:
                    ob.count[j] += 1
                    ob.dmin[j] = min(ob.dmin[j], math.sqrt(d2))
            if ob.count[j] > 0:
                ob.observed[0] += 1
    for i in range(R):
        row = ob.rows[i]
        row[:] = 0.0
        row[SELF.X], row[SELF.Y] = rob.x[i], rob.y[i]
        row[SELF.COS], row[SELF.SIN] = math.cos(rob.th[i]), math.sin(rob.th[i])
        row[SELF.TRACKING] = 1.0 if rob.mode[i] == Mode.TRACK else 0.0
        row[SELF.GOAL_DX], row[SELF.GOAL_DY] = rob.gx[i] - rob.x[i], rob.gy[i] - rob.y[i]
        n, ob.sensed[i] = 0, 0
        for j in range(T):
            if tgt.state[j] != Where.OUTSIDE:
                dx, dy = tgt.x[j] - rob.x[i], tgt.y[j] - rob.y[i]
                d2 = dx * dx + dy * dy
                if d2 <= sensor2:
                    ob.sensed[i] += 1
                    n = keep_nearest(n, nt, math.sqrt(d2), j, ob)
        for s in range(n):
            j, base = ob.near_k[s], t0 + s * N_TARGET
            dx, dy = tgt.x[j] - rob.x[i], tgt.y[j] - rob.y[i]
            row[base + TARGET.PRESENT], row[base + TARGET.DX], row[base + TARGET.DY] = 1.0, dx, dy
            row[base + TARGET.D], row[base + TARGET.SENSING] = ob.near_d[s], ob.count[j]
            row[base + TARGET.DMIN], row[base + TARGET.INDEX] = ob.dmin[j], j
        n = 0
        for k in range(R):
            if k != i:
                dx, dy = rob.x[k] - rob.x[i], rob.y[k] - rob.y[i]
                d2 = dx * dx + dy * dy
                if d2 <= sensor2:
                    n = keep_nearest(n, nr, math.sqrt(d2), k, ob)
        for s in range(n):
            k, base = ob.near_k[s], r0 + s * N_ROBOT
            row[base + ROBOT.PRESENT] = 1.0
            row[base + ROBOT.DX], row[base + ROBOT.DY] = rob.x[k] - rob.x[i], rob.y[k] - rob.y[i]
            row[base + ROBOT.D] = ob.near_d[s]
        if op[OP.MEMORY] == ObservedMemory.own:
            for c in range(mem.F1.shape[1]):
                row[g0 + c] = mem.F1[i, c]
    if op[OP.MEMORY] == ObservedMemory.team:
        team_memory(mem.F1, mem.F2, ob.rows[0, g0:])
        for i in range(1, R):
            for c in range(mem.F1.shape[1]):
                ob.rows[i, g0 + c] = ob.rows[0, g0 + c]
