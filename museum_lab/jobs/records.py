"""Records on disk: one job directory per setting, written so a kill never leaves a result that
looks complete.

A job directory holds Hydra's `.hydra/config.yaml`, `episodes.csv` (one row per episode),
`arrays.npz` (per-grid visits and memory; plain arrays, never pickles) and `metrics.json`
(summary + provenance + config hash). `metrics.json` is written last; every file goes through a
temp file and an atomic rename, so a job is complete exactly when `metrics.json` exists and its
hash matches the config.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import os
import platform
import secrets
import subprocess
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Dict, Optional

import numpy as np

from ..config.schema import MuseumConfig
from ..config.validate import ConfigError, to_schema

if TYPE_CHECKING:
    import pandas as pd

# Bump when the model's numbers change for the same config, so old results are not resumed.
MODEL_VERSION = "1"
EPISODES_FILE, ARRAYS_FILE, SUMMARY_FILE = "episodes.csv", "arrays.npz", "metrics.json"
_NOT_HASHED = ("force", "progress", "name")  # where and how to run, not what is simulated


def outputs_root() -> Path:
    """Where results go: $MUSEUM_LAB_OUTPUTS, else the project's top-level outputs/."""
    return Path(os.environ.get("MUSEUM_LAB_OUTPUTS") or Path(__file__).resolve().parent.parent / "outputs")


def config_dict(c: MuseumConfig) -> Dict[str, Any]:
    def plain(v):
        if isinstance(v, enum.Enum):
            return v.name
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    return plain(dataclasses.asdict(c))


def config_hash(c: MuseumConfig) -> str:
    d = {k: v for k, v in config_dict(c).items() if k not in _NOT_HASHED}
    blob = json.dumps({"model": MODEL_VERSION, "config": d}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """Write via a temp file in the same directory, fsync, then rename over `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # Not tempfile.mkstemp: it creates mode 600 whatever the umask, and results are meant to be
    # shared like any other file the user writes; O_EXCL keeps the name unique.
    tmp = str(path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"))
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _git_commit() -> Optional[str]:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(c: MuseumConfig, wall_s: float) -> Dict[str, Any]:
    import hydra
    import numba

    from .. import __version__

    return {
        "museum_lab": __version__,
        "model_version": MODEL_VERSION,
        "git_commit": _git_commit(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "hydra": hydra.__version__,
        "seed": c.seed,
        "episodes": [c.episode_offset, c.episode_offset + c.episodes],
        "wall_s": round(wall_s, 3),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "host": platform.node(),
    }


def write_job(job_dir: Path, c: MuseumConfig, episodes: "pd.DataFrame", summary: Dict[str, Any],
              arrays: Dict[str, np.ndarray], wall_s: float) -> None:
    job_dir = Path(job_dir)
    _atomic_write(job_dir / EPISODES_FILE, lambda p: episodes.to_csv(p, index=False))
    _atomic_write(job_dir / ARRAYS_FILE, lambda p: np.savez_compressed(open(p, "wb"), **arrays))
    record = {"complete": True, "config_hash": config_hash(c), "n_episodes": len(episodes),
              "summary": summary, "provenance": provenance(c, wall_s)}
    _atomic_write(job_dir / SUMMARY_FILE, lambda p: Path(p).write_text(json.dumps(record, indent=1)))


def read_config(job_dir: Path) -> MuseumConfig:
    """The job's validated config from Hydra's `.hydra/config.yaml`, read with a safe YAML loader.
    Raises OSError/yaml.YAMLError when unreadable, ConfigError when it is not a museum_lab config."""
    import yaml

    raw = yaml.safe_load((Path(job_dir) / ".hydra" / "config.yaml").read_text())
    if not isinstance(raw, dict):
        raise ConfigError("config: not a museum_lab config (not a mapping)")
    return to_schema(raw)


def read_summary(job_dir: Path) -> Optional[Dict[str, Any]]:
    try:
        record = json.loads((Path(job_dir) / SUMMARY_FILE).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("complete") is True else None


def is_complete(job_dir: Path, c: MuseumConfig) -> bool:
    """Complete = summary written last, for this exact config, and its episode table readable."""
    record = read_summary(job_dir)
    if record is None or record.get("config_hash") != config_hash(c):
        return False
    import pandas as pd  # only here: keeps the start-up of a config check light

    try:
        return len(pd.read_csv(Path(job_dir) / EPISODES_FILE)) == record.get("n_episodes") == c.episodes
    except (OSError, ValueError, pd.errors.ParserError):
        return False


def clear_results(job_dir: Path) -> None:
    """Remove a previous (possibly partial) result before recomputing; summary first."""
    for name in (SUMMARY_FILE, EPISODES_FILE, ARRAYS_FILE):
        (Path(job_dir) / name).unlink(missing_ok=True)
