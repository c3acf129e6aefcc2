"""What a new user meets first, on the real CLI: the `museum-lab` console script is `python -m
museum_lab`, the help page says what the app does and how to drive it, dry_run=true lists a command's jobs without running or writing anything, sweep lines
count the jobs and estimate the rest, and animate refuses Hydra settings it cannot honour."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from museum_lab.config import compose
from museum_lab.jobs import records

CONF = Path(compose.CONF_DIR)
def tree(root: Path) -> list:
    return sorted((str(p.relative_to(root)), p.stat().st_mtime_ns) for p in root.rglob("*"))


def test_the_console_script_runs_what_python_m_museum_lab_runs(tmp_path):
    scripts = tomllib.loads((CONF.parent / "pyproject.toml").read_text())["project"]["scripts"]
    module, _, function = scripts["museum-lab"].partition(":")
    assert (module, function) == ("museum_lab.__main__", "main")  # the function `python -m museum_lab` calls
    # What the script pip generates does: import the function, exit with what it returns.
    script = f"import sys; from {module} import {function}; sys.argv = ['museum-lab', '--help']; sys.exit({function}())"
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("python -m museum_lab [GROUP=OPTION ...] [KEY=VALUE ...] [-m]      (or: museum-lab ...)")


@pytest.mark.xdist_group("conf_tracker")  # lists conf/tracker/, where test_experiments.py adds a file for a while
def test_help_says_what_the_app_does_its_groups_and_where_results_go(finish_cli, start_cli, tmp_path):
    done = finish_cli(start_cli(["--help"], tmp_path))
    assert done.returncode == 0, done.stderr
    page = done.stdout
    assert "powered by Hydra" not in page  # not the stock page
    for needed in ("museum problem", "-m ", "+experiment=", "force=true", "dry_run=true", "--cfg job",
                   f"tracker: {', '.join(sorted(['base_tracker', *(f.stem for f in (CONF / 'tracker').glob('*.yaml'))]))}",
                   f"Results: {tmp_path}/<name>/",
                   "MUSEUM_LAB_OUTPUTS", "python -m museum_lab.figures"):
        assert needed in page, needed


@pytest.mark.parametrize("launcher", [["hydra/launcher=basic"], []], ids=["hydra", "pool"])
def test_sweep_lines_count_the_jobs_and_dry_run_lists_them_without_running_or_writing(finish_cli, start_cli, tmp_path, launcher):
    out = tmp_path / "outputs"
    sweep = ["-m", *launcher, "name=new", "episodes=1", "steps=300"]  # the default launcher: the pool
    first = finish_cli(start_cli([*sweep, "seed=0,1"], out))
    assert first.returncode == 0, first.stderr
    finished = [line for line in first.stdout.splitlines() if " P = " in line]
    if launcher:  # Hydra's: each job a process of its own, counted by its sweep's jobs
        assert re.search(r"  \[1/2, ETA \d+:\d\d:\d\d\]$", finished[0]) and finished[1].endswith("  [2/2]"), finished
    else:  # the pool's: the command's jobs and episodes
        assert re.search(r"  \[1/2 jobs, 1/2 episodes, ETA \d+:\d\d:\d\d\]$", finished[0]), finished
        assert finished[1].endswith("  [2/2 jobs, 2/2 episodes]"), finished
    (out / "new" / "episodes=1,seed=1,steps=300" / records.SUMMARY_FILE).unlink()
    before = tree(out)

    # The dry runs read the same folders and write nothing: all at once (each is an interpreter start-up).
    started = [start_cli([*sweep, "seed=0,1,2", "dry_run=true"], out),
               start_cli([*sweep, "seed=0", "dry_run=true"], out),  # every job complete
               start_cli(["name=new", "episodes=1", "steps=300", "seed=5", "dry_run=true"], out),
               start_cli([*sweep, "seed=0,-1", "dry_run=true"], out)]
    dry, again, single, bad = (finish_cli(p) for p in started)
    assert dry.returncode == 0, dry.stderr
    assert dry.stdout.splitlines() == [
        "[new] 3 jobs validated",
        "[new] episodes=1,seed=0,steps=300: complete, would be skipped",
        "[new] episodes=1,seed=1,steps=300: incomplete (no metrics.json (still running, killed or failed)), "
        "would be recomputed",
        "[new] episodes=1,seed=2,steps=300: would be computed",
        "[new] dry run: 3 jobs, 2 to compute, 1 to skip. Nothing was run."]
    assert again.returncode == 0 and again.stdout.splitlines()[-1] == (
        "[new] dry run: 1 jobs, 0 to compute, 1 to skip. Nothing was run."), again.stdout + again.stderr
    assert single.returncode == 0 and single.stdout.splitlines() == [
        "[new] episodes=1,seed=5,steps=300: would be computed",
        "[new] dry run: 1 jobs, 1 to compute, 0 to skip. Nothing was run."], single.stdout + single.stderr
    assert bad.returncode == 2 and "seed: must be >= 0" in bad.stderr
    assert tree(out) == before  # no folder, no multirun.yaml, no log, no remembered plan


def test_animate_refuses_hydra_settings_instead_of_ignoring_them(tmp_path):
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "outputs"))
    done = subprocess.run([sys.executable, "-m", "museum_lab.animate", "steps=100", f"hydra.run.dir={tmp_path / 'x'}"],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"python -m museum_lab.animate: hydra.run.dir={tmp_path / 'x'}: animate runs "
                                        "no Hydra job, so hydra settings do nothing; --out PATH says where the GIF goes"]
    assert sorted(p.name for p in tmp_path.iterdir()) == []
