"""Plug-in policies: a user's numba function, named in YAML, replaces one rule of the kernel.

    tracker:
      impl: my_pkg.rules:my_weight          # replaces the Eq. 2 weight rule
    search_policy:
      memory: local
      impl: my_pkg.rules:my_score           # replaces the local selection score p = f1 * f2 / t

Signatures (float = float64, int = int64; plain Python functions are compiled with numba.njit):

    weight(d: float, dmin: float, n_sensing: int, rule: int, ratio: float) -> float
        d: this robot's distance to the target; dmin: the smallest distance to it over the robots
        sensing it; n_sensing: how many robots sense it (this one included); rule, ratio: the
        config's tracker.weighting code and tracker.reduction_ratio (see museum_lab/model/rules.py).
    score(f1: float, f2: float, tau: float) -> float
        one grid of the robot's memory F at memory time tau; the robot goes to the largest score.

How: every engine stage is re-created over a private namespace in which the hook name points
to the user's function, so the built-in kernel and its on-disk cache stay untouched. Cost: numba
cannot cache a kernel whose callee is chosen at run time, so each process that runs a plug-in
compiles its variant once (a few seconds, about the built-in kernel's cold compile; measured in
docs/performance.md), then reuses it for every episode of the job.
"""

from __future__ import annotations

import functools
import types
from typing import Callable

import numba

from ..config.plugins import resolve
from ..model.params import HOOKS


def _jit(fn: Callable):
    return fn if isinstance(fn, numba.core.dispatcher.Dispatcher) else numba.njit(fn)


@functools.lru_cache(maxsize=None)  # compiled variants only: pure, so safe in reused workers
def variant(specs: tuple, modules: tuple, entry: str):
    """The function named `entry` of the last of the engine `modules` with the rules in `specs`
    (one 'module:function' or '' per name in HOOKS) replaced, in it and in every stage of
    `modules` it reaches."""
    namespaces = {m: dict(vars(m)) for m in modules}
    clones = {}
    for m in modules:
        # The engine's own stages only: the model's compiled rules keep their namespaces.
        for obj in vars(m).values():
            if isinstance(obj, numba.core.dispatcher.Dispatcher) and obj.py_func.__module__ == m.__name__:
                f = obj.py_func
                clone = types.FunctionType(f.__code__, namespaces[m], f.__name__, f.__defaults__, f.__closure__)
                options = {k: v for k, v in obj.targetoptions.items() if k not in ("nopython", "cache")}
                clones[obj] = numba.njit(**options)(clone)  # never cached: see above
    for ns in namespaces.values():
        for name, obj in ns.items():
            if isinstance(obj, numba.core.dispatcher.Dispatcher) and obj in clones:
                ns[name] = clones[obj]
        for name, spec in zip(HOOKS, specs):
            if spec and name in ns:
                ns[name] = _jit(resolve(spec))
    return clones[getattr(modules[-1], entry)]
