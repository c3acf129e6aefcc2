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
from matplotlib import colors
from hydra.errors import HydraException
from PIL import Image

from ..config import compose
from ..config.validate import ConfigError
from ..draw.scene import KEY_COLOURS, MEMORY_CMAP, MuseumScene, memory_norm
from ..jobs import forking, records
from . import trajectory
from .trajectory import Trajectory


class Scene(MuseumScene):
    """The scene of a trajectory's frames: frame k is the museum at step k * every, its memory
    coloured on one scale for the whole episode."""

    def __init__(self, tr: Trajectory, trail_s: float, size_px: int = 480, dpi: int = 80):
        super().__init__(tr.config, tr.every, memory_norm(tr.memory) if tr.has_memory else None, trail_s,
                         size_px, dpi)
        self.tr = tr

    def update(self, k: int) -> None:
        tr = self.tr
        self.show(k * tr.every, tr.robots[max(0, k - self.trail):k + 1], tr.targets[k], tr.memory[k])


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
