"""Remembered sweep plans: what a sweep's command line composed to (its jobs' folders, override
lists and validated configs), one file per command line under `<outputs>/.plans`. A plan is valid
only while everything composing reads is unchanged (`inputs`). The app writes one as it plans a
sweep and reads it back to skip composing an unchanged sweep; the report reads it to know which
jobs a sweep runs without composing it (Hydra composition costs 0.1-0.2 s per group combination)."""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

from . import tree

PLANS_DIR = ".plans"  # under the outputs root: a dot folder, so no reader takes it for results
_OTHER_RESOLVER = re.compile(rb"\$\{(?!ml_outputs:|ml_dirname:)[\w.]+:")  # ${oc.env:..}, ${now:..}


def _file(outputs: str, overrides: Sequence[str]) -> Path:
    key = hashlib.sha256(json.dumps(list(overrides)).encode()).hexdigest()[:16]
    return Path(outputs) / PLANS_DIR / f"{key}.json"


def inputs(overrides: Sequence[str], outputs: str) -> Optional[str]:
    """A digest of all that composing a sweep reads: the command line, conf/, this package's
    sources, Hydra's and OmegaConf's versions, the outputs root and the working directory. None
    when the command line or conf/ call another resolver: what it returns is not in the digest."""
    files = tree.sources()
    conf = [p.read_bytes() for p in files if p.suffix != ".py"]
    if any(_OTHER_RESOLVER.search(t) for t in [*(o.encode() for o in overrides), *conf]):
        return None
    versions = [importlib.metadata.version(d) for d in ("hydra-core", "omegaconf")]
    # abspath: `outputs` and `outputs/` are one root, whoever spells it
    return tree.digest(files, list(overrides), os.path.abspath(outputs), os.getcwd(), sys.version, versions)


def remember(overrides: Sequence[str], outputs: str, plan: Dict[str, Any]) -> None:
    """Store `plan` (JSON) for this command line, stamped with its inputs; nothing when they
    cannot be known, or the file cannot be written (a folder in its place, say): a plan only
    saves composing, so the sweep runs without it."""
    digest = inputs(overrides, outputs)
    if digest is None:
        return
    path = _file(outputs, overrides)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({**plan, "inputs": digest}))  # a torn file is no valid JSON: composed afresh
    except OSError:
        pass


def recall(overrides: Sequence[str], outputs: str) -> Optional[Dict[str, Any]]:
    """The plan remembered for this command line if all it was composed from is unchanged, else
    None (never remembered, unreadable, or stale)."""
    digest = inputs(overrides, outputs)
    plan = last(overrides, outputs) if digest is not None else None
    return plan if plan is not None and plan.get("inputs") == digest else None


def last(overrides: Sequence[str], outputs: str) -> Optional[Dict[str, Any]]:
    """The plan last remembered for this command line, stale or not; None if none is readable."""
    try:
        plan = json.loads(_file(outputs, overrides).read_text())
    except (OSError, ValueError):
        return None
    return plan if isinstance(plan, dict) else None
