"""engine/vector.py: N museums stepped by the kernel's own stages. Museum k seeded as a job's
episode k is that episode (metrics equal the kernel's bit for bit) on one thread or two; actions
replace the drive of the robots they name exactly as the reference does; the observation lists
what the reference senses, nearest first."""

from __future__ import annotations

import math

import numpy as np
import pytest

from museum_lab.config.schema import ObservedMemory
from museum_lab.config.validate import to_schema
from museum_lab.engine import kernel, observe, vector
from museum_lab.model import params, reference

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

TRACKING = ("world=tracking", "targets=random", "steps=400")
DOORS = ("world=search", "targets=doors", "targets.stay_mean=150", "targets.absence_mean=100",
         "search_policy=shared", "steps=600")


def museums(compose_cfg, overrides, n, seed=3, memory=ObservedMemory.none):
    c = to_schema(compose_cfg(*overrides))
    c.env.memory = memory
    p, lay = params.pack(c), observe.layout(c)
    m = vector.Museums(p, lay, n)
    m.reset(np.arange(n), [params.episode_seed(seed, k) for k in range(n)])
    return m, observe.params(lay), lay


def run_out(m, op, threads=1, actions=None):
    while (m.clock.status != vector.Status.DONE).any():
        if actions is not None:
            actions(m)
        m.step(op, threads)


@pytest.mark.parametrize("overrides", [TRACKING, DOORS], ids=["tracking", "doors,shared"])
@pytest.mark.parametrize("threads", [1, 2])
def test_each_museum_is_the_jobs_episode(compose_cfg, overrides, threads):
    m, op, _ = museums(compose_cfg, overrides, 3)
    run_out(m, op, threads)
    m.close()
    for k in range(3):
        metrics = kernel.run_episode(m.p, params.episode_seed(3, k))[0]
        assert np.array_equal(m.state.out.metrics[k], metrics, equal_nan=True), f"museum {k}"
    assert len({m.state.out.metrics[k, params.M.P] for k in range(3)}) == 3, "the museums ran the same episode"


def test_an_action_replaces_the_drive_as_in_the_reference(compose_cfg):
    """Robot 1 driven by a fixed random force sequence, the others by their rule: engine == reference."""
    m, op, _ = museums(compose_cfg, TRACKING, 1)
    forces = np.random.default_rng(0).uniform(-1.5, 1.5, (400, 2))

    def drive(mm):
        t = int(mm.clock.t[0])
        mm.state.rob.acting[0, 1], mm.state.rob.ux[0, 1], mm.state.rob.uy[0, 1] = 1, *forces[min(t, 399)]

    run_out(m, op, actions=drive)
    ep = reference.Episode(m.p, params.episode_seed(3, 0))
    for t in range(400):
        ep.perceive(t)
        ep.actions = {1: tuple(forces[t])}
        ep.act(t)
    assert np.array_equal(m.state.rob.x[0], ep.rx) and np.array_equal(m.state.rob.y[0], ep.ry)
    assert np.array_equal(m.state.out.metrics[0], ep.finish(), equal_nan=True)
    plain = kernel.run_episode(m.p, params.episode_seed(3, 0))[0]
    assert not np.array_equal(plain, m.state.out.metrics[0], equal_nan=True), "the action changed nothing"


@pytest.mark.parametrize("cap", [None, 1])
def test_the_observation_lists_what_the_reference_senses(compose_cfg, cap):
    m, _, _ = museums(compose_cfg, DOORS, 1)
    c = to_schema(compose_cfg(*DOORS))
    c.env.max_targets, c.env.memory = cap, ObservedMemory.team
    lay = observe.layout(c)
    m = vector.Museums(m.p, lay, 1)
    m.reset(np.arange(1), [params.episode_seed(3, 0)])
    op = observe.params(lay)
    ep = reference.Episode(m.p, params.episode_seed(3, 0))
    seen = 0
    for t in range(300):
        m.step(op)  # perceives step t (t = 0: places the museum first)
        ep.perceive(t)
        sensed, count, dmin = ep.sensed
        rows = lay.target_rows(m.state.obs.rows[0])
        for i in range(ep.R):
            want = sorted(sensed[i], key=lambda s: (s[1], s[0]))[:cap]
            got = rows[i][rows[i][:, observe.TARGET.PRESENT] == 1.0]
            assert [int(j) for j in got[:, observe.TARGET.INDEX]] == [j for j, *_ in want], (t, i)
            for row, (j, d, dx, dy) in zip(got, want):
                assert (row[observe.TARGET.D], row[observe.TARGET.DX], row[observe.TARGET.DY]) == (d, dx, dy)
                assert (row[observe.TARGET.SENSING], row[observe.TARGET.DMIN]) == (count[j], dmin[j])
            assert m.state.obs.sensed[0, i] == len(sensed[i])
            seen += len(want)
        assert m.state.obs.observed[0, 0] == sum(1 for n in count if n > 0)
        G = [reference.eq1(ep.F1, ep.F2, cc) for cc in range(ep.C)]
        assert np.array_equal(m.state.obs.rows[0, :, lay.grid], np.tile(G, (ep.R, 1)))
        ep.act(t)
    assert seen > 50, "hardly anything was sensed: the comparison would be empty"


def test_keep_nearest_orders_by_distance_then_index():
    ob = observe.Observations(rows=np.zeros((1, 1)), sensed=np.zeros(1, np.int64), observed=np.zeros(1, np.int64),
                              count=np.zeros(1, np.int64), dmin=np.zeros(1), near_d=np.zeros(3),
                              near_k=np.zeros(3, np.int64))
    n = 0
    for k, d in enumerate([0.4, 0.2, 0.4, 0.1, 0.2, math.inf]):
        n = observe.keep_nearest.py_func(n, 3, d, k, ob)
    assert n == 3 and list(ob.near_k) == [3, 1, 4] and list(ob.near_d) == [0.1, 0.2, 0.2]
