"""How the engine compiles: numba options, the on-disk cache location, and the model's plain
Python rules compiled from their own source.

`compile_rules(module)` compiles every function the model module defines. Each is re-created over
a copy of its module's namespace in which the model functions it calls (its own module's and the
ones it imported from other model modules) are their compiled versions, so `new_leg` calling
`u01` compiles to a call of compiled `u01`. Modules are compiled callees first (stream, rules,
motion, metrics); each compiled function is cached on disk like any other.
"""

from __future__ import annotations

import types
from typing import Dict, List

import numba

from .cachedir import cache_dir

numba.config.CACHE_DIR = cache_dir()  # content-hashed: engine/cachedir.py

# Nothing compiled here allocates, so none of it needs reference counting (`_nrt=False`).
OPTS = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)

# Every function the engine compiles (filled once at import, read-only afterwards): what the cache
# guard switches off when the cache cannot be written.
_ALL: List[numba.core.dispatcher.Dispatcher] = []
# plain model function -> its compiled version
_COMPILED: Dict[types.FunctionType, numba.core.dispatcher.Dispatcher] = {}


def _compiler(**options):
    def compile_(f):
        dispatcher = numba.njit(**OPTS, **options)(f)
        _ALL.append(dispatcher)
        return dispatcher

    return compile_


# Only the entry is called from Python: the others get no CPython wrapper (numba builds one per
# function otherwise, unboxing every state tuple), and nothing is a C callback.
entry = _compiler(no_cfunc_wrapper=True)  # the compiled calls: an episode, environments' steps
# Ordinary functions, compiled once each: scalar helpers (small enough for LLVM to inline) and the
# rarely run or once-per-episode parts, where a call costs nothing measurable.
leaf = _compiler(no_cpython_wrapper=True, no_cfunc_wrapper=True)
# The per-step stages taking the state tuples: inlined as numba IR (as calls, 2x the run time).
stage = _compiler(inline="always")


def compiled_functions() -> List[numba.core.dispatcher.Dispatcher]:
    return list(_ALL)


def compile_rules(module: types.ModuleType, stages: tuple = ()) -> types.SimpleNamespace:
    """Every function `module` defines, compiled (those named in `stages` inlined as numba IR)."""
    namespace = dict(vars(module))
    for name, obj in vars(module).items():
        if isinstance(obj, types.FunctionType) and obj in _COMPILED:
            namespace[name] = _COMPILED[obj]
    out = {}
    for name, f in vars(module).items():
        if isinstance(f, types.FunctionType) and f.__module__ == module.__name__:
            clone = types.FunctionType(f.__code__, namespace, f.__name__, f.__defaults__, f.__closure__)
            clone.__qualname__, clone.__module__ = f.__qualname__, f.__module__
            compiled = (stage if name in stages else leaf)(clone)
            namespace[name] = out[name] = _COMPILED[f] = compiled
    return types.SimpleNamespace(**out)
