"""Pictures of what happens inside episodes: what the memory learned against where targets really
went, and where robots drove. `make_pictures` writes one set per experiment found in outputs/
(called by `make figures`); `python -m museum_lab.pictures` does the same from the command line."""

from __future__ import annotations

import argparse
import json
import os
import warnings
from pathlib import Path
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..config.schema import Memory, MuseumConfig
from ..jobs import records, tree
from ..model.params import Mode, Where
from ..draw.scene import (MEMORY_CMAP, SEARCH_COLOUR, TRACK_COLOUR, arena_handles, draw_arena, memory_colorbar,
                          memory_norm)
from . import animate, trajectory
from .paper import TRACKER_ORDER, ordered

WINDOW_S = 120.0  # simulated seconds of robot paths per trajectory panel (a whole episode is a tangle)
PATH_EVERY = 10  # steps between path points (0.32 s)


def _save(fig: Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)
    return path


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation as scipy.stats.spearmanr computes it (Pearson's correlation of
    the average ranks), without importing scipy.stats (~1 s)."""
    return float(np.corrcoef(pd.Series(a).rank().to_numpy(), pd.Series(b).rank().to_numpy())[0, 1])


def memory_vs_visits(job_dir: Path, path: Path) -> Path:
    """Final team memory G against the true visit frequency, both averaged over the job's episodes."""
    return _memory_picture(*_memory_arrays(Path(job_dir)), path)


def _memory_arrays(job_dir: Path) -> Tuple[MuseumConfig, np.ndarray, np.ndarray]:
    """The job's config and its episodes' final memory G and visits."""
    c = records.read_config(job_dir)
    with np.load(job_dir / records.ARRAYS_FILE, allow_pickle=False) as a:
        return c, a["memory"].astype(float), a["visits"].astype(float)


def _memory_picture(c: MuseumConfig, memory: np.ndarray, visits: np.ndarray, path: Path) -> Path:
    g = c.world.grid
    share = visits / np.maximum(visits.sum(axis=1, keepdims=True), 1.0)
    mean_g, mean_share = memory.mean(axis=0), share.mean(axis=0)
    rho = spearman(mean_g, mean_share) if np.ptp(mean_g) > 0 else float("nan")
    fig = Figure(figsize=(9.0, 4.6))
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.1, top=0.86, wspace=0.15)
    L = c.world.size
    im = axes[0].imshow(mean_g.reshape(g, g), origin="lower", extent=(0, L, 0, L), cmap=MEMORY_CMAP,
                        norm=memory_norm(mean_g, symmetric=True))
    memory_colorbar(fig, im, ax=axes[0], fraction=0.046, pad=0.02)
    axes[0].set_title("team memory G at episode end (Eq. 1)", fontsize=9)
    im = axes[1].imshow(100 * mean_share.reshape(g, g), origin="lower", extent=(0, L, 0, L), cmap="viridis")
    fig.colorbar(im, ax=axes[1], fraction=0.046, pad=0.02).ax.tick_params(labelsize=7)
    axes[1].set_title("where targets were: % of target-steps per grid", fontsize=9)
    for ax in axes:
        draw_arena(ax, c)
    fig.legend(handles=arena_handles(c), loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"{c.name}: {c.search_policy.name} memory, preference {c.targets.preference:g}, "
                 f"{memory.shape[0]} episodes x {c.steps} steps; Spearman rank correlation "
                 f"over grids = {rho:.2f}", fontsize=9)
    return _save(fig, path)


def _window(tr: trajectory.Trajectory) -> Tuple[np.ndarray, np.ndarray]:
    """The robots' and targets' frames of the last WINDOW_S seconds."""
    n = max(2, int(WINDOW_S / (tr.config.world.dt * tr.every)))
    return tr.robots[-n:], tr.targets[-n:]


def _paths(ax, tr: trajectory.Trajectory) -> None:
    """Robot paths coloured by mode and target paths in grey over the last WINDOW_S seconds."""
    c = tr.config
    r, t = _window(tr)
    for j in range(t.shape[1]):
        xy = np.where((t[:, j, 2] != Where.OUTSIDE)[:, None], t[:, j, :2], np.nan)
        ax.plot(xy[:, 0], xy[:, 1], color="0.6", lw=0.6, zorder=2)
    for i in range(r.shape[1]):
        seg = np.stack([r[:-1, i, :2], r[1:, i, :2]], axis=1)
        colours = np.where(r[1:, i, 2] == Mode.TRACK, TRACK_COLOUR, SEARCH_COLOUR)
        ax.add_collection(LineCollection(seg, colors=colours, lw=1.3, zorder=4))
        ax.plot(*r[-1, i, :2], "o", color=colours[-1], ms=5, mec="white", zorder=5)
    draw_arena(ax, c)


def trajectories(runs: Sequence[trajectory.Trajectory], path: Path, titles: Sequence[str]) -> Path:
    """One panel per run (a job's first episode, sampled every PATH_EVERY steps: `episodes`): its
    last WINDOW_S seconds."""
    fig = Figure(figsize=(3.6 * len(runs), 4.2))
    axes = np.atleast_1d(fig.subplots(1, len(runs)))
    for ax, tr, title in zip(axes, runs, titles):
        _paths(ax, tr)
        ax.set_title(title, fontsize=9)
    c: MuseumConfig = tr.config
    handles = path_legend(runs)
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{c.name}: paths over the last {WINDOW_S:.0f} s of one episode ({c.steps * c.world.dt:.0f} s) "
                 f"per tracker, titled with that episode's {c.metrics.headline}", fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.1, top=0.85, wspace=0.05)
    return _save(fig, path)


def path_legend(runs: Sequence[trajectory.Trajectory]) -> List[Line2D]:
    """Legend entries for the robots' modes drawn in some panel's window (`_paths`), and the targets."""
    modes = set(np.unique(np.concatenate([_window(tr)[0][1:, :, 2].ravel() for tr in runs])))
    shown = [(Mode.SEARCH, SEARCH_COLOUR, "robot searching"), (Mode.TRACK, TRACK_COLOUR, "robot tracking")]
    return [*(Line2D([], [], color=colour, label=label) for mode, colour, label in shown if mode in modes),
            Line2D([], [], color="0.6", lw=0.6, label="target")]


def _episode_title(job: records.Job) -> str:
    """The tracker, and the headline metric of the episode its panel shows (the job's first)."""
    c = job.config
    first, metric = job.episodes.iloc[0], c.metrics.headline
    return f"{c.tracker.name}: episode {int(first['episode'])}, {metric} = {float(first[metric]):.2f}"


def _stale(picture: Path, job_dirs: Sequence[Path]) -> bool:
    """True when `picture` is missing or older than any of the jobs' results (or they are gone:
    then reading them says so, `_read`)."""
    try:
        made = picture.stat().st_mtime
        return any((Path(j) / records.SUMMARY_FILE).stat().st_mtime > made for j in job_dirs)
    except OSError:
        return True


class JobChangedWarning(UserWarning):
    """A job the pictures were drawn from was removed or rewritten while they read it (a sweep
    running meanwhile), and what it shows was not drawn; the message names it."""


def _identity(job_dir: Path) -> Tuple[Optional[Tuple[int, int, int]], ...]:
    """What a rerun of the job changes: its config (rewritten as it starts) and each result file
    (removed first, then written anew), by inode, size and time; None for a missing one."""
    marks = []
    for name in (".hydra/config.yaml", *records.RESULT_FILES):
        try:
            st = os.stat(Path(job_dir) / name)
            marks.append((st.st_ino, st.st_size, st.st_mtime_ns))
        except OSError:
            marks.append(None)
    return tuple(marks)


Asked = Tuple[records.Job, Optional[int]]  # a job picked as complete, and its trajectory's sampling


def _read(asked: Sequence[Asked], read: Callable[[Sequence[Asked]], list]) -> Tuple[List[Asked], list]:
    """`read(asked)`, a value per job read from its files, for the jobs still as they were picked.
    One that no longer holds the results it was picked with, or with a file changed while read (a
    sweep rewriting it: what was read may be another run's, or gone), is left out with a
    JobChangedWarning naming it, and the rest read again if the read failed; a failure with no
    job changed is raised. Returns the jobs kept and their values."""
    asked = list(asked)
    while asked:
        before = [_identity(job.dir) for job, _ in asked]
        gone = {i for i, (job, _) in enumerate(asked) if not _as_picked(job)}
        failure, values = None, None
        if not gone:
            try:
                values = read(asked)
            except Exception as e:  # a race, if a job changed meanwhile
                failure = e
        gone |= {i for i, ((job, _), mark) in enumerate(zip(asked, before)) if _identity(job.dir) != mark}
        if not gone:
            if failure is not None:
                raise failure
            return asked, values
        for i in sorted(gone):
            warnings.warn(f"not drawn from {asked[i][0].dir}: it was removed or rewritten while the pictures read "
                          "it (a sweep running meanwhile?); the next build draws it", JobChangedWarning, stacklevel=2)
        if values is not None:
            return [a for i, a in enumerate(asked) if i not in gone], [v for i, v in enumerate(values) if i not in gone]
        asked = [a for i, a in enumerate(asked) if i not in gone]
    return [], []


def _as_picked(job: records.Job) -> bool:
    """The job still holds the results it was picked with, by the verdict that picked it."""
    status = records.check(job.dir)
    return status.complete and json.dumps(status.job.record) == json.dumps(job.record)  # NaN != NaN


def animated_job(outputs_dir: Path, select: str = "") -> Optional[records.Job]:
    """The job the pictures show search by: shared memory at the highest preference."""
    shared = [j for j in tree.complete_jobs(Path(outputs_dir) / "search_memory", select)
              if j.config.search_policy.memory is Memory.shared and j.config.search_policy.communication]
    if not shared:
        return None
    top = max(j.config.targets.preference for j in shared)
    return next(j for j in shared if j.config.targets.preference == top)


# The figures' animation shows the stored episode at half its frames and half the frame rate: the
# same pace, half the drawing (the frames are most of the figures stage's CPU time).
# `python -m museum_lab.animate --job-dir` draws every stored frame.
ANIMATION_FRAMES, ANIMATION_FPS = 150, 10


class Episodes(NamedTuple):
    """The episodes the pictures draw."""
    animation: Optional[trajectory.Trajectory]  # None: nothing to animate, or its GIF is up to date
    paths: List[trajectory.Trajectory]  # one per tracker, in Fig. 4's order
    titles: List[str]  # the paths' panel titles


def episodes(outputs_dir: Path, figures_dir: Path, select: str, animated: Optional[records.Job]) -> Episodes:
    """What the animation (of `animated_job`, only when its results changed: it dominates a warm
    `make figures`) and the tracking paths (each tracker's fullest run) draw, the episodes to re-run
    run together where the kernel is loaded (`trajectory.from_jobs`)."""
    by_tracker = {}
    for job in tree.complete_jobs(Path(outputs_dir) / "tracking_algorithms", select):  # most work first
        by_tracker.setdefault(job.config.tracker.name, job)
    paths = [(by_tracker[k], PATH_EVERY) for k in ordered(by_tracker, TRACKER_ORDER)]
    animate_it = animated is not None and _stale(_gif(figures_dir), [animated.dir])
    asked, runs = _read([(animated, None)] * animate_it + paths,
                        lambda asked: trajectory.from_jobs([(job.dir, every) for job, every in asked]))
    shown = None
    if asked and asked[0][0] is animated:
        asked.pop(0)
        shown = trajectory.thinned(runs.pop(0), ANIMATION_FRAMES)
    return Episodes(shown, runs, [_episode_title(job) for job, _ in asked])


def _gif(figures_dir: Path) -> Path:
    return Path(figures_dir) / "search_memory_episode.gif"


def make_animation(tr: Optional[trajectory.Trajectory], figures_dir: Path, split: bool = True) -> List[Path]:
    """The episode animation of `episodes`, if any; `split` as for `animate.save`. Returns the
    files written."""
    return [] if tr is None else animate.save(tr, _gif(figures_dir), ANIMATION_FPS, split=split)


def make_stills(outputs_dir: Path, figures_dir: Path, select: str, animated: Optional[records.Job],
                runs: Episodes) -> List[Path]:
    """The pictures but the animation (see make_pictures); `animated` is `animated_job`, `runs`
    its `episodes`. Returns the files written."""
    outputs_dir, figures_dir = Path(outputs_dir), Path(figures_dir)
    written: List[Path] = []
    arrays = _read([(animated, None)], lambda asked: [_memory_arrays(animated.dir)])[1] if animated else []
    for c, memory, visits in arrays:
        written.append(_memory_picture(c, memory, visits, figures_dir / "search_memory_memory_vs_visits.png"))
    if runs.paths:
        written.append(trajectories(runs.paths, figures_dir / "tracking_algorithms_paths.png", runs.titles))
    from . import tune

    if tune.trials(outputs_dir / tune.NAME, select):
        written.append(tune.plot(outputs_dir / tune.NAME, figures_dir / f"{tune.NAME}.png", select))
    return written


def make_pictures(outputs_dir: Path, figures_dir: Path, select: str = "") -> List[Path]:
    """Per experiment with complete jobs under `outputs_dir` (matching `select`, see
    tree.complete_jobs): search_memory -> animation + memory-vs-visits of shared memory at the
    highest preference; tracking_algorithms -> paths under each tracker; tune_goodrange -> P
    against the good range. Returns the files written."""
    job = animated_job(outputs_dir, select)
    runs = episodes(outputs_dir, figures_dir, select, job)
    return make_animation(runs.animation, figures_dir) + make_stills(outputs_dir, figures_dir, select, job, runs)


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.pictures", description=__doc__.split("\n")[0])
    ap.add_argument("--outputs", type=Path, default=records.outputs_root(), help="default: $MUSEUM_LAB_OUTPUTS or outputs/")
    ap.add_argument("--figures", type=Path, help="default: <outputs>/figures")
    ap.add_argument("--select", default="", help='only jobs with these values, e.g. "episodes=4 steps=3000"')
    a = ap.parse_args(argv)
    for p in make_pictures(a.outputs, a.figures or a.outputs / "figures", a.select):
        print(f"{p}  {p.stat().st_size / 1e6:.2f} MB")
