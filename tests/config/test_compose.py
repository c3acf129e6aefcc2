"""Composing conf/ with Hydra's public API: every sweep and every job as Hydra's own command
line and launcher compose them (the oracle: Hydra's private path, used by these tests only)."""

from __future__ import annotations

from pathlib import Path

import pytest

from museum_lab.config import compose


SWEEPS = {
    "paper, groups and values swept": ["+experiment=search_memory"],
    "one group swept": ["+experiment=tracking_algorithms"],
    "values only, hydra overrides": ["name=s", "tracker.good_range=0.3,0.4", "steps=300", "hydra.launcher.n_jobs=3",
                                     "hydra.sweep.dir=elsewhere"],
    # two of the paper's six preferences: 16 jobs to compose twice each, not 48
    "lists, additions, several groups": ["world.obstacles=[[1.0,1.0,0.2]],[]", "+metrics.extra=1,2",
                                         "+experiment=search_memory", "search_policy=local,shared",
                                         "targets.preference=0.0,0.7"],
}


def hydra_multirun_config(overrides):
    """What Hydra's own command line composes for `<overrides> -m` (its private path: the oracle)."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    return GlobalHydra.instance().hydra.compose_config("config", [*overrides, "hydra.mode=MULTIRUN"],
                                                       run_mode=RunMode.MULTIRUN)


def composed_alike(overrides) -> None:
    """The sweep's config and each of its jobs as planned (`compose.multirun_config`,
    `compose.Sweep`: Hydra's public API) are what Hydra's command line and launcher compose."""
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    with compose.session():
        master = hydra_multirun_config(overrides)
        loader = GlobalHydra.instance().config_loader()
        expected = [OmegaConf.to_yaml(loader.load_sweep_config(master, job)) for job in compose.sweep_job_overrides(master)]
        ours = compose.multirun_config(overrides)
        assert OmegaConf.to_yaml(ours) == OmegaConf.to_yaml(master)
        sweep = compose.Sweep(ours)
        assert len(sweep.jobs) > 1
        configs = [sweep.config(job) for job in sweep.jobs]
        assert [OmegaConf.to_yaml(cfg) for cfg in configs] == expected
        if sweep._composed:  # composed once per combination of group choices (else each job whole: `+key`, a search path)
            assert len(sweep._composed) == len({tuple(o for o in job if sweep._parse(o)[1]) for job in sweep.jobs})


def test_the_package_uses_no_private_hydra_module():
    package = Path(compose.__file__).resolve().parents[1]
    used = [str(p.relative_to(package)) for p in package.rglob("*.py") if "hydra._internal" in p.read_text()
            or "from hydra import _internal" in p.read_text()]
    assert used == []


def test_the_basic_sweepers_grid_is_expanded_as_hydra_expands_it():
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import open_dict

    overrides = ["a=1,2", "b=x", "+c=range(0,3)", "a=3,4", "d=[1,2]", "e=choice(u,v)", "hydra.sweep.dir=x"]
    with compose.session():
        cfg = compose.multirun_config(["+experiment=tracking_goodrange", "seed=1,2", "episodes=3"])
        with open_dict(cfg):
            cfg.hydra.overrides.task = overrides
        theirs = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(
            [*[f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()], *overrides]), None)
        assert compose.sweep_job_overrides(cfg) == [list(job) for batch in theirs for job in batch]


def test_a_group_combination_that_fails_to_compose_fails_its_job_alone():
    from hydra.errors import HydraException

    with compose.session():
        sweep = compose.Sweep(compose.multirun_config(["tracker=pure,nosuch,weighted"]))
        assert sweep.config(["tracker=weighted"]).tracker.name == "weighted"
        with pytest.raises(HydraException, match="nosuch"):
            sweep.config(["tracker=nosuch"])


def test_a_plain_override_of_a_key_the_config_lacks_is_refused_as_hydra_refuses_it():
    from hydra.errors import ConfigCompositionException

    with compose.session():
        master = compose.multirun_config(["tracker=pure,weighted"])
        sweep = compose.Sweep(master)
        with pytest.raises(ConfigCompositionException) as ours:
            sweep.config(["tracker=pure", "tracker.good_rang=0.4"])
        with pytest.raises(ConfigCompositionException) as hydras:
            from hydra.core.global_hydra import GlobalHydra

            GlobalHydra.instance().config_loader().load_sweep_config(master, ["tracker=pure", "tracker.good_rang=0.4"])
    assert str(ours.value) == str(hydras.value)


@pytest.mark.parametrize("case", list(SWEEPS))
def test_sweep_jobs_are_composed_as_the_launcher_composes_them(case):
    composed_alike(SWEEPS[case])


def _conf_copy(tmp_path, monkeypatch) -> Path:
    """A copy of conf/ that compose reads instead, for a test to edit."""
    import shutil

    conf = tmp_path / "conf"
    shutil.copytree(compose.CONF_DIR, conf)
    monkeypatch.setattr(compose, "CONF_DIR", str(conf))
    return conf


def test_interpolated_defaults_are_composed_as_the_launcher_composes_them(tmp_path, monkeypatch):
    """A defaults list may choose an option by the choices made so far (`- metrics: ${tracker}`)."""
    conf = _conf_copy(tmp_path, monkeypatch)
    for tracker, every in (("pure", 7), ("conditional", 9)):
        (conf / "metrics" / f"{tracker}.yaml").write_text(f"defaults:\n  - base_metrics\ntrajectory_every: {every}\n")
    primary = conf / "config.yaml"
    primary.write_text(primary.read_text().replace("  - metrics: default\n", "  - metrics: ${tracker}\n"))
    composed_alike(["tracker=pure,conditional"])
    with compose.session():
        sweep = compose.Sweep(compose.multirun_config(["tracker=pure,conditional"]))
        assert [sweep.config(job).metrics.trajectory_every for job in sweep.jobs] == [7, 9]


def test_a_config_that_fails_to_merge_is_named_as_hydra_names_it(tmp_path, monkeypatch):
    from hydra.errors import ConfigCompositionException

    conf = _conf_copy(tmp_path, monkeypatch)
    (conf / "world" / "typo.yaml").write_text("defaults:\n  - base_world\nsenor_range: 2.0\n")
    overrides = ["world=typo", "seed=1,2"]
    with compose.session():
        with pytest.raises(ConfigCompositionException) as hydra:
            hydra_multirun_config(overrides)
        with pytest.raises(ConfigCompositionException) as planned:
            compose.multirun_config(overrides)
    assert str(planned.value) == str(hydra.value) and "In 'world/typo'" in str(planned.value)
    assert "Key 'senor_range' not in 'WorldConfig'" in str(planned.value)


def test_a_config_changed_after_composing_leaves_the_next_one_read_from_the_same_files_alone():
    from omegaconf import OmegaConf, open_dict

    with compose.session():
        fresh = OmegaConf.to_yaml(compose.multirun_config(["+experiment=search_memory"]))
    with compose.session():
        first = compose.multirun_config(["+experiment=search_memory"])
        with open_dict(first):  # Hydra merges what it loads into the config without copying it
            first.tracker.good_range, first.world.dt, first.hydra.launcher.n_jobs = 0.99, 1.0, 7
            first.hydra.callbacks.preflight._target_ = "changed"
        assert OmegaConf.to_yaml(compose.multirun_config(["+experiment=search_memory"])) == fresh


def test_a_group_only_an_added_search_path_holds_is_composed_too(tmp_path):
    for option, seed in (("a", 3), ("b", 4)):
        (tmp_path / "site").mkdir(exist_ok=True)
        (tmp_path / "site" / f"{option}.yaml").write_text(f"# @package _global_\nseed: {seed}\n")
    composed_alike([f"hydra.searchpath=[file://{tmp_path}]", "+site=a,b", "steps=300"])
