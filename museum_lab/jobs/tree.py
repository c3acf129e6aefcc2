"""The outputs tree: `<outputs>/<experiment>/.../<job dir>`, walked the same way by every reader.

A job directory is any directory holding `.hydra/config.yaml`; whether it is complete is
`records.check`'s call. Dot directories and the figures stage's own folders are never jobs. The walk
stays inside the outputs root: an experiment folder may be a link to another place under it, no
link below an experiment folder is followed.

What is made from the tree (the figures) can tell whether anything it was made from changed since
(`Made`): the tree's files, conf/ and the package's sources, the options.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import Any, Iterable, List, Optional, Sequence, Tuple

import yaml
from omegaconf import OmegaConf

from ..config.compose import CONF_DIR
from ..config.validate import FIGURES_DIR, QUICK_PREFIX
from . import records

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


def figures_dir(outputs: Path, episodes: Optional[int] = None, steps: Optional[int] = None) -> Path:
    """Where the figures of this scale go: outputs/figures at the experiments' own episodes and
    steps, a folder of its own for a quick run, so the two scales never mix."""
    quick = "".join(f"-{k}{v}" for k, v in (("e", episodes), ("s", steps)) if v is not None)
    return Path(outputs) / (f"{QUICK_PREFIX}{quick}" if quick else FIGURES_DIR)


def is_figures_dir(name: str) -> bool:
    """A figures folder of some scale (no experiment folder may be named so: config/validate.py)."""
    return name == FIGURES_DIR or name.startswith(QUICK_PREFIX)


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
        if (not d.is_dir() or d.name.startswith(".") or is_figures_dir(d.name)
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
        plain = OmegaConf.create(records.config_dict(status.job.config)) if want else None  # ~10 ms a job
        if all(OmegaConf.select(plain, k) == yaml.safe_load(v) for k, v in want):
            out.append(status.job)
    return sorted(out, key=lambda j: -j.config.episodes * j.config.steps)


STAMP_FILE = ".inputs.json"  # in a folder of things made from the tree: what they were made from
ROBUSTNESS_STEM = "robustness"  # the robustness map's files in FIGURES_DIR: robustness.{csv,md,png,pdf}
ROBUSTNESS_STAMP = ".robustness-inputs.json"  # its own stamp (Made), beside the figures' STAMP_FILE
EVALUATE_STEM = "evaluate"  # the evaluate experiment's table in FIGURES_DIR: evaluate{,_differences}.csv, .md
EVALUATE_STAMP = ".evaluate-inputs.json"  # its own stamp (Made)


def sources() -> List[Path]:
    """conf/ and the package's Python sources: what makes every config and every result."""
    package = Path(__file__).resolve().parent.parent
    return files_under(CONF_DIR) + sorted(package.rglob("*.py"))


def files_under(top: str) -> List[Path]:
    """Every file under `top`, sorted, through links to folders as Hydra reads them (a group folder
    may be one; `Path.rglob` does not enter it before Python 3.13); a folder reached again (a link
    back up) is not walked twice."""
    seen, found = set(), []
    for dirpath, dirnames, filenames in os.walk(top, followlinks=True):
        real = os.path.realpath(dirpath)
        if real in seen:
            dirnames[:] = []
            continue
        seen.add(real)
        found += [Path(dirpath, f) for f in filenames if os.path.isfile(os.path.join(dirpath, f))]
    return sorted(found)


def digest(files: Sequence[Path], *extra: Any) -> str:
    """The files' bytes (with their paths) and `extra` (JSON), as one hash."""
    h = hashlib.sha256(json.dumps(extra).encode())
    for path in files:
        h.update(f"\0{path}\0".encode())
        h.update(path.read_bytes())
    return h.hexdigest()


class Made:
    """A folder of things made from the outputs tree with these options, and whether what it holds
    is up to date: made since anything it was made from last changed. Its inputs are every file of
    the tree (name, size and modification time: results are replaced, never edited in place) as it
    was when this object was created, but the ones the folder itself made and other figures
    folders'; conf/ and the sources;
    the options. Locks, temp files, remembered plans and launcher logs (dot names) are no input,
    jobs' `.hydra/` configs are."""

    def __init__(self, outputs: Path, folder: Path, *options: Any, stamp: str = STAMP_FILE) -> None:
        self.folder, self._stamp = Path(folder), stamp  # one stamp per maker of things in the folder
        self._files = []
        root = os.path.abspath(outputs)
        for dirpath, dirnames, filenames in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") or d == ".hydra")
            if dirpath == root:  # another scale's figures are made from the tree too, not an input
                dirnames[:] = [d for d in dirnames if not is_figures_dir(d) or d == self.folder.name]
            for name in sorted(f for f in filenames if not f.startswith(".")):
                path = os.path.join(dirpath, name)
                try:
                    st = os.stat(path)
                except OSError:  # a dangling link, or a file removed meanwhile: the link itself
                    try:
                        st = os.lstat(path)
                    except OSError:
                        continue
                self._files.append((path, st.st_size, st.st_mtime_ns))
        self._rest = digest(sources(), options)

    def up_to_date(self) -> bool:
        stamped = _stamped(self.folder / self._stamp)
        written = stamped.get("written", {})
        try:
            unchanged = all([(st := os.stat(p)).st_size, st.st_mtime_ns] == mark for p, mark in written.items())
        except OSError:
            return False
        return unchanged and stamped.get("inputs") == self._inputs(written)

    def stamp(self, written: Iterable[Path]) -> None:
        """Record that the folder now holds `written`, made from the inputs. Best effort: what was
        made is written already, and without a stamp the next run only makes it again."""
        try:
            marks = {os.path.abspath(p): [(st := os.stat(p)).st_size, st.st_mtime_ns] for p in written}
            (self.folder / self._stamp).write_text(json.dumps({"inputs": self._inputs(marks), "written": marks}))
        except OSError:
            pass

    def _inputs(self, own: Iterable[str]) -> str:
        own = set(own)
        return hashlib.sha256(json.dumps([self._rest, [f for f in self._files if f[0] not in own]]).encode()
                              ).hexdigest()


def _stamped(stamp: Path) -> dict:
    try:
        stamped = json.loads(stamp.read_text())
        return stamped if isinstance(stamped, dict) and isinstance(stamped.get("written", {}), dict) else {}
    except (OSError, ValueError):
        return {}
