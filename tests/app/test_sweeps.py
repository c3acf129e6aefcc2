"""The sweep path that runs many jobs on one pool: a job run in pieces gives the bytes of one run."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from museum_lab.config import compose
from museum_lab.config.validate import task_config, without_hydra
from museum_lab.jobs import records, run

pytestmark = pytest.mark.xdist_group("test_sweeps")  # one worker: `launched` (module scope) is made once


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


@pytest.mark.parametrize("experiment", ["tracking_algorithms", "museum"])
def test_a_jobs_hydra_files_are_the_texts_hydra_writes(experiment):
    """The pool writes a job's config.yaml, hydra.yaml and overrides.yaml from its composed config
    (no HydraConfig set, entries' texts remembered across jobs): Hydra's `_save_config` texts."""
    from omegaconf import OmegaConf

    from museum_lab import app

    with compose.session():
        jobs = list(app.launch.sweep_jobs(compose.Sweep(compose.multirun_config([f"+experiment={experiment}"]))))
    app.launch._ENTRIES.clear()
    for _ in range(2):  # the second time from remembered entries
        for job in jobs:
            cfg = job.composed
            assert app.launch.to_yaml(job.task) == OmegaConf.to_yaml(without_hydra(cfg))
            assert app.launch.to_yaml(cfg.hydra, "hydra") == OmegaConf.to_yaml(OmegaConf.masked_copy(cfg, "hydra"))
            assert app.launch.to_yaml(cfg.hydra.overrides.task) == OmegaConf.to_yaml(cfg.hydra.overrides.task)
    assert all(isinstance(job.task, dict) for job in jobs)  # no interpolation: read without a copy
    assert len({app.launch.to_yaml(j.composed.hydra, "hydra") for j in jobs}) == len(jobs)
    assert app.launch._ENTRIES
    for data in ({"a": {}}, {"a": []}, {"a": 1, "b": 1.0, "c": "1", "d": True, "e": None, "f": "x: y"}, {}, []):
        assert app.launch.to_yaml(OmegaConf.create(data)) == OmegaConf.to_yaml(data)
    assert app.launch.to_yaml(OmegaConf.create({}), "hydra") == OmegaConf.to_yaml({"hydra": {}})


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
                      and not re.search(r" s(  \[\d+/\d+( jobs, [\d/,]+ episodes)?(, ETA [\d:]+)?\])?$", line))

    def progress(out: str) -> list:
        return sorted(re.findall(r"  \[(\d+/\d+)(?: jobs, [\d/,]+ episodes)?(?:, ETA [\d:]+)?\]$", out, re.M))

    pool, joblib = launched["pool"][1], launched["joblib"][1]
    assert said(pool) == said(joblib) == ["[tracking_goodrange] 2 jobs validated"]
    assert progress(pool) == ["1/2", "2/2"]  # every finished job: [i/N jobs, E/T episodes, ETA ...]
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
    # Fig. 5's 0.45 m is Fig. 4's conditional field: computed once (jobs/twins.py)
    assert "[tracking_algorithms] sweep done: 4 jobs, 4 computed, 0 skipped," in together.stdout
    assert "[tracking_goodrange] sweep done: 5 jobs, 4 computed, 0 skipped, 1 shared" in together.stdout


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

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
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
    said = capsys.readouterr().out
    assert "sweep done: 3 jobs, 0 computed, 3 skipped" in said and "complete, skipped" not in said  # counted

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
    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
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

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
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

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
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
    assert "2 jobs validated (unchanged since they ran)" in out and "sweep done: 2 jobs, 0 computed, 2 skipped" in out

    job = next(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    written = {p.name: p.read_bytes() for p in (job / ".hydra").iterdir()}
    # One job incomplete, though its metrics.json says complete: the plan is still taken, and
    # that job alone is composed when its resume finds it incomplete, then rerun as planned.
    (job / records.EPISODES_FILE).unlink()
    monkeypatch.undo()
    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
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
