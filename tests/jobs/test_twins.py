"""Identical jobs computed once (jobs/twins.py): the same job key in two folders runs once, both
folders read as complete, and each survives deleting the other."""

from __future__ import annotations

import shutil

import pytest

from museum_lab import app
from museum_lab.jobs import batch, launch, records, run

ONE_JOB = ["+experiment=tracking_goodrange", "tracker.good_range=0.3", "episodes=2", "steps=200"]


@pytest.fixture
def pieces(tmp_path, monkeypatch, InlineExecutor):
    """The pool on tmp_path, in this process; the names of the configs whose episodes ran."""
    monkeypatch.setattr(launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    ran = []
    real = run.piece
    monkeypatch.setattr(run, "piece", lambda c, *args: ran.append(c.name) or real(c, *args))
    return ran


def _job(tmp_path, name):
    (job,) = [d for d in (tmp_path / name).iterdir() if d.is_dir()]
    return job


def test_a_job_the_same_as_another_runs_once_and_both_folders_stand_alone(tmp_path, capsys, pieces):
    # In one command: the second waits for the first and shares its results.
    plans = [launch.pool_plan([*ONE_JOB, f"name={name}"]) for name in ("first", "second")]
    assert launch.run_sweeps(plans) == 0
    assert pieces and set(pieces) == {"first"}
    first, second = _job(tmp_path, "first"), _job(tmp_path, "second")
    said = capsys.readouterr().out
    assert "[second] sweep done: 1 jobs, 0 computed, 0 skipped, 1 shared with the same job elsewhere" in said, said
    assert records.read_config(second).name == "second"
    for name in (records.EPISODES_FILE, records.ARRAYS_FILE, records.SUMMARY_FILE):
        assert (second / name).read_bytes() == (first / name).read_bytes()

    # In a later command: the complete job from before is found under the outputs root.
    pieces.clear()
    assert launch.run_sweeps([launch.pool_plan([*ONE_JOB, "name=third"])]) == 0
    assert pieces == [] and "sweep done: 1 jobs, 0 computed, 0 skipped, 1 shared" in capsys.readouterr().out

    shutil.rmtree(first)
    assert records.check(second).complete and records.check(_job(tmp_path, "third")).complete
    assert launch.run_sweeps([launch.pool_plan([*ONE_JOB, "name=second"])]) == 0
    assert pieces == [] and "sweep done: 1 jobs, 0 computed, 1 skipped" in capsys.readouterr().out


def test_force_recomputes_once_and_shares_within_the_command(tmp_path, capsys, pieces):
    assert launch.run_sweeps([launch.pool_plan([*ONE_JOB, "name=first"])]) == 0
    pieces.clear()
    plans = [launch.pool_plan([*ONE_JOB, f"name={name}", "force=true"]) for name in ("second", "third")]
    assert launch.run_sweeps(plans) == 0
    assert pieces and set(pieces) == {"second"}, "force=true takes up no result from before, only its own"
    assert "[third]" in capsys.readouterr().out
    assert records.check(_job(tmp_path, "third")).complete


def test_the_figures_dry_run_computes_44_of_their_54_jobs_and_shares_10(tmp_path, monkeypatch, capsys):
    """Fig. 6's nine conditional-tracker jobs (the `museum` sweep) are Fig. 3's (`search_memory`) but
    for their name, which is not hashed; Fig. 5's good range 0.45 m is Fig. 4's conditional tracker."""
    from museum_lab.report import commands

    monkeypatch.setattr(launch, "OUTPUTS_DIR", str(tmp_path))
    assert app.sweeps_main([*(f"+experiment={e}" for e in commands.FIGURE_EXPERIMENTS), "dry_run=true"]) == 0
    said = capsys.readouterr().out
    assert "[search_memory] dry run: 18 jobs, 18 to compute, 0 to skip." in said
    assert "[museum] dry run: 27 jobs, 18 to compute, 9 to share with the same job elsewhere, 0 to skip." in said
    assert "[tracking_algorithms] dry run: 4 jobs, 4 to compute, 0 to skip." in said
    assert "[tracking_goodrange] dry run: 5 jobs, 4 to compute, 1 to share with the same job elsewhere" in said
    assert (f"[tracking_goodrange] tracker.good_range=0.45: same as {tmp_path.name}/tracking_algorithms/"
            "tracker=conditional: would share its results" in said)
    assert said.count("would share its results") == 10
    assert ("[museum] search_policy=local,targets.preference=0.35,tracker=conditional: same as "
            f"{tmp_path.name}/search_memory/search_policy=local,targets.preference=0.35: would share its results"
            in said), said
