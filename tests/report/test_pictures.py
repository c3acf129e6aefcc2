"""Pictures: the animation CLI writes a small GIF of a tiny run; a job's stored trajectory and a
re-run of its first episode are the same frames; `make_pictures` draws one set per experiment from
tiny job directories; the tune report finds the best trial within one setting."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib import colors
from omegaconf import OmegaConf
from PIL import Image

from museum_lab.draw import scene
from museum_lab.draw.scene import KEY_COLOURS, SEARCH_COLOUR, TRACK_COLOUR
from museum_lab.jobs import records, tree
from museum_lab.report import animate, pictures, trajectory, tune
from museum_lab.jobs.run import run
from museum_lab.model.params import Mode
from museum_lab.config.validate import to_schema

pytestmark = pytest.mark.xdist_group("test_pictures")  # one worker: `tiny_outputs` (module scope) is made once



@pytest.fixture(scope="session")  # a helper over session fixtures
def make_job(compose_cfg):
    def make_job_(outputs: Path, name: str, *overrides: str) -> Path:
        """A complete job directory as a sweep writes it (config, episodes, arrays, summary)."""
        cfg = compose_cfg(*overrides, f"name={name}")
        c = to_schema(cfg)
        res = run(c, progress=False)
        job = outputs / name / ",".join(overrides)
        records.write_job(job, c, res.episodes, res.summary, res.arrays, res.wall_s)
        (job / ".hydra").mkdir()
        OmegaConf.save(cfg, job / ".hydra" / "config.yaml", resolve=True)
        return job

    return make_job_

SEARCH = ("world=search", "targets=doors", "search_policy=shared", "episodes=2", "steps=500")


def test_animate_cli_writes_a_small_gif(tmp_path, capsys):
    out = tmp_path / "episode.gif"
    animate.main([*SEARCH[:3], "steps=400", "every=20", "--out", str(out), "--no-mp4"])
    with Image.open(out) as gif:
        assert gif.n_frames == 20 and gif.size == (480, 552)
        palette = np.array(gif.getpalette()).reshape(-1, 3)
    for colour in KEY_COLOURS:  # small markers keep their colours
        rgb = np.array([round(255 * v) for v in colors.to_rgb(colour)])
        assert np.abs(palette - rgb).max(axis=1).min() <= 1, colour
    assert out.stat().st_size < 1_000_000
    assert "20 frames (every 20 of 400 steps)" in capsys.readouterr().out


def test_stored_trajectory_equals_rerun_of_the_first_episode(make_job, tmp_path):
    stored = trajectory.from_job(make_job(tmp_path, "s", *SEARCH, "metrics.trajectory_every=20", "episode_offset=3"))
    rerun = trajectory.from_job(make_job(tmp_path, "s", *SEARCH, "episode_offset=3"), every=20)
    assert stored.robots.shape == (25, 4, 3) and stored.has_memory
    for name in ("robots", "targets", "memory"):
        np.testing.assert_array_equal(getattr(rerun, name), getattr(stored, name))


def test_a_thinned_trajectory_is_the_episode_sampled_less_often(make_job, tmp_path):
    """The figures' animation draws a thinned stored trajectory: the same states as a re-run at the
    coarser sampling, not an interpolation."""
    stored = trajectory.from_job(make_job(tmp_path, "s", *SEARCH, "metrics.trajectory_every=20"))
    thin = trajectory.thinned(stored, 13)  # 25 frames: every 2nd is 13
    rerun = trajectory.from_job(make_job(tmp_path, "r", *SEARCH), every=40)
    assert thin.every == 40 and thin.robots.shape == rerun.robots.shape == (13, 4, 3)
    for name in ("robots", "targets", "memory"):
        np.testing.assert_array_equal(getattr(thin, name), getattr(rerun, name))
    assert trajectory.thinned(stored, 25) is not stored and trajectory.thinned(stored, 25).every == 20



def test_from_jobs_reads_stored_trajectories_and_reruns_the_rest_elsewhere(make_job, tmp_path, monkeypatch):
    """The pictures' episodes (`from_jobs`): each the same frames as `from_job` gives, stored ones
    read here, the re-runs all in one call of `batch.elsewhere` (where the kernel is loaded)."""
    from museum_lab.jobs import batch

    stored = make_job(tmp_path, "s", *SEARCH, "metrics.trajectory_every=20")
    plain = make_job(tmp_path, "r", *SEARCH, "episode_offset=2")
    calls = []
    elsewhere = batch.elsewhere
    monkeypatch.setattr(batch, "elsewhere", lambda fn, *args: calls.append(args) or elsewhere(fn, *args))
    asked = [(plain, 25), (stored, None), (stored, 50), (plain, None)]
    got = trajectory.from_jobs(asked)
    assert [len(configs) for configs, in calls] == [3]  # the stored one is read, not re-run
    for tr, (job, every) in zip(got, asked):
        want = trajectory.from_job(job, every)
        assert tr.every == want.every and tr.config == want.config
        for name in ("robots", "targets", "memory"):
            np.testing.assert_array_equal(getattr(tr, name), getattr(want, name))
    assert [tr.every for tr in got] == [25, 20, 50, 2]  # 500 steps: about 300 frames
    calls.clear()
    assert trajectory.from_jobs([(stored, 20)])[0].every == 20 and calls == []


def test_spearman_is_scipys_rank_correlation():
    from scipy import stats

    rng = np.random.default_rng(1)
    for ties in (3, 1000):
        a, b = rng.integers(0, ties, 100).astype(float), rng.random(100)
        assert pictures.spearman(a, b) == pytest.approx(stats.spearmanr(a, b).statistic, abs=1e-12)
    assert pictures.spearman(np.arange(5.0), -np.arange(5.0)) == pytest.approx(-1.0)

def test_the_memory_still_scales_both_sides_of_0_alike_and_names_doors_and_preferred_area(compose_cfg):
    g = np.array([-90.0] * 50 + [9.0] * 50)
    norm = scene.memory_norm(g, symmetric=True)
    assert (norm.vmin, norm(0.0), norm(9.0) - 0.5) == (-90.0, 0.5, pytest.approx(0.5 - norm(-9.0)))
    doors = to_schema(compose_cfg(*SEARCH))
    assert [h.get_label() for h in scene.arena_handles(doors)] == ["door", "preferred area"]
    assert [h.get_label() for h in scene.arena_handles(to_schema(compose_cfg("targets.preference=0")))] == []


@pytest.fixture(scope="module")
def tiny_outputs(make_job, tmp_path_factory):
    outputs = tmp_path_factory.mktemp("pictures_outputs")
    for pref in ("0.0", "0.5"):
        make_job(outputs, "search_memory", *SEARCH, f"targets.preference={pref}", "metrics.trajectory_every=25")
    for tracker in ("pure", "conditional"):
        make_job(outputs, "tracking_algorithms", f"tracker={tracker}", "episodes=2", "steps=500")
    for good_range in ("0.2", "0.35", "0.45"):
        make_job(outputs, tune.NAME, f"tracker.good_range={good_range}", "episodes=2", "steps=500")
    make_job(outputs, tune.NAME, "tracker.good_range=0.3", "episodes=2", "steps=300")  # another setting
    return outputs


def test_make_pictures_draws_one_set_per_experiment(tiny_outputs, tmp_path, monkeypatch):
    animated = []
    from_jobs = trajectory.from_jobs
    monkeypatch.setattr(trajectory, "from_jobs", lambda asked: animated.extend(Path(d).name for d, _ in asked)
                        or from_jobs(asked))
    monkeypatch.setattr(pictures, "ANIMATION_FRAMES", 10)
    with warnings.catch_warnings():
        warnings.simplefilter("error", pictures.JobChangedWarning)  # none changed: every picture is drawn
        written = pictures.make_pictures(tiny_outputs, tmp_path)
    names = sorted(p.name for p in written if p.suffix != ".mp4")
    assert names == ["search_memory_episode.gif", "search_memory_memory_vs_visits.png",
                     "tracking_algorithms_paths.png", "tune_goodrange.png"]
    assert "targets.preference=0.5" in animated[0]  # shared memory at the highest preference
    assert any(p.suffix == ".mp4" for p in written) == bool(shutil.which("ffmpeg"))
    with Image.open(tmp_path / "search_memory_episode.gif") as gif:
        assert gif.n_frames == 10  # the stored trajectory (500 steps every 25: 20 frames), thinned
        assert gif.info["duration"] == 1000 // pictures.ANIMATION_FPS
    for p in written:
        assert p.stat().st_size > 1000


def test_the_paths_panels_follow_fig4s_order_each_titled_with_its_own_episodes_P(tiny_outputs, tmp_path):
    runs = pictures.episodes(tiny_outputs, tmp_path, "", None)
    assert [tr.config.tracker.name for tr in runs.paths] == ["pure", "conditional"]  # not by name
    for title, tracker in zip(runs.titles, ("pure", "conditional")):
        job = tiny_outputs / "tracking_algorithms" / f"tracker={tracker},episodes=2,steps=500"
        first = pd.read_csv(job / records.EPISODES_FILE).iloc[0]
        assert title == f"{tracker}: episode {int(first['episode'])}, P = {first['P']:.2f}"


def test_the_paths_legend_lists_only_the_modes_drawn(compose_cfg):
    c = to_schema(compose_cfg())
    frames = int(pictures.WINDOW_S / (c.world.dt * pictures.PATH_EVERY))

    def episode(modes_before: float, modes_in_window: float) -> trajectory.Trajectory:
        robots = np.zeros((2 * frames, 2, 3))
        robots[:frames, :, 2], robots[frames:, :, 2] = modes_before, modes_in_window
        return trajectory.Trajectory(c, pictures.PATH_EVERY, robots, np.zeros((2 * frames, 1, 3)), np.zeros((1, 1)))

    def labels(*runs) -> list:
        return [h.get_label() for h in pictures.path_legend(runs)]

    tracking, searching = float(Mode.TRACK), float(Mode.SEARCH)
    assert labels(episode(searching, tracking)) == ["robot tracking", "target"]  # searched only before the window
    assert labels(episode(tracking, tracking), episode(tracking, searching)) == ["robot searching", "robot tracking", "target"]


def test_tune_report_compares_trials_of_one_setting(tiny_outputs):
    r = tune.report(tiny_outputs / tune.NAME)
    assert r["n_trials"] == 3  # the steps=300 trial is another setting
    means = {t["good_range"]: t["mean"] for t in r["trials"]}
    assert r["best"]["mean"] == max(means.values())
    lo, hi = r["plateau"]
    assert lo <= r["best"]["good_range"] <= hi
    assert r["paper_good_range"] == pytest.approx(0.45) and r["nearest_paper"]["good_range"] == 0.45
    assert "90 %" in tune.format_report(r)
    assert tune.report(tiny_outputs / tune.NAME, "steps=300")["n_trials"] == 1


def test_the_figures_render_the_animation_in_processes_of_its_own_and_fail_with_it(tiny_outputs, tmp_path, monkeypatch):
    import os

    from museum_lab.report import figures

    out = tmp_path / "outputs"
    shutil.copytree(tiny_outputs, out)
    rendered_by = tmp_path / "pids"
    save = animate.save

    def recording(tr, gif, *args, **kwargs):
        with open(rendered_by, "a") as f:
            f.write(f"{os.getpid()} {kwargs.get('split', True)}\n")
        return save(tr, gif, *args, **kwargs)

    monkeypatch.setattr(animate, "save", recording)
    res = figures.build(out, 2, 500)
    gif = tree.figures_dir(out, 2, 500) / "search_memory_episode.gif"
    paths = tree.figures_dir(out, 2, 500) / "tracking_algorithms_paths.png"
    assert gif in res["written"] and gif.is_file() and paths in res["written"]
    # in two halves (the stage's longest chain, drawn whole, ended alone)
    assert [(int(pid) != os.getpid(), split) for pid, split in map(str.split, rendered_by.read_text().splitlines())] \
        == [(True, "True")]

    def failing(*args, **kwargs):
        raise RuntimeError("the animation failed")

    before = {p.name: p.read_bytes() for p in (tree.figures_dir(out, 2, 500)).iterdir()}
    summary = next((out / "search_memory").glob("*preference=0.5*")) / records.SUMMARY_FILE
    os.utime(summary, (gif.stat().st_mtime + 10,) * 2)  # newer results: the animation is drawn again
    monkeypatch.setattr(animate, "save", failing)
    with pytest.raises(RuntimeError, match="the animation failed"):
        figures.build(out, 2, 500)
    assert {p.name: p.read_bytes() for p in (tree.figures_dir(out, 2, 500)).iterdir()} == before  # no copy left behind either


def test_the_figures_stage_forks_with_one_thread_and_re_runs_the_pictures_episodes_as_a_plot_is_drawn(
        tiny_outputs, tmp_path, monkeypatch):
    import os
    import threading

    from museum_lab.report import figures

    out = tmp_path / "outputs"
    shutil.copytree(tiny_outputs, out)
    events, fork, this = [], os.fork, os.getpid()

    def recording_fork():
        if os.getpid() == this:
            events.append(("fork", threading.active_count()))
        return fork()

    monkeypatch.setattr(os, "fork", recording_fork)
    episodes = pictures.episodes
    monkeypatch.setattr(pictures, "episodes", lambda *a, **k: events.append(("episodes", None)) or episodes(*a, **k))
    figures.build(out, 2, 500)
    forks = [n for what, n in events if what == "fork"]
    assert forks and set(forks) == {1}  # a copy of a process with another thread could inherit its locks held
    assert events[0][0] == "fork" and ("episodes", None) in events  # the first plot is drawn meanwhile


def test_the_gif_frames_drawn_in_two_processes_are_the_ones_one_process_draws(compose_cfg, tmp_path, monkeypatch):
    import os

    tr = trajectory.simulate(to_schema(compose_cfg(*SEARCH[:3], "steps=400")), every=20)
    scene = animate.Scene(tr, trail_s=10.0)
    palette = Image.fromarray(scene.rgb().copy()).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    one = [animate._frame(scene, palette, k)[1] for k in range(20)]
    drawn_by = tmp_path / "pids"
    frame = animate._frame

    def recording(scene, palette, k):
        with open(drawn_by, "a") as f:
            f.write(f"{k} {os.getpid()}\n")
        return frame(scene, palette, k)

    monkeypatch.setattr(animate, "_frame", recording)
    two = animate._in_two(scene, palette, 20)
    assert [np.asarray(f).tobytes() for f in two] == [np.asarray(f).tobytes() for f in one]
    assert all(f.getpalette() == one[0].getpalette() for f in two)
    pids = dict(line.split() for line in drawn_by.read_text().splitlines())
    assert {pids[str(k)] for k in range(10)} == {str(os.getpid())}  # the first half here, the second elsewhere
    assert str(os.getpid()) not in {pids[str(k)] for k in range(10, 20)}


def test_each_frame_shows_its_memory_in_its_cells_and_its_step_in_the_title(compose_cfg):
    tr = trajectory.simulate(to_schema(compose_cfg(*SEARCH[:3], "steps=400")), every=20)
    scene = animate.Scene(tr, trail_s=10.0)
    for artist in (scene.discs, scene.robots, scene.inside, scene.leaving, scene.trails):
        artist.set_visible(False)  # nothing over the cells' centres
    c, g = tr.config, tr.config.world.grid
    cell = c.world.size / g
    centres = [(i, j, scene.ax.transData.transform(((j + 0.5) * cell, (i + 0.5) * cell))) for i in range(g) for j in range(g)]
    titles = {}
    for k in (0, 7, 19):
        scene.update(k)
        frame = scene.rgb().astype(int)
        h = frame.shape[0]
        expected = scene.heat.cmap(scene.heat.norm(tr.memory[k].reshape(g, g)), bytes=True)[..., :3]
        got = np.array([frame[h - 1 - int(y), int(x)] for _, _, (x, y) in centres]).reshape(g, g, 3)
        assert np.abs(got - expected).max() <= 1  # Agg rounds a colour to within one level
        band = frame[: int(h - scene.ax.bbox.y1)]  # above the axes: the title, on the background
        assert (band.min(axis=2) < 128).sum() > 50
        titles[scene.title] = band
    assert len(titles) == 3 and f"step {19 * tr.every:,}" in scene.title
    bands = list(titles.values())
    assert not np.array_equal(bands[0], bands[2])


def test_each_robots_trail_is_its_last_positions_in_the_colour_of_its_mode(compose_cfg):
    from museum_lab.model.params import Mode

    tr = trajectory.simulate(to_schema(compose_cfg(*SEARCH[:3], "steps=400")), every=20)
    scene = animate.Scene(tr, trail_s=5 * tr.config.world.dt * tr.every)
    assert scene.trail == 5
    for k in (0, 3, 19):
        scene.update(k)
        k0 = max(0, k - scene.trail)
        segments = scene.trails.get_segments()
        assert len(segments) == tr.robots.shape[1]
        assert all(np.array_equal(s, tr.robots[k0:k + 1, i, :2]) for i, s in enumerate(segments))
        mode = np.where(tr.robots[k, :, 2] == Mode.TRACK, TRACK_COLOUR, SEARCH_COLOUR)
        assert np.array_equal(scene.trails.get_edgecolor(), colors.to_rgba_array(mode, alpha=0.8))


def _rewritten(job: Path) -> None:
    """A rerun's summary written anew (the same bytes, another file)."""
    summary = job / records.SUMMARY_FILE
    summary.with_name("tmp").write_bytes(summary.read_bytes())
    summary.with_name("tmp").replace(summary)


# What a rerun (force=true) does first: records.clear_results, the summary first.
@pytest.mark.parametrize("moment, change", [("picked", records.clear_results), ("read", records.clear_results),
                                            ("read", _rewritten)],
                         ids=["cleared-once-picked", "cleared-as-read", "rewritten-as-read"])
def test_a_job_changed_under_the_figures_is_not_drawn_and_named_and_the_rest_is_built(
        tiny_outputs, tmp_path, monkeypatch, capsys, moment, change):
    """`python -m museum_lab.figures` while a sweep reruns a job the pictures draw: once it ended
    `cannot write the figures (No such file or directory: .../metrics.json)`, exit 1."""
    from museum_lab.report import commands

    out = tmp_path / "outputs"
    shutil.copytree(tiny_outputs, out)
    animated = next((out / "search_memory").glob("*preference=0.5*"))
    if moment == "picked":
        pick = pictures.animated_job
        monkeypatch.setattr(pictures, "animated_job", lambda *a: [job := pick(*a), change(job.dir)][0])
    else:
        from_jobs = trajectory.from_jobs

        def changing(asked):
            if change is records.clear_results:
                change(animated)
                return from_jobs(asked)
            runs = from_jobs(asked)
            change(animated)
            return runs

        monkeypatch.setattr(trajectory, "from_jobs", changing)
    with pytest.warns(Warning) as caught:
        assert commands.figures(["--outputs", str(out), "--episodes", "2", "--steps", "500"]) == 0
    said = {(w.category.__name__, str(w.message).split(":")[0]) for w in caught}
    assert ("JobChangedWarning", f"not drawn from {animated}") in said, said
    # Cleared before the tables were read, the job is not in them either.
    skipped = ("SkippedJobWarning", f"skipped {animated.relative_to(out)}")
    assert (skipped in said) == (change is records.clear_results), said
    assert "wrote " in capsys.readouterr().out
    figures = tree.figures_dir(out, 2, 500)
    assert not (figures / "search_memory_episode.gif").exists()
    assert (figures / "tracking_algorithms_paths.png").is_file() and (figures / "claims.md").is_file()
    assert (figures / "search_memory_memory_vs_visits.png").is_file() == (change is _rewritten)


def test_a_job_file_that_cannot_be_read_is_not_said_to_be_a_write_failure(tiny_outputs, tmp_path, monkeypatch, capsys):
    from museum_lab.report import commands

    out = tmp_path / "outputs"
    shutil.copytree(tiny_outputs, out)
    study = out / tune.NAME / "optuna.db"

    def unreadable(*args):
        raise PermissionError(13, "Permission denied", str(study))

    monkeypatch.setattr(tune, "trials", unreadable)
    with pytest.raises(SystemExit) as stop:
        commands.figures(["--outputs", str(out), "--episodes", "2", "--steps", "500"])
    assert stop.value.code == 1
    assert capsys.readouterr().err == (f"python -m museum_lab.figures: cannot read {study} (Permission denied); "
                                       "none of the figures was changed\n")
