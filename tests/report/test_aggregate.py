"""Aggregation and figures on real (tiny) sweeps: one run of each paper experiment, shared by the
module, written to a tmp outputs root by the sweep command's own code (in this process)."""

from __future__ import annotations

import errno
import functools
import itertools
import json
import math
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from scipy import stats

from museum_lab.jobs import tree
from museum_lab.report import aggregate, commands, figures
from museum_lab.report.stats import lincomb

pytestmark = pytest.mark.xdist_group("test_aggregate")  # one worker: `tiny` (module scope) is made once

CONF = Path(__file__).resolve().parents[2] / "conf"
FIGURES = list(figures.FIGURES)
EXPERIMENTS = ["search_memory", "tracking_algorithms", "tracking_goodrange", "museum"]
EPISODES, STEPS = 2, 300


def sweep(experiment: str) -> dict:
    """{column in the jobs table: set of swept values} from the experiment file."""
    params = OmegaConf.load(CONF / "experiment" / f"{experiment}.yaml").hydra.sweeper.params
    out = {}
    for key, values in params.items():
        values = str(values).split(",")
        out[key if "." in key else f"{key}.name"] = {float(v) for v in values} if "." in key else set(values)
    return out


def n_jobs(experiment: str) -> int:
    return math.prod(len(v) for v in sweep(experiment).values())


@pytest.fixture(scope="module")
def tiny(sweep_in_process, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("outputs")
    # What `make figures EPISODES=2 STEPS=300` runs (`python -m museum_lab.sweep`), in this process:
    # the same job folders, without four interpreters each loading numba and starting a pool.
    said = sweep_in_process([*(f"+experiment={e}" for e in EXPERIMENTS), f"episodes={EPISODES}", f"steps={STEPS}"], out)
    shared = {"tracking_goodrange": 1, "museum": 9}  # their jobs the same as an earlier sweep's (jobs/twins.py)
    for e in EXPERIMENTS:
        done = f"[{e}] sweep done: {n_jobs(e)} jobs, {n_jobs(e) - shared.get(e, 0)} computed, 0 skipped"
        assert done + (f", {shared[e]} shared" if e in shared else ",") in said, said
    return out


def snapshot(root: Path) -> list:
    return sorted((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*")
                  if not tree.is_figures_dir(p.relative_to(root).parts[0]))


def copy_experiments(src: Path, dst: Path, *names: str) -> Path:
    for name in names:
        shutil.copytree(src / name, dst / name)
    return dst


def job_dirs(root: Path, experiment: str) -> list:
    return sorted(d for d in (root / experiment).iterdir() if d.is_dir())


def test_tiny_sweeps_aggregate_to_expected_rows_and_columns(tiny):
    before = snapshot(tiny)
    with warnings.catch_warnings():
        warnings.simplefilter("error", aggregate.SkippedJobWarning)  # clean outputs: nothing skipped
        agg = aggregate.collect(tiny)
    assert snapshot(tiny) == before, "collect must not write inside outputs"
    for col in ["experiment", "job_dir", "config_hash", "n_episodes", "P_mean", "P_ci", "ss_mean_mean", "pf_mean",
                "tracker.good_range", "search_policy.name", "targets.preference", "world.sensor_range", "steps"]:
        assert col in agg.jobs.columns, col
    for col in ["job_dir", "config_hash", "tracker.good_range", "search_policy.name", "targets.preference",
                "episode", "episode_seed", "P", "ss_mean", "n_censored", "pf"]:
        assert col in agg.episodes.columns, col
    for e in EXPERIMENTS:
        jobs = agg.jobs[agg.jobs["experiment"] == e]
        assert len(jobs) == n_jobs(e)
        assert jobs["config_hash"].is_unique
        for col, values in sweep(e).items():
            assert set(jobs[col]) == values, col
        assert (jobs["n_episodes"] == EPISODES).all() and (jobs["steps"] == STEPS).all()
        assert all((tiny / d / "metrics.json").is_file() for d in jobs["job_dir"])
        assert len(agg.episodes[agg.episodes["experiment"] == e]) == EPISODES * len(jobs)
    one = agg.jobs.iloc[0]
    rows = agg.episodes[agg.episodes["job_dir"] == one["job_dir"]]
    assert rows["P"].mean() == pytest.approx(one["P_mean"])
    assert list(rows["episode"]) == list(range(EPISODES))


def test_damaged_stale_and_foreign_dirs_are_skipped_with_a_warning_naming_them(tiny, tmp_path):
    out = copy_experiments(tiny, tmp_path, "tracking_goodrange", "tracking_algorithms")
    g, a = job_dirs(out, "tracking_goodrange"), job_dirs(out, "tracking_algorithms")
    text = (g[0] / "episodes.csv").read_text()
    (g[0] / "episodes.csv").write_text(text[: len(text) - len(text.splitlines()[-1]) // 2])  # cut mid-row
    (g[1] / "metrics.json").write_text('{"complete": true, "config_hash": ')
    (g[2] / "metrics.json").unlink()
    (a[0] / "episodes.csv").write_text(text.splitlines()[0] + "\n")  # header only
    cfg = a[1] / ".hydra" / "config.yaml"
    cfg.write_text(cfg.read_text().replace(f"steps: {STEPS}", f"steps: {STEPS + 1}"))
    record = json.loads((a[2] / "metrics.json").read_text())
    (a[2] / "metrics.json").write_text(json.dumps({**record, "complete": False}))
    notes = out / "tracking_goodrange" / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("not a job")
    other = out / "other_app" / "run1" / ".hydra"
    other.mkdir(parents=True)
    (other / "config.yaml").write_text("db:\n  host: localhost\n")
    empty = out / "empty_experiment"
    empty.mkdir()
    (out / "README.md").write_text("a file at the top is fine")

    with pytest.warns(aggregate.SkippedJobWarning) as caught:
        agg = aggregate.collect(out)
    messages = [str(w.message) for w in caught]
    expect = [(g[0], "episodes.csv"), (g[1], "corrupted metrics.json"), (g[2], "no metrics.json"),
              (a[0], "row count"), (a[1], "stale"), (a[2], "complete=true"), (notes, "foreign"),
              (other.parent, "not a museum_lab config"), (empty, "foreign")]
    for d, why in expect:
        rel = str(d.relative_to(out))
        assert any(m.startswith(f"skipped {rel}:") and why in m for m in messages), (rel, why, messages)
    assert len(messages) == len(expect)
    good = [str(d.relative_to(out)) for d in g[3:] + a[3:]]
    assert sorted(agg.jobs["job_dir"]) == sorted(good)
    assert sorted(set(agg.episodes["job_dir"])) == sorted(good)
    assert sorted(d for d, _ in agg.skipped) == sorted(str(d.relative_to(out)) for d, _ in expect)


def test_duplicates_keep_the_newest_and_one_config_may_serve_two_experiments(tiny, tmp_path):
    out = copy_experiments(tiny, tmp_path, "tracking_algorithms")
    original = job_dirs(out, "tracking_algorithms")[0]
    copy = original.with_name("episodes=2,steps=300,spelled_differently")
    shutil.copytree(original, copy)
    record = json.loads((copy / "metrics.json").read_text())
    record["provenance"]["finished"] = "2999-01-01T00:00:00+0000"
    (copy / "metrics.json").write_text(json.dumps(record))
    shutil.copytree(original, out / "another_experiment" / original.name)

    with pytest.warns(aggregate.SkippedJobWarning, match="duplicate") as caught:
        agg = aggregate.collect(out)
    assert [str(w.message).split(":")[0] for w in caught] == [f"skipped {original.relative_to(out)}"]
    h = record["config_hash"]
    kept = agg.jobs[agg.jobs["config_hash"] == h]
    assert sorted(kept["job_dir"]) == sorted([str(copy.relative_to(out)),
                                              f"another_experiment/{original.name}"])
    assert len(agg.jobs) == n_jobs("tracking_algorithms") + 1
    assert not agg.episodes.duplicated(["experiment", "config_hash", "episode"]).any()


def test_figures_write_every_file_with_the_required_columns(tiny):
    res = figures.build(tiny, EPISODES, STEPS)
    fig = tree.figures_dir(tiny, EPISODES, STEPS)
    for key, ext in itertools.product(["fig3", "fig4", "fig5", "fig6"], [".png", ".pdf", ".csv", ".md"]):
        assert (fig / f"{key}{ext}").stat().st_size > 0, key + ext
    assert all((fig / f"fig3_fresh{ext}").stat().st_size > 0 for ext in (".png", ".pdf"))  # Fig. 3's companion
    t3, t4, t5, t6 = (pd.read_csv(fig / f"fig{i}.csv") for i in (3, 4, 5, 6))
    need = {3: ["search_policy", "preference", "pf", "ss_mean", "ss_ci95", "n_episodes", "censored", "ss_new_mean",
                "ss_new_ci95", "drift_fraction_mean", "reacquisitions_mean", "fresh_rate_mean", "fresh_rate_ci95",
                "trail_goal_share_mean", "wall_time_share_mean", "door_time_share_mean", "search_speed_mean", "jobs"],
            4: ["tracker", "P_mean", "P_ci95", "n_episodes", "jobs"],
            5: ["good_range", "P_mean", "P_ci95", "n_episodes", "jobs"],
            6: ["search_policy", "tracker", "preference", "pf", "P_mean", "P_ci95", "ss_new_mean", "ss_new_ci95",
                "drift_fraction_mean", "drift_fraction_ci95", "n_episodes", "jobs"]}
    for i, t in zip((3, 4, 5, 6), (t3, t4, t5, t6)):
        assert set(need[i]) <= set(t.columns), (i, t.columns)
        assert (t["n_episodes"] == EPISODES).all()
        assert all((tiny / j).is_dir() for jobs in t["jobs"] for j in jobs.split(";"))
    assert len(t3) == n_jobs("search_memory")
    assert set(t3["search_policy"]) == sweep("search_memory")["search_policy.name"]
    assert set(t4["tracker"]) == sweep("tracking_algorithms")["tracker.name"]
    assert set(t5["good_range"]) == sweep("tracking_goodrange")["tracker.good_range"]
    assert len(t6) == n_jobs("museum")

    # What it prints: the verdicts and where to read them; the tables only with --verbose.
    said = figures.summary(res, fig)
    assert said.splitlines() == [*res["verdicts"], f"wrote {len(res['written'])} files to {fig}",
                                 f"report page: {fig / 'index.html'}"], said
    verbose = figures.summary(res, fig, verbose=True)
    assert "| tracker | weighting |" in verbose and said.splitlines()[-1] == verbose.splitlines()[-1]

    # Compared settings as paired differences: Fig. 3 three per preference, of ss and of each search
    # diagnostic, Fig. 4 each tracker against each before it, Fig. 5 each good range against 0.45 and the
    # best against each other (best − 0.45 once).
    d3, d4, d5 = (pd.read_csv(fig / f"fig{i}_differences.csv") for i in (3, 4, 5))
    trackers = len(sweep("tracking_algorithms")["tracker.name"])
    metric = d3["difference"].str.split("(").str[0]
    assert (metric.value_counts()[["ss_mean", "fresh_rate"]] == 3 * len(sweep("search_memory")["targets.preference"])).all()
    assert len(d4) == math.comb(trackers, 2)
    assert len(d5) in (7, 8) and set(d3["pairing"]) == set(d4["pairing"]) == set(d5["pairing"]) == {"paired"}
    assert "Differences, paired by episode seed" in (fig / "fig4.md").read_text()
    a = pd.read_csv(tiny / t4.set_index("tracker").at["weighted", "jobs"] / "episodes.csv")["P"].to_numpy()
    b = pd.read_csv(tiny / t4.set_index("tracker").at["pure", "jobs"] / "episodes.csv")["P"].to_numpy()
    row = d4.set_index("difference").loc["P(weighted) − P(pure)"]
    assert (row["estimate"], row["ci95"]) == pytest.approx(
        (np.mean(a - b), stats.t.ppf(0.975, len(a) - 1) * np.std(a - b, ddof=1) / np.sqrt(len(a))))

    # The table's numbers are the t-interval over that job's episodes.
    row = t5.iloc[0]
    p = pd.read_csv(tiny / row["jobs"] / "episodes.csv")["P"].to_numpy()
    assert row["P_mean"] == pytest.approx(p.mean())
    assert row["P_ci95"] == pytest.approx(stats.t.ppf(0.975, len(p) - 1) * p.std(ddof=1) / np.sqrt(len(p)))

    claims = (fig / "claims.md").read_text()
    for c in ("1", "2", "3", "4a", "4b"):
        assert f"## Claim {c}:" in claims
    assert claims.count("**Verdict at the defaults: ") == 5 and "not tested" not in claims
    assert claims.startswith("**Scale: quick run (episodes=2, steps=300), NOT the paper's")
    assert claims.count("run `make robustness`") == 5  # no map in this outputs folder
    assert len(res["verdicts"]) == 5
    assert fig / "index.html" in res["written"] and "claims.md" in (fig / "index.html").read_text()


def test_strip_plots_are_the_same_files_on_every_build(tiny, tmp_path):
    out = copy_experiments(tiny, tmp_path, "tracking_algorithms", "tracking_goodrange")
    fig = tree.figures_dir(out, EPISODES, STEPS)
    files = [fig / f"fig{i}{ext}" for i in (4, 5) for ext in (".png", ".pdf")]
    figures.build(out, EPISODES, STEPS, pictures=False)
    first = [f.read_bytes() for f in files]
    np.random.seed(12345)  # what else the process draws must not move the episodes' dots
    figures.build(out, EPISODES, STEPS, pictures=False)
    assert [f.read_bytes() for f in files] == first


def _drawn_in(plot, pids: Path, *args):
    with open(pids, "a") as f:
        f.write(f"{os.getpid()}\n")
    return plot(*args)


def _noted(events: list, event: str, function, *args):
    events.append(event)
    return function(*args)


@pytest.mark.slow  # two builds, one with the pictures; the default suite builds the figures in test_figures_write_*
def test_the_plots_are_drawn_beside_the_tables_as_the_tables_process_draws_them(tiny, tmp_path, monkeypatch):
    """With the pictures, the figures' plots are drawn by the pictures' processes as their tables
    are made (the tables' process is the figures stage's longest); the files are the ones this
    process draws without them; a plot is handed to them before its differences are computed, and
    before the next figure's experiment is read."""
    pids = {"apart": tmp_path / "apart.pids", "here": tmp_path / "here.pids"}
    drawn, written, made, events = {}, {}, [], []
    selected, collect = figures._selected, aggregate.collect
    monkeypatch.setattr(figures, "_selected", lambda agg, f, *a: made.append(f.key) or selected(agg, f, *a))
    monkeypatch.setattr(aggregate, "collect", lambda outputs, experiments: _noted(
        events, f"read {' '.join(experiments)}", collect, outputs, experiments))
    for where, pictures in (("apart", True), ("here", False)):  # "here" last: its plots are noted here
        events.clear()
        monkeypatch.setattr(figures, "FIGURES", [
            f._replace(plot=functools.partial(_noted, events, f"plot {f.key}", functools.partial(_drawn_in, f.plot, pids[where])),
                       differences=f.differences and functools.partial(_noted, events, f"differences {f.key}", f.differences))
            for f in FIGURES])
        out = copy_experiments(tiny, tmp_path / where, *EXPERIMENTS)
        res = figures.build(out, EPISODES, STEPS, pictures=pictures)
        drawn[where] = {p.name: p.read_bytes() for p in tree.figures_dir(out, EPISODES, STEPS).glob("fig*.p*")}
        written[where] = [p.relative_to(out).as_posix() for p in res["written"] if p.name.startswith(("fig", "claims"))]
    apart, here = ([int(pid) for pid in pids[w].read_text().split()] for w in ("apart", "here"))
    assert len(apart) == len(here) == 4 and os.getpid() not in apart and set(here) == {os.getpid()}
    assert sorted(drawn["apart"]) == sorted(f"{f}.{e}" for f in ("fig3", "fig3_fresh", "fig4", "fig5", "fig6")
                                            for e in ("png", "pdf"))
    assert drawn["apart"] == drawn["here"]
    # Made last figure first (Fig. 6's plot is the largest), listed in the figures' order.
    assert made == ["fig6", "fig5", "fig4", "fig3"] * 2
    # Each experiment read as its figure's turn comes: Fig. 6's plot before the other experiments are read.
    assert [e for e in events if e.startswith("read")] == [f"read {f.experiment}" for f in reversed(FIGURES)]
    assert events.index("plot fig6") < events.index(f"read {FIGURES[-2].experiment}")
    with_differences = [f.key for f in FIGURES if f.differences]
    assert with_differences and all(events.index(f"plot {k}") < events.index(f"differences {k}") for k in with_differences)
    quick = tree.figures_dir(out, EPISODES, STEPS).name
    assert written["apart"] == written["here"] and written["apart"][-1] == f"{quick}/claims.md"
    figure_of = [name.split("/")[1][:4] for name in written["apart"][:-1]]
    assert figure_of == sorted(figure_of) and set(figure_of) == {"fig3", "fig4", "fig5", "fig6"}


def test_figures_report_missing_experiments_and_jobs_instead_of_drawing_them(tiny, tmp_path):
    out = copy_experiments(tiny, tmp_path, "tracking_goodrange")
    gone = job_dirs(out, "tracking_goodrange")[0]
    shutil.rmtree(gone)
    stale, stale_companion = (tree.figures_dir(out, EPISODES, STEPS) / name for name in ("fig4.png", "fig3_fresh.png"))
    stale.parent.mkdir()
    stale.write_bytes(b"an older run's figure")
    stale_companion.write_bytes(b"an older run's figure")

    figures.build(out, EPISODES, STEPS)
    fig = tree.figures_dir(out, EPISODES, STEPS)
    assert not (fig / "fig3.png").exists() and not stale.exists() and not stale_companion.exists()
    assert (fig / "fig5.png").exists() and len(pd.read_csv(fig / "fig5.csv")) == n_jobs("tracking_goodrange") - 1
    assert "No complete jobs" in (fig / "fig4.md").read_text()
    label = gone.name.split("tracker.good_range=")[1]
    assert f"tracker.good_range={label}" in (fig / "fig5.md").read_text().split("Missing jobs")[1]
    claims = (fig / "claims.md").read_text()
    assert claims.count("**Verdict at the defaults: not tested.**") == 3  # claims 1-3 need the missing experiments


def test_a_build_that_fails_half_way_leaves_every_previous_figure_as_it_was(tiny, tmp_path, monkeypatch):
    out = copy_experiments(tiny, tmp_path, "tracking_goodrange")
    figures.build(out, EPISODES, STEPS, pictures=False)
    fig = tree.figures_dir(out, EPISODES, STEPS)
    before = {p.name: p.read_bytes() for p in fig.iterdir()}
    shutil.rmtree(job_dirs(out, "tracking_goodrange")[0])  # so that fig5 and its table change
    write_text = Path.write_text

    def disk_full_at_claims(path, *args, **kwargs):
        if path.name == "claims.md":  # the last file: fig3-5 are all rendered by then
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return write_text(path, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", disk_full_at_claims)
    with pytest.raises(OSError, match="No space left"):
        figures.build(out, EPISODES, STEPS, pictures=False)
    assert {p.name: p.read_bytes() for p in fig.iterdir()} == before  # nothing new, nothing gone, no copy left
    monkeypatch.undo()
    figures.build(out, EPISODES, STEPS, pictures=False)
    assert (fig / "fig5.csv").read_bytes() != before["fig5.csv"]


def test_a_killed_builds_staging_copy_is_removed_by_the_next_build_unless_another_build_runs(tmp_path):
    import fcntl

    out, fig = tmp_path / "outputs", tmp_path / "outputs" / aggregate.FIGURES_DIR
    left = fig / ".build-k1ll3d" / "fig3.png"  # what kill -9 of a build leaves

    def build_with_one_left() -> None:
        left.parent.mkdir(parents=True, exist_ok=True)
        left.write_bytes(b"half drawn")
        (fig / tree.STAMP_FILE).unlink(missing_ok=True)  # so that the figures are built again
        done = subprocess.run([sys.executable, "-m", "museum_lab.figures", "--outputs", str(out), "--no-pictures"],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and "wrote " in done.stdout, done.stderr

    fig.mkdir(parents=True)
    with open(fig / ".build.lock", "a") as running:  # another build, as it holds the lock
        fcntl.flock(running, fcntl.LOCK_SH)
        build_with_one_left()
        assert left.exists(), "another build's copy was removed while it may still run"
    build_with_one_left()
    assert not left.parent.exists() and not list(fig.glob(".build-*"))
    assert (fig / "claims.md").is_file()


def test_a_figure_or_map_without_data_names_the_sweep_of_its_scale_to_run(tmp_path, capsys):
    """It named the paper-scale sweep, which does not make a quick run's figure."""
    assert commands.figures(["--outputs", str(tmp_path), "--episodes", "2", "--steps", "300", "--no-pictures"]) == 0
    said = capsys.readouterr().out
    for experiment in EXPERIMENTS:
        run = f"`python -m museum_lab +experiment={experiment} episodes=2 steps=300 -m`"
        assert f"NO DATA: run {run} first" in said
        page = (tree.figures_dir(tmp_path, 2, 300) / f"{FIGURES[EXPERIMENTS.index(experiment)].key}.md").read_text()
        assert f"Run {run} first." in page
    assert said.startswith(f"drawing the figures into {tree.figures_dir(tmp_path, 2, 300)} ...\n"), said
    assert commands.robustness(["--outputs", str(tmp_path), "--episodes", "2", "--steps", "300"]) == 0
    said = capsys.readouterr().out
    assert said.splitlines()[-1] == f"report page: {tree.figures_dir(tmp_path, 2, 300) / 'index.html'}", said
    assert "claims.md at the defaults: " in said and "# Robustness map" not in said, said
    page = (tree.figures_dir(tmp_path, 2, 300) / "robustness.md").read_text()
    for experiment in ("robustness_search", "robustness_readings", "robustness_tracking"):
        run = f"`python -m museum_lab +experiment={experiment} episodes=2 steps=300 -m`"
        assert f"No complete jobs: run {run} first." in page


@pytest.mark.parametrize("command", ["museum_lab.figures", "museum_lab.aggregate", "museum_lab.robustness"])
def test_report_clis_refuse_an_outputs_folder_that_does_not_exist(tmp_path, command):
    typo = tmp_path / "outptus"
    out = ["--out", str(typo / "jobs.csv")] if command == "museum_lab.aggregate" else []  # nor would this make it
    done = subprocess.run([sys.executable, "-m", command, "--outputs", str(typo), *out], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"python -m {command}: --outputs {typo}: no such folder "
                                        "(the sweeps write their jobs there)"]
    assert not typo.exists()


def test_welch_interval():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 1.0, 12), rng.normal(0.0, 2.0, 30)
    d = lincomb([a, b], [1, -1])
    welch = stats.ttest_ind(a, b, equal_var=False)
    assert (d.est - d.half, d.est + d.half) == pytest.approx(welch.confidence_interval(0.95))
    assert d.interval(0.90) == pytest.approx(welch.confidence_interval(0.90))  # TOST's interval, Welch's df


def test_aggregate_cli_writes_tables_but_never_loose_files_in_outputs(tiny, tmp_path, capsys):
    assert commands.aggregate(["--outputs", str(tiny), "--out", str(tmp_path / "jobs.csv")]) == 0
    assert len(pd.read_csv(tmp_path / "jobs.csv")) == sum(n_jobs(e) for e in EXPERIMENTS)
    assert len(pd.read_csv(tmp_path / "jobs_episodes.csv")) == EPISODES * sum(n_jobs(e) for e in EXPERIMENTS)
    with pytest.raises(SystemExit):
        commands.aggregate(["--outputs", str(tiny), "--out", str(tiny / "jobs.csv")])
    assert not (tiny / "jobs.csv").exists()
