"""What decides a job's numbers besides its config: the code that computed them.

A job's identity is its config hash (records.config_hash) and its code fingerprint: the bytes of
every source the engine compiles (engine/, model/, config/schema.py: `engine.cachedir.SOURCES`),
of jobs/run.py (which puts the episodes' tables together), of each plug-in's module and of the
policy's module (policy.impl: museum_lab/policies/__init__.py for the paper's controllers), and the
versions of the libraries whose releases change floating-point results (numpy, numba, llvmlite).
A complete job computed by other code is not complete for this code: resume recomputes it
(`records.read_job` says which part changed), unless the command says `reuse=any`.

The fingerprint is read once per process and source: a process runs the code it loaded.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
import json
import subprocess
from pathlib import Path
from typing import Any, Dict, Optional

from ..config.schema import MuseumConfig
from ..engine.cachedir import SOURCES

PACKAGE = Path(__file__).resolve().parent.parent
NUMBERS = (*SOURCES, PACKAGE / "jobs" / "run.py")  # the package's sources that decide a job's numbers
VERSIONS = ("numpy", "numba", "llvmlite")
PLUGIN = "plug-in "  # prefix of a plug-in's entry in `files`
POLICY = "policy "  # prefix of the policy's entry


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


@functools.lru_cache(maxsize=None)
def _package() -> Dict[str, str]:
    return {str(p.relative_to(PACKAGE)): _digest(p.read_bytes()) for p in NUMBERS}


@functools.lru_cache(maxsize=None)  # each lookup scans the installed distributions
def installed(distribution: str) -> str:
    """The installed version, read without importing it (numba, into a process that only writes records)."""
    return importlib.metadata.version(distribution)


def _versions() -> Dict[str, str]:
    return {d: installed(d) for d in VERSIONS}


@functools.lru_cache(maxsize=None)
def _plugin(spec: str) -> str:
    """The digest of the source file of the module a plug-in's (or a policy's) spec names, found
    without importing it; "unreadable" when there is none (validation refuses such a spec before
    any job runs)."""
    module = spec.partition(":")[0]
    try:
        found = importlib.util.find_spec(module)
        return _digest(Path(found.origin).read_bytes())
    except (ImportError, AttributeError, TypeError, ValueError, OSError):
        return "unreadable"


def code(c: MuseumConfig) -> Dict[str, Any]:
    """The code a job of `c` is computed by: per-file digests, library versions, and their
    fingerprint (a hash of both)."""
    files = dict(_package())
    for spec in sorted({s for s in (c.tracker.impl, c.search_policy.impl) if s}):
        files[PLUGIN + spec] = _plugin(spec)
    if c.policy.impl:
        files[POLICY + c.policy.impl] = _plugin(c.policy.impl)
    versions = _versions()
    blob = json.dumps({"files": files, "versions": versions}, sort_keys=True).encode()
    return {"fingerprint": _digest(blob), "files": files, "versions": versions}


def fingerprint(c: MuseumConfig) -> str:
    return code(c)["fingerprint"]


def changes(recorded: Any, current: Dict[str, Any]) -> str:
    """What differs between the code a job recorded and `current`, in a few words:
    "model/rules.py changed", "numba 0.60.0 -> 0.68.1", "no code recorded"."""
    if not isinstance(recorded, dict) or not isinstance(recorded.get("files"), dict):
        return "no code fingerprint recorded"
    said = []
    theirs, ours = recorded["files"], current["files"]
    for name in sorted(set(theirs) | set(ours)):
        if name not in ours:
            said.append(f"{name} gone")
        elif name not in theirs:
            said.append(f"{name} new")
        elif theirs[name] != ours[name]:
            said.append(f"{name} changed")
    their_versions = recorded.get("versions") if isinstance(recorded.get("versions"), dict) else {}
    for lib, version in current["versions"].items():
        if their_versions.get(lib) != version:
            said.append(f"{lib} {their_versions.get(lib)} -> {version}")
    if len(said) > 3:
        said = [*said[:3], f"{len(said) - 3} more"]
    return ", ".join(said) or "fingerprint differs"


@functools.lru_cache(maxsize=None)
def git() -> Dict[str, Optional[Any]]:
    """The checkout's commit and whether its tree differs from it (None outside a checkout)."""
    def ask(*args: str) -> Optional[str]:
        try:
            out = subprocess.run(["git", *args], cwd=PACKAGE, capture_output=True, text=True, timeout=5)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout if out.returncode == 0 else None

    commit = ask("rev-parse", "HEAD")
    status = ask("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"git_commit": commit.strip() or None if commit else None,
            "git_dirty": None if status is None else bool(status.strip())}
