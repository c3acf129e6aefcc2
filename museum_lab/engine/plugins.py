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
        config's tracker.weighting code and tracker.reduction_ratio (see museum_lab/forces.py).
    score(f1: float, f2: float, tau: float) -> float
        one grid of the robot's memory F at memory time tau; the robot goes to the largest score.

How: every kernel function is re-created over a private namespace in which the hook name points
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
def variant(specs: tuple):
    """The kernel's `simulate_episode` with the hooks in `specs` (one 'module:function' or '' per
    name in HOOKS) replaced."""
    from . import kernel

    namespace = dict(vars(kernel))
    for name, obj in vars(kernel).items():
        # Kernel functions only: the scalar rules compiled from forces.py keep their own globals.
        if isinstance(obj, numba.core.dispatcher.Dispatcher) and obj.py_func.__module__ == kernel.__name__:
            f = obj.py_func
            clone = types.FunctionType(f.__code__, namespace, f.__name__, f.__defaults__, f.__closure__)
            options = {k: v for k, v in obj.targetoptions.items() if k != "nopython"}
            namespace[name] = numba.njit(**options)(clone)  # never cache=True: see above
    for name, spec in zip(HOOKS, specs):
        if spec:
            namespace[name] = _jit(resolve(spec))
    return namespace["simulate_episode"]
