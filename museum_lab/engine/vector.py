"""N museums advanced one step per compiled call: the engine of museum_lab.env.

Each museum's state is the episode kernel's (engine/state.py), stacked along a first axis, and each
step runs the kernel's own stages (kernel.begin / perceive / act / end), so museum k seeded like a
job's episode k is that episode, step for step. Robots flagged `acting` take their drive force from
(ux, uy), the action, instead of their configured rule. A museum's status says what its next call
does: BEGIN (place robots and targets, perceive step 0), RUN (act on step t, perceive t + 1, or end
the episode after the last step: DONE). Museums draw only from their own streams, so `Museums.step`
spreads them over threads (the compiled step releases the GIL) with results independent of the
thread count.
"""

from __future__ import annotations

from enum import IntEnum
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Callable, NamedTuple, Optional, Sequence

import numpy as np

from ..model.params import I, TARGET_STREAM, KernelParams, pack
from .jit import entry, leaf, stage
from .kernel import act, begin, end, perceive
from .observe import Layout, Observations, layout, new_observations, observe, params
from .state import Neighbours, Outputs, Robots, Tables, Targets, new_state

if TYPE_CHECKING:
    from ..config.schema import MuseumConfig

Status = IntEnum("Status", "BEGIN RUN DONE", start=0)

# Per-museum fields that are the same for all museums (scalars and read-only tables): not stacked.
SHARED = {"n", "inv", "reach2", "inv_cell", "edges"}


class Clock(NamedTuple):
    t: np.ndarray  # (N,) the step each museum acts on next
    status: np.ndarray  # (N,) Status


def stack(fields: NamedTuple, n: int) -> NamedTuple:
    """`n` copies of one museum's tuple along a new first axis (SHARED fields once)."""
    return type(fields)(*(v if name in SHARED else np.repeat(v[None], n, axis=0)
                          for name, v in zip(fields._fields, fields)))


class State(NamedTuple):
    """N museums' state: the episode state's tuples (engine/state.py) and the observations, stacked."""
    rng: np.ndarray  # (N, 1)
    trng: np.ndarray
    nb: Neighbours
    rob: Robots
    tgt: Targets
    mem: Tables
    out: Outputs
    obs: Observations


class Museums:
    """The stacked state of N museums of one config, and their fresh state to reset from."""

    def __init__(self, p: KernelParams, lay: Layout, n: int):
        fresh = new_state(p._replace(ip=_no_trajectory(p.ip)), 0)
        self.p, self.n, self.fresh = p, n, fresh + (new_observations(p, lay),)
        self.state = State(*(stack(v, n) if isinstance(v, tuple) else np.repeat(v[None], n, axis=0)
                             for v in self.fresh))
        self.clock = Clock(t=np.zeros(n, np.int64), status=np.full(n, Status.DONE, np.int64))
        self._pool: Optional[ThreadPoolExecutor] = None
        self._parts = 0

    def reset(self, which: np.ndarray, seeds: np.ndarray) -> None:
        """Museums `which` start the episodes of generator seeds `seeds` at their next step."""
        for stacked, fresh in zip(self.state, self.fresh):
            if isinstance(fresh, tuple):
                for name, v, v0 in zip(fresh._fields, stacked, fresh):
                    if name not in SHARED:
                        v[which] = v0
        rng, trng = self.state.rng, self.state.trng
        seeds = np.asarray(seeds, np.uint64)
        rng[which, 0] = seeds
        trng[which, 0] = seeds ^ np.uint64(TARGET_STREAM)
        self.clock.t[which], self.clock.status[which] = 0, Status.BEGIN

    def step(self, op: np.ndarray, threads: int = 1) -> None:
        """Every museum's next step (museums DONE are only observed again), in `threads` ranges of
        museums run at once."""
        p = self.p
        args = (p.fp, p.ip, op, p.doors, p.obstacles, p.starts, *self.state, self.clock)
        parts = max(1, min(threads, self.n))
        if parts == 1:
            step_range(0, self.n, *args)
            return
        if self._parts != parts:
            self.close()
            self._pool, self._parts = ThreadPoolExecutor(parts, thread_name_prefix="museums"), parts
        bounds = [self.n * i // parts for i in range(parts + 1)]
        for f in [self._pool.submit(step_range, lo, hi, *args) for lo, hi in zip(bounds, bounds[1:])]:
            f.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool, self._parts = None, 0


def _no_trajectory(ip: np.ndarray) -> np.ndarray:
    ip = ip.copy()
    ip[I.TRAJ_EVERY] = 0
    return ip


@stage
def robots_of(n, b):
    return Robots(x=b.x[n], y=b.y[n], gx=b.gx[n], gy=b.gy[n], mode=b.mode[n], search_start=b.search_start[n],
                  next_select=b.next_select[n], nsensed=b.nsensed[n], sole=b.sole[n], ends=b.ends[n],
                  good=b.good[n], near_d=b.near_d[n], near_dx=b.near_dx[n], near_dy=b.near_dy[n], ax=b.ax[n],
                  ay=b.ay[n],
                  fx=b.fx[n], fy=b.fy[n], due=b.due[n], th=b.th[n], hx=b.hx[n], hy=b.hy[n], fresh=b.fresh[n],
                  phase=b.phase[n], phase_start=b.phase_start[n], cause=b.cause[n], first_find=b.first_find[n],
                  saw_step=b.saw_step[n], saw_phase=b.saw_phase[n], looked=b.looked[n], held=b.held[n],
                  obs_gen=b.obs_gen[n], was_obs=b.was_obs[n], acting=b.acting[n], ux=b.ux[n], uy=b.uy[n])


@stage
def targets_of(n, b):
    return Targets(x=b.x[n], y=b.y[n], vx=b.vx[n], vy=b.vy[n], state=b.state[n], leg_end=b.leg_end[n],
                   life_end=b.life_end[n], cell=b.cell[n], x0=b.x0[n], x1=b.x1[n], y0=b.y0[n], y1=b.y1[n],
                   paused=b.paused[n], who=b.who[n], wd=b.wd[n], wdx=b.wdx[n], wdy=b.wdy[n])


@stage
def tables_of(n, b):
    return Tables(F1=b.F1[n], F2=b.F2[n], seen=b.seen[n], G=b.G[n], stale=b.stale[n], stale_list=b.stale_list[n],
                  n_stale=b.n_stale[n], obs_cells=b.obs_cells[n], n_obs=b.n_obs[n], obs_x=b.obs_x[n],
                  obs_y=b.obs_y[n], obs_r2=b.obs_r2[n], score=b.score[n], visits=b.visits[n],
                  inv_cell=b.inv_cell, edges=b.edges, H1=b.H1[n], H2=b.H2[n], sent_F1=b.sent_F1[n],
                  sent_F2=b.sent_F2[n], sent_x=b.sent_x[n], sent_y=b.sent_y[n], sent_search=b.sent_search[n],
                  sent_due=b.sent_due[n], got=b.got[n], heard=b.heard[n])


@stage
def neighbours_of(n, b):
    return Neighbours(n=b.n, inv=b.inv, reach2=b.reach2, start=b.start[n], order=b.order[n], cell=b.cell[n])


@stage
def outputs_of(n, b):
    return Outputs(metrics=b.metrics[n], visits=b.visits[n], memory=b.memory[n], traj_robots=b.traj_robots[n],
                   traj_targets=b.traj_targets[n], traj_memory=b.traj_memory[n], acc=b.acc[n], speed=b.speed[n],
                   min_d2=b.min_d2[n])


@stage
def observations_of(n, b):
    return Observations(rows=b.rows[n], sensed=b.sensed[n], observed=b.observed[n], count=b.count[n],
                        dmin=b.dmin[n], near_d=b.near_d[n], near_k=b.near_k[n])


@leaf
def step_one(k, fp, ip, op, doors, obstacles, starts, RNG, TRNG, NB, ROB, TGT, MEM, OUT, OB, clock):
    """Museum k's next step (module docstring), then what its robots observe."""
    rng, trng = RNG[k], TRNG[k]
    nb, rob, tgt = neighbours_of(k, NB), robots_of(k, ROB), targets_of(k, TGT)
    mem, out, ob = tables_of(k, MEM), outputs_of(k, OUT), observations_of(k, OB)
    status, t = clock.status[k], clock.t[k]
    if status == Status.BEGIN:  # t = 0 (an int64, as the kernel's step: no second compile of a callee)
        begin(fp, ip, obstacles, starts, rng, trng, rob, tgt)
        perceive(t, fp, ip, rng, nb, rob, tgt, mem, out)
        clock.status[k] = Status.RUN
    elif status == Status.RUN:
        act(t, fp, ip, doors, obstacles, trng, nb, rob, tgt, out)
        clock.t[k] = t + 1
        if t + 1 < ip[I.STEPS]:
            perceive(t + 1, fp, ip, rng, nb, rob, tgt, mem, out)
        else:
            end(ip, rob, mem, out)
            clock.status[k] = Status.DONE
    observe(fp, ip, op, rob, tgt, mem, ob)


@entry
def step_range(lo, hi, fp, ip, op, doors, obstacles, starts, RNG, TRNG, NB, ROB, TGT, MEM, OUT, OB, clock):
    """Museums lo..hi-1, one after the other (without the GIL: `Museums.step` runs ranges on threads)."""
    for k in range(lo, hi):
        step_one(k, fp, ip, op, doors, obstacles, starts, RNG, TRNG, NB, ROB, TGT, MEM, OUT, OB, clock)


class PolicySpec(NamedTuple):
    """What a policy is built for (a policy factory's one argument, museum_lab.policies)."""
    config: "MuseumConfig"
    layout: Layout
    action_limit: float  # each action component lies in [-action_limit, action_limit]


def policy_spec(c: "MuseumConfig") -> PolicySpec:
    limit = float(c.targets.count) if c.env.action_limit is None else float(c.env.action_limit)
    return PolicySpec(config=c, layout=layout(c), action_limit=limit)


class ActionError(ValueError):
    """An action that is not in the action space: the message names the robot and the space."""


def check_actions(actions, shape: tuple, limit: float, robot_names: Sequence[str]) -> np.ndarray:
    """`actions` as float64 of `shape` (..., R, 2), every component finite and within `limit`."""
    a = np.asarray(actions, dtype=np.float64)
    if a.shape != shape:
        raise ActionError(f"actions have shape {a.shape}, expected {shape} (drive force (fx, fy) per robot)")
    bad = ~np.isfinite(a) | (np.abs(a) > limit)
    if bad.any():
        where = np.argwhere(bad)[0]
        museum = f"museum {where[0]}, " if a.ndim == 3 else ""  # a batch's (N, R, 2): which of its museums
        raise ActionError(f"{museum}{robot_names[where[-2]]}: action {a[tuple(where[:-1])].tolist()} is not in "
                          f"Box(-{limit:g}, {limit:g}, (2,)) (finite drive force components within the limit)")
    return a


def run_policy(spec: PolicySpec, seeds: Sequence[int], act: Callable[[np.ndarray], np.ndarray],
               threads: int = 1) -> Outputs:
    """The episodes of generator seeds `seeds`, every robot driven by `act` (observations
    (N, R, D) -> drive forces (N, R, 2)), as one batch: their Outputs (metrics, visits, memory, ...)."""
    p = pack(spec.config)
    n, R = len(seeds), spec.config.world.robots
    museums = Museums(p, spec.layout, n)
    op = params(spec.layout)
    museums.reset(np.arange(n), seeds)
    museums.state.rob.acting[:] = 1
    names = [f"robot_{i}" for i in range(R)]
    try:
        museums.step(op, threads)
        while (museums.clock.status != Status.DONE).any():
            a = check_actions(act(museums.state.obs.rows.copy()), (n, R, 2), spec.action_limit, names)
            museums.state.rob.ux[:], museums.state.rob.uy[:] = a[..., 0], a[..., 1]
            museums.step(op, threads)
    finally:
        museums.close()
    return museums.state.out
