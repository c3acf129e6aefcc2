"""Aggregate job directories into two tidy tables: one row per job and one row per episode.

Scans `outputs/<experiment>/...` for job directories (`jobs.tree`: any directory holding
`.hydra/config.yaml`) instead of relying on Hydra's `on_multirun_end`, which never runs when a job
fails. Every directory that cannot be trusted is skipped with a `SkippedJobWarning` naming it and
saying why, in the words of `jobs.records.check`, the verdict resume acts on too: foreign
directories, unfinished or killed jobs, results whose hash no longer matches the config, and files
that are truncated or disagree with the summary written after them. Only safe loaders are used
(YAML `safe_load`, JSON, CSV); nothing is written inside the outputs folder.

`python -m museum_lab.aggregate --outputs outputs [--out jobs.csv]`
"""

from __future__ import annotations

import argparse
import json
import warnings
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import pandas as pd

from ..jobs import records, tree
from ..jobs.tree import FIGURES_DIR

JOB_COLUMNS = ["experiment", "job_dir", "config_hash", "n_episodes", "finished", "wall_s", "git_commit"]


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
    row = {**base, "n_episodes": record["n_episodes"], "finished": prov.get("finished"),
           "wall_s": prov.get("wall_s"), "git_commit": prov.get("git_commit"), **config}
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


def _inside(path: Path, folder: Path) -> bool:
    path, folder = path.resolve(), folder.resolve()
    return path == folder or folder in path.parents


def outputs_arg(ap: argparse.ArgumentParser, value: Optional[str]) -> Path:
    """A report command's --outputs (default: $MUSEUM_LAB_OUTPUTS or <repo>/outputs), refused with
    exit 2 when it is no folder: a typo would otherwise read as an empty outputs root."""
    outputs = Path(value) if value else records.outputs_root()
    if not outputs.is_dir():
        ap.exit(2, f"{ap.prog}: --outputs {outputs}: no such folder (the sweeps write their jobs there)\n")
    return outputs


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.aggregate", description=__doc__.split("\n\n")[0])
    ap.add_argument("--outputs", help="outputs root (default: $MUSEUM_LAB_OUTPUTS or <repo>/outputs)")
    ap.add_argument("--experiments", nargs="+", help="only these experiment folders")
    ap.add_argument("--out", type=Path, help="write the jobs table here (CSV) and the episodes table "
                    "next to it as <name>_episodes.csv")
    args = ap.parse_args(argv)
    outputs = outputs_arg(ap, args.outputs)
    if args.out and _inside(args.out, outputs) and not _inside(args.out, outputs / FIGURES_DIR):
        ap.error(f"--out {args.out}: inside {outputs} only {outputs / FIGURES_DIR}/ may be written "
                 "(anything else there would be scanned as a foreign directory)")
    agg = collect(outputs, args.experiments)
    print(f"{len(agg.jobs)} jobs, {len(agg.episodes)} episodes, {len(agg.skipped)} skipped under {outputs}")
    if len(agg.jobs):
        cols = [c for c in ["job_dir", "n_episodes", "P_mean", "P_ci", "ss_mean_mean", "ss_mean_ci", "pf_mean"]
                if c in agg.jobs.columns]
        with pd.option_context("display.width", 200, "display.max_colwidth", 80, "display.max_rows", 500):
            print(agg.jobs[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        agg.jobs.to_csv(args.out, index=False)
        episodes_out = args.out.with_name(f"{args.out.stem}_episodes.csv")
        agg.episodes.to_csv(episodes_out, index=False)
        print(f"wrote {args.out} and {episodes_out}")
    return 0
