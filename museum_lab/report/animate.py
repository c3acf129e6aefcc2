"""Animate one episode: arena, doors, preferred area, robots with sensor discs coloured by mode,
targets, short trails and, for memory search, the team memory G as a heatmap underneath.

    python -m museum_lab.animate targets=doors world=search search_policy=shared steps=30000 every=50
    python -m museum_lab.animate --job-dir outputs/search_memory/search_policy=shared,targets.preference=0.5

Positional arguments are Hydra overrides of conf/config.yaml; `every=K` is short for
`metrics.trajectory_every=K` (one frame every K steps). A job directory is animated from its stored
trajectory or, when it has none, by re-running its first episode (same seed, bit-identical kernel).
Writes a GIF (Pillow, no extra dependency) and an MP4 when ffmpeg is on the PATH.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import matplotlib
import numpy as np
from matplotlib import colors, font_manager
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle
from hydra.errors import HydraException
from PIL import Image, ImageDraw, ImageFont

from ..config import compose
from ..config.schema import MuseumConfig, TargetKind
from ..config.validate import ConfigError
from ..jobs import forking, records
from ..model.params import Mode, Where
from . import trajectory
from .trajectory import Trajectory

SEARCH_COLOUR, TRACK_COLOUR = "#e66101", "#2166ac"
DOOR_COLOUR, PREFERRED_COLOUR = "#8c510a", "#c51b7d"
MEMORY_CMAP = "PRGn"  # G < 0: seen empty lately, G > 0: targets found there
# The scene's solid colours, each held exactly by the GIF's palette (`_swatch`).
KEY_COLOURS = (SEARCH_COLOUR, TRACK_COLOUR, "black", "white", DOOR_COLOUR, PREFERRED_COLOUR, "0.4", "0.6")




def memory_norm(values: np.ndarray) -> colors.Normalize:
    """Diverging around 0 (never seen/neutral) with robust limits, fixed for the whole episode."""
    lo = min(float(np.percentile(values, 1)), -1e-6)
    hi = max(float(np.percentile(values, 99)), 1e-6)
    return colors.TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)


def memory_colorbar(fig, mappable, **kwargs):
    """Colour bar with ticks on both halves of the diverging scale (G's two sides differ in size)."""
    n = mappable.norm
    cb = fig.colorbar(mappable, ticks=[n.vmin, n.vmin / 2, 0.0, n.vmax / 2, n.vmax], format="%.2g", **kwargs)
    cb.ax.tick_params(labelsize=7)
    return cb


def draw_arena(ax, c: MuseumConfig) -> None:
    """Walls, doors (doors scenario), preferred area (doors or preference > 0), obstacles."""
    w, t = c.world, c.targets
    L, cell = w.size, w.size / w.grid
    ax.add_patch(Rectangle((0, 0), L, L, fill=False, lw=1.5, ec="black", zorder=3))
    if t.kind is TargetKind.doors:
        half = 0.3 * cell
        segments = []
        for x, y in w.doors:
            on_vertical_wall = x < 1e-9 or abs(x - L) < 1e-9
            dx, dy = (0.0, half) if on_vertical_wall else (half, 0.0)
            segments.append([(x - dx, y - dy), (x + dx, y + dy)])
        # One collection, not a line per door: the animation redraws the arena every frame.
        ax.add_collection(LineCollection(segments, colors=DOOR_COLOUR, linewidths=5, capstyle="butt", zorder=4))
    if t.kind is TargetKind.doors or t.preference > 0:
        r0, r1, c0, c1 = t.preferred_area
        ax.add_patch(Rectangle((c0 * cell, r0 * cell), (c1 - c0 + 1) * cell, (r1 - r0 + 1) * cell,
                               fill=False, ls="--", lw=1.2, ec=PREFERRED_COLOUR, zorder=3))
    for x, y, r in w.obstacles:
        ax.add_patch(Circle((x, y), r, color="0.6", zorder=2))
    ax.set_xlim(-0.05 * L, 1.05 * L)
    ax.set_ylim(-0.05 * L, 1.05 * L)
    ax.set_aspect("equal")
    ax.set_axis_off()


def legend_handles(tr: Trajectory) -> List:
    c = tr.config
    h = [Line2D([], [], marker="o", ls="", color=SEARCH_COLOUR, label="robot searching"),
         Line2D([], [], marker="o", ls="", color=TRACK_COLOUR, label="robot tracking"),
         Line2D([], [], marker=".", ls="", color="black", label="target")]
    if c.targets.kind is TargetKind.doors:
        h += [Line2D([], [], marker="x", ls="", color="0.4", label="target leaving"),
              Line2D([], [], color=DOOR_COLOUR, lw=4, label="door")]
    if c.targets.kind is TargetKind.doors or c.targets.preference > 0:
        h.append(Line2D([], [], color=PREFERRED_COLOUR, ls="--", label="preferred area"))
    return h


class Scene:
    """The artists of one frame, updated in place. The arena axes are blitted over a background
    (colour bar, legend) drawn once, which is most of the drawing cost. Two choices keep a frame
    at a third of its plain cost: the memory is a mesh of flat cells, not an image resampled to the
    axes' pixels (the same cells, coloured alike); the title, a new string every frame, is drawn by
    Pillow in Matplotlib's font (Matplotlib renders and blends each glyph on its own)."""

    def __init__(self, tr: Trajectory, trail_s: float, size_px: int = 480, dpi: int = 80):
        c = tr.config
        self.tr = tr
        self.trail = max(1, round(trail_s / (c.world.dt * tr.every)))  # frames
        self.fig = Figure(figsize=(size_px / dpi, size_px / dpi * 1.15), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        bottom = 0.17 if tr.has_memory else 0.09
        self.ax = ax = self.fig.add_axes((0.02, bottom, 0.96, 0.96 - bottom))
        g, L = c.world.grid, c.world.size
        self.heat = None
        if tr.has_memory:
            edges = np.linspace(0.0, L, g + 1)
            self.heat = ax.pcolormesh(edges, edges, tr.memory[0].reshape(g, g), cmap=MEMORY_CMAP,
                                      norm=memory_norm(tr.memory), zorder=0, antialiased=False)
            cb = memory_colorbar(self.fig, self.heat, cax=self.fig.add_axes((0.2, 0.125, 0.6, 0.02)),
                                 orientation="horizontal")
            cb.set_label("team memory G (Eq. 1)", fontsize=8, labelpad=1)
        draw_arena(ax, c)
        R = tr.robots.shape[1]
        # Filled discs over the heatmap would mix into colours the GIF palette cannot hold.
        self.disc_alpha = 0.0 if tr.has_memory else 0.12
        self.discs = PatchCollection([Circle((0, 0), c.world.sensor_range) for _ in range(R)], zorder=5)
        ax.add_collection(self.discs)
        # One collection, drawn as the lines of one `plot` each would be (caps, joins), in one call.
        self.trails = LineCollection([], linewidths=1.0, alpha=0.8, zorder=6,
                                     capstyle=matplotlib.rcParams["lines.solid_capstyle"],
                                     joinstyle=matplotlib.rcParams["lines.solid_joinstyle"])
        ax.add_collection(self.trails)
        self.robots = ax.scatter(np.zeros(R), np.zeros(R), s=36, zorder=8, edgecolors="white", linewidths=0.5)
        self.inside = ax.scatter([], [], s=12, color="black", zorder=7)
        self.leaving = ax.scatter([], [], s=16, marker="x", color="0.4", zorder=7)
        self.title, self._ink = "", tuple(round(255 * v) for v in colors.to_rgb(matplotlib.rcParams["text.color"]))
        # Where Matplotlib puts a 9-point title: centred, its baseline titlepad above the axes.
        self._font = ImageFont.truetype(font_manager.findfont(font_manager.FontProperties(size=9)), 9 * dpi / 72)
        box = ax.get_position()
        pad = matplotlib.rcParams["axes.titlepad"] * dpi / 72
        self._title_at = ((box.x0 + box.x1) / 2 * self.fig.bbox.width, self.fig.bbox.height * (1 - box.y1) - pad)
        self.fig.legend(handles=legend_handles(tr), loc="lower center", ncol=3, fontsize=7, frameon=False,
                        bbox_to_anchor=(0.5, 0.0))
        ax.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def update(self, k: int) -> None:
        tr, c = self.tr, self.tr.config
        r, t = tr.robots[k], tr.targets[k]
        mode_colours = np.where(r[:, 2] == Mode.TRACK, TRACK_COLOUR, SEARCH_COLOUR)
        self.discs.set_paths([Circle((x, y), c.world.sensor_range) for x, y in r[:, :2]])
        self.discs.set_facecolors(colors.to_rgba_array(mode_colours, alpha=self.disc_alpha))
        self.discs.set_edgecolors(colors.to_rgba_array(mode_colours, alpha=0.8))
        self.robots.set_offsets(r[:, :2])
        self.robots.set_facecolors(mode_colours)
        k0 = max(0, k - self.trail)
        self.trails.set_segments(list(tr.robots[k0:k + 1, :, :2].transpose(1, 0, 2)))
        self.trails.set_color(mode_colours)
        present = t[:, 2] != Where.OUTSIDE
        self.inside.set_offsets(t[t[:, 2] == Where.INSIDE, :2].reshape(-1, 2))
        self.leaving.set_offsets(t[t[:, 2] == Where.EXITING, :2].reshape(-1, 2))
        d2 = ((t[present, None, :2] - r[None, :, :2]) ** 2).sum(axis=2)
        seen = int((d2 <= c.world.sensor_range ** 2).any(axis=1).sum())
        step = k * tr.every
        self.title = f"step {step:,} ({step * c.world.dt:,.0f} s)   {seen} of {int(present.sum())} targets in view"
        if self.heat is not None:
            self.heat.set_array(tr.memory[k])

    def image(self) -> Image.Image:
        """The frame `update` set, as an RGB image of its own. Pillow drops the canvas's alpha
        itself: copying the strided RGB view of it was a third of a frame's cost."""
        self.canvas.restore_region(self.background)
        self.fig.draw_artist(self.ax)
        canvas = self.canvas.buffer_rgba()
        h, w = canvas.shape[:2]
        frame = Image.frombuffer("RGBA", (w, h), canvas, "raw", "RGBA", 0, 1).convert("RGB")
        ImageDraw.Draw(frame).text(self._title_at, self.title, fill=self._ink, font=self._font, anchor="ms")
        return frame

    def rgb(self) -> np.ndarray:
        return np.asarray(self.image())


def _swatch(width: int, band: int = 40) -> np.ndarray:
    """Bands of the scene's solid colours and a band of the memory colour ramp, `width` wide."""
    rows = [np.broadcast_to(colors.to_rgb(k), (band, width, 3)) for k in KEY_COLOURS]
    ramp = matplotlib.colormaps[MEMORY_CMAP](np.linspace(0, 1, width))[:, :3]
    rows.append(np.broadcast_to(ramp, (band, width, 3)))
    return (255 * np.concatenate(rows)).round().astype(np.uint8)


def _frame(scene: Scene, palette: Image.Image, k: int) -> Tuple[Image.Image, Image.Image]:
    """Frame k as RGB and as the GIF stores it (the palette's colours, no dithering)."""
    scene.update(k)
    rgb = scene.image()
    return rgb, rgb.quantize(palette=palette, dither=Image.Dither.NONE)


def _in_two(scene: Scene, palette: Image.Image, n: int) -> List[Image.Image]:
    """The GIF's n frames, the second half drawn by a forked copy of this process. A frame is a
    function of its index alone (every moving artist is set from the trajectory), so the copies
    draw the same pixels one process would."""
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    half = n // 2
    first = os.getpid()

    def second_half() -> None:
        forking.die_with(first)  # it would wait forever to hand its frames over to a killed first half
        try:
            send.send([_frame(scene, palette, k)[1] for k in range(half, n)])
        except BaseException as e:  # said to the first half, which raises it
            send.send(e)

    helper = ctx.Process(target=second_half, daemon=True)
    helper.start()
    try:
        frames = [_frame(scene, palette, k)[1] for k in range(half)]
        rest = receive.recv()
    finally:
        helper.terminate()  # done by now, unless this half failed
        helper.join()
    if isinstance(rest, BaseException):
        raise rest
    return frames + rest


def save(tr: Trajectory, gif: Path, fps: int = 20, trail_s: float = 10.0, mp4: bool = True,
         split: bool = True) -> List[Path]:
    """Write the GIF (and the MP4 beside it when ffmpeg exists); returns the files written. With
    `split`, a forked copy of this process draws half the GIF's frames (`_in_two`): for a caller
    that leaves a core free, not one that has the cores busy with other work.

    GIF frames share one palette, taken from a few frames spread over the episode plus solid
    swatches of the key colours and the heatmap's colour ramp (small legend markers would
    otherwise lose their colour), so colours stay fixed and Pillow stores only what changed. The MP4 gets the same
    RGB frames through a pipe (matplotlib's movie writers would redraw without the blitted axes).
    """
    gif = Path(gif)
    gif.parent.mkdir(parents=True, exist_ok=True)
    scene = Scene(tr, trail_s)
    n = tr.robots.shape[0]
    samples = []
    for k in np.linspace(0, n - 1, min(n, 8)).astype(int):
        scene.update(k)
        samples.append(scene.rgb())  # a frame of its own, not a view of the canvas
    h, w = samples[0].shape[:2]
    # Every other row and column of them: a quarter of the median cut's work, no farther from the frames.
    palette = Image.fromarray(np.ascontiguousarray(np.concatenate(samples + [_swatch(w)])[::2, ::2])).quantize(
        colors=255, method=Image.Quantize.MEDIANCUT)
    ffmpeg = shutil.which("ffmpeg") if mp4 else None
    movie = None
    if ffmpeg:
        movie = subprocess.Popen(
            [ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
             "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264",
             "-pix_fmt", "yuv420p", str(gif.with_suffix(".mp4"))], stdin=subprocess.PIPE)
    if movie is not None:  # the movie takes the RGB frames in order, through one pipe
        frames = []
        for k in range(n):
            rgb, frame = _frame(scene, palette, k)
            frames.append(frame)
            movie.stdin.write(rgb.tobytes())
    elif split:
        frames = _in_two(scene, palette, n)
    else:
        frames = [_frame(scene, palette, k)[1] for k in range(n)]
    tmp = gif.with_name(f".{gif.name}.tmp")
    frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    tmp.replace(gif)
    written = [gif]
    if movie is not None:
        movie.stdin.close()
        if movie.wait() != 0:
            raise RuntimeError(f"ffmpeg failed writing {gif.with_suffix('.mp4')}")
        written.append(gif.with_suffix(".mp4"))
    return written


def _label(overrides: Sequence[str]) -> str:
    return ",".join(o.replace("/", "_") for o in overrides) or "default"


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.animate", description=__doc__.split("\n\n")[0])
    ap.add_argument("overrides", nargs="*", help="Hydra overrides; every=K samples one frame per K steps")
    ap.add_argument("--job-dir", type=Path, help="animate the first episode of this job directory")
    ap.add_argument("--out", type=Path, help="GIF path (default: <outputs>/figures/episode_<name>_<label>.gif)")
    ap.add_argument("--fps", type=int, default=20)
    ap.add_argument("--trail", type=float, default=10.0, help="seconds of trail behind each robot")
    ap.add_argument("--no-mp4", action="store_true", help="GIF only, even when ffmpeg exists")
    a = ap.parse_args(argv)
    every = None
    overrides = []
    for o in a.overrides:
        if o.lstrip("+~").startswith("hydra"):  # no Hydra job runs here: its settings would go nowhere
            ap.exit(2, f"{ap.prog}: {o}: animate runs no Hydra job, so hydra settings do nothing; --out PATH "
                    "says where the GIF goes\n")
        if o.startswith("every="):
            every = int(o.split("=", 1)[1])
        else:
            overrides.append(o)
    t0 = time.perf_counter()
    if a.job_dir is not None:
        if overrides:
            ap.error("--job-dir takes no overrides except every=K")
        tr, label = trajectory.from_job(a.job_dir, every), a.job_dir.name
    else:
        try:
            tr, label = trajectory.from_overrides(overrides, every), _label(overrides)
        except (ConfigError, HydraException) as e:
            ap.exit(2, f"{ap.prog}: {compose.error_message(e)}\n")
    t1 = time.perf_counter()
    out = a.out or records.outputs_root() / "figures" / f"episode_{tr.config.name}_{label}.gif"
    written = save(tr, out, a.fps, a.trail, mp4=not a.no_mp4)
    t2 = time.perf_counter()
    for p in written:
        print(f"{p}  {p.stat().st_size / 1e6:.2f} MB")
    print(f"{tr.robots.shape[0]} frames (every {tr.every} of {tr.config.steps} steps): "
          f"episode {t1 - t0:.1f} s, rendering {t2 - t1:.1f} s")
