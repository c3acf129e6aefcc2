"""What an episode measures: the search/track state machine that the search metrics count, and
the formulas turning the step sums (params.A) into the per-episode results (params.M)."""

from __future__ import annotations

import math

from .params import A, I, M, Mode


def switch_modes(t, nsensed, mode, search_start, next_select, acc) -> None:
    """A searching robot that senses a target tracks it, ending a search of t - start steps; a
    tracking robot that senses none searches again from step t (choosing a goal at once)."""
    for i in range(len(mode)):
        if nsensed[i] > 0:
            if mode[i] == Mode.SEARCH:
                acc[A.SEARCH_STEPS] += t - search_start[i]
                acc[A.SEARCHES] += 1
                mode[i] = Mode.TRACK
        elif mode[i] == Mode.TRACK:
            mode[i] = Mode.SEARCH
            search_start[i] = t
            next_select[i] = t
        if mode[i] == Mode.TRACK:
            acc[A.TRACKING] += 1


def finish(ip, acc, min_d2, mode, search_start, visits, m) -> None:
    """Write the episode's results into `m` (NaN where undefined: ss with no completed search,
    pf with no target-steps, the minimum distance of a single robot)."""
    R, T, g, steps = ip[I.ROBOTS], ip[I.TARGETS], ip[I.GRID], ip[I.STEPS]
    m[M.P] = acc[A.OBSERVED] / steps
    m[M.A] = m[M.P] / T
    m[M.INSIDE_MEAN] = acc[A.INSIDE] / steps
    m[M.PER_ROBOT_MEAN] = acc[A.SENSED] / (steps * R)
    m[M.TRACK_FRACTION] = acc[A.TRACKING] / (steps * R)
    if R > 1:
        m[M.MIN_ROBOT_DIST] = math.sqrt(min_d2)
    m[M.CLOSE_STEPS] = acc[A.CLOSE]
    if acc[A.SEARCHES] > 0:
        m[M.SS_MEAN] = acc[A.SEARCH_STEPS] / acc[A.SEARCHES]
    m[M.N_SEARCHES] = acc[A.SEARCHES]
    # Searches still open at the end are censored: counted apart, never mixed into ss.
    n_open, open_sum = 0, 0
    for i in range(R):
        if mode[i] == Mode.SEARCH:
            n_open += 1
            open_sum += steps - search_start[i]
    m[M.N_CENSORED] = n_open
    if n_open > 0:
        m[M.CENSORED_STEPS_MEAN] = open_sum / n_open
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
