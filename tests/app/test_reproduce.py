"""`python -m museum_lab.reproduce`, what `make figures` runs: the figures' sweeps, then the figures,
in one process."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from museum_lab import reproduce
from museum_lab.jobs import tree
from museum_lab.report import commands, figures

QUICK = ["--episodes", "2", "--steps", "300"]


def test_the_experiments_it_sweeps_are_those_the_figures_are_made_from_in_their_order():
    assert commands.FIGURE_EXPERIMENTS == tuple(dict.fromkeys(f.experiment for f in figures.FIGURES))


@pytest.fixture
def goodrange_in_process(tmp_path, monkeypatch, InlineExecutor):
    """`reproduce` of Fig. 5's sweep alone (5 small jobs), in this process, into tmp_path (also the
    figures' default outputs root)."""
    from museum_lab import app
    from museum_lab.jobs import batch

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setenv("MUSEUM_LAB_OUTPUTS", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    monkeypatch.setattr(commands, "FIGURE_EXPERIMENTS", ("tracking_goodrange",))


def test_a_quick_run_leaves_the_paper_scale_figures_as_they_were_and_writes_its_own_folder(
        tmp_path, capsys, goodrange_in_process):
    paper = tmp_path / "figures"  # as a paper-scale `make figures` and `make robustness` left it
    for name in ("fig5.csv", "fig5.md", "claims.md", "robustness.csv", tree.STAMP_FILE):
        (paper / name).parent.mkdir(exist_ok=True)
        (paper / name).write_text(f"paper scale {name}\n")

    def snapshot() -> dict:
        return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in paper.rglob("*")}

    before = snapshot()
    assert reproduce.main([*QUICK, "--no-pictures"]) == 0
    assert commands.robustness(["--episodes", "2", "--steps", "300"]) == 0
    assert snapshot() == before
    quick = tmp_path / "figures-quick-e2-s300"
    assert "wrote " in capsys.readouterr().out
    for page in ("fig5.md", "claims.md", "robustness.md"):
        first = (quick / page).read_text().splitlines()[0]
        assert first.startswith("**Scale: quick run (episodes=2, steps=300), NOT the paper's"), page
    assert pd.read_csv(quick / "fig5.csv")["n_episodes"].eq(2).all()


def test_it_runs_the_sweeps_then_the_figures_and_imports_the_figures_libraries_only_when_jobs_run(
        tmp_path, monkeypatch, capsys, goodrange_in_process):
    loaded = []
    real = commands.load_figure_libraries
    monkeypatch.setattr(commands, "load_figure_libraries", lambda: loaded.append(1) or real())

    assert reproduce.main([*QUICK, "--no-pictures"]) == 0
    said = capsys.readouterr().out
    assert "[tracking_goodrange] sweep done: 5 jobs, 5 computed, 0 skipped" in said, said
    assert said.index("sweep done") < said.index("wrote "), "the figures come after the sweeps"
    quick = tree.figures_dir(tmp_path, 2, 300)
    assert (quick / "fig5.csv").is_file() and not list(quick.glob("*.gif"))
    assert loaded == [1], "the figures' libraries are imported once, while jobs run"
    # The jobs' logging (each job's log file) ended with the sweeps: nothing later lands in a job's log.
    assert logging.getLogger().handlers == []
    logs = sorted(tmp_path.glob("tracking_goodrange/*/*.log"))
    assert logs
    before = [p.read_bytes() for p in logs]
    logging.getLogger("museum_lab.after").warning("after the sweeps")
    assert [p.read_bytes() for p in logs] == before

    assert reproduce.main([*QUICK, "--no-pictures"]) == 0
    said = capsys.readouterr().out
    assert "5 jobs, 0 computed, 5 skipped" in said and "up to date" in said, said
    assert loaded == [1], "nothing ran: the figures' libraries were not imported"

    # In a fresh interpreter, nothing to do answers without matplotlib, seaborn or scipy.stats.
    said = subprocess.run(
        [sys.executable, "-c", "import sys; from museum_lab import reproduce; from museum_lab.report import commands; "
         "commands.FIGURE_EXPERIMENTS = ('tracking_goodrange',); "
         f"code = reproduce.main({[*QUICK, '--no-pictures']!r}); "
         "print(code, sorted({'matplotlib', 'seaborn', 'scipy.stats'} & set(sys.modules)))"],
        capture_output=True, text=True, timeout=120, check=True,
        env={**os.environ, "MUSEUM_LAB_OUTPUTS": str(tmp_path)}).stdout
    assert "up to date" in said and said.splitlines()[-1] == "0 []", said


@pytest.mark.parametrize("option", ["--episodes", "--steps"])
def test_a_scale_below_one_is_refused_before_anything_runs(tmp_path, monkeypatch, capsys, option):
    from museum_lab import app

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path / "outputs"))
    with pytest.raises(SystemExit) as stop:
        reproduce.main([option, "0"])
    assert stop.value.code == 2
    assert f"{option} must be >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "outputs").exists()


def test_the_equivalence_margin_is_refused_before_anything_runs_and_else_passed_to_the_figures(
        tmp_path, monkeypatch, capsys):
    from museum_lab import app

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path / "outputs"))
    with pytest.raises(SystemExit) as stop:
        reproduce.main(["--equivalence-margin", "1.5"])
    assert stop.value.code == 2
    assert "--equivalence-margin must be > 0 and < 1 (a fraction of the baseline's mean), got 1.5" in capsys.readouterr().err
    assert not (tmp_path / "outputs").exists()
    monkeypatch.setattr(app, "sweeps_main", lambda argv, **options: 0)  # the sweeps are done
    drawn = []
    monkeypatch.setattr(commands, "figures", lambda argv: drawn.append(argv) or 0)
    assert reproduce.main([*QUICK, "--equivalence-margin", "0.1"]) == 0
    (argv,) = drawn
    assert argv[argv.index("--equivalence-margin") + 1] == "0.1"


def test_ctrl_c_while_the_figures_are_drawn_ends_it_with_one_line(monkeypatch, capsys):
    from museum_lab import app

    monkeypatch.setattr(app, "sweeps_main", lambda argv, **options: 0)  # the sweeps are done

    def pressed(argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "figures", pressed)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(SystemExit) as stop:
        reproduce.main(QUICK)
    assert stop.value.code == 130 and signal.getsignal(signal.SIGINT) is before  # not a command line's process
    said = capsys.readouterr().err
    assert "interrupted" in said and "Traceback" not in said, said


def test_make_figures_runs_it():
    makefile = (Path(__file__).resolve().parents[2] / "Makefile").read_text()
    recipe = makefile.split("\nfigures:", 1)[1].split("\n\n", 1)[0]
    assert "-m museum_lab.reproduce" in recipe and "museum_lab.sweep" not in recipe, recipe


def test_a_folder_holding_another_configs_results_is_refused_with_advice_it_takes_and_replaced_with_force(
        tmp_path, monkeypatch, capsys, goodrange_in_process):
    """After an edit of a conf/ default `make figures` advised `pass force=true`, which it does not take."""
    import yaml

    from museum_lab.config import compose
    from museum_lab.jobs import records, run

    overrides = ["+experiment=tracking_goodrange", "episodes=2", "steps=300", "tracker.good_range=0.3"]
    job = tmp_path / "tracking_goodrange" / "episodes=2,steps=300,tracker.good_range=0.3"
    other = compose.load([*overrides, "world.robots=4"])  # as an older default
    res = run.run(other)
    records.write_job(job, other, res.episodes, res.summary, res.arrays, res.wall_s)
    (job / ".hydra").mkdir()
    (job / ".hydra" / "config.yaml").write_text(yaml.safe_dump(records.config_dict(other)))

    with pytest.raises(SystemExit) as stop:
        reproduce.main([*QUICK, "--no-pictures"])
    assert stop.value.code == 2
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 1 and said[0].startswith(f"museum_lab: {job} holds the complete results of another config")
    assert said[0].endswith("; pass --force to replace them (make figures FORCE=1)") and "force=true" not in said[0]
    assert records.check(job).job.config == other

    assert reproduce.main([*QUICK, "--no-pictures", "--force"]) == 0
    assert "5 jobs, 5 computed, 0 skipped" in capsys.readouterr().out
    assert records.check(job).job.record["config_hash"] == records.config_hash(compose.load(overrides))
    make = subprocess.run(["make", "-n", "figures", "FORCE=1"], cwd=Path(__file__).resolve().parents[2],
                          capture_output=True, text=True, check=True).stdout
    assert "-m museum_lab.reproduce --force" in " ".join(make.split())


@pytest.mark.parametrize("entry", ["museum_lab.reproduce", "museum_lab.sweep"])
def test_its_module_and_the_sweeps_import_no_library_when_run_again_in_a_pool_worker(entry):
    """Every pool worker runs the command's main module again (multiprocessing's `__mp_main__`),
    so these modules import what the command needs only when it runs: not Hydra, pandas, plots."""
    heavy = ("hydra", "omegaconf", "numpy", "pandas", "matplotlib")
    done = subprocess.run(
        [sys.executable, "-c", f"import runpy, sys; runpy.run_module({entry!r}, run_name='__mp_main__'); "
                               f"print([m for m in {heavy!r} if m in sys.modules])"],
        capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stdout + done.stderr


_SEABORN_KDE = """
import numpy as np, seaborn
from seaborn._statistics import KDE
x = np.random.default_rng(0).normal(size=50)
density, cumulative = KDE()(x)[0], KDE(cumulative=True)(x)[0]
from scipy.stats import gaussian_kde
support = KDE()(x)[1]
grid = seaborn.clustermap(np.random.default_rng(0).normal(size=(6, 4)))
from scipy.cluster import hierarchy
print(np.allclose(density, gaussian_kde(x)(support)), cumulative[-1] > 0.99,
      grid.dendrogram_row.linkage.shape, seaborn.matrix.hierarchy.linkage is hierarchy.linkage)
"""


def test_the_figures_libraries_leave_numba_and_scipy_stats_out():
    """The command imports the figures' libraries while its workers run; numba (~0.5 s) is for the
    fork server's children that re-run an episode, and scipy.stats (~1 s) and scipy.cluster, which
    seaborn imports for its KDE and clustermap alone, are imported by seaborn when it first uses
    them: its KDEs and clusterings are scipy's. The PDF backend is in: the processes that save the
    plots are forked after the import."""
    done = subprocess.run(
        [sys.executable, "-c", "import sys; from museum_lab.report import commands; commands.load_figure_libraries(); "
                               "print([m for m in ('numba', 'llvmlite', 'museum_lab.engine.kernel', 'scipy.stats', 'scipy.cluster')"
                               " if m in sys.modules], 'matplotlib.backends.backend_pdf' in sys.modules)"
                               + _SEABORN_KDE],
        capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.split("\n")[:2] == ["[] True", "True True (5, 4) True"], \
        done.stdout + done.stderr
