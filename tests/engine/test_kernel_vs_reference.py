"""The numba kernel equals the plain-Python reference bit for bit (NaN included): metrics (the
search diagnostics and the redundancy counts among them), visits, memory and every recorded step
of the trajectories, over 2000+ steps, for the four trackers, the three search policies on door
targets, each reading of the memory rule, shared memory over imperfect communication and under
each design, and with obstacles."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from museum_lab.model.params import OUTPUT_NAMES
from museum_lab.engine import kernel
from museum_lab.model import params, reference

STEPS = ("steps=2000", "metrics.trajectory_every=1")
TRACKING = ("world=tracking", "targets=random", *STEPS)
SEARCH = ("world=search", "targets=doors", "targets.stay_mean=400", "targets.absence_mean=250",
          "targets.preference=0.5", *STEPS)
OBSTACLES = "world.obstacles=[[1.5,1.5,0.4],[3.4,3.1,0.3],[4.2,1.0,0.25]]"

CASES = {
    **{f"tracker={t}": (*TRACKING, f"tracker={t}") for t in ("pure", "weighted", "conditional", "parker")},
    **{f"doors,search_policy={s}": (*SEARCH, f"search_policy={s}") for s in ("none", "local", "shared")},
    "obstacles,tracker=conditional": (*TRACKING, OBSTACLES),
    "obstacles,doors,search_policy=shared": (*SEARCH, OBSTACLES, "search_policy=shared"),
    "doors,local,tie_break=index,exponential": (*SEARCH, "search_policy=local", "search_policy.tie_break=index",
                                                "targets.time_distribution=exponential"),
    "doors,shared,fixed times,robot_starts,reselect 1": (
        *SEARCH, "search_policy=shared", "search_policy.reselect_every=1", "targets.time_distribution=fixed",
        "world.robot_starts=[[0.1,0.1],[4.9,0.1],[4.9,4.9],[2.5,2.5]]"),
    # the paper's unstated choices, each as an option (docs/model.md)
    "taper tail (edge_pull=0)": (*TRACKING, "tracker.edge_pull=0"),
    "doors,local,edge_pull=0.3,scaled breakpoints": (*SEARCH, "search_policy=local", "tracker.edge_pull=0.3",
                                                      "tracker.scale_to_sensor=0.5"),
    "constant speed": (*TRACKING, "world.speed_law=constant"),
    "differential drive,obstacles": (*TRACKING, "world.kinematics=differential", "world.turn_rate_max=1.0", OBSTACLES),
    "doors,shared,differential,constant": (*SEARCH, "search_policy=shared", "world.kinematics=differential",
                                           "world.speed_law=constant"),
    "stop-and-go targets": (*TRACKING, "targets=stopgo", "targets.pause_mean=100", "targets.turn_rate=2"),
    "waypoint legs,clustered": (*TRACKING, "targets.legs=waypoint", "targets.preference=0.3"),
    "doors,walk baseline,stop-and-go": (*SEARCH, "search_policy=walk", "targets.pause_prob=0.5",
                                        "targets.pause_mean=50"),
}
# the readings of the memory rule (docs/model.md, "Searching"), each alone, last override the reading
READINGS = {f"doors,{memory},{key}={value}": (*SEARCH, f"search_policy={memory}", f"search_policy.{key}={value}")
            for memory in ("local", "shared")
            for key, value in (("found", "any"), ("update", "searching"), ("credit", "search_find"))}
CASES.update(READINGS)
# shared memory over imperfect communication (comm), each setting alone and all together
COMM = {f"doors,shared,comm {', '.join(keys)}": (*SEARCH, "search_policy=shared", *keys)
        for keys in (("comm.range=1.6",), ("comm.loss=0.5",), ("comm.delay=7",),
                     ("comm.range=2.4", "comm.loss=0.3", "comm.delay=3", "search_policy.reselect_every=0"))}
CASES.update(COMM)
# the designs of the shared memory beyond the paper (conf/memory_design/)
DESIGNS = {f"doors,shared,{', '.join(keys)}": (*SEARCH, "search_policy=shared", *keys)
           for keys in (("search_policy.goals=spread",), ("search_policy.occupied=avoid",),
                        ("search_policy.goals=spread", "search_policy.occupied=avoid", "search_policy.tie_break=index"),
                        ("search_policy.ends_on=unwatched",),
                        ("search_policy.goals=spread", "search_policy.occupied=avoid", "search_policy.ends_on=unwatched"))}
DESIGNS["doors,none,ends_on=unwatched"] = (*SEARCH, "search_policy=none", "search_policy.ends_on=unwatched")
DESIGNS["tracker=weighted,ends_on=unwatched"] = (*TRACKING, "tracker=weighted", "search_policy.ends_on=unwatched")
CASES.update(DESIGNS)


@pytest.mark.parametrize("case", sorted(CASES))
def test_kernel_matches_reference_bit_for_bit(make_params, case):
    p = make_params(*CASES[case])
    seed = params.episode_seed(7, zlib.crc32(case.encode()))  # a case's own: adding one changes no other
    ker = dict(zip(OUTPUT_NAMES, kernel.run_episode(p, seed)))
    ref = dict(zip(OUTPUT_NAMES, reference.run_episode(p, seed)))
    for name in OUTPUT_NAMES:
        assert ker[name].dtype == ref[name].dtype and ker[name].shape == ref[name].shape, name
        assert np.array_equal(ker[name], ref[name], equal_nan=True), f"kernel != reference in {name}"

    # the run exercised what the case is about, so equality means something
    modes, states = ker["traj_robots"][:, :, 2], ker["traj_targets"][:, :, 2]
    assert modes.shape[0] == 2000 and {0, 1} <= set(np.unique(modes))
    if "doors" in case:
        assert set(np.unique(states)) == {params.Where.OUTSIDE, params.Where.INSIDE, params.Where.EXITING}
        assert ker["metrics"][params.M.N_SEARCHES] > 3
        assert ker["metrics"][params.M.FRESH_RATE] > 0 and ker["metrics"][params.M.DOOR_TIME_SHARE] > 0
        # with memory (which brings robots together), tracking steps both redundant and not, so
        # equality covers that count; without, a seed may give none in 2000 steps. Finds are too few
        # here (4-6) to be sure of both kinds: tests/model/test_search_metrics.py counts them by hand
        finds, share = ker["metrics"][params.M.FINDS_REDUNDANT], ker["metrics"][params.M.REDUNDANT_SHARE]
        assert 0 <= finds <= 1 and ((0 < share < 1) if p.ip[params.I.MEMORY] > 0 else (0 <= share <= 1))
    if p.ip[params.I.MEMORY] > 0:
        assert np.count_nonzero(ker["memory"]) > 10
        # defined wherever memory chooses goals (on the trail or not: a seed may give none on it;
        # tests/model/test_search_diagnostics.py counts trail goals by hand)
        assert np.isfinite(ker["metrics"][params.M.TRAIL_GOAL_SHARE])


@pytest.mark.parametrize("case", sorted(READINGS))
def test_each_reading_changes_the_episode(make_params, run_kernel, case):
    """So that the reading cases above compare what the reading does, not two runs ignoring it."""
    reading = run_kernel(make_params(*READINGS[case]))["memory"]
    default = run_kernel(make_params(*READINGS[case][:-1]))["memory"]
    assert not np.array_equal(reading, default)
