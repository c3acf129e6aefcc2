"""Aggregate job directories into two tidy tables: one row per job and one row per episode.

Scans `outputs/<experiment>/...` for job directories (`jobs.tree`: any directory holding
`.hydra/config.yaml`) instead of relying on Hydra's `on_multirun_end`, which never runs when a job
fails. Every directory that cannot be trusted is skipped with a `SkippedJobWarning` naming it and
saying why, in the words of `jobs.records.check`, the verdict resume acts on too: foreign
directories, unfinished or killed jobs, results whose hash no longer matches the config, and files
that are truncated or disagree with the summary written after them. Only safe loaders are used
(YAML `safe_load`, JSON, CSV); nothing is written inside the outputs folder.

`python -m museum_lab.aggregate --outputs outputs [--out jobs.csv]` (its command line: commands.py)
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Tuple

import pandas as pd

from ..jobs import identity, records, tree
from ..jobs.tree import FIGURES_DIR  # noqa: F401  (the paper-scale figures' folder, for the tables' readers)

JOB_COLUMNS = ["experiment", "job_dir", "config_hash", "n_episodes", "finished", "wall_s", "git_commit", "git_dirty",
               "code", "code_current"]


class SkippedJobWarning(UserWarning):
    """A directory under outputs/ was not aggregated; the message names it and says why."""


@dataclass
class Aggregate:
    jobs: pd.DataFrame  # one row per job: flattened config, provenance, <metric>_mean/_ci/_n
    episodes: pd.DataFrame  # one row per episode: the same config columns + per-episode metrics
    skipped: List[Tuple[str, str]] = field(default_factory=list)  # (dir relative to outputs, reason)
    outputs: Optional[Path] = None  # the outputs root read


def flatten(d: Dict[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Nested config -> {"tracker.good_range": 0.45, ...}; lists become JSON so cells stay scalar."""
    out: Dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, (list, tuple)):
            out[key] = json.dumps(v)
        else:
            out[key] = v
    return out


def _finished(record: Dict[str, Any], job_dir: Path) -> datetime:
    try:
        return datetime.strptime(record["provenance"]["finished"], "%Y-%m-%dT%H:%M:%S%z")
    except (KeyError, TypeError, ValueError):
        mtime = (job_dir / records.SUMMARY_FILE).stat().st_mtime
        return datetime.fromtimestamp(mtime, timezone.utc)


def _tables(job: records.Job, outputs: Path) -> Tuple[Dict[str, Any], pd.DataFrame, datetime]:
    """The job's row of the jobs table and its rows of the episodes table."""
    record = job.record
    prov = record.get("provenance") or {}
    rel = job.dir.relative_to(outputs)
    base = {"experiment": rel.parts[0], "job_dir": str(rel), "config_hash": record["config_hash"]}
    config = flatten(records.config_dict(job.config))
    code = prov.get("code") if isinstance(prov.get("code"), dict) else {}
    # code: the fingerprint of the code that computed the job; code_current: it is this code's
    row = {**base, "n_episodes": record["n_episodes"], "finished": prov.get("finished"),
           "wall_s": prov.get("wall_s"), "git_commit": prov.get("git_commit"), "git_dirty": prov.get("git_dirty"),
           "code": code.get("fingerprint"), "code_current": code.get("fingerprint") == identity.fingerprint(job.config),
           **config}
    for m, s in record["summary"].items():
        row.update({f"{m}_mean": s.get("mean"), f"{m}_ci": s.get("ci"), f"{m}_n": s.get("n")})
    episodes = job.episodes.rename(columns={"seed": "episode_seed"})
    episodes = pd.concat([pd.DataFrame([{**base, **config}] * len(episodes)), episodes], axis=1)
    return row, episodes, _finished(record, job.dir)


def _skip(skipped: List[Tuple[str, str]], rel: str, reason: str) -> None:
    skipped.append((rel, reason))
    warnings.warn(f"skipped {rel}: {reason}", SkippedJobWarning, stacklevel=3)


def collect(outputs_dir, experiments: Optional[Iterable[str]] = None) -> Aggregate:
    """Read every trustworthy job under `outputs_dir` (optionally only these experiment folders).

    Duplicates (same experiment folder, same config hash, e.g. one run with `episodes=40` spelled
    out and one without) keep the newest by `provenance.finished`. The same config in two
    experiment folders is kept in both: one simulation may serve two figures.
    """
    outputs = Path(outputs_dir)
    skipped: List[Tuple[str, str]] = []
    found: Dict[Tuple[str, str], List[Tuple[datetime, Dict[str, Any], pd.DataFrame]]] = {}
    for top in tree.experiment_dirs(outputs, experiments):
        jobs, foreign = tree.job_dirs(top)
        for d in foreign:
            _skip(skipped, str(d.relative_to(outputs)), "foreign directory: no .hydra/config.yaml (not a job)")
        for d in jobs:
            status = records.check(d)
            if not status.complete:
                _skip(skipped, str(d.relative_to(outputs)), status.reason)
                continue
            row, episodes, finished = _tables(status.job, outputs)
            found.setdefault((row["experiment"], row["config_hash"]), []).append((finished, row, episodes))
    rows, tables = [], []
    for (experiment, h), versions in sorted(found.items()):
        versions.sort(key=lambda v: (v[0], v[1]["job_dir"]))
        _, row, episodes = versions[-1]
        for _, old, _ in versions[:-1]:
            _skip(skipped, old["job_dir"], f"duplicate of {row['job_dir']} (config_hash {h}); kept the newer one")
        rows.append(row)
        tables.append(episodes)
    jobs = pd.DataFrame(rows) if rows else pd.DataFrame(columns=JOB_COLUMNS)
    episodes = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=JOB_COLUMNS[:3])
    return Aggregate(jobs.sort_values("job_dir", ignore_index=True), episodes, skipped, outputs)
