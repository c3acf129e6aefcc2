"""What an episode measures: the search/track state machine that the search metrics count, the
search diagnostics (fresh ground, trail goals, time near walls and doors, speed), and the
formulas turning the step sums (params.A) into the per-episode results (params.M)."""

from __future__ import annotations

import math

from .params import A, I, Loss, M, Mode, Where

# m: a searching robot this close to a wall, to a door's centre, counts towards wall_time_share,
# door_time_share: where a robot parked on the departed target's door grid stands (docs/model.md)
NEAR_WALL, NEAR_DOOR = 0.5, 0.7


def note_sensed(i, j, t, mode, phase, saw_step, saw_phase, fresh) -> None:
    """Robot i senses target j at step t. A searching robot that senses a target it did not track
    in its last track phase has found a new one; otherwise it re-acquires. `phase[i]` counts the
    track phases the robot has begun; `saw_phase[i, j]` is the last one in which it sensed j (a
    searching robot's sighting joins the phase it begins in switch_modes, so one it passes by under
    `ends_on: unwatched` joins none)."""
    if mode[i] == Mode.SEARCH:
        if saw_phase[i, j] != phase[i]:
            fresh[i] = 1
    else:
        saw_phase[i, j] = phase[i]
    saw_step[i, j] = t


def switch_modes(t, nsensed, sole, ends, fresh, mode, search_start, next_select, phase, phase_start, cause,
                 first_find, saw_step, saw_phase, state, acc) -> None:
    """A searching robot that senses a target that may end its search tracks it, ending a search of
    t - start steps (counted as a new find or a re-acquisition, and apart if it began with an exit);
    a tracking robot that senses none searches again from step t (choosing a goal at once). The loss
    is an exit when a target it sensed in its last tracking step has left the museum, else a drift.
    `sole[i]`: how many of its targets robot i alone senses; none (0) makes a find, and a
    tracking step, redundant. `ends[i]`: how many of them may end its search (every one, or under
    `search_policy.ends_on: unwatched` those no tracking robot senses)."""
    for i in range(len(mode)):
        if nsensed[i] > 0:
            if mode[i] == Mode.SEARCH and ends[i] > 0:
                steps = t - search_start[i]
                acc[A.SEARCH_STEPS] += steps
                acc[A.SEARCHES] += 1
                if fresh[i] == 1:
                    acc[A.NEW_STEPS] += steps
                    acc[A.NEW_SEARCHES] += 1
                else:
                    acc[A.REACQUISITIONS] += 1
                if cause[i] == Loss.EXIT:
                    acc[A.EXIT_STEPS] += steps
                    acc[A.EXIT_SEARCHES] += 1
                if sole[i] == 0:
                    acc[A.REDUNDANT_FINDS] += 1
                if first_find[i] < 0:
                    first_find[i] = t
                mode[i] = Mode.TRACK
                phase[i] += 1
                phase_start[i] = t
                for j in range(len(state)):
                    if saw_step[i, j] == t:  # the targets it senses now begin the phase
                        saw_phase[i, j] = phase[i]
        elif mode[i] == Mode.TRACK:
            cause[i] = Loss.DRIFT
            for j in range(len(state)):
                if saw_step[i, j] == t - 1 and state[j] == Where.OUTSIDE:
                    cause[i] = Loss.EXIT
            acc[A.LOSSES_EXIT if cause[i] == Loss.EXIT else A.LOSSES_DRIFT] += 1
            acc[A.PHASE_STEPS] += t - phase_start[i]
            acc[A.PHASES] += 1
            mode[i] = Mode.SEARCH
            search_start[i] = t
            next_select[i] = t
        if mode[i] == Mode.TRACK:
            acc[A.TRACKING] += 1
            if sole[i] == 0:
                acc[A.REDUNDANT_TRACKING] += 1


def entered(t, last, searching, after, acc) -> None:
    """A grid enters a robot's sensor range at step t, last in it at step `last` (-1: never):
    fresh ground when the robot is searching and has not seen it for more than `after` steps."""
    if searching and (last < 0 or t - last > after):
        acc[A.FRESH] += 1


def chose_goal(on_trail, acc) -> None:
    """A searching robot's memory goal choice; `on_trail`: the goal grid held a target it sensed
    in its last track phase (the departed target's trail) or since (passing by, ends_on: unwatched)."""
    acc[A.GOALS] += 1
    if on_trail:
        acc[A.TRAIL_GOALS] += 1


def search_step(x, y, nx, ny, size, vmax, doors, acc, speed) -> None:
    """A searching robot's move from (x, y) to (nx, ny): near a wall, near a door, its speed / v_max."""
    if min(x, y, size - x, size - y) < NEAR_WALL:
        acc[A.NEAR_WALL] += 1
    for k in range(doors.shape[0]):
        dx, dy = x - doors[k, 0], y - doors[k, 1]
        if dx * dx + dy * dy < NEAR_DOOR * NEAR_DOOR:
            acc[A.NEAR_DOOR] += 1
            break
    dx, dy = nx - x, ny - y
    speed[0] += math.sqrt(dx * dx + dy * dy) / vmax


def _ratio(num, den):
    return num / den if den > 0 else math.nan


def finish(ip, acc, min_d2, speed, mode, search_start, first_find, visits, m) -> None:
    """Write the episode's results into `m` (NaN where undefined: a mean over no events, pf with
    no target-steps, the minimum distance of a single robot). `speed`: the searching robots'
    speeds / v_max summed over their steps (search_step)."""
    R, T, g, steps = ip[I.ROBOTS], ip[I.TARGETS], ip[I.GRID], ip[I.STEPS]
    m[M.P] = acc[A.OBSERVED] / steps
    m[M.A] = m[M.P] / T
    m[M.INSIDE_MEAN] = acc[A.INSIDE] / steps
    m[M.PER_ROBOT_MEAN] = acc[A.SENSED] / (steps * R)
    m[M.TRACK_FRACTION] = acc[A.TRACKING] / (steps * R)
    if R > 1:
        m[M.MIN_ROBOT_DIST] = math.sqrt(min_d2)
    m[M.CLOSE_STEPS] = acc[A.CLOSE]
    m[M.SS_MEAN] = _ratio(acc[A.SEARCH_STEPS], acc[A.SEARCHES])
    m[M.N_SEARCHES] = acc[A.SEARCHES]
    # Searches still open at the end are censored: counted apart, never mixed into ss.
    # 0 * steps: int64s in the engine; literal 0s would compile _ratio once more for them.
    n_open = open_sum = n_found = found_sum = 0 * steps
    for i in range(R):
        if mode[i] == Mode.SEARCH:
            n_open += 1
            open_sum += steps - search_start[i]
        if first_find[i] >= 0:
            n_found += 1
            found_sum += first_find[i]
    m[M.N_CENSORED] = n_open
    m[M.CENSORED_STEPS_MEAN] = _ratio(open_sum, n_open)
    m[M.SS_NEW] = _ratio(acc[A.NEW_STEPS], acc[A.NEW_SEARCHES])
    m[M.N_NEW] = acc[A.NEW_SEARCHES]
    m[M.REACQUISITIONS] = acc[A.REACQUISITIONS]
    m[M.SS_EXIT] = _ratio(acc[A.EXIT_STEPS], acc[A.EXIT_SEARCHES])
    m[M.LOSSES_EXIT] = acc[A.LOSSES_EXIT]
    m[M.LOSSES_DRIFT] = acc[A.LOSSES_DRIFT]
    m[M.DRIFT_FRACTION] = _ratio(acc[A.LOSSES_DRIFT], acc[A.LOSSES_EXIT] + acc[A.LOSSES_DRIFT])
    m[M.TRACK_PHASE_MEAN] = _ratio(acc[A.PHASE_STEPS], acc[A.PHASES])
    m[M.FIRST_FIND_MEAN] = _ratio(found_sum, n_found)
    searching = steps * R - acc[A.TRACKING]  # robot-steps
    m[M.FRESH_RATE] = _ratio(100 * acc[A.FRESH], searching)
    m[M.TRAIL_GOAL_SHARE] = _ratio(acc[A.TRAIL_GOALS], acc[A.GOALS])
    m[M.WALL_TIME_SHARE] = _ratio(acc[A.NEAR_WALL], searching)
    m[M.DOOR_TIME_SHARE] = _ratio(acc[A.NEAR_DOOR], searching)
    m[M.SEARCH_SPEED] = speed[0] / searching if searching > 0 else math.nan  # a float: not _ratio's types
    m[M.FINDS_REDUNDANT] = _ratio(acc[A.REDUNDANT_FINDS], acc[A.SEARCHES])
    m[M.REDUNDANT_SHARE] = _ratio(acc[A.REDUNDANT_TRACKING], acc[A.TRACKING])
    # pf: visit frequency of the preferred grids over their uniform expectation (paper 3.2).
    total = 0
    for c in range(g * g):
        total += visits[c]
    if total > 0:
        pref = 0
        for r in range(ip[I.PR0], ip[I.PR1] + 1):
            for c in range(ip[I.PC0], ip[I.PC1] + 1):
                pref += visits[r * g + c]
        npref = (ip[I.PR1] - ip[I.PR0] + 1) * (ip[I.PC1] - ip[I.PC0] + 1)
        m[M.PF] = pref / (npref * (total / (g * g)))
