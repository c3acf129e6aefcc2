"""The outputs tree: `<outputs>/<experiment>/.../<job dir>`, walked the same way by every reader.

A job directory is any directory holding `.hydra/config.yaml`; whether it is complete is
`records.check`'s call. Dot directories and the figures stage's own folder are never jobs. The walk
stays inside the outputs root: an experiment folder may be a link to another place under it, no
link below an experiment folder is followed.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path
from typing import Iterable, List, Optional, Tuple

import yaml
from omegaconf import OmegaConf

from . import records

FIGURES_DIR = "figures"  # the figures stage's own folder under outputs/, never scanned
NAME_MAX = 255  # bytes in one file name (ext4, XFS, APFS, tmpfs...)
_PREFIX_BYTES = 200  # of a shortened job dir name; the rest is "__" and the hash


class OutsideOutputsWarning(UserWarning):
    """A link under outputs/ leads out of it and was not followed; the message names it."""


def job_dir_name(override_dirname: str) -> str:
    """A job's folder name: its overrides (`key=value,...`, "default" when none). Past NAME_MAX
    (a long `world.obstacles` list, say) the folder could not be made: then a readable prefix
    plus a hash of the whole, so the same overrides always name the same folder and resume
    finds it."""
    name = override_dirname or "default"
    raw = name.encode()
    if len(raw) <= NAME_MAX:
        return name
    prefix = raw[:_PREFIX_BYTES].decode(errors="ignore")  # never half a character
    return f"{prefix}__{hashlib.sha256(raw).hexdigest()[:16]}"


def experiment_dirs(outputs: Path, wanted: Optional[Iterable[str]] = None) -> List[Path]:
    """The experiment folders directly under `outputs` (optionally only those named `wanted`).
    A link leading out of `outputs` (say to /, which would be walked whole) is skipped with an
    OutsideOutputsWarning."""
    outputs = Path(outputs)
    wanted = None if wanted is None else set(wanted)
    if not outputs.is_dir():
        return []
    root = outputs.resolve()
    found = []
    for d in sorted(outputs.iterdir()):
        if (not d.is_dir() or d.name.startswith(".") or d.name == FIGURES_DIR
                or (wanted is not None and d.name not in wanted)):
            continue
        if d.is_symlink() and root not in d.resolve().parents:
            warnings.warn(f"skipped {d.name}: a symbolic link to {d.resolve()}, outside {root}: not followed",
                          OutsideOutputsWarning, stacklevel=2)
            continue
        found.append(d)
    return found


def job_dirs(top: Path) -> Tuple[List[Path], List[Path]]:
    """Job directories under `top`, and the directories directly under it holding no job at all
    (foreign). Links below `top` are not followed (they may lead anywhere, or back up)."""
    top = Path(top)
    jobs: List[Path] = []
    for dirpath, dirnames, _ in os.walk(top, followlinks=False):
        if (Path(dirpath) / ".hydra" / "config.yaml").is_file():
            jobs.append(Path(dirpath))
            dirnames[:] = []  # a job's own subfolders are its business
        else:
            dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
    if not jobs:
        return [], [top]
    children = [d for d in top.iterdir() if d.is_dir() and not d.name.startswith(".")]
    foreign = [d for d in children if not any(j == d or d in j.parents for j in jobs)]
    return sorted(jobs), sorted(foreign)


def complete_jobs(exp_dir: Path, select: str = "") -> List[records.Job]:
    """Every complete job under `exp_dir` whose config matches `select` ("key=value key=value",
    e.g. "episodes=4 steps=3000"), most work first."""
    want = [kv.split("=", 1) for kv in select.split()]
    out = []
    for job_dir in job_dirs(exp_dir)[0]:
        status = records.check(job_dir)
        if not status.complete:
            continue
        plain = OmegaConf.create(records.config_dict(status.job.config))
        if all(OmegaConf.select(plain, k) == yaml.safe_load(v) for k, v in want):
            out.append(status.job)
    return sorted(out, key=lambda j: -j.config.episodes * j.config.steps)
