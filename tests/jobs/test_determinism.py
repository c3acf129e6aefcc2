"""Determinism: an episode's numbers depend only on (config, master seed, episode index), so they are
the same on every run, under every launcher, however the episodes are split over jobs; another
master seed gives another stream."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from museum_lab.config import schema
from museum_lab.jobs import run
from museum_lab.model.params import episode_seed
from museum_lab.config.validate import to_schema

SEARCH = ("world=search", "targets=doors", "search_policy=shared", "targets.stay_mean=100",
          "targets.absence_mean=100")
SCENARIOS = {"tracking": (), "searching": SEARCH}


@pytest.fixture(scope="session")  # a helper over session fixtures
def results(compose_cfg):
    def results_(*overrides: str) -> run.Results:
        return run.run(to_schema(compose_cfg(*overrides, "steps=400", "progress=false")))

    return results_

@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_same_config_and_seed_give_identical_episodes(results, scenario):
    a, b = (results(*SCENARIOS[scenario], "episodes=3", "seed=7") for _ in range(2))
    pd.testing.assert_frame_equal(a.episodes, b.episodes, check_exact=True)
    for name in a.arrays:
        assert a.arrays[name].tobytes() == b.arrays[name].tobytes(), name


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_splitting_episodes_over_jobs_gives_the_same_rows(results, scenario):
    whole = results(*SCENARIOS[scenario], "episodes=4", "seed=3")
    parts = [results(*SCENARIOS[scenario], "episodes=2", f"episode_offset={k}", "seed=3") for k in (0, 2)]
    joined = pd.concat([p.episodes for p in parts], ignore_index=True)
    pd.testing.assert_frame_equal(whole.episodes, joined, check_exact=True)
    for name in ("visits", "memory"):
        assert np.array_equal(whole.arrays[name], np.concatenate([p.arrays[name] for p in parts]))


def test_different_master_seeds_give_different_streams(results):
    a, b = results("episodes=3", "seed=0"), results("episodes=3", "seed=1")
    assert not set(a.episodes["seed"]) & set(b.episodes["seed"])
    metrics = [m for m in schema.METRIC_NAMES if m in a.episodes.columns]
    for e in range(3):
        assert not a.episodes.loc[e, metrics].equals(b.episodes.loc[e, metrics]), e


def test_episode_seeds_are_distinct_and_not_shifts_of_each_other():
    """Seeds come from SeedSequence([seed, episode]), not seed + episode: (0, 1) != (1, 0)."""
    seeds = {episode_seed(s, e) for s, e in itertools.product(range(20), range(50))}
    assert len(seeds) == 20 * 50
    assert episode_seed(0, 1) != episode_seed(1, 0)


SWEEP = ["-m", "tracker=pure,conditional", "episodes=3", "steps=400"]
LAUNCHERS = {"basic": ["hydra/launcher=basic"], "pool": []}  # the default launcher: the pool


# By default: tests/app/test_sweeps.py's launched sweep (the pool's, joblib's and the basic launcher's
# job folders byte for byte, and their rows those of an in-process run), one sweep instead of two more.
@pytest.mark.slow
def test_basic_launcher_and_pool_write_identical_results(results, finish_cli, start_cli, tmp_path):
    started = {name: start_cli([*SWEEP, *extra], tmp_path / name) for name, extra in LAUNCHERS.items()}
    for name, proc in started.items():
        done = finish_cli(proc)
        assert done.returncode == 0, f"{name}: {done.stderr}"
    jobs = {name: sorted(p.parent for p in (tmp_path / name / "single").glob("*/metrics.json"))
            for name in LAUNCHERS}
    assert [j.name for j in jobs["basic"]] == [j.name for j in jobs["pool"]] and len(jobs["basic"]) == 2
    for basic, pool in zip(jobs["basic"], jobs["pool"]):
        assert (basic / "episodes.csv").read_bytes() == (pool / "episodes.csv").read_bytes(), basic.name
        with np.load(basic / "arrays.npz", allow_pickle=False) as a, \
                np.load(pool / "arrays.npz", allow_pickle=False) as b:
            assert sorted(a.files) == sorted(b.files)
            for k in a.files:
                assert a[k].tobytes() == b[k].tobytes(), (basic.name, k)
    # ... and the same rows as an in-process run of that config
    tracker = jobs["basic"][0].name.split("tracker=")[1]
    in_process = results(f"tracker={tracker}", "episodes=3").episodes
    on_disk = pd.read_csv(jobs["basic"][0] / "episodes.csv", dtype={"seed": str})
    pd.testing.assert_frame_equal(in_process, on_disk, check_exact=True, check_dtype=False)


def test_every_policy_and_tracker_faces_the_same_targets():
    """Targets draw from their own stream (params.TARGET_STREAM), so with one seed the search
    policies and trackers are compared on identical target motion (common random numbers)."""
    from museum_lab.engine import kernel
    from museum_lab.model import params
    from museum_lab.config.schema import Memory, MuseumConfig, TargetKind, Weighting

    def targets(**set_):
        c = MuseumConfig(steps=1500, episodes=1, progress=False)
        c.targets.kind, c.targets.preference, c.metrics.trajectory_every = TargetKind.doors, 0.3, 1
        c.world.robots, c.world.sensor_range = 4, 0.8
        c.search_policy.memory = set_.get("memory", Memory.none)
        c.tracker.weighting = set_.get("weighting", Weighting.farther)
        out = kernel.run_episode(params.pack(c), 12345)
        return out[4], out[3]

    base_t, base_r = targets()
    for variant in ({"memory": Memory.local}, {"memory": Memory.shared}, {"weighting": Weighting.none}):
        t, r = targets(**variant)
        assert np.array_equal(t, base_t), variant
        assert not np.array_equal(r, base_r), variant  # the robots did behave differently
