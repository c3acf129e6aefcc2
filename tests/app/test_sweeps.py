"""The sweep path that runs many jobs on one pool: a job run in pieces gives the bytes of one run."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from museum_lab.config import compose
from museum_lab.config.validate import task_config, without_hydra
from museum_lab.jobs import records, run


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
    assert parts.cpu_s == pytest.approx(sum(p.cpu_s for p in pieces)) and 0 < parts.cpu_s <= 1.1 * parts.wall_s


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


@pytest.mark.parametrize("experiment", ["tracking_algorithms", "museum"])
def test_a_jobs_hydra_files_are_the_texts_hydra_writes(experiment):
    """The pool writes a job's config.yaml, hydra.yaml and overrides.yaml from its composed config
    (no HydraConfig set, entries' texts remembered across jobs): Hydra's `_save_config` texts."""
    from omegaconf import OmegaConf

    from museum_lab import app

    with compose.session():
        jobs = list(app.sweep_jobs(compose.Sweep(compose.multirun_config([f"+experiment={experiment}"]))))
    app._ENTRIES.clear()
    for _ in range(2):  # the second time from remembered entries
        for job in jobs:
            cfg = job.composed
            assert app._to_yaml(job.task) == OmegaConf.to_yaml(without_hydra(cfg))
            assert app._to_yaml(cfg.hydra, "hydra") == OmegaConf.to_yaml(OmegaConf.masked_copy(cfg, "hydra"))
            assert app._to_yaml(cfg.hydra.overrides.task) == OmegaConf.to_yaml(cfg.hydra.overrides.task)
    assert all(isinstance(job.task, dict) for job in jobs)  # no interpolation: read without a copy
    assert len({app._to_yaml(j.composed.hydra, "hydra") for j in jobs}) == len(jobs)
    assert app._ENTRIES
    for data in ({"a": {}}, {"a": []}, {"a": 1, "b": 1.0, "c": "1", "d": True, "e": None, "f": "x: y"}, {}, []):
        assert app._to_yaml(OmegaConf.create(data)) == OmegaConf.to_yaml(data)
    assert app._to_yaml(OmegaConf.create({}), "hydra") == OmegaConf.to_yaml({"hydra": {}})

def test_a_jobs_task_config_is_read_without_a_copy_only_when_nothing_in_it_interpolates():
    """`task_config`: the plain container of `without_hydra`'s config; an interpolation (into the
    hydra node, which must then fail as in a job; escaped; anywhere inside) keeps the config."""
    from omegaconf import DictConfig, OmegaConf
    from omegaconf.errors import InterpolationKeyError

    from museum_lab.config.validate import to_schema

    with compose.session():
        master = compose.multirun_config(["+experiment=tracking_algorithms"])
        cfg = compose.Sweep(master).config(compose.sweep_job_overrides(master)[0])
    plain = task_config(cfg)
    assert plain == OmegaConf.to_container(without_hydra(cfg), enum_to_str=True)
    assert list(plain) == [k for k in cfg if k != "hydra"]
    assert to_schema(plain) == to_schema(without_hydra(cfg))
    for key, value in (("name", "${hydra.job.name}"), ("name", "\\${x}"), ("world.size", "${world.grid}")):
        changed = _with(cfg, key, value)
        task = task_config(changed)
        assert isinstance(task, DictConfig) and OmegaConf.to_yaml(task) == OmegaConf.to_yaml(without_hydra(changed))
    with pytest.raises(InterpolationKeyError, match="hydra"):
        OmegaConf.to_container(task_config(_with(cfg, "name", "${hydra.job.name}")), resolve=True)


def _with(cfg, key, value):
    from omegaconf import OmegaConf, open_dict

    changed = cfg.copy()
    with open_dict(changed):
        OmegaConf.update(changed, key, value)
    return changed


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


# -- the pool path writes what Hydra's launchers write ---------------------------------------------
SWEEP = ["+experiment=tracking_goodrange", "episodes=3", "steps=300", "tracker.good_range=0.3,0.45", "-m"]
LAUNCHERS = {"pool": [], "joblib": ["hydra/launcher=joblib"], "basic": ["hydra/launcher=basic"]}


def _cli(args, outputs: Path, cwd: Path) -> subprocess.Popen:
    """The CLI writing into `outputs`, all runs from one working directory (hydra.yaml records it)."""
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(outputs))
    return subprocess.Popen([sys.executable, "-m", "museum_lab", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _tree(root: Path) -> dict:
    """Every file under `root` -> its bytes, the root itself written as ROOT; locks and the pool's
    remembered plans aside."""
    from museum_lab.jobs.plans import PLANS_DIR

    return {str(p.relative_to(root)): p.read_bytes().replace(str(root).encode(), b"ROOT")
            for p in sorted(root.rglob("*")) if p.is_file() and p.name != records.LOCK_FILE
            and PLANS_DIR not in p.relative_to(root).parts}


def _launcher_free(text: bytes) -> dict:
    """A hydra.yaml or multirun.yaml without what names the launcher (and the job id it gives)."""
    cfg = yaml.safe_load(text)
    h = cfg["hydra"]
    del h["launcher"], h["runtime"]["choices"]["hydra/launcher"], h["job"]["id"]
    h["overrides"]["hydra"] = [o for o in h["overrides"]["hydra"] if not o.startswith("hydra/launcher=")]
    return cfg


@pytest.fixture(scope="module")
def launched(tmp_path_factory, sweep_in_process):
    """The sweep under each launcher on the CLI, and (while they run) as `python -m museum_lab.sweep`
    runs it, in this process, from the same working directory."""
    root = tmp_path_factory.mktemp("launched")
    procs = {name: _cli([*SWEEP[:-1], *extra, "-m"], root / name, root) for name, extra in LAUNCHERS.items()}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        said = sweep_in_process(SWEEP[:-1], root / "sweep_command")
    done = {name: p.communicate(timeout=300) + (p.returncode,) for name, p in procs.items()}
    for name, (out, err, code) in done.items():
        assert code == 0, f"{name}: {err}"
    return {**{name: (_tree(root / name), done[name][0]) for name in LAUNCHERS},
            "sweep_command": (_tree(root / "sweep_command"), said)}


def _without_times(summary: bytes) -> dict:
    record = json.loads(summary)
    del record["provenance"]["wall_s"], record["provenance"]["cpu_s"], record["provenance"]["finished"]
    return record


def test_the_sweep_command_writes_what_the_cli_writes(launched):
    """`python -m museum_lab.sweep +experiment=E ...` (several sweeps on one pool, below) and the
    CLI's `-m` on the pool write the same job folders."""
    cli, command = launched["pool"][0], launched["sweep_command"][0]
    assert sorted(cli) == sorted(command) and len([f for f in cli if f.endswith("episodes.csv")]) == 2
    for name in cli:
        if name.endswith(records.SUMMARY_FILE):
            assert _without_times(cli[name]) == _without_times(command[name]), name
        else:
            assert cli[name] == command[name], name
    assert launched["sweep_command"][1].count("[tracking_goodrange] ") == launched["pool"][1].count("[tracking_goodrange] ")


@pytest.mark.parametrize("launcher", ["joblib", "basic"])
def test_the_pool_writes_the_job_directories_hydra_launchers_write(launched, launcher):
    pool, hydra = launched["pool"][0], launched[launcher][0]
    assert sorted(pool) == sorted(hydra) and len([f for f in pool if f.endswith("episodes.csv")]) == 2
    for name in pool:
        if name.endswith(("hydra.yaml", "multirun.yaml")):
            assert _launcher_free(pool[name]) == _launcher_free(hydra[name]), name
        elif name.endswith(records.SUMMARY_FILE):
            assert _without_times(pool[name]) == _without_times(hydra[name]), name
        else:  # episodes.csv, arrays.npz, .hydra/config.yaml and overrides.yaml, museum_lab.log
            assert pool[name] == hydra[name], name


def test_every_launcher_writes_the_rows_of_an_in_process_run(launched):
    """Determinism across launchers: the pool's, joblib's and the basic launcher's episode tables of
    a job are the rows `run.run` gives for its config in this process."""
    import io

    import pandas as pd

    c = compose.load([*SWEEP[:-2], "tracker.good_range=0.3", "progress=false"])
    in_process = run.run(c).episodes
    for name in LAUNCHERS:
        (table,) = [data for f, data in launched[name][0].items() if f.endswith("tracker.good_range=0.3/episodes.csv")]
        on_disk = pd.read_csv(io.BytesIO(table), dtype={"seed": str})
        pd.testing.assert_frame_equal(in_process, on_disk, check_exact=True, check_dtype=False)


def test_the_pool_says_what_hydra_jobs_say(launched):
    def said(out: str) -> list:  # but the times
        return sorted(line for line in out.splitlines() if line.startswith("[tracking_goodrange]")
                      and not re.search(r" s(  \[\d+/\d+(, ETA [\d:]+)?\])?$", line))

    def progress(out: str) -> list:
        return sorted(re.findall(r"  \[(\d+/\d+)(?:, ETA [\d:]+)?\]$", out, re.M))

    pool, joblib = launched["pool"][1], launched["joblib"][1]
    assert said(pool) == said(joblib) == ["[tracking_goodrange] 2 jobs validated"]
    assert progress(pool) == ["1/2", "2/2"]  # every finished job: [i/N, ETA ...]
    # Hydra's joblib path numbers a job from the multirun.yaml its worker finds; once in a fresh
    # clone (cold cache, three sweeps starting at once) the first job's line came without it.
    assert progress(joblib) and set(progress(joblib)) <= {"1/2", "2/2"}
    assert "[HYDRA]" in joblib and "[HYDRA]" not in pool  # the pool ran it, not Hydra's launcher
    assert "sweep done: 2 jobs, 2 computed, 0 skipped" in pool


def test_several_sweeps_on_one_pool_write_what_each_sweep_writes_alone(tmp_path, monkeypatch, sweep_in_process):
    """Together: `python -m museum_lab.sweep` with both experiments, one process and pool. Alone: each
    as its own sweep, run in this process on the pool's path (the CLI's `-m` on the pool against
    Hydra's launchers: the launched tests above)."""
    small = ["episodes=2", "steps=300"]
    experiments = ["tracking_algorithms", "tracking_goodrange"]
    together = subprocess.Popen([sys.executable, "-m", "museum_lab.sweep", *(f"+experiment={e}" for e in experiments),
                                 *small], cwd=tmp_path, env=dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "one")),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    monkeypatch.chdir(tmp_path)  # the working directory, as the CLI's
    for e in experiments:
        sweep_in_process([f"+experiment={e}", *small], tmp_path / "each")
    out, err = together.communicate(timeout=300)
    together = subprocess.CompletedProcess(together.args, together.returncode, out, err)
    assert together.returncode == 0, together.stderr
    assert _tree(tmp_path / "one").keys() == _tree(tmp_path / "each").keys()
    for name, data in _tree(tmp_path / "one").items():
        if not name.endswith(records.SUMMARY_FILE):  # provenance times differ
            assert data == _tree(tmp_path / "each")[name], name
    for e, n in zip(experiments, (4, 5)):
        assert f"[{e}] sweep done: {n} jobs, {n} computed, 0 skipped" in together.stdout


def test_a_sweep_the_pool_cannot_run_is_refused_naming_the_command_that_can(tmp_path):
    done = subprocess.run([sys.executable, "-m", "museum_lab.sweep", "+experiment=tracking_goodrange",
                           "hydra/launcher=basic"], cwd=tmp_path, capture_output=True, text=True,
                          env=dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path)), timeout=120)
    assert done.returncode == 2 and "python -m museum_lab +experiment=tracking_goodrange hydra/launcher=basic -m" \
        in done.stderr, done.stderr
    assert list(tmp_path.iterdir()) == []


def test_complete_jobs_are_skipped_before_any_worker_starts_and_only_the_rest_is_sent(tmp_path, monkeypatch, capsys,
                                                                                      InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    sweep = ["+experiment=tracking_goodrange", "episodes=3", "steps=300", "tracker.good_range=0.3,0.35,0.4"]
    executor = InlineExecutor()
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: executor))
    assert app.sweeps_main(sweep) == 0
    assert sorted(first for _, first, _, _ in executor.pieces) == [0, 0, 0, 1, 1, 1, 2, 2, 2]  # 3 jobs x 3 pieces
    jobs = sorted(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    assert len(jobs) == 3 and all(records.check(j).complete for j in jobs)

    def no_worker(workers):
        raise AssertionError("a worker was asked for")

    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(no_worker))
    capsys.readouterr()
    assert app.sweeps_main(sweep) == 0
    assert capsys.readouterr().out.count("complete, skipped") == 3

    (jobs[1] / records.SUMMARY_FILE).unlink()
    executor = InlineExecutor()
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: executor))
    assert app.sweeps_main(sweep) == 0
    assert {c.tracker.good_range for c, *_ in executor.pieces} == {0.35}
    assert "sweep done: 3 jobs, 1 computed, 2 skipped" in capsys.readouterr().out


def test_a_failing_job_leaves_nothing_complete_the_others_finish_and_the_exit_code_says_so(tmp_path, monkeypatch,
                                                                                          capsys, InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch

    def episodes(c, first, count, **kept):
        if c.tracker.good_range == 0.35 and first > 0:  # a later piece: earlier ones of the job succeeded
            raise RuntimeError("worker lost")
        return real(c, first, count, **kept)

    real = run.episodes
    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(run, "episodes", episodes)
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    sweep = ["+experiment=tracking_goodrange", "episodes=3", "steps=300", "tracker.good_range=0.3,0.35,0.4"]
    assert app.sweeps_main(sweep) == 1
    out, err = capsys.readouterr()
    assert "tracker.good_range=0.35: failed: RuntimeError: worker lost" in err
    assert "sweep done: 3 jobs, 2 computed, 0 skipped, 1 incomplete" in out
    verdicts = {d.name.rsplit("=", 1)[1]: records.check(d).complete
                for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir()}
    assert verdicts == {"0.3": True, "0.35": False, "0.4": True}


def test_a_long_job_on_the_pool_keeps_its_finished_episodes_and_a_rerun_takes_them_up(tmp_path, monkeypatch,
                                                                                        capsys, InlineExecutor):
    """As a job run whole does (tests/jobs/test_resume.py), in pieces on the pool."""
    from museum_lab import app
    from museum_lab.engine import kernel
    from museum_lab.jobs import batch
    from museum_lab.model import params

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    monkeypatch.setattr(run, "LONG_JOB_S", 0.0)  # so that this one counts as long
    sweep = ["+experiment=tracking_goodrange", "name=long", "episodes=4", "steps=300", "tracker.good_range=0.45",
             "hydra.launcher.n_jobs=2"]  # 4 pieces of one episode
    whole = run.run(compose.load(sweep[:-1]))
    episode, ran, lost = kernel.run_episode, [], []

    def counted(p, seed):
        ran.append(seed)
        if seed in lost:
            raise RuntimeError("worker lost")
        return episode(p, seed)

    monkeypatch.setattr(kernel, "run_episode", counted)
    lost.append(params.episode_seed(whole.config.seed, 2))
    assert app.sweeps_main(sweep) == 1
    (job,) = (d for d in (tmp_path / "long").iterdir() if d.is_dir())
    (kept,) = job.glob(".episodes-*")
    assert sorted(f.name for f in kept.iterdir()) == ["0.npz", "1.npz", "3.npz"]
    assert "finished episodes are kept in" in capsys.readouterr().out

    ran.clear(), lost.clear()
    assert app.sweeps_main(sweep) == 0
    out = capsys.readouterr().out
    assert out.count(f"[long] resuming: 3 of 4 episodes were kept by an interrupted run in {kept}") == 1, out
    assert ran == [params.episode_seed(whole.config.seed, 2)]  # only the lost one ran again
    assert (job / records.EPISODES_FILE).read_bytes() == whole.episodes.to_csv(index=False).encode()
    assert not kept.exists()  # dropped once the job is written


@pytest.mark.parametrize("experiment", ["search_memory", "tracking_algorithms", "tracking_goodrange"])
def test_a_config_is_rebuilt_from_its_record_as_it_was(experiment):
    for job in compose.sweep_jobs([f"+experiment={experiment}", "world.obstacles=[[1.0,1.0,0.2]]"]):
        c = compose.load(job)
        again = records.config_from_dict(json.loads(json.dumps(records.config_dict(c))))
        assert again == c and records.config_hash(again) == records.config_hash(c)


# -- remembered plans -------------------------------------------------------------------------------
def test_a_sweep_with_nothing_to_do_composes_nothing_and_starts_no_worker(tmp_path, monkeypatch, capsys,
                                                                         InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    sweep = ["+experiment=tracking_goodrange", "episodes=2", "steps=300", "tracker.good_range=0.3,0.4"]
    assert app.sweeps_main(sweep) == 0

    def refused(*args, **kwargs):
        raise AssertionError("asked for Hydra or a worker")

    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(refused))
    monkeypatch.setattr(compose, "multirun_config", refused)
    capsys.readouterr()
    assert app.sweeps_main(sweep) == 0
    out = capsys.readouterr().out
    assert "2 jobs validated (unchanged since they ran)" in out and out.count("complete, skipped") == 2
    assert "sweep done: 2 jobs, 0 computed, 2 skipped" in out

    job = next(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    written = {p.name: p.read_bytes() for p in (job / ".hydra").iterdir()}
    # One job incomplete, though its metrics.json says complete: the plan is still taken, and
    # that job alone is composed when its resume finds it incomplete, then rerun as planned.
    (job / records.EPISODES_FILE).unlink()
    monkeypatch.undo()
    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    composed = []
    real = compose.multirun_config
    monkeypatch.setattr(compose, "multirun_config", lambda overrides: composed.append(overrides) or real(overrides))
    capsys.readouterr()
    assert app.sweeps_main(sweep) == 0
    out = capsys.readouterr().out
    assert "(unchanged since they ran)" in out and "sweep done: 2 jobs, 1 computed, 1 skipped" in out
    assert len(composed) == 1 and records.check(job).complete
    assert {p.name: p.read_bytes() for p in (job / ".hydra").iterdir()} == written
    (job / records.SUMMARY_FILE).unlink()  # no longer says complete: the sweep is composed and checked again
    assert app.sweeps_main(sweep) == 0
    assert "2 jobs validated\n" in capsys.readouterr().out and len(composed) == 2


def test_a_folder_in_place_of_a_plan_file_is_ignored_like_a_damaged_plan(finish_cli, start_cli, tmp_path):
    from museum_lab.jobs import plans

    out = tmp_path / "outputs"
    sweep = ["+experiment=tracking_goodrange", "episodes=2", "steps=300", "tracker.good_range=0.3", "-m"]
    first = finish_cli(start_cli(sweep, out))
    assert first.returncode == 0, first.stderr
    (plan,) = (out / plans.PLANS_DIR).iterdir()
    plan.unlink()
    plan.mkdir()  # neither read (the sweep is composed) nor written (it runs without one)
    again = finish_cli(start_cli(sweep, out))
    assert again.returncode == 0 and again.stderr == "", again.stderr
    assert "1 jobs validated\n" in again.stdout and "1 jobs, 0 computed, 1 skipped" in again.stdout, again.stdout
    assert plan.is_dir() and list(plan.iterdir()) == []


def test_a_remembered_plan_is_only_used_while_all_it_was_composed_from_is_unchanged(tmp_path, monkeypatch):
    import shutil

    from museum_lab.jobs import plans, tree

    conf = tmp_path / "conf"
    shutil.copytree(compose.CONF_DIR, conf)
    monkeypatch.setattr(tree, "CONF_DIR", str(conf))
    sweep, out = ["+experiment=tracking_goodrange"], str(tmp_path / "outputs")
    before = plans.inputs(sweep, out)
    assert before == plans.inputs(list(sweep), out) and before != plans.inputs([*sweep, "steps=300"], out)
    (conf / "tracker" / "conditional.yaml").write_text((conf / "tracker" / "conditional.yaml").read_text() + "\n")
    edited = plans.inputs(sweep, out)
    assert edited != before
    assert plans.inputs(sweep, out + "/") == edited != plans.inputs(sweep, str(tmp_path))  # the root, however spelt
    monkeypatch.chdir(tmp_path)
    assert plans.inputs(sweep, out) != edited  # the working directory is an input (relative outputs roots)
    assert plans.inputs([*sweep, "name=${oc.env:USER}"], out) is None  # what another resolver returns is not known


def test_the_figures_take_a_sweeps_jobs_from_its_remembered_plan_while_it_holds(tmp_path, monkeypatch, InlineExecutor):
    import shutil

    from museum_lab import app
    from museum_lab.jobs import batch, plans, tree
    from museum_lab.report import aggregate, select

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    experiment, quick = "tracking_goodrange", ["episodes=2", "steps=300"]
    assert app.sweeps_main([f"+experiment={experiment}", *quick]) == 0
    composed = select.expected_jobs(experiment, 2, 300)  # no outputs root: no plan to read
    agg = aggregate.collect(tmp_path)

    def refused(*args, **kwargs):
        raise AssertionError("composed")

    real = compose.multirun_config
    monkeypatch.setattr(compose, "multirun_config", refused)
    sel = select.select(agg, experiment, 2, 300)
    assert list(sel.expected.items()) == list(composed.items()) and len(sel.jobs) == len(composed) == 5
    with pytest.raises(AssertionError, match="composed"):
        select.select(agg, experiment, 3, 300)  # another scale: another sweep, never remembered
    # The plain command's plan serves only a selection at the scale all its jobs ran at.
    plan = plans.recall([f"+experiment={experiment}", *quick], str(tmp_path))
    shutil.rmtree(tmp_path / plans.PLANS_DIR)
    plans.remember([f"+experiment={experiment}"], str(tmp_path), plan)
    assert select.select(agg, experiment, 2, 300).expected == composed
    with pytest.raises(AssertionError, match="composed"):
        select.select(agg, experiment)  # the experiment file's own scale: the plan's jobs ran at another
    # A changed conf/ (or source) is another composition: the plan no longer holds.
    conf = tmp_path / "conf"
    shutil.copytree(compose.CONF_DIR, conf)
    monkeypatch.setattr(tree, "CONF_DIR", str(conf))
    plans.remember([f"+experiment={experiment}"], str(tmp_path), plan)  # as planned from the copy
    assert select.select(agg, experiment, 2, 300).expected == composed
    (conf / "tracker" / "conditional.yaml").write_text((conf / "tracker" / "conditional.yaml").read_text() + "\n")
    with pytest.raises(AssertionError, match="composed"):
        select.select(agg, experiment, 2, 300)
    monkeypatch.setattr(compose, "multirun_config", real)
    assert select.select(agg, experiment, 2, 300).expected == composed


@pytest.mark.parametrize("maker, options, own", [("figures", ["--no-pictures"], "fig5.png"),
                                                  ("robustness", [], "robustness.csv")])
def test_what_is_made_from_the_outputs_is_rebuilt_only_when_something_it_is_made_from_changed(
        tmp_path, monkeypatch, capsys, maker, options, own, InlineExecutor):
    import importlib

    from museum_lab import app
    from museum_lab.jobs import batch
    from museum_lab.report import commands

    report = importlib.import_module(f"museum_lab.report.{maker}")
    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    assert app.sweeps_main(["+experiment=tracking_goodrange", "episodes=2", "steps=300"]) == 0
    built = []
    real = report.build
    monkeypatch.setattr(report, "build", lambda *a, **k: built.append(a) or real(*a, **k))
    args = ["--outputs", str(tmp_path), "--episodes", "2", "--steps", "300", *options]

    def rebuilt() -> bool:
        before = len(built)
        assert getattr(commands, maker)(args) == 0
        return len(built) > before

    assert rebuilt()
    assert not rebuilt() and "up to date" in capsys.readouterr().out
    # ... said by the command line before it imports what builds (1.5-3 s of a 2-3 s run)
    said = subprocess.run([sys.executable, "-c", f"import sys; from museum_lab.report import commands; "
                           f"commands.{maker}({args!r}); print(sorted({{'pandas', 'matplotlib', 'scipy'}} & set(sys.modules)))"],
                          capture_output=True, text=True, timeout=120, check=True).stdout
    assert "up to date" in said and said.splitlines()[-1] == "[]"
    job = next(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    summary = job / records.SUMMARY_FILE
    os.utime(summary, ns=(summary.stat().st_atime_ns, summary.stat().st_mtime_ns + 1))  # a result replaced
    assert rebuilt() and not rebuilt()
    (tmp_path / "figures" / own).unlink()  # what was built is gone
    assert rebuilt() and not rebuilt()
    (tmp_path / "figures" / "claims.md").write_text("rewritten by another build")  # both write it
    assert rebuilt() and not rebuilt()
    args[3] = "3"  # other options (--episodes): other figures
    assert rebuilt()


def test_the_figures_and_the_robustness_map_made_in_turn_settle(tmp_path, monkeypatch, capsys, InlineExecutor):
    """Each counts the other's files as inputs and both write claims.md: a file made again the
    same is not replaced, so after one round neither needs making again."""
    from museum_lab import app
    from museum_lab.jobs import batch
    from museum_lab.report import commands

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    assert app.sweeps_main(["+experiment=tracking_goodrange", "episodes=2", "steps=300"]) == 0
    args = {"figures": ["--no-pictures"], "robustness": []}

    def make(maker: str) -> str:
        capsys.readouterr()
        assert getattr(commands, maker)(["--outputs", str(tmp_path), "--episodes", "2", "--steps", "300",
                                         *args[maker]]) == 0
        return capsys.readouterr().out

    for maker in ("figures", "robustness", "figures"):
        make(maker)
    for maker in ("robustness", "figures", "robustness", "figures"):
        assert "up to date" in make(maker), maker


def _sigint_blocked() -> bool:
    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])


def test_the_pools_workers_leave_ctrl_c_to_the_command():
    """Ctrl-C signals the whole process group: the workers start with SIGINT blocked (the command
    stops them), so none prints a traceback from the middle of its start-up, and the command
    itself holds it back until they are started, then takes it."""
    from museum_lab.jobs import batch, forking

    with forking.ctrl_c_for_this_process_only():
        executor = batch.Pool._pool(2)
        seen = [executor.submit(_sigint_blocked) for _ in range(4)]
        blocked_meanwhile = _sigint_blocked()  # no worker start may lift it (multiprocessing's tracker did)
    try:
        assert blocked_meanwhile and not _sigint_blocked()
        assert [f.result(timeout=60) for f in seen] == [True] * 4
    finally:
        executor.shutdown(wait=True)
        forking.stop_server()


def _as_forked() -> tuple:
    """(pid, its parent, whether the kernel was loaded and the job code imported before this call,
    the signal it gets when its parent dies)."""
    import ctypes

    from museum_lab.engine import kernel

    death = ctypes.c_int()
    ctypes.CDLL(None).prctl(2, ctypes.byref(death))  # PR_GET_PDEATHSIG
    return (os.getpid(), os.getppid(), bool(kernel.simulate_episode.signatures), "museum_lab.jobs.run" in sys.modules,
            death.value)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").exists() and Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"


def test_the_pools_workers_are_forked_with_the_kernel_loaded_and_end_with_the_pool():
    """One fork server loads the kernel for every worker (~1 s of CPU each otherwise), started
    before any job is composed (`prestart`); closing the pool ends the workers and the server."""
    from multiprocessing import forkserver

    from museum_lab.jobs import batch, forking

    forking.prestart()
    server = forkserver._forkserver._forkserver_pid
    assert server is not None and _alive(server)
    pool = batch.Pool()
    pool._executor = batch.Pool._pool(2)
    seen = [pool._executor.submit(_as_forked) for _ in range(4)]
    try:
        results = [f.result(timeout=60) for f in seen]
    finally:
        pool.close()
    assert {parent for _, parent, *_ in results} == {server}
    assert all(loaded and imported and death == signal.SIGKILL for _, _, loaded, imported, death in results)
    assert forkserver._forkserver._forkserver_pid is None
    assert not any(_alive(pid) for pid in {server, *(pid for pid, *_ in results)})



def _elsewhere_as_forked() -> tuple:
    return (*_as_forked(), _sigint_blocked())


def test_elsewhere_runs_a_call_forked_from_the_server_and_stops_only_a_server_it_started():
    """`batch.elsewhere` (the pictures' episode re-runs): the call runs in a child of the fork
    server, with the kernel loaded and Ctrl-C left to the command; a server it had to start is
    stopped after, one that ran before (the sweeps', kept by `Pool.close(keep_server=True)`) is not."""
    from multiprocessing import forkserver

    from museum_lab.jobs import batch, forking

    pid, parent, loaded, imported, death, blocked = batch.elsewhere(_elsewhere_as_forked)
    assert pid != os.getpid() and parent != os.getpid() and not _alive(parent)  # its server, stopped
    assert loaded and imported and death == signal.SIGKILL and blocked
    assert forkserver._forkserver._forkserver_pid is None

    forking.prestart()
    pool = batch.Pool()
    pool._executor = batch.Pool._pool(1)
    pool._executor.submit(os.getpid).result(timeout=60)
    pool.close(keep_server=True)
    server = forkserver._forkserver._forkserver_pid
    try:
        assert server is not None and _alive(server)
        assert batch.elsewhere(_elsewhere_as_forked)[1] == server
        assert forkserver._forkserver._forkserver_pid == server and _alive(server)
    finally:
        forking.stop_server()
    assert not _alive(server)


def _blas_as_forked() -> tuple:
    """(whether scipy.linalg was imported before this call, numba's answer to its BLAS probe, a
    dot product numba compiles here)."""
    import numba
    import numba.np.arraymath

    before = "scipy.linalg" in sys.modules
    dot = numba.njit(lambda a: np.dot(a, a))
    return before, numba.np.arraymath._HAVE_BLAS, float(dot(np.arange(3.0)))


def test_the_fork_server_loads_the_kernel_without_numbas_blas_probe_and_its_workers_compile_as_anywhere():
    """The probe imports scipy.linalg (~0.5 s of the server's start), which the kernel never needs;
    a worker still has numba's own answer to it and compiles BLAS calls (a plug-in's)."""
    import numba.np.arraymath

    from museum_lab.jobs import batch, forking

    forking.prestart()
    pool = batch.Pool()
    pool._executor = batch.Pool._pool(1)
    try:
        before, have_blas, dot = pool._executor.submit(_blas_as_forked).result(timeout=120)
    finally:
        pool.close()
    assert not before
    assert have_blas is numba.np.arraymath._HAVE_BLAS is True  # this process's numba probed for real
    assert dot == 5.0


def test_a_sweep_command_line_starts_the_fork_server_before_its_imports():
    """`python -m museum_lab ... -m` and `make figures`'s `python -m museum_lab.reproduce` start it
    before importing Hydra, OmegaConf, numpy or the app (~0.5 s), on the core they leave idle; any
    other command line does not."""
    probe = textwrap.dedent("""
        import runpy, sys
        from museum_lab.jobs import forking
        seen = []
        forking.prestart = lambda: seen.append([m for m in ("hydra", "omegaconf", "numpy", "museum_lab.app")
                                                if m in sys.modules])
        sys.argv = sys.argv[1:]
        try:
            runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
        except SystemExit:
            pass
        print("prestarted:", seen)
        """)

    def prestarted(*args: str) -> str:
        done = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=120)
        return done.stdout.splitlines()[-1]

    assert prestarted("museum_lab", "--help", "-m") == "prestarted: [[]]"
    assert prestarted("museum_lab", "--help") == "prestarted: []"
    assert prestarted("museum_lab.reproduce", "--help") == "prestarted: [[]]"


def test_a_fork_server_started_early_is_stopped_when_the_sweep_last_found_every_job_complete(
        tmp_path, monkeypatch, InlineExecutor):
    from multiprocessing import forkserver

    from museum_lab import app
    from museum_lab.jobs import batch, forking

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda n: InlineExecutor()))
    sweep = ["+experiment=tracking_goodrange", "episodes=2", "steps=200", "tracker.good_range=0.3,0.4"]
    assert app.sweeps_main(sweep) == 0
    forking.prestart()
    assert forkserver._forkserver._forkserver_pid is not None
    app._prestart(sweep)
    assert forkserver._forkserver._forkserver_pid is None


def test_a_worker_whose_fork_server_died_before_its_start_ends_at_once():
    """Named, not looked up: a worker forked just before the server was killed has init as its
    parent by the time it starts, and would otherwise take the queued pieces, orphaned."""
    done = subprocess.run([sys.executable, "-c", "from museum_lab.jobs import forking; "
                                                 "forking.die_with(1); print('working')"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "working" not in done.stdout


def test_a_sweep_asking_for_another_number_of_workers_gets_its_own_and_the_last_ones_finish_what_they_have(
        tmp_path, monkeypatch):
    from museum_lab import app
    from museum_lab.jobs import batch

    made = []

    def executor(workers):
        made.append((workers, real(workers)))
        return made[-1][1]

    real = batch.Pool._pool
    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(executor))
    plans = [app._pool_plan(["+experiment=tracking_goodrange", "tracker.good_range=0.3", f"steps={steps}",
                             "episodes=2", f"hydra.launcher.n_jobs={n}"]) for steps, n in ((200, 1), (300, 1), (400, 2))]
    pool = batch.Pool()
    try:
        for plan in plans:
            pool.add(plan.name, plan.jobs, plan.n_jobs)
        assert [n for n, _ in made] == [1, 2]  # the first kept for both sweeps of its size
        assert pool.wait()
        workers = [pid for _, e in made for pid in e.pids()]
    finally:
        pool.close()
    assert all(records.check(job.dir).complete for plan in plans for job in plan.jobs)
    assert workers and not any(_alive(pid) for pid in workers)


def test_the_fork_server_is_started_before_composing_unless_the_sweep_last_found_every_job_complete(
        tmp_path, monkeypatch, capsys, InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch, forking

    monkeypatch.setattr(app, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda n: InlineExecutor()))
    started = []
    monkeypatch.setattr(forking, "prestart", lambda: started.append(True))
    sweep = ["+experiment=tracking_goodrange", "episodes=2", "steps=200", "tracker.good_range=0.3,0.4"]

    assert app.sweeps_main(sweep) == 0 and started  # nothing remembered: it will run
    started.clear()
    assert app.sweeps_main(sweep) == 0 and not started  # recalled, every job complete: nothing composed
    jobs = sorted(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    (jobs[0] / records.SUMMARY_FILE).unlink()
    assert app.sweeps_main(sweep) == 0 and started  # a job of the remembered plan incomplete
    started.clear()
    monkeypatch.setattr(app.plans, "recall", lambda *a: None)  # stale, as after an edit of the code or conf/
    assert app.sweeps_main(sweep) == 0 and not started  # and every job complete: most likely nothing runs
