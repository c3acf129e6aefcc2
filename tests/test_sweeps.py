"""The sweep path that runs many jobs on one pool: a job run in pieces gives the bytes of one run."""

from __future__ import annotations

import numpy as np
import pytest

from museum_lab.config import compose
from museum_lab.jobs import run


@pytest.mark.parametrize("overrides", [
    ["episodes=5", "steps=400"],
    ["+experiment=search_memory", "search_policy=shared", "episodes=4", "steps=600", "metrics=trajectory"],
])
def test_a_job_run_in_pieces_assembles_to_the_tables_of_one_run(overrides):
    c = compose.load([*overrides, "progress=false"])
    whole = run.run(c)
    pieces = [run.episodes(c, first, n) for first, n in ((3, c.episodes - 3), (0, 1), (1, 2))]  # out of order
    parts = run.assemble(c, pieces)
    assert parts.episodes.to_csv(index=False) == whole.episodes.to_csv(index=False)
    assert parts.summary == whole.summary
    assert sorted(parts.arrays) == sorted(whole.arrays)
    for k, a in whole.arrays.items():
        assert parts.arrays[k].dtype == a.dtype and np.array_equal(parts.arrays[k], a), k
    assert parts.wall_s == pytest.approx(sum(p.wall_s for p in pieces))


SWEEPS = {
    "paper, groups and values swept": ["+experiment=search_memory"],
    "one group swept": ["+experiment=tracking_algorithms"],
    "values only, hydra overrides": ["name=s", "tracker.good_range=0.3,0.4", "steps=300", "hydra.launcher.n_jobs=3",
                                     "hydra.sweep.dir=elsewhere"],
    "lists, additions, several groups": ["world.obstacles=[[1.0,1.0,0.2]],[]", "+metrics.extra=1,2",
                                         "+experiment=search_memory", "search_policy=local,shared"],
}


def composed_alike(overrides) -> None:
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    with compose.session():
        master = compose.multirun_config(overrides)
        sweep = compose.Sweep(master)
        loader = GlobalHydra.instance().config_loader()
        assert len(sweep.jobs) > 1
        for job in sweep.jobs:
            assert OmegaConf.to_yaml(sweep.config(job)) == OmegaConf.to_yaml(loader.load_sweep_config(master, job))


@pytest.mark.parametrize("case", list(SWEEPS))
def test_sweep_jobs_are_composed_as_the_launcher_composes_them(case):
    composed_alike(SWEEPS[case])


def test_a_group_only_an_added_search_path_holds_is_composed_too(tmp_path):
    for option, seed in (("a", 3), ("b", 4)):
        (tmp_path / "site").mkdir(exist_ok=True)
        (tmp_path / "site" / f"{option}.yaml").write_text(f"# @package _global_\nseed: {seed}\n")
    composed_alike([f"hydra.searchpath=[file://{tmp_path}]", "+site=a,b", "steps=300"])
