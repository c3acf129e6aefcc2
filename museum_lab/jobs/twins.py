"""Jobs computed once: a job whose job key (config hash and code fingerprint, `records.job_key`)
is that of another job's complete results takes them up instead of computing them again. Fig. 6's
sweep holds nine jobs of Fig. 3's (only `name` differs, and it is not hashed).

`Twins` knows the complete jobs under the outputs root by job key (read from each metrics.json
on first use, then confirmed in full by `records.check` before anything is shared) and the jobs
this command computes or plans to. The results are shared as hard links (copies where links
fail), so both folders read as complete and either survives deleting the other: result files are
only ever replaced (`records.atomic_write`) or removed, never edited in place.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Dict, Optional

from ..config.schema import MuseumConfig
from . import records, tree


def _key(config_hash: str, fingerprint: str) -> str:
    return f"{config_hash}:{fingerprint}"


class Twins:
    def __init__(self, outputs: Optional[Path]) -> None:
        self.outputs = outputs  # None: no complete job from before is known, only those planned
        self._complete: Optional[Dict[str, Path]] = None  # job key -> a job dir whose record says complete
        self.planned: Dict[str, Path] = {}  # job key -> the job dir this command computes it in

    def key(self, c: MuseumConfig) -> str:
        from . import identity

        return _key(records.config_hash(c), identity.fingerprint(c))

    def _index(self) -> Dict[str, Path]:
        if self._complete is None:
            self._complete = {}
            for exp_dir in tree.experiment_dirs(self.outputs) if self.outputs is not None else []:
                for job_dir in tree.job_dirs(exp_dir)[0]:
                    recorded = records.recorded_identity(job_dir)
                    if recorded is not None:
                        self._complete.setdefault(_key(*recorded), job_dir)
        return self._complete

    def complete(self, job_dir: Path, c: MuseumConfig) -> Optional[Path]:
        """Another folder holding the complete results of `c` computed by this code, if any."""
        twin = self._index().get(self.key(c))
        if twin is None or os.path.abspath(twin) == os.path.abspath(job_dir):
            return None
        return twin if records.check(twin, c).complete else None

    def name(self, job_dir: Path) -> str:
        """How a line names a job folder: relative to the outputs root's parent (`outputs/...`)."""
        try:
            return str(Path(job_dir).resolve().relative_to(Path(self.outputs).resolve().parent))
        except (ValueError, TypeError):  # outside it, or no outputs root known
            return str(job_dir)


def share(source: Path, job_dir: Path) -> None:
    """Give `job_dir` the result files of `source` (complete): each a hard link, or a copy where a
    link cannot be made (another file system, a file system without links), put in place by a
    rename; metrics.json, which says complete, last."""
    for name in (records.EPISODES_FILE, records.ARRAYS_FILE, records.SUMMARY_FILE):
        records.atomic_write(job_dir / name, lambda tmp, name=name: _link_or_copy(source / name, Path(tmp)))


def _link_or_copy(source: Path, tmp: Path) -> None:
    tmp.unlink()  # atomic_write made it empty; the link takes its name
    try:
        os.link(source, tmp)
    except OSError:
        shutil.copyfile(source, tmp)
