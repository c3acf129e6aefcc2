"""Remembered sweep plans: what a sweep's command line composed to (its jobs' folders, override
lists and validated configs), one file per command line under `<outputs>/.plans`. A plan is valid
only while everything composing reads is unchanged (`inputs`). The app writes one as it plans a
sweep and reads it back to skip composing an unchanged sweep; the report reads it to know which
jobs a sweep runs without composing it (Hydra composition costs 0.1-0.2 s per group combination).

A plan file is a line of JSON for the plan, then one per job: a sweep of any size is written and
read a job at a time, and its jobs are held as their text (`Jobs`)."""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import re
import sys
from collections.abc import Sequence as SequenceABC
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence

from . import records, tree

PLANS_DIR = ".plans"  # under the outputs root: a dot folder, so no reader takes it for results
_OTHER_RESOLVER = re.compile(rb"\$\{(?!ml_outputs:|ml_dirname:)[\w.]+:")  # ${oc.env:..}, ${now:..}
_FOLDER = re.compile(r"^(file://)?(?!\w+://)")  # a search path entry naming a folder (no other scheme)


class Jobs(SequenceABC):
    """A plan's jobs (dicts), each kept as its JSON text (a fifth of a dict's memory) and parsed
    when read."""

    def __init__(self, lines: Iterable[str] = ()) -> None:
        self._lines = list(lines)

    def append(self, job: Dict[str, Any]) -> None:
        self._lines.append(json.dumps(job))

    def __len__(self) -> int:
        return len(self._lines)

    def __getitem__(self, i: int) -> Dict[str, Any]:
        return json.loads(self._lines[i])


def _file(outputs: str, overrides: Sequence[str]) -> Path:
    key = hashlib.sha256(json.dumps(list(overrides)).encode()).hexdigest()[:16]
    return Path(outputs) / PLANS_DIR / f"{key}.json"


def search_folders(searchpath: Sequence[str]) -> Optional[List[str]]:
    """The folders a sweep's `hydra.searchpath` adds to conf/, absolute as Hydra reads them (from
    the working directory); None when an entry is no folder (`pkg://`: an installed package)."""
    if not all(_FOLDER.match(entry) for entry in searchpath):
        return None
    return [os.path.abspath(_FOLDER.sub("", entry)) for entry in searchpath]


def inputs(overrides: Sequence[str], outputs: str, searched: Sequence[str] = ()) -> Optional[str]:
    """A digest of all that composing a sweep reads: the command line, conf/ and the `searched`
    folders (`search_folders`) with every file in them, this package's sources, Hydra's and
    OmegaConf's versions, the outputs root and the working directory. None when the command
    line or a config file calls another resolver: what it returns is not in the digest."""
    files = [*tree.sources(), *(p for folder in searched for p in tree.files_under(folder))]
    conf = [p.read_bytes() for p in files if p.suffix != ".py"]
    if any(_OTHER_RESOLVER.search(t) for t in [*(o.encode() for o in overrides), *conf]):
        return None
    versions = [importlib.metadata.version(d) for d in ("hydra-core", "omegaconf")]
    # abspath: `outputs` and `outputs/` are one root, whoever spells it
    return tree.digest(files, list(overrides), list(searched), os.path.abspath(outputs), os.getcwd(), sys.version,
                       versions)


def remember(overrides: Sequence[str], outputs: str, plan: Dict[str, Any], searchpath: Sequence[str] = ()) -> None:
    """Store `plan` (JSON; its "jobs" any iterable of dicts) for this command line, stamped with
    its inputs (`searchpath`: the sweep's `hydra.searchpath`); nothing when they cannot be known,
    or the file cannot be written (a folder in its place, say): a plan only saves composing, so
    the sweep runs without it."""
    searched = search_folders(searchpath)
    digest = None if searched is None else inputs(overrides, outputs, searched)
    if digest is None:
        return
    path = _file(outputs, overrides)
    head = {k: v for k, v in plan.items() if k != "jobs"}
    lines = plan["jobs"]._lines if isinstance(plan["jobs"], Jobs) else map(json.dumps, plan["jobs"])

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(json.dumps({**head, "searched": searched, "inputs": digest, "count": len(plan["jobs"])}) + "\n")
            for line in lines:
                f.write(line + "\n")

    try:
        records.atomic_write(path, write)  # a reader finds the whole plan or none
    except OSError:
        pass


def recall(overrides: Sequence[str], outputs: str) -> Optional[Dict[str, Any]]:
    """The plan remembered for this command line if all it was composed from is unchanged, else
    None (never remembered, unreadable, or stale)."""
    plan = last(overrides, outputs)
    searched = None if plan is None else plan.get("searched")
    if not (isinstance(searched, list) and all(isinstance(s, str) for s in searched)):
        return None
    digest = inputs(overrides, outputs, searched)
    return plan if digest is not None and plan.get("inputs") == digest else None


def last(overrides: Sequence[str], outputs: str) -> Optional[Dict[str, Any]]:
    """The plan last remembered for this command line, stale or not ("jobs": `Jobs`); None if none
    is readable."""
    try:
        with open(_file(outputs, overrides), encoding="utf-8") as f:
            plan = json.loads(f.readline())
            jobs = Jobs(line.rstrip("\n") for line in f)
    except (OSError, ValueError):
        return None
    if not isinstance(plan, dict) or plan.get("count") != len(jobs):
        return None
    return {**plan, "jobs": jobs}
