"""One museum frame: arena, doors, preferred area, robots with sensor discs coloured by mode,
targets, short trails and, for memory search, the team memory G as a heatmap underneath. The
animation's GIF frames (report/animate.py) and the environment's `render()` (env/render.py) are
both this scene."""

from __future__ import annotations

from typing import List, Optional

import matplotlib
import numpy as np
from matplotlib import colors, font_manager
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle
from PIL import Image, ImageDraw, ImageFont

from ..config.schema import MuseumConfig, TargetKind
from ..model.params import Mode, Where

SEARCH_COLOUR, TRACK_COLOUR = "#e66101", "#2166ac"
DOOR_COLOUR, PREFERRED_COLOUR = "#8c510a", "#c51b7d"
MEMORY_CMAP = "PRGn"  # G < 0: seen empty lately, G > 0: targets found there
# The scene's solid colours, each held exactly by the GIF's palette (report/animate.py `_swatch`).
KEY_COLOURS = (SEARCH_COLOUR, TRACK_COLOUR, "black", "white", DOOR_COLOUR, PREFERRED_COLOUR, "0.4", "0.6")


def memory_norm(values: np.ndarray, symmetric: bool = False) -> colors.Normalize:
    """Diverging around 0 (never seen/neutral) with robust limits, fixed for the whole episode.
    Each side spans its own limit (both sides' cells readable in an animation), or with
    `symmetric` both the larger one: one colour, one value on either side, as a still compares them."""
    lo = min(float(np.percentile(values, 1)), -1e-6)
    hi = max(float(np.percentile(values, 99)), 1e-6)
    if symmetric:
        return colors.Normalize(vmin=-max(-lo, hi), vmax=max(-lo, hi))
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


def legend_handles(c: MuseumConfig) -> List:
    h = [Line2D([], [], marker="o", ls="", color=SEARCH_COLOUR, label="robot searching"),
         Line2D([], [], marker="o", ls="", color=TRACK_COLOUR, label="robot tracking"),
         Line2D([], [], marker=".", ls="", color="black", label="target")]
    if c.targets.kind is TargetKind.doors:
        h.append(Line2D([], [], marker="x", ls="", color="0.4", label="target leaving"))
    return h + arena_handles(c)


def arena_handles(c: MuseumConfig) -> List:
    """Legend entries of what `draw_arena` marks: doors and the preferred area, where drawn."""
    h = []
    if c.targets.kind is TargetKind.doors:
        h.append(Line2D([], [], color=DOOR_COLOUR, lw=4, label="door"))
    if c.targets.kind is TargetKind.doors or c.targets.preference > 0:
        h.append(Line2D([], [], color=PREFERRED_COLOUR, ls="--", label="preferred area"))
    return h


class MuseumScene:
    """The artists of one frame of a museum of config `c` seen every `every` steps, updated in
    place; `memory` is the team memory's colour scale (None: no heatmap). The arena axes are
    blitted over a background (colour bar, legend) drawn once, which is most of the drawing cost.
    Two choices keep a frame at a third of its plain cost: the memory is a mesh of flat cells, not
    an image resampled to the axes' pixels (the same cells, coloured alike); the title, a new
    string every frame, is drawn by Pillow in Matplotlib's font (Matplotlib renders and blends each
    glyph on its own)."""

    def __init__(self, c: MuseumConfig, every: int, memory: Optional[colors.Normalize], trail_s: float,
                 size_px: int = 480, dpi: int = 80):
        self.config = c
        self.trail = max(1, round(trail_s / (c.world.dt * every)))  # frames
        self.fig = Figure(figsize=(size_px / dpi, size_px / dpi * 1.15), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        bottom = 0.17 if memory is not None else 0.09
        self.ax = ax = self.fig.add_axes((0.02, bottom, 0.96, 0.96 - bottom))
        g, L = c.world.grid, c.world.size
        self.heat = self.colorbar = None
        if memory is not None:
            edges = np.linspace(0.0, L, g + 1)
            self.heat = ax.pcolormesh(edges, edges, np.zeros((g, g)), cmap=MEMORY_CMAP, norm=memory, zorder=0,
                                      antialiased=False)
            self._add_colorbar()
        draw_arena(ax, c)
        R = c.world.robots
        # Filled discs over the heatmap would mix into colours the GIF palette cannot hold.
        self.disc_alpha = 0.0 if memory is not None else 0.12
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
        self.fig.legend(handles=legend_handles(c), loc="lower center", ncol=3, fontsize=7, frameon=False,
                        bbox_to_anchor=(0.5, 0.0))
        ax.set_animated(True)
        self._draw_background()

    def _add_colorbar(self) -> None:
        self.colorbar = memory_colorbar(self.fig, self.heat, cax=self.fig.add_axes((0.2, 0.125, 0.6, 0.02)),
                                        orientation="horizontal")
        self.colorbar.set_label("team memory G (Eq. 1)", fontsize=8, labelpad=1)

    def _draw_background(self) -> None:
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def rescale(self, memory: colors.Normalize) -> None:
        """The memory coloured by a new scale from now on, its colour bar redrawn (a frame's cost
        several times over: for a caller whose memory outgrows the scale it started with)."""
        self.colorbar.remove()
        self.heat.set_norm(memory)
        self._add_colorbar()
        self._draw_background()

    def show(self, step: int, robots: np.ndarray, targets: np.ndarray, memory: Optional[np.ndarray] = None) -> None:
        """The museum at `step`: `robots` (frames, R, 3) the robots' (x, y, mode) over the trail,
        now last; `targets` (T, 3) their (x, y, state) now; `memory` (C,) the team memory G now."""
        c = self.config
        r, t = robots[-1], targets
        mode_colours = np.where(r[:, 2] == Mode.TRACK, TRACK_COLOUR, SEARCH_COLOUR)
        self.discs.set_paths([Circle((x, y), c.world.sensor_range) for x, y in r[:, :2]])
        self.discs.set_facecolors(colors.to_rgba_array(mode_colours, alpha=self.disc_alpha))
        self.discs.set_edgecolors(colors.to_rgba_array(mode_colours, alpha=0.8))
        self.robots.set_offsets(r[:, :2])
        self.robots.set_facecolors(mode_colours)
        self.trails.set_segments(list(robots[:, :, :2].transpose(1, 0, 2)))
        self.trails.set_color(mode_colours)
        present = t[:, 2] != Where.OUTSIDE
        self.inside.set_offsets(t[t[:, 2] == Where.INSIDE, :2].reshape(-1, 2))
        self.leaving.set_offsets(t[t[:, 2] == Where.EXITING, :2].reshape(-1, 2))
        d2 = ((t[present, None, :2] - r[None, :, :2]) ** 2).sum(axis=2)
        seen = int((d2 <= c.world.sensor_range ** 2).any(axis=1).sum())
        self.title = f"step {step:,} ({step * c.world.dt:,.0f} s)   {seen} of {int(present.sum())} targets in view"
        if self.heat is not None:
            self.heat.set_array(memory)

    def image(self) -> Image.Image:
        """The frame `show` set, as an RGB image of its own. Pillow drops the canvas's alpha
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
