"""A sweep's remembered plan (`outputs/.plans`) holds only while every file composing it read is
unchanged, wherever Hydra found it (a `hydra.searchpath` folder, a linked group folder), so a
rerun and its dry run agree; and planning a sweep holds a bounded memory per job, saying how far it
has come."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from museum_lab.config import compose
from museum_lab.jobs import plans, tree

TINY = ["episodes=1", "steps=10"]
MINE = "defaults: [conditional]\nname: mine\ngood_range: {}\n"


def _search_folder(tmp_path: Path, linked: bool) -> tuple:
    """A search path folder holding tracker/mine.yaml, its group folder itself or a link to one;
    the folder and the option's file."""
    folder = tmp_path / "elsewhere"
    group = tmp_path / "real_tracker" if linked else folder / "tracker"
    group.mkdir(parents=True)
    if linked:
        folder.mkdir()
        (folder / "tracker").symlink_to(group, target_is_directory=True)
    (group / "mine.yaml").write_text(MINE.format(0.40))
    return folder, group / "mine.yaml"


@pytest.mark.parametrize("linked", [False, True], ids=["searchpath", "linked_group_folder"])
def test_an_edited_option_in_a_search_path_folder_is_seen_by_the_rerun_and_its_dry_run_alike(
        finish_cli, start_cli, tmp_path, linked):
    (folder, option), out = _search_folder(tmp_path, linked), tmp_path / "outputs"
    sweep = [f"hydra.searchpath=[file://{folder}]", "tracker=mine", "seed=0,1", *TINY, "-m"]
    first = finish_cli(start_cli(sweep, out))
    assert first.returncode == 0 and "2 computed" in first.stdout, first.stderr
    option.write_text(MINE.format(0.10))
    rerun, dry = finish_cli(start_cli(sweep, out)), finish_cli(start_cli([*sweep, "dry_run=true"], out))
    # The old plan would say "2 jobs validated (unchanged since they ran)" and skip both jobs.
    assert "unchanged since they ran" not in rerun.stdout
    assert rerun.returncode == dry.returncode == 2 and rerun.stderr == dry.stderr
    assert "tracker=mine" in rerun.stderr and "holds the complete results of another config" in rerun.stderr
    forced = finish_cli(start_cli([*sweep, "force=true"], out))
    assert forced.returncode == 0 and "2 computed" in forced.stdout, forced.stderr
    jobs = sorted((out / "single").glob("*tracker=mine*/.hydra/config.yaml"))
    assert len(jobs) == 2 and all("good_range: 0.1\n" in j.read_text() for j in jobs)
    again = finish_cli(start_cli(sweep, out))  # composed once more (its plan is stale), then skipped
    assert again.returncode == 0 and "sweep done: 2 jobs, 0 computed, 2 skipped" in again.stdout, again.stderr


def test_a_plan_keys_on_the_files_of_its_search_path_folders_and_of_linked_group_folders(tmp_path, monkeypatch):
    sweep, out = ["tracker=mine,pure"], str(tmp_path / "outputs")
    folder, option = _search_folder(tmp_path, linked=True)
    searched = plans.search_folders([f"file://{folder}"])
    before = plans.inputs(sweep, out, searched)
    option.write_text(MINE.format(0.10))
    assert plans.inputs(sweep, out, searched) != before
    assert plans.search_folders(["pkg://somewhere.conf"]) is None  # no folder to read: never remembered
    # conf/ itself: a group folder there may be a link too.
    conf, group = tmp_path / "conf", tmp_path / "linked_search_policy"
    shutil.copytree(compose.CONF_DIR, conf, ignore=shutil.ignore_patterns("search_policy"))
    shutil.copytree(Path(compose.CONF_DIR) / "search_policy", group)
    (conf / "search_policy").symlink_to(group, target_is_directory=True)
    (conf / "loop").symlink_to(conf, target_is_directory=True)  # a link back up is walked once
    monkeypatch.setattr(tree, "CONF_DIR", str(conf))
    before = plans.inputs(sweep, out)
    (group / "walk.yaml").write_text((group / "walk.yaml").read_text() + "\n")
    assert plans.inputs(sweep, out) != before


def _planning(tmp_path: Path, jobs: int) -> tuple:
    """A `dry_run` of a sweep of `jobs` jobs on the real CLI: its output and its peak RSS in KB (the
    kernel's VmHWM, of this process image only: `ru_maxrss` keeps the forking parent's)."""
    code = ("import re, sys; from museum_lab import app; sys.argv = ['museum_lab', *sys.argv[1:]]\ntry: app.cli()\n"
            "finally: print(re.search(r'VmHWM:\\s*(\\d+)', open('/proc/self/status').read())[1], file=sys.stderr)")
    out = tmp_path / f"outputs_{jobs}"
    out.mkdir()
    done = subprocess.run([sys.executable, "-c", code, f"seed=range(0,{jobs})", *TINY, "dry_run=true", "-m"],
                          cwd=out, env={**os.environ, "MUSEUM_LAB_OUTPUTS": str(out)},
                          capture_output=True, text=True, timeout=1800)
    return done, int(done.stderr.splitlines()[-1])


def test_planning_a_sweep_holds_a_few_kilobytes_per_job(tmp_path):
    small, small_kb = _planning(tmp_path, 50)
    large, large_kb = _planning(tmp_path, 650)
    assert small.returncode == large.returncode == 0
    assert "dry run: 650 jobs, 650 to compute" in large.stdout
    assert (large_kb - small_kb) / 600 < 10, (small_kb, large_kb)  # was ~210 KB a job


@pytest.mark.slow
def test_planning_twenty_thousand_jobs_stays_within_bounds_and_says_how_far_it_has_come(tmp_path):
    done, rss_kb = _planning(tmp_path, 20_000)
    assert done.returncode == 0 and "dry run: 20000 jobs, 20000 to compute" in done.stdout
    assert "planning: " in done.stderr and " of 20,000 jobs" in done.stderr
    assert rss_kb < 400_000, rss_kb  # ~210 KB a job before: 4 GB


def test_jobs_not_kept_composed_from_planning_are_composed_again_as_they_start_to_the_same_files(
        tmp_path, monkeypatch, InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch

    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    trees = []
    for keep in (app.launch.KEEP_COMPOSED, 1):
        out = tmp_path / f"keep_{keep}"
        monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(out))
        monkeypatch.setattr(app.launch, "KEEP_COMPOSED", keep)
        assert app.sweeps_main(["+experiment=tracking_goodrange", *TINY]) == 0
        trees.append({str(p.relative_to(out)): p.read_bytes().replace(str(out).encode(), b"ROOT")
                      for p in sorted(out.rglob(".hydra/*"))})
    assert len(trees[0]) == 5 * 3 and trees[0] == trees[1]


def test_the_pool_takes_a_sweeps_jobs_as_others_finish_holding_a_bounded_number(tmp_path, monkeypatch, capsys,
                                                                                InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    monkeypatch.setattr(batch, "RUNNING_MAX", 2)
    held, launch = [], batch.Pool._launch

    def launched(pool, *args):
        launch(pool, *args)
        held.append(pool._running)

    monkeypatch.setattr(batch.Pool, "_launch", launched)
    assert app.sweeps_main(["+experiment=tracking_goodrange", *TINY]) == 0
    assert len(held) == 5 and max(held) == 2
    assert "sweep done: 5 jobs, 5 computed, 0 skipped" in capsys.readouterr().out
