"""Where the compiled engine is cached, and whether it is there: without importing numba, so a
launcher can ask before it decides to compile (`warm.compiled`)."""

from __future__ import annotations

import glob
import hashlib
import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent.parent
# The engine compiles the model and reads the config enums' codes: all of them key the cache.
SOURCES = sorted((_PACKAGE / "engine").glob("*.py")) + sorted((_PACKAGE / "model").glob("*.py")) \
    + [_PACKAGE / "config" / "schema.py"]


def cache_dir() -> str:
    """numba keys its cache on each file's timestamp only, so an edit to a model rule would load a
    stale engine. A directory named by the hash of every source the engine compiles cannot. Its
    root: $MUSEUM_LAB_CACHE_DIR, else numba's own $NUMBA_CACHE_DIR (numba's setting of it is
    replaced by this directory), else the package's `.numba_cache`."""
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in SOURCES)).hexdigest()[:16]
    root = (os.environ.get("MUSEUM_LAB_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
            or str(_PACKAGE / ".numba_cache"))
    return os.path.join(root, digest)


def compiled(directory: str) -> bool:
    """The kernel's entry is in the cache `directory` (for some numba and Python version)."""
    return bool(glob.glob(os.path.join(glob.escape(directory), "**", "kernel.simulate_episode-*.nbi"),
                          recursive=True))
