"""museum_lab/policies: the paper's controllers as policies. Every robot driven through
`vector.run_policy` by the policy of a tracker runs the rules job's episodes bit for bit when the
observation hides nothing; a cap that hides targets hides them from the policy too (documented,
and the numbers then differ); `random` is reproducible, different per seed, and independent of how
a job's episodes are batched."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from museum_lab import policies
from museum_lab.config import compose
from museum_lab.engine import kernel, vector
from museum_lab.model import params

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

REPO = Path(__file__).resolve().parents[2]
STEPS = ("steps=400",)
DOORS = ("world=search", "targets=doors", "targets.stay_mean=150", "targets.absence_mean=100", "steps=600")


def run(overrides, episodes=3, first=0):
    """The policy config's episodes [first, first + episodes) as one batch: its Outputs."""
    c = compose.load([*overrides, f"episodes={episodes}", f"episode_offset={first}"])
    spec = vector.policy_spec(c)
    factory = getattr(policies, c.policy.impl.partition(":")[2])
    return vector.run_policy(spec, [params.episode_seed(c.seed, e) for e in range(first, first + episodes)],
                             factory(spec))


def kernel_episodes(overrides, episodes=3):
    p = params.pack(compose.load(list(overrides)))
    return [kernel.run_episode(p, params.episode_seed(0, e))[:3] for e in range(episodes)]


@pytest.mark.parametrize("world, policy, rules", [
    (STEPS, "pure", "tracker=pure"),
    (STEPS, "conditional", "tracker=conditional"),
    (DOORS + ("search_policy=shared",), "conditional", "tracker=conditional"),
    (STEPS + ("world.sensor_range=1.5",), "rules", "tracker=weighted"),
], ids=["pure", "conditional", "doors,shared,conditional", "rules=weighted"])
def test_a_policy_of_the_rules_runs_the_rules_jobs_episodes(world, policy, rules):
    """The policy's config keeps the default tracker (conditional) unless `rules` is its own."""
    own = (rules,) if policy == "rules" else ()
    out = run([*world, *own, f"policy.impl=museum_lab.policies:{policy}"])
    for k, (metrics, visits, memory) in enumerate(kernel_episodes([*world, rules])):
        assert np.array_equal(out.metrics[k], metrics, equal_nan=True), f"episode {k}"
        assert np.array_equal(out.visits[k], visits) and np.array_equal(out.memory[k], memory), f"episode {k}"
    track = out.metrics[:, params.M.TRACK_FRACTION]
    assert track.max() > 0 and track.min() < 1, "the tracking drive and the goal pull were both exercised"


def test_a_cap_that_hides_targets_hides_them_from_the_policy():
    wide = (*STEPS, "world.sensor_range=2.0")  # robots sense several targets at once
    rules = [m for m, _, _ in kernel_episodes([*wide, "tracker=pure"])]
    uncapped = run([*wide, "policy.impl=museum_lab.policies:pure"]).metrics
    capped = run([*wide, "env.max_targets=1", "policy.impl=museum_lab.policies:pure"]).metrics
    assert np.array_equal(uncapped, np.stack(rules), equal_nan=True)
    assert not np.array_equal(capped, uncapped, equal_nan=True)
    assert "A cap that hides targets" in policies.__doc__ and "hides targets" in policies.pure.__doc__
    assert "can hide a target from the policy" in (REPO / "docs" / "model.md").read_text()


def test_random_is_reproducible_different_per_seed_and_independent_of_the_batches():
    args = [*STEPS, "policy.impl=museum_lab.policies:random"]
    once = run(args).metrics
    assert np.array_equal(run(args).metrics, once, equal_nan=True)
    assert not np.array_equal(run([*args, "seed=1"]).metrics, once, equal_nan=True)
    pieces = np.concatenate([run(args, 1).metrics, run(args, 2, first=1).metrics])
    assert np.array_equal(pieces, once, equal_nan=True)
    assert not np.array_equal(once, np.stack([m for m, _, _ in kernel_episodes(STEPS)]), equal_nan=True)


@pytest.mark.parametrize("name", sorted(policies.TRACKERS))
def test_the_policies_trackers_are_conf_trackers(name):
    t = compose.load([f"tracker={name}"]).tracker
    assert policies.TRACKERS[name] == (t.weighting, t.good_range)
