"""Pictures of what happens inside episodes: what the memory learned against where targets really
went, and where robots drove. `make_pictures` writes one set per experiment found in outputs/
(called by `make figures`); `python -m museum_lab.pictures` does the same from the command line."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List, NamedTuple, Optional, Sequence

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..config.schema import Memory, MuseumConfig
from ..jobs import records, tree
from ..model.params import Mode, Where
from . import animate, trajectory
from .animate import SEARCH_COLOUR, TRACK_COLOUR, draw_arena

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
    job_dir = Path(job_dir)
    c = records.read_config(job_dir)
    g = c.world.grid
    with np.load(job_dir / records.ARRAYS_FILE, allow_pickle=False) as a:
        memory, visits = a["memory"].astype(float), a["visits"].astype(float)
    share = visits / np.maximum(visits.sum(axis=1, keepdims=True), 1.0)
    mean_g, mean_share = memory.mean(axis=0), share.mean(axis=0)
    rho = spearman(mean_g, mean_share) if np.ptp(mean_g) > 0 else float("nan")
    fig = Figure(figsize=(9.0, 4.3))
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.03, top=0.86, wspace=0.15)
    L = c.world.size
    im = axes[0].imshow(mean_g.reshape(g, g), origin="lower", extent=(0, L, 0, L), cmap=animate.MEMORY_CMAP,
                        norm=animate.memory_norm(mean_g))
    animate.memory_colorbar(fig, im, ax=axes[0], fraction=0.046, pad=0.02)
    axes[0].set_title("team memory G at episode end (Eq. 1)", fontsize=9)
    im = axes[1].imshow(100 * mean_share.reshape(g, g), origin="lower", extent=(0, L, 0, L), cmap="viridis")
    fig.colorbar(im, ax=axes[1], fraction=0.046, pad=0.02).ax.tick_params(labelsize=7)
    axes[1].set_title("where targets were: % of target-steps per grid", fontsize=9)
    for ax in axes:
        draw_arena(ax, c)
    fig.suptitle(f"{c.name}: {c.search_policy.name} memory, preference {c.targets.preference:g}, "
                 f"{memory.shape[0]} episodes x {c.steps} steps; Spearman rank correlation "
                 f"over grids = {rho:.2f}", fontsize=9)
    return _save(fig, path)


def _paths(ax, tr: trajectory.Trajectory) -> None:
    """Robot paths coloured by mode and target paths in grey over the last WINDOW_S seconds."""
    c = tr.config
    n = max(2, int(WINDOW_S / (c.world.dt * tr.every)))
    r, t = tr.robots[-n:], tr.targets[-n:]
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
    handles = [Line2D([], [], color=SEARCH_COLOUR, label="robot searching"),
               Line2D([], [], color=TRACK_COLOUR, label="robot tracking"),
               Line2D([], [], color="0.6", lw=0.6, label="target")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"{c.name}: paths over the last {WINDOW_S:.0f} s of episode {c.episode_offset} "
                 f"({c.steps * c.world.dt:.0f} s)", fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.1, top=0.85, wspace=0.05)
    return _save(fig, path)


def _headline(job: records.Job) -> str:
    c = job.config
    s = job.record["summary"][c.metrics.headline]
    return f"{c.metrics.headline} = {s['mean']:.2f} ± {s['ci']:.2f}"


def _stale(picture: Path, job_dirs: Sequence[Path]) -> bool:
    """True when `picture` is missing or older than any of the jobs' results."""
    if not picture.exists():
        return True
    made = picture.stat().st_mtime
    return any((Path(j) / records.SUMMARY_FILE).stat().st_mtime > made for j in job_dirs)


def animated_job(outputs_dir: Path, select: str = "") -> Optional[Path]:
    """The job the pictures show search by: shared memory at the highest preference."""
    shared = [j for j in tree.complete_jobs(Path(outputs_dir) / "search_memory", select)
              if j.config.search_policy.memory is Memory.shared and j.config.search_policy.communication]
    if not shared:
        return None
    top = max(j.config.targets.preference for j in shared)
    return next(j.dir for j in shared if j.config.targets.preference == top)


# The figures' animation shows the stored episode at half its frames and half the frame rate: the
# same pace, half the drawing (the frames are most of the figures stage's CPU time).
# `python -m museum_lab.animate --job-dir` draws every stored frame.
ANIMATION_FRAMES, ANIMATION_FPS = 150, 10


class Episodes(NamedTuple):
    """The episodes the pictures draw."""
    animation: Optional[trajectory.Trajectory]  # None: nothing to animate, or its GIF is up to date
    paths: List[trajectory.Trajectory]  # one per tracker, in name order
    titles: List[str]  # the paths' panel titles


def episodes(outputs_dir: Path, figures_dir: Path, select: str, animated: Optional[Path]) -> Episodes:
    """What the animation (of `animated_job`, only when its results changed: it dominates a warm
    `make figures`) and the tracking paths (each tracker's fullest run) draw, the episodes to re-run
    run together where the kernel is loaded (`trajectory.from_jobs`)."""
    by_tracker = {}
    for job in tree.complete_jobs(Path(outputs_dir) / "tracking_algorithms", select):  # most work first
        name = job.config.tracker.name
        by_tracker.setdefault(name, (job.dir, f"{name}: {_headline(job)}"))
    paths = [by_tracker[k] for k in sorted(by_tracker)]
    animate_it = animated is not None and _stale(_gif(figures_dir), [animated])
    runs = trajectory.from_jobs([(animated, None)] * animate_it + [(job_dir, PATH_EVERY) for job_dir, _ in paths])
    shown = trajectory.thinned(runs.pop(0), ANIMATION_FRAMES) if animate_it else None
    return Episodes(shown, runs, [title for _, title in paths])


def _gif(figures_dir: Path) -> Path:
    return Path(figures_dir) / "search_memory_episode.gif"


def make_animation(tr: Optional[trajectory.Trajectory], figures_dir: Path, split: bool = True) -> List[Path]:
    """The episode animation of `episodes`, if any; `split` as for `animate.save`. Returns the
    files written."""
    return [] if tr is None else animate.save(tr, _gif(figures_dir), ANIMATION_FPS, split=split)


def make_stills(outputs_dir: Path, figures_dir: Path, select: str, animated: Optional[Path],
                runs: Episodes) -> List[Path]:
    """The pictures but the animation (see make_pictures); `animated` is `animated_job`, `runs`
    its `episodes`. Returns the files written."""
    outputs_dir, figures_dir = Path(outputs_dir), Path(figures_dir)
    written: List[Path] = []
    if animated is not None:
        written.append(memory_vs_visits(animated, figures_dir / "search_memory_memory_vs_visits.png"))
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
    job_dir = animated_job(outputs_dir, select)
    runs = episodes(outputs_dir, figures_dir, select, job_dir)
    return make_animation(runs.animation, figures_dir) + make_stills(outputs_dir, figures_dir, select, job_dir, runs)


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.pictures", description=__doc__.split("\n")[0])
    ap.add_argument("--outputs", type=Path, default=records.outputs_root(), help="default: $MUSEUM_LAB_OUTPUTS or outputs/")
    ap.add_argument("--figures", type=Path, help="default: <outputs>/figures")
    ap.add_argument("--select", default="", help='only jobs with these values, e.g. "episodes=4 steps=3000"')
    a = ap.parse_args(argv)
    for p in make_pictures(a.outputs, a.figures or a.outputs / "figures", a.select):
        print(f"{p}  {p.stat().st_size / 1e6:.2f} MB")
