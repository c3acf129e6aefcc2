"""Records on disk: one job directory per setting, written so a kill never leaves a result that
looks complete.

A job directory holds Hydra's `.hydra/config.yaml`, `episodes.csv` (one row per episode),
`arrays.npz` (per-grid visits and memory; plain arrays, never pickles) and `metrics.json`
(summary + provenance + config hash). `metrics.json` is written last; every file goes through a
temp file and an atomic rename. Whether a directory holds a complete result is decided here
only (`check`, `read_job`), for every reader: resume, aggregation, pictures, the sweep summary.
The process running a job holds its `.lock` (`lock`); a folder holding another config's complete
results is not taken over (`claim`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import fcntl
import hashlib
import io
import json
import math
import os
import platform
import secrets
import stat
import time
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, Callable, Dict, Iterator, Optional, Tuple

import numpy as np
import yaml

from ..config.schema import MuseumConfig, Reuse
from ..config.validate import ConfigError, exact, memory_bytes, to_schema
from . import identity

if TYPE_CHECKING:
    import pandas as pd

# Bump when the model's numbers change for the same config, so old results are not resumed.
MODEL_VERSION = "1"
EPISODES_FILE, ARRAYS_FILE, SUMMARY_FILE = "episodes.csv", "arrays.npz", "metrics.json"
RESULT_FILES = (SUMMARY_FILE, EPISODES_FILE, ARRAYS_FILE)  # the order they are cleared in
LOCK_FILE = ".lock"  # held by the process running the job
# where and how to run, not what is simulated
_NOT_HASHED = ("force", "reuse", "dry_run", "progress", "max_memory_gb", "name")
_NOT_HASHED_METRICS = ("headline",)  # what a job prints (and a sweeper optimises), not what it records
# Reading limits: a file under outputs/ is data anyone may have put there (a sparse 10 GB file
# reads as zeros). The config and the summary do not grow with the job; the tables do (`_read_episodes`).
CONFIG_MAX_BYTES, SUMMARY_MAX_BYTES = 16 << 20, 1 << 20
_SLACK_BYTES = 1 << 20


def outputs_root() -> Path:
    """Where results go: $MUSEUM_LAB_OUTPUTS, else the project's top-level outputs/."""
    return Path(os.environ.get("MUSEUM_LAB_OUTPUTS") or Path(__file__).resolve().parents[2] / "outputs")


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


def config_from_dict(d: Dict[str, Any]) -> MuseumConfig:
    """The config `config_dict` made `d` from, rebuilt as it was (enums from their names). No
    value checks: `d` is this package's own record of a config validated at the boundary. Raises
    ValueError when `d` is not one (edited, or of another schema)."""
    c = exact(d)
    if c is None:
        raise ValueError("not the record of a museum_lab config")
    return c


def config_hash(c: MuseumConfig) -> str:
    d = {k: v for k, v in config_dict(c).items() if k not in _NOT_HASHED}
    d["metrics"] = {k: v for k, v in d["metrics"].items() if k not in _NOT_HASHED_METRICS}
    blob = json.dumps({"model": MODEL_VERSION, "config": d}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def job_key(c: MuseumConfig) -> str:
    """The config hash and the code fingerprint (jobs/identity.py) as one: what a job's kept
    episodes are filed under, so that no code takes up another code's episodes."""
    return hashlib.sha256(f"{config_hash(c)}:{identity.fingerprint(c)}".encode()).hexdigest()[:16]


def atomic_write(path: Path, write: Callable[[str], None]) -> None:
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


def provenance(c: MuseumConfig, wall_s: float, cpu_s: Optional[float] = None) -> Dict[str, Any]:
    from .. import __version__

    return {
        "museum_lab": __version__,
        "model_version": MODEL_VERSION,
        "code": identity.code(c),
        **identity.git(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": identity.installed("numba"),
        "hydra": identity.installed("hydra-core"),
        "seed": c.seed,
        "episodes": [c.episode_offset, c.episode_offset + c.episodes],
        "wall_s": round(wall_s, 3),
        **({} if cpu_s is None else {"cpu_s": round(cpu_s, 3)}),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "host": platform.node(),
    }


def write_job(job_dir: Path, c: MuseumConfig, episodes: "pd.DataFrame", summary: Dict[str, Any],
              arrays: Dict[str, np.ndarray], wall_s: float, cpu_s: Optional[float] = None) -> None:
    job_dir = Path(job_dir)
    atomic_write(job_dir / EPISODES_FILE, lambda p: episodes.to_csv(p, index=False))
    atomic_write(job_dir / ARRAYS_FILE, lambda p: np.savez_compressed(open(p, "wb"), **arrays))
    record = {"complete": True, "config_hash": config_hash(c), "n_episodes": len(episodes),
              "summary": summary, "provenance": provenance(c, wall_s, cpu_s)}
    atomic_write(job_dir / SUMMARY_FILE, lambda p: Path(p).write_text(json.dumps(record, indent=1)))


class _NoAliasLoader(yaml.SafeLoader):
    """The safe loader, refusing aliases: a few hundred bytes of nested `&a [*a, *a, ...]` (the
    "billion laughs") expand to billions of nodes in whoever walks the result. Hydra never writes
    aliases."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, f"alias *{event.anchor} refused", event.start_mark)
        return super().compose_node(parent, index)


_FAST_LOADER = getattr(yaml, "CSafeLoader", None)


def read_config(job_dir: Path) -> MuseumConfig:
    """The job's validated config from Hydra's `.hydra/config.yaml`, read with a safe YAML loader
    that refuses aliases. Raises OSError/yaml.YAMLError when unreadable, NotComplete when it is
    not a plain file of the job or too large to be one, ConfigError when it is not a museum_lab config."""
    with _open(Path(job_dir), ".hydra/config.yaml", CONFIG_MAX_BYTES) as f:
        text = f.read(CONFIG_MAX_BYTES).decode()
    # A text without `*` holds no alias: then libyaml's safe loader (~20x faster), when installed.
    loader = (_NoAliasLoader if "*" in text or _FAST_LOADER is None else _FAST_LOADER)(text)
    try:
        raw = loader.get_single_data()
    finally:
        loader.dispose()
    if not isinstance(raw, dict):
        raise ConfigError("config: not a museum_lab config (not a mapping)")
    return to_schema(raw)


def _open(job_dir: Path, name: str, limit: int) -> BinaryIO:
    """Open the job's own file `name` for reading, if it can be one: a plain file of at most
    `limit` bytes, reached without leaving the job folder. A link (to /, to /dev/zero, to another
    user's files), a FIFO or a device is refused, so is a file larger than any job of this config
    writes. Raises OSError when it cannot be opened, NotComplete saying why it was refused."""
    path = job_dir / name
    if os.path.realpath(path) != os.path.join(os.path.realpath(job_dir), name):
        raise NotComplete(f"{name} is a symbolic link out of the job folder: not followed")
    f = os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK), "rb")  # O_NONBLOCK: a FIFO does not hang the open
    st = os.fstat(f.fileno())
    if stat.S_ISREG(st.st_mode) and st.st_size <= limit:
        return f
    f.close()
    if not stat.S_ISREG(st.st_mode):
        raise NotComplete(f"{name} is not a regular file: not read")
    raise NotComplete(f"{name} is {st.st_size} bytes, more than the {limit} a job of its config writes: not read")


class NotComplete(Exception):
    """A job directory holds no result to trust; the message says why."""


class OtherCode(NotComplete):
    """A complete result of the config, computed by other code; the message says what differs."""


@dataclasses.dataclass(frozen=True)
class Job:
    dir: Path
    config: MuseumConfig
    record: Dict[str, Any]  # metrics.json: summary, n_episodes, config_hash, provenance
    episodes: "pd.DataFrame"  # episodes.csv as written (seed as text), checked against the record


@dataclasses.dataclass(frozen=True)
class Status:
    complete: bool
    reason: str = ""  # why not, when not
    job: Optional[Job] = None  # when complete
    other_code: bool = False  # not complete only because other code computed it


def check(job_dir: Path, c: Optional[MuseumConfig] = None) -> Status:
    """The one verdict on a job directory, asked by resume, aggregation, pictures and the sweep
    summary alike: see `read_job`."""
    try:
        return Status(True, job=read_job(job_dir, c))
    except NotComplete as e:
        return Status(False, str(e), other_code=isinstance(e, OtherCode))


def says_complete(job_dir: Path, c: MuseumConfig) -> bool:
    """Whether the job's metrics.json says complete for `c`: a tenth of `check`'s cost (no table
    read), for a guess that `check` confirms later, as resume does under the job's lock."""
    try:
        _read_record(Path(job_dir), c, c.reuse is Reuse.same_code)
        return True
    except NotComplete:
        return False


def read_job(job_dir: Path, c: Optional[MuseumConfig] = None) -> Job:
    """The job's config, summary and episode table, each checked against the others; raises
    NotComplete saying why not. Complete = metrics.json (written last) says complete for the hash
    of `c`, episodes.csv holds exactly the rows and values it summarises, arrays.npz is there.

    `c` is the config the directory should hold: resume passes the command's, and then the result
    must also come from this code (jobs/identity.py) unless `c.reuse` is any; by default it is the
    one stored in `.hydra/config.yaml`, computed by whatever code its record names (the report's
    readers say which).
    """
    job_dir = Path(job_dir)
    this_code = c is not None and c.reuse is Reuse.same_code
    c = _stored_config(job_dir) if c is None else c
    record = _read_record(job_dir, c, this_code)
    episodes = _read_episodes(job_dir, c, record)
    _check_arrays(job_dir, c)
    return Job(job_dir, c, record, episodes)


def _stored_config(job_dir: Path) -> MuseumConfig:
    try:
        return read_config(job_dir)
    except NotComplete:
        raise
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        why = getattr(e, "problem", None) or type(e).__name__  # a YAML error's problem, without its marks
        raise NotComplete(f"unreadable .hydra/config.yaml ({why})") from None
    except Exception as e:  # whatever a foreign or edited file makes validation raise: never crash a reader
        raise NotComplete(f"foreign directory: .hydra/config.yaml is not a museum_lab config ({e})") from None


def _read_record(job_dir: Path, c: MuseumConfig, this_code: bool) -> Dict[str, Any]:
    path = job_dir / SUMMARY_FILE
    if not path.exists():
        raise NotComplete(f"no {SUMMARY_FILE} (still running, killed or failed)")
    try:
        with _open(job_dir, SUMMARY_FILE, SUMMARY_MAX_BYTES) as f:
            record = json.loads(f.read(SUMMARY_MAX_BYTES))
    except (OSError, UnicodeDecodeError, ValueError):
        raise NotComplete(f"corrupted {SUMMARY_FILE} (not valid JSON)") from None
    if not isinstance(record, dict) or record.get("complete") is not True:
        raise NotComplete(f"{SUMMARY_FILE} does not say complete=true")
    expected = config_hash(c)
    if record.get("config_hash") != expected:
        raise NotComplete(f"stale results: {SUMMARY_FILE} has config_hash {record.get('config_hash')!r}, "
                          f"the config (and model version) now hash to {expected!r}")
    summary = record.get("summary")
    if (not isinstance(summary, dict) or not all(isinstance(s, dict) for s in summary.values())
            or not isinstance(record.get("n_episodes"), int)):
        raise NotComplete(f"corrupted {SUMMARY_FILE} (no summary or n_episodes)")
    if this_code:
        provenance = record.get("provenance")
        recorded = provenance.get("code") if isinstance(provenance, dict) else None
        current = identity.code(c)
        if not isinstance(recorded, dict) or recorded.get("fingerprint") != current["fingerprint"]:
            raise OtherCode(f"computed by other code ({identity.changes(recorded, current)})")
    return record


def recorded_identity(job_dir: Path) -> Optional[Tuple[str, str]]:
    """The config hash and code fingerprint a metrics.json that says complete names, read as
    `check` reads it (a link out of the job, a FIFO, an oversized file refused); None without one.
    A hint only: `check` tells whether the results are complete."""
    try:
        with _open(Path(job_dir), SUMMARY_FILE, SUMMARY_MAX_BYTES) as f:
            record = json.loads(f.read(SUMMARY_MAX_BYTES))
        if record.get("complete") is True:
            return record["config_hash"], record["provenance"]["code"]["fingerprint"]
    except (OSError, NotComplete, UnicodeDecodeError, ValueError, AttributeError, KeyError, TypeError):
        pass
    return None


def _same(a: float, b: Any) -> bool:
    if not isinstance(b, (int, float)):
        return False
    return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _read_episodes(job_dir: Path, c: MuseumConfig, record: Dict[str, Any]) -> "pd.DataFrame":
    import pandas as pd  # only here: keeps the start-up of a config check light

    # Each cell is a number pandas writes in at most 24 characters, or a 20-digit seed.
    limit = (c.episodes + 1) * (2 + len(c.metrics.record)) * 32 + _SLACK_BYTES
    try:
        with _open(job_dir, EPISODES_FILE, limit) as f:
            data = f.read(limit)
        # The writer ends every row with a newline: without one, the last row lost its tail,
        # maybe only digits that still parse (and average) to nearly the same numbers.
        if not data.endswith(b"\n"):
            raise NotComplete(f"{EPISODES_FILE} is cut off (its last line has no newline)")
        df = pd.read_csv(io.BytesIO(data), dtype={"seed": str})
    except (OSError, UnicodeDecodeError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        raise NotComplete(f"missing or corrupted {EPISODES_FILE}") from None
    n = record["n_episodes"]
    if not len(df) == n == c.episodes:
        raise NotComplete(f"row count mismatch: {EPISODES_FILE} has {len(df)} rows, "
                          f"{SUMMARY_FILE} says {n}, the config says episodes={c.episodes}")
    summary = record["summary"]
    missing = [col for col in ["episode", "seed", *summary] if col not in df.columns]
    if missing:
        raise NotComplete(f"{EPISODES_FILE} lacks columns {missing}")
    episodes = pd.to_numeric(df["episode"], errors="coerce")
    if not np.array_equal(episodes.to_numpy(), np.arange(c.episode_offset, c.episode_offset + n)):
        raise NotComplete(f"{EPISODES_FILE} episode column is not {c.episode_offset}..{c.episode_offset + n - 1}")
    # An edited value, or a row cut so that fields went missing (NaN), still parses: check the
    # values against the summary that was computed from them before they were written.
    dtypes = df.dtypes
    for m in summary:
        if not pd.api.types.is_numeric_dtype(dtypes[m]):  # a text cell in a column of numbers: NaN (checked below)
            df[m] = pd.to_numeric(df[m], errors="coerce")
    values = df[list(summary)].to_numpy(dtype=float)
    for v, (m, s) in zip(values.T, summary.items()):
        v = v[np.isfinite(v)]
        mean = float(v.mean()) if v.size else math.nan
        if v.size != s.get("n") or not _same(mean, s.get("mean")):
            raise NotComplete(f"{EPISODES_FILE} disagrees with {SUMMARY_FILE} on {m!r} (truncated or edited)")
    return df


def _check_arrays(job_dir: Path, c: MuseumConfig) -> None:
    """Reads only the zip directory at the file's end (a cut file has none), never the arrays
    themselves: the tables never need them, pictures do. The file, and what its directory says
    the arrays unpack to, are bounded by what the job holds in memory (`memory_bytes`, which
    counts them at least once), so a zip bomb is not handed to the pictures either."""
    limit = sum(memory_bytes(c).values()) + _SLACK_BYTES
    try:
        with _open(job_dir, ARRAYS_FILE, limit) as f, zipfile.ZipFile(f) as z:
            names = set(z.namelist())
            unpacked = sum(i.file_size for i in z.infolist())
    except (OSError, zipfile.BadZipFile):
        raise NotComplete(f"missing or corrupted {ARRAYS_FILE}") from None
    if unpacked > limit:
        raise NotComplete(f"{ARRAYS_FILE} unpacks to {unpacked} bytes, more than the {limit} a job of its config "
                          "writes: not read")
    missing = [k for k in ("visits", "memory") if f"{k}.npy" not in names]
    if missing:
        raise NotComplete(f"{ARRAYS_FILE} lacks {missing}")


class FolderTaken(Exception):
    """Running would replace another config's complete results: `what` names the folder, the
    message adds the advice of a command line that takes overrides."""

    ADVICE = "pass force=true to replace them, or another name= to keep both"

    def __init__(self, what: str) -> None:
        super().__init__(f"{what}; {self.ADVICE}")
        self.what = what


def claim(job_dir: Path, c: MuseumConfig) -> None:
    """Raise FolderTaken when `job_dir` holds the complete results of a config other than `c`
    and `c` does not say force=true. One folder name can stand for several configs (two
    `+experiment=` under the same `name=`, edited defaults, another search path): running would
    silently replace the other's results. Hydra rewrites `.hydra/` as a job starts, so the app
    asks this before any job starts. Results of the same config under an older MODEL_VERSION
    are not protected: they are stale, and resume recomputes them. Another config's results are,
    whatever code computed them."""
    if c.force:
        return
    try:
        theirs = _stored_config(job_dir)
    except NotComplete:
        return  # no config there (a new job) or none of ours: no result of ours to lose
    theirs_hash, ours_hash = config_hash(theirs), config_hash(c)
    if theirs_hash != ours_hash and check(job_dir).complete:
        raise FolderTaken(f"{job_dir} holds the complete results of another config (config_hash {theirs_hash}, "
                          f"this command's is {ours_hash})")


@contextlib.contextmanager
def lock(job_dir: Path) -> Iterator[bool]:
    """Hold the job's lock file while the job is checked, run and written; yields False (and
    holds nothing) when another process holds it. An flock dies with its process, so a killed
    job never leaves a stale lock behind; the file itself stays."""
    Path(job_dir).mkdir(parents=True, exist_ok=True)
    fd = os.open(Path(job_dir) / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            mine = True
        except BlockingIOError:
            mine = False
        yield mine
    finally:
        os.close(fd)  # releases the lock


def has_results(job_dir: Path) -> bool:
    """Whether any result file is there, complete or not (a job never run has none)."""
    return any((Path(job_dir) / name).exists() for name in RESULT_FILES)


def clear_results(job_dir: Path) -> None:
    """Remove a previous (possibly partial) result before recomputing; summary first."""
    for name in RESULT_FILES:
        (Path(job_dir) / name).unlink(missing_ok=True)
