"""The validated config packed once per job into plain arrays, and the names of their slots.

One compiled engine serves every setting because everything that varies is data here. The slot
enums below are the only contract between the model's rules, the reference and the engine.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from ..config import plugins
from ..config.schema import METRIC_NAMES, Memory, MuseumConfig

# Slots of the arrays the engine and the reference share (IntEnum members compile to constants).
F = IntEnum("F", """SIZE CELL SENSOR2 VMAX DIAM2 TSPEED TURN PREF PX0 PX1 PY0 PY1 STAY ABSENCE SPREAD
                    RO1 RO2 RO3 SENSOR RR1 RR2 RATIO GOOD2 ADD SUB ARRIVE2
                    EDGE PAUSE_PROB PAUSE_MEAN TURN_MAX WALK_TURN COMM_RANGE2 COMM_LOSS""", start=0)  # float parameters
# integer parameters; the codes stored in them are the config enums' values
I = IntEnum("I", """ROBOTS TARGETS GRID DOORS_ON WEIGHTING CONDITIONAL MEMORY TIE RESELECT TIMEDIST STEPS
                    TRAJ_EVERY PR0 PR1 PC0 PC1 SPEED_LAW KINEMATICS LEGS BASELINE
                    FOUND UPDATE CREDIT FRESH_AFTER COMM DELAY SHARED_GOALS OCCUPIED ENDS_ON""", start=0)  # noqa: E741
M = IntEnum("M", [name.upper() for name in METRIC_NAMES], start=0)  # per-episode results
# Step sums over an episode, turned into M by model.metrics.finish: targets sensed by at least one
# robot (P), targets inside, robot-target sensing pairs, robots tracking, robot pairs closer than a
# diameter, steps and count of the completed searches, of those ending on a new target, of those
# begun by an exit; re-acquisitions; losses by cause; steps and count of completed track phases;
# fresh grids entering searching robots' ranges, memory goal selections and those on the last
# track phase's trail, searching robot-steps near a wall and near a door; completed searches and
# tracking robot-steps whose every sensed target another robot senses too (redundant).
A = IntEnum("A", """OBSERVED INSIDE SENSED TRACKING CLOSE SEARCH_STEPS SEARCHES NEW_STEPS NEW_SEARCHES
                    EXIT_STEPS EXIT_SEARCHES REACQUISITIONS LOSSES_EXIT LOSSES_DRIFT PHASE_STEPS PHASES
                    FRESH GOALS TRAIL_GOALS NEAR_WALL NEAR_DOOR REDUNDANT_FINDS REDUNDANT_TRACKING""", start=0)
N_FP, N_IP, N_METRICS, N_ACC = len(F), len(I), len(M), len(A)


class Mode(IntEnum):
    """A robot's state (paper 1.1: a robot that senses a target tracks it)."""
    SEARCH = 0
    TRACK = 1


class Reading(IntEnum):
    """How one robot updates F in one step (model/rules.py: memory_reading)."""
    SKIP = 0  # not at all
    EMPTY = 1  # every observable grid as "no target found"
    TARGETS = 2  # the grids holding a target it senses as found, the others not
    EVERY = 3  # every observable grid as found


class Loss(IntEnum):
    """Why a robot's current search began."""
    START = 0  # the episode's start
    EXIT = 1  # a target it tracked left the museum
    DRIFT = 2  # every target it tracked is still inside, out of sensor range


class Where(IntEnum):
    """A target's state: outside the museum, inside, or walking to a door to leave."""
    OUTSIDE = 0
    INSIDE = 1
    EXITING = 2


# Targets draw from their own stream, seeded `seed ^ TARGET_STREAM`: their motion does not depend
# on the robots, so with the same seed every policy and tracker faces the very same targets.
TARGET_STREAM = 0x632BE59BD9B4E019


# what an episode returns, engine and reference alike (kernel.run_episode, reference.run_episode)
OUTPUT_NAMES = ("metrics", "visits", "memory", "traj_robots", "traj_targets", "traj_memory")

HOOKS = tuple(hook.rule for hook in plugins.HOOKS)  # rules a plug-in may replace, in KernelParams.plugins order


class KernelParams(NamedTuple):
    fp: np.ndarray  # float64[N_FP]
    ip: np.ndarray  # int64[N_IP]
    doors: np.ndarray  # float64[n_doors, 2]
    obstacles: np.ndarray  # float64[n_obstacles, 3]
    starts: np.ndarray  # float64[n_starts, 2] (0 rows = random starts)
    plugins: tuple = ("", "")  # 'module:function' per HOOKS name, '' = built-in rule


def pack(c: MuseumConfig) -> KernelParams:
    """The validated config as the engine's arrays."""
    w, t, s, tr, m, k = c.world, c.targets, c.search_policy, c.tracker, c.metrics, c.comm
    cell = w.size / w.grid
    r0, r1, c0, c1 = t.preferred_area
    memory = s.memory.value
    if memory == Memory.shared and not s.communication:
        memory = Memory.local  # shared memory needs communication; without it each robot keeps its own F
    arrive = s.arrive_radius if s.arrive_radius is not None else 0.5 * cell
    scale = 1.0 if tr.scale_to_sensor is None else w.sensor_range / tr.scale_to_sensor
    good = None if tr.good_range is None else tr.good_range * scale
    good2 = -1.0 if good is None else good * good

    fp = np.zeros(N_FP)
    fp[F.SIZE] = w.size
    fp[F.CELL] = cell
    fp[F.SENSOR] = w.sensor_range
    fp[F.SENSOR2] = w.sensor_range * w.sensor_range
    fp[F.VMAX] = w.robot_speed * w.dt  # m per step
    fp[F.DIAM2] = (2.0 * w.robot_radius) ** 2
    fp[F.TSPEED] = t.speed * w.dt
    fp[F.TURN] = t.turn_rate * w.dt  # heading changes per step
    fp[F.PREF] = t.preference
    fp[F.PX0], fp[F.PX1] = c0 * cell, (c1 + 1) * cell
    fp[F.PY0], fp[F.PY1] = r0 * cell, (r1 + 1) * cell
    fp[F.STAY] = t.stay_mean
    fp[F.ABSENCE] = t.absence_mean
    fp[F.SPREAD] = t.time_spread
    fp[F.RO1], fp[F.RO2], fp[F.RO3] = tr.ro1 * scale, tr.ro2 * scale, tr.ro3 * scale
    fp[F.RR1], fp[F.RR2] = tr.rr1, tr.rr2
    fp[F.RATIO] = tr.reduction_ratio
    fp[F.GOOD2] = good2
    fp[F.ADD], fp[F.SUB] = s.preference_add, s.preference_sub
    fp[F.ARRIVE2] = arrive * arrive
    fp[F.EDGE] = tr.edge_pull
    fp[F.PAUSE_PROB], fp[F.PAUSE_MEAN] = t.pause_prob, t.pause_mean
    fp[F.TURN_MAX] = w.turn_rate_max * w.dt  # rad per step
    fp[F.WALK_TURN] = s.walk_turn_rate * w.dt  # heading changes per step
    fp[F.COMM_RANGE2] = math.inf if k.range is None else k.range * k.range
    fp[F.COMM_LOSS] = k.loss

    ip = np.zeros(N_IP, dtype=np.int64)
    ip[I.ROBOTS] = w.robots
    ip[I.TARGETS] = t.count
    ip[I.GRID] = w.grid
    ip[I.DOORS_ON] = t.kind.value
    ip[I.WEIGHTING] = tr.weighting.value
    ip[I.CONDITIONAL] = int(tr.good_range is not None)
    ip[I.MEMORY] = memory
    ip[I.TIE] = s.tie_break.value
    # 0 = re-select only on arrival (and on entering search): a step count no episode reaches.
    ip[I.RESELECT] = s.reselect_every if s.reselect_every > 0 else 1 << 62
    ip[I.TIMEDIST] = t.time_distribution.value
    ip[I.STEPS] = c.steps
    ip[I.TRAJ_EVERY] = m.trajectory_every
    ip[I.PR0], ip[I.PR1], ip[I.PC0], ip[I.PC1] = r0, r1, c0, c1
    ip[I.SPEED_LAW], ip[I.KINEMATICS] = w.speed_law, w.kinematics
    ip[I.LEGS], ip[I.BASELINE] = t.legs, s.baseline
    ip[I.FOUND], ip[I.UPDATE], ip[I.CREDIT] = s.found, s.update, s.credit
    ip[I.SHARED_GOALS], ip[I.OCCUPIED], ip[I.ENDS_ON] = s.goals, s.occupied, s.ends_on
    ip[I.FRESH_AFTER] = m.fresh_after
    ip[I.COMM] = int(k.imperfect())  # 0: G over every robot's current F, as the paper's shared memory
    ip[I.DELAY] = k.delay

    return KernelParams(
        fp=fp,
        ip=ip,
        doors=np.asarray(w.doors, dtype=np.float64).reshape(-1, 2),
        obstacles=np.asarray(w.obstacles, dtype=np.float64).reshape(-1, 3),
        starts=np.asarray(w.robot_starts, dtype=np.float64).reshape(-1, 2),
        plugins=(tr.impl or "", s.impl or ""),
    )


def episode_seed(seed: int, episode: int) -> int:
    """The episode's 64-bit generator seed: a function of (master seed, episode index) only, so
    the numbers do not depend on how episodes are split over jobs or launchers."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1, dtype=np.uint64)[0])


def episode_seeds(seed: int, episodes) -> np.ndarray:
    """`episode_seed` of each of `episodes` (indices), as the uint64 array the engine takes."""
    return np.array([episode_seed(seed, e) for e in episodes], np.uint64)


def n_frames(p: KernelParams) -> int:
    every = int(p.ip[I.TRAJ_EVERY])
    return 0 if every == 0 else (int(p.ip[I.STEPS]) - 1) // every + 1
