"""Shared memory over imperfect communication (comm, beyond the paper): its limits are the
policies it lies between, bit for bit, and a message carries the sender's table of `delay` steps
ago to the teammates within range of it then. Engine == reference for each setting:
test_kernel_vs_reference.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from museum_lab.engine import kernel
from museum_lab.model import params, reference
from museum_lab.model.params import OUTPUT_NAMES

SEARCH = ("world=search", "targets=doors", "targets.stay_mean=400", "targets.absence_mean=250",
          "targets.preference=0.5", "steps=3000", "metrics.trajectory_every=10")
SEED = params.episode_seed(3, 1)


def _outputs(make_params, *overrides):
    return dict(zip(OUTPUT_NAMES, kernel.run_episode(make_params(*SEARCH, *overrides), SEED)))


def _same(a, b):
    return all(np.array_equal(a[n], b[n], equal_nan=True) for n in OUTPUT_NAMES)


@pytest.mark.parametrize("limit, equal_to", [
    (("comm.range=0",), ("search_policy=local",)),  # nobody is within 0 m: each robot keeps its own F
    (("comm.loss=1",), ("search_policy=shared_nocomm",)),  # every message lost: communication=false
    (("comm.range=1000",), ("search_policy=shared",)),  # every message arrives at once: today's shared G
])
def test_the_limits_are_the_policies_between(make_params, limit, equal_to):
    assert make_params("search_policy=shared", *limit).ip[params.I.COMM] == 1  # the messages are sent
    got = _outputs(make_params, "search_policy=shared", *limit)
    assert _same(got, _outputs(make_params, *equal_to))


def test_imperfect_links_change_the_search(make_params):
    """Between the limits the result is neither (what the limits' test alone would not show)."""
    got = _outputs(make_params, "search_policy=shared", "comm.range=1.6")
    assert not _same(got, _outputs(make_params, "search_policy=shared"))
    assert not _same(got, _outputs(make_params, "search_policy=local"))


def _run(make_params, *overrides, steps=600):
    """A reference episode stepped by hand, with each step's tables and positions after it."""
    ep = reference.Episode(make_params(*SEARCH, "search_policy=shared", *overrides), SEED)
    history = []
    for t in range(steps):
        ep.step(t)
        history.append((ep.F1.copy(), ep.F2.copy(), ep.H1.copy(), ep.H2.copy(), ep.sent.get(t)))
    return ep, history


def test_a_copy_is_the_senders_table_delay_steps_ago(make_params):
    delay = 5
    ep, history = _run(make_params, f"comm.delay={delay}")
    for t in range(delay, len(history)):
        F1_then, F2_then = history[t - delay][0], history[t - delay][1]
        H1, H2 = history[t][2], history[t][3]
        for i in range(ep.R):
            for j in range(ep.R):
                want = (history[t][0][i], history[t][1][i]) if i == j else (F1_then[j], F2_then[j])
                assert np.array_equal(H1[i, j], want[0]) and np.array_equal(H2[i, j], want[1]), (t, i, j)
    assert all(ep.heard)


def test_only_teammates_in_range_of_the_sender_receive(make_params):
    r = 1.6
    ep = reference.Episode(make_params(*SEARCH, "search_policy=shared", f"comm.range={r}"), SEED)
    received = 0
    for t in range(800):
        x, y = list(ep.rx), list(ep.ry)  # where the robots are when this step's messages are sent
        before = ep.H2.copy()
        ep.step(t)
        for i in range(ep.R):
            for j in range(ep.R):
                if i != j and not np.array_equal(ep.H2[i, j], before[i, j]):
                    assert math.hypot(x[i] - x[j], y[i] - y[j]) < r, (t, i, j)
                    received += 1
    assert received > 0
    assert not all(np.array_equal(ep.H2[0, j], ep.F2[j]) for j in range(1, ep.R))  # someone is out of date


def test_a_robot_that_heard_nobody_chooses_as_local_memory(make_params):
    """Before any message arrives (the first `delay` steps) every robot's goal is its own argmax
    p, as under local memory: the same goals, step for step."""
    delay = 400
    comm = reference.Episode(make_params(*SEARCH, "search_policy=shared", f"comm.delay={delay}"), SEED)
    local = reference.Episode(make_params(*SEARCH, "search_policy=local"), SEED)
    for t in range(delay):
        comm.step(t)
        local.step(t)
        assert (comm.gx, comm.gy) == (local.gx, local.gy), t
    assert not any(comm.heard)
