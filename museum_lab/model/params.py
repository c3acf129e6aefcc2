"""Typed kernel parameters: the validated config packed once per job into plain arrays.

One compiled kernel serves every setting because everything that varies is data here. The index
constants below are the only contract between this module, `kernel` and `reference`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..config.schema import MuseumConfig

# float parameters (fp)
(F_SIZE, F_CELL, F_SENSOR2, F_VMAX, F_DIAM2, F_TSPEED, F_TURN, F_PREF,
 F_PX0, F_PX1, F_PY0, F_PY1, F_STAY, F_ABSENCE, F_SPREAD,
 F_RO1, F_RO2, F_RO3, F_SENSOR, F_RR1, F_RR2, F_RATIO, F_GOOD2,
 F_ADD, F_SUB, F_ARRIVE2) = range(26)
N_FP = 26

# integer parameters (ip)
(I_ROBOTS, I_TARGETS, I_GRID, I_DOORS_ON, I_WEIGHTING, I_CONDITIONAL, I_MEMORY, I_TIE,
 I_RESELECT, I_TIMEDIST, I_STEPS, I_TRAJ_EVERY, I_PR0, I_PR1, I_PC0, I_PC1) = range(16)
N_IP = 16

# per-episode scalar results, in schema.METRIC_NAMES order
(M_P, M_A, M_INSIDE, M_PER_ROBOT, M_TRACK_FRAC, M_MIN_DIST, M_CLOSE, M_SS, M_NSEARCH,
 M_NCENSORED, M_CENSORED_MEAN, M_PF) = range(12)
N_METRICS = 12

# robot modes and target states
SEARCH, TRACK = 0, 1
OUTSIDE, INSIDE, EXITING = 0, 1, 2


# Targets draw from their own stream, seeded `seed ^ TARGET_STREAM`: their motion does not depend
# on the robots, so with the same seed every policy and tracker faces the very same targets.
TARGET_STREAM = 0x632BE59BD9B4E019


HOOKS = ("weight", "local_score")  # rules a plug-in may replace, in KernelParams.plugins order


class KernelParams(NamedTuple):
    fp: np.ndarray  # float64[N_FP]
    ip: np.ndarray  # int64[N_IP]
    doors: np.ndarray  # float64[n_doors, 2]
    obstacles: np.ndarray  # float64[n_obstacles, 3]
    starts: np.ndarray  # float64[n_starts, 2] (0 rows = random starts)
    plugins: tuple = ("", "")  # 'module:function' per HOOKS name, '' = built-in rule


def pack(c: MuseumConfig) -> KernelParams:
    """The validated config as the engine's arrays."""
    w, t, s, tr, m = c.world, c.targets, c.search_policy, c.tracker, c.metrics
    cell = w.size / w.grid
    r0, r1, c0, c1 = t.preferred_area
    memory = s.memory.value
    if memory == 2 and not s.communication:
        memory = 1  # shared memory needs communication; without it each robot keeps its own F
    arrive = s.arrive_radius if s.arrive_radius is not None else 0.5 * cell
    good2 = -1.0 if tr.good_range is None else tr.good_range * tr.good_range

    fp = np.zeros(N_FP)
    fp[F_SIZE] = w.size
    fp[F_CELL] = cell
    fp[F_SENSOR] = w.sensor_range
    fp[F_SENSOR2] = w.sensor_range * w.sensor_range
    fp[F_VMAX] = w.robot_speed * w.dt  # m per step
    fp[F_DIAM2] = (2.0 * w.robot_radius) ** 2
    fp[F_TSPEED] = t.speed * w.dt
    fp[F_TURN] = t.turn_rate * w.dt  # heading changes per step
    fp[F_PREF] = t.preference
    fp[F_PX0], fp[F_PX1] = c0 * cell, (c1 + 1) * cell
    fp[F_PY0], fp[F_PY1] = r0 * cell, (r1 + 1) * cell
    fp[F_STAY] = t.stay_mean
    fp[F_ABSENCE] = t.absence_mean
    fp[F_SPREAD] = t.time_spread
    fp[F_RO1], fp[F_RO2], fp[F_RO3] = tr.ro1, tr.ro2, tr.ro3
    fp[F_RR1], fp[F_RR2] = tr.rr1, tr.rr2
    fp[F_RATIO] = tr.reduction_ratio
    fp[F_GOOD2] = good2
    fp[F_ADD], fp[F_SUB] = s.preference_add, s.preference_sub
    fp[F_ARRIVE2] = arrive * arrive

    ip = np.zeros(N_IP, dtype=np.int64)
    ip[I_ROBOTS] = w.robots
    ip[I_TARGETS] = t.count
    ip[I_GRID] = w.grid
    ip[I_DOORS_ON] = t.kind.value
    ip[I_WEIGHTING] = tr.weighting.value
    ip[I_CONDITIONAL] = int(tr.good_range is not None)
    ip[I_MEMORY] = memory
    ip[I_TIE] = s.tie_break.value
    # 0 = re-select only on arrival (and on entering search): a step count no episode reaches.
    ip[I_RESELECT] = s.reselect_every if s.reselect_every > 0 else 1 << 62
    ip[I_TIMEDIST] = t.time_distribution.value
    ip[I_STEPS] = c.steps
    ip[I_TRAJ_EVERY] = m.trajectory_every
    ip[I_PR0], ip[I_PR1], ip[I_PC0], ip[I_PC1] = r0, r1, c0, c1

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


def n_frames(p: KernelParams) -> int:
    every = int(p.ip[I_TRAJ_EVERY])
    return 0 if every == 0 else (int(p.ip[I_STEPS]) - 1) // every + 1
