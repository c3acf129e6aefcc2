"""The episode entry point: `run_episode` allocates the state (engine/state.py) and makes one
compiled call, `simulate_episode`, that runs the whole episode.

The step reads like the paper: sense, switch modes, update memory, choose search goals, sum the
forces, move the robots, move the targets. It makes the same floating-point operations in the same
order as the reference (model/reference.py), so both give identical bits on the same streams.
That call allocates nothing, so it is compiled without numba's reference counting (atomic
increments and decrements on every array handed between stages were most of the run time), and
its stages are inlined (a new observable set too: recomputed every few steps per robot for the
fresh-ground count, a call was most of its cost), so a step makes no calls but on rare paths (goal
choice, a trajectory frame) and with the neighbour grid. docs/performance.md has the measurements.
No fastmath (it would break bit-identity), no prange (streams must reproduce).
"""

from __future__ import annotations

import sys

import numba

from ..config.schema import Memory
from ..model.params import F, I, KernelParams, Mode
from . import memory, robots, space
from .cache import recover
from .jit import compiled_functions, entry, leaf, stage
from .memory import look, select_goals, team_memory, update_memory
from .robots import drive_force, robot_pairs, sense
from .rules import (boundary_force, finish, move_targets, place_robots, place_targets, search_step, step_robot,
                    switch_modes)
from .space import NEIGHBOURS_AUTO, bin_robots
from .state import new_state


@leaf
def record(f, ip, rob, tgt, mem, out):
    """Frame f of the trajectory: robots (x, y, mode), targets (x, y, state), team memory G."""
    for i in range(rob.x.shape[0]):
        out.traj_robots[f, i, 0], out.traj_robots[f, i, 1] = rob.x[i], rob.y[i]
        out.traj_robots[f, i, 2] = rob.mode[i]
    for j in range(tgt.x.shape[0]):
        out.traj_targets[f, j, 0], out.traj_targets[f, j, 1] = tgt.x[j], tgt.y[j]
        out.traj_targets[f, j, 2] = tgt.state[j]
    if ip[I.MEMORY] != Memory.none:
        team_memory(mem.F1, mem.F2, out.traj_memory[f])


@stage
def begin(fp, ip, obstacles, starts, rng, trng, rob, tgt):
    """Place the robots (each one's first goal where it stands) and the targets."""
    place_robots(ip, starts, fp[F.SIZE], obstacles, rng, rob.x, rob.y, rob.th)
    for i in range(rob.x.shape[0]):
        rob.gx[i], rob.gy[i] = rob.x[i], rob.y[i]
    place_targets(fp, ip, obstacles, trng, tgt)


@stage
def perceive(t, fp, ip, rng, nb, rob, tgt, mem, out):
    """Step t up to the forces: sense, switch modes, record, the observable grids (fresh ground),
    update memory, choose search goals."""
    if nb.n > 1:
        bin_robots(rob, nb)
    sense(t, fp, ip, nb, rob, tgt, mem, out.acc)
    switch_modes(t, rob.nsensed, rob.sole, rob.ends, rob.fresh, rob.mode, rob.search_start, rob.next_select,
                 rob.phase, rob.phase_start, rob.cause, rob.first_find, rob.saw_step, rob.saw_phase, tgt.state,
                 out.acc)
    every = ip[I.TRAJ_EVERY]
    if every > 0 and t % every == 0:
        record(t // every, ip, rob, tgt, mem, out)
    look(t, fp, ip, rob, mem, out.acc)
    if ip[I.MEMORY] != Memory.none:
        update_memory(t, fp, ip, rob, mem)
    select_goals(t, fp, ip, rng, rob, mem, out.acc)


@stage
def act(t, fp, ip, doors, obstacles, trng, nb, rob, tgt, out):
    """The rest of step t: each robot's drive (its configured rule, or the action it was given),
    robot repulsion, walls and obstacles, the move (a searching robot's counted: search_step);
    then the targets move."""
    L = fp[F.SIZE]
    for i in range(rob.x.shape[0]):
        if rob.acting[i] == 1:
            rob.fx[i], rob.fy[i] = rob.ux[i], rob.uy[i]
        else:
            rob.fx[i], rob.fy[i] = drive_force(i, fp, ip, rob)
    robot_pairs(fp, nb, rob, out.acc, out.min_d2)
    for i in range(rob.x.shape[0]):
        x, y = rob.x[i], rob.y[i]
        fx, fy = boundary_force(x, y, rob.fx[i], rob.fy[i], fp[F.RR1], fp[F.RR2], L, obstacles)
        rob.x[i], rob.y[i], rob.th[i] = step_robot(x, y, rob.th[i], fx, fy, ip, fp, obstacles)
        if rob.mode[i] == Mode.SEARCH:
            search_step(x, y, rob.x[i], rob.y[i], L, fp[F.VMAX], doors, out.acc, out.speed)
    move_targets(t + 1, fp, ip, doors, obstacles, trng, tgt)


@stage
def end(ip, rob, mem, out):
    """The episode's results: metrics, visits per grid, the team memory G."""
    finish(ip, out.acc, out.min_d2[0], out.speed, rob.mode, rob.search_start, rob.first_find, mem.visits, out.metrics)
    for c in range(mem.visits.shape[0]):
        out.visits[c] = mem.visits[c]
    if ip[I.MEMORY] != Memory.none:
        team_memory(mem.F1, mem.F2, out.memory)


@entry
def simulate_episode(fp, ip, doors, obstacles, starts, rng, trng, nb, rob, tgt, mem, out):
    """Run one episode in the given state (fresh from `new_state`), writing `out`. Robots draw
    from `rng`, targets from `trng` (params.TARGET_STREAM). An environment (engine/vector.py) runs
    the same stages one step per call."""
    begin(fp, ip, obstacles, starts, rng, trng, rob, tgt)
    for t in range(ip[I.STEPS]):
        perceive(t, fp, ip, rng, nb, rob, tgt, mem, out)
        act(t, fp, ip, doors, obstacles, trng, nb, rob, tgt, out)
    end(ip, rob, mem, out)


@recover(numba.config.CACHE_DIR, compiled_functions)  # a damaged or unwritable cache: warn, recover
def run_episode(p: KernelParams, seed: int, neighbours: int = NEIGHBOURS_AUTO):
    """Same outputs as reference.run_episode: (metrics, visits, memory, traj_robots, traj_targets,
    traj_memory). `neighbours` forces the robot grid on (NEIGHBOURS_GRID, where the arena allows
    one) or off (NEIGHBOURS_ALL); the results are identical either way."""
    state = new_state(p, seed, neighbours)
    args = (p.fp, p.ip, p.doors, p.obstacles, p.starts, *state)
    if any(p.plugins):
        from . import plugins  # numba's plug-in compilation only when one is named

        plugins.run(tuple(p.plugins), (space, robots, memory, sys.modules[__name__]), "simulate_episode", args)
    else:
        simulate_episode(*args)
    out = state[-1]
    return out.metrics, out.visits, out.memory, out.traj_robots, out.traj_targets, out.traj_memory
