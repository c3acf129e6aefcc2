"""Recover from a damaged numba cache instead of crashing obscurely.

numba keeps each compiled function as an index pickle (`name-line.pyXY.nbi`: numba's version, then
source stamp and overloads) plus one data pickle per overload (`name-line.pyXY.N.nbc`). It writes
them through a temp file and a rename but without fsync, so after a crash or a full disk an entry
can be empty or truncated. numba 0.68 then fails on every first call until the files go:
`UnpicklingError`/`EOFError` for a short `.nbi` or `.nbc`, an LLVM "bitcode parsing error" for
data damaged inside. `recover` catches exactly the errors raised from numba's cache module, deletes
the entries whose pickles are incomplete (all entries if none is, i.e. the damage is inside a
pickle), warns, and compiles once more. Damage that still loads cleanly cannot be seen (numba
stores no checksums): `make clean-cache` deletes every cache by hand.

A cache that cannot be written (read-only, full disk, over quota) is not damage: numba would skip an
unwritable directory for the timestamp-keyed `__pycache__` beside the sources, and a save that fails
on a full disk fails the call every time. `recover` therefore checks on the first call that the
directory takes a cache's worth of bytes and, if not (or if a save fails later), warns once and
compiles the rest of the process without a disk cache.
"""

from __future__ import annotations

import functools
import io
import os
import pickletools
import re
import tempfile
import traceback
import warnings
from pathlib import Path
from typing import Callable, Iterable, List, Optional, TypeVar

from numba.core.caching import NullCache
from numba.core.dispatcher import Dispatcher

F = TypeVar("F", bound=Callable)

_CACHE_MODULE = os.path.join("numba", "core", "caching.py")
_PICKLES = {".nbi": 2, ".nbc": 1}
_PROBE_BYTES = 1 << 20  # a little more than the kernel's whole cache (~0.8 MB)


def _cache_fault(exc: BaseException) -> Optional[BaseException]:
    """`exc`, or an exception it was raised from, that passed through numba's cache module."""
    seen, todo = set(), [exc]
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if any(f.filename.endswith(_CACHE_MODULE) for f in traceback.extract_tb(e.__traceback__)):
            return e
        todo += [e.__cause__, e.__context__]
    return None


def _unwritable(cache_dir: str) -> Optional[str]:
    """Why a cache cannot be written under `cache_dir`, or None if it can."""
    try:
        os.makedirs(cache_dir, exist_ok=True)
        with tempfile.TemporaryFile(dir=cache_dir) as f:
            f.write(bytes(_PROBE_BYTES))
    except OSError as e:
        return f"{type(e).__name__}: {e}"
    return None


def _uncached(functions: Iterable, cache_dir: str, reason: str) -> None:
    """These numba functions compile from now on without a disk cache."""
    for obj in functions:
        if isinstance(obj, Dispatcher):
            obj._cache = NullCache()  # what a function compiled without cache=True has
    warnings.warn(f"museum_lab: cannot write the numba cache in {cache_dir} ({reason}); compiling without "
                  f"a disk cache, so every process compiles the kernel again", RuntimeWarning, stacklevel=3)


def _complete(path: Path) -> bool:
    """The file is exactly the number of whole pickles numba writes there (parsed, not loaded)."""
    try:
        data = path.read_bytes()
        stream, n = io.BytesIO(data), 0
        while stream.tell() < len(data):
            for _ in pickletools.genops(stream):
                pass
            n += 1
        return n == _PICKLES[path.suffix]
    except Exception:  # any parse failure (truncation, unknown opcode) means damaged
        return False


def _entry(path: Path) -> Path:
    """The function an index or data file belongs to: its directory and `name-line.pyXY`."""
    return path.parent / re.sub(r"(\.\d+)?\.nb[ic]$", "", path.name)


def damaged_files(cache_dir: str) -> List[Path]:
    """Every file of the cache entries (index and data) with an incomplete pickle."""
    files = [p for p in Path(cache_dir).rglob("*.nb[ic]") if p.is_file()]
    bad = {_entry(p) for p in files if not _complete(p)}
    return [p for p in files if _entry(p) in bad]


def recover(cache_dir: str, functions: Optional[Callable[[], Iterable]] = None) -> Callable[[F], F]:
    """Decorate the kernel's entry point: a cache-load failure deletes the damaged entries under
    `cache_dir` (or the whole cache if no file is visibly damaged) and calls once more; a cache
    that cannot be written (checked on the first call) or fails to save is switched off for
    `functions()` (every compiled function of the engine; default: those of `fn`'s module)."""

    def wrap(fn: F) -> F:
        probed = False
        compiled = functions or (lambda: list(fn.__globals__.values()))

        @functools.wraps(fn)
        def call(*args, **kwargs):
            nonlocal probed
            if not probed:
                probed = True
                reason = _unwritable(cache_dir)
                if reason:
                    _uncached(compiled(), cache_dir, reason)
            try:
                return fn(*args, **kwargs)
            except Exception as e:
                fault = _cache_fault(e)
                if fault is None:
                    raise
                if isinstance(fault, OSError):
                    # numba keeps what it compiled before the failed save, so the call resumes there.
                    _uncached(compiled(), cache_dir, f"{type(fault).__name__}: {fault}")
                    return fn(*args, **kwargs)
                doomed = damaged_files(cache_dir) or list(Path(cache_dir).rglob("*.nb[ic]*"))
                for p in doomed:
                    p.unlink(missing_ok=True)
                reason = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
                warnings.warn(f"museum_lab: damaged numba cache in {cache_dir} ({reason}); deleted "
                              f"{sorted({_entry(p).name for p in doomed})}, recompiling",
                              RuntimeWarning, stacklevel=2)
                return fn(*args, **kwargs)

        return call  # type: ignore[return-value]

    return wrap
