"""Plug-in policies: a user's numba function, named in YAML, replaces one rule of the kernel.

    tracker:
      impl: my_pkg.rules:my_weight          # replaces the Eq. 2 weight rule
    search_policy:
      memory: local
      impl: my_pkg.rules:my_score           # replaces the local selection score p = f1 * f2 / t

Signatures (float = float64, int = int64; config/plugins.py: HOOKS). Validation compiles each plug-in
for exactly these types (a plain Python function with numba.njit, a numba one with its own options),
so a wrong signature, a body numba cannot compile or a return value that is no float is one line
naming it before anything runs; the kernel calls that compiled function:

    weight(d: float, dmin: float, n_sensing: int, rule: int, ratio: float) -> float
        d: this robot's distance to the target; dmin: the smallest distance to it over the robots
        sensing it; n_sensing: how many robots sense it (this one included); rule, ratio: the
        config's tracker.weighting code and tracker.reduction_ratio (see museum_lab/model/rules.py).
    score(f1: float, f2: float, tau: float) -> float
        one grid of the robot's memory F at memory time tau; the robot goes to the largest score.

Running: a plug-in that raises, or returns nan or inf (checked on every call, in the variant only),
stops the episode with a PluginError naming it. The episode runs in a thread of its own while the
calling thread waits, so Ctrl-C stops a plug-in that never returns (the kernel releases the GIL).

How: every engine stage is re-created over a private namespace in which the hook name points
to the user's function (guarded), so the built-in kernel and its on-disk cache stay untouched.
Cost: numba cannot cache a kernel whose callee is chosen at run time, so each process that runs a
plug-in compiles its variant once (a few seconds, about the built-in kernel's cold compile;
measured in docs/performance.md), then reuses it for every episode of the job.
"""

from __future__ import annotations

import functools
import math
import threading
import time
import traceback
import types
from pathlib import Path
from typing import List, Sequence

import numba

from ..config.plugins import HOOKS, Hook, PluginError, compiled, resolve


def _guarded(hook: Hook, spec: str):
    """The plug-in as validation compiled it, raising a PluginError naming it on a nan or inf."""
    fn = compiled(spec, hook.signature)
    nan, inf = (f"plug-in {hook.key}={spec} returned {value}" for value in ("nan", "inf or -inf"))

    def guarded(*args):
        value = fn(*args)
        if math.isnan(value):  # each message a constant: numba raises those without allocating
            raise PluginError(nan)
        if math.isinf(value):
            raise PluginError(inf)
        return value

    return numba.njit(guarded)


@functools.lru_cache(maxsize=None)  # compiled variants only: pure, so safe in reused workers
def variant(specs: tuple, modules: tuple, entry: str):
    """The function named `entry` of the last of the engine `modules` with the rules in `specs`
    (one 'module:function' or '' per hook in HOOKS) replaced, guarded, in it and in every stage of
    `modules` it reaches."""
    namespaces = {m: dict(vars(m)) for m in modules}
    rules = {hook.rule: _guarded(hook, spec) for hook, spec in zip(HOOKS, specs) if spec}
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
        ns.update({name: rule for name, rule in rules.items() if name in ns})
    return clones[getattr(modules[-1], entry)]


_waited = threading.local()  # cpu_s: of the plug-in episodes this thread ran in threads of their own


def thread_time() -> float:
    """time.thread_time() of this thread, counting the plug-in episodes it waited for as its own."""
    return time.thread_time() + getattr(_waited, "cpu_s", 0.0)


def run(specs: tuple, modules: tuple, entry: str, args: tuple) -> None:
    """`variant(specs, modules, entry)(*args)` in a daemon thread while this thread waits (see
    above: Ctrl-C). A plug-in's exception leaves as a PluginError naming the plug-in."""
    failed: List[BaseException] = []
    cpu_s: List[float] = []
    done = threading.Event()  # waited for, not the thread: an interrupted join marks a running thread stopped

    def episode() -> None:
        try:
            variant(specs, modules, entry)(*args)
        except BaseException as e:  # noqa: BLE001  whatever it is, the waiting thread raises it
            failed.append(e)
        cpu_s.append(time.thread_time())
        done.set()

    threading.Thread(target=episode, name="plug-in episode", daemon=True).start()
    done.wait()
    _waited.cpu_s = getattr(_waited, "cpu_s", 0.0) + cpu_s[0]
    if not failed:
        return
    if isinstance(failed[0], numba.core.errors.NumbaError):  # compiling the variant: a bug of ours, as it is
        raise failed[0]
    raise _named(failed[0], specs) from None  # the compiled stages raise nothing: the plug-in did


def _named(error: BaseException, specs: Sequence[str]) -> PluginError:
    """A plug-in's exception as a PluginError naming the plug-in: the one whose function (else
    whose source file) the raise is in, as numba's traceback frame locates it; every named one if
    none is."""
    if isinstance(error, PluginError):
        return error
    frames = traceback.extract_tb(error.__traceback__)
    where = frames[-1] if frames and frames[-1].filename != __file__ else None
    named = [(hook, spec, getattr(fn, "py_func", fn).__code__)
             for hook, spec in zip(HOOKS, specs) if spec for fn in [resolve(spec)]]
    if where is not None:
        in_file = [n for n in named if n[2].co_filename == where.filename]
        named = [n for n in in_file if n[2].co_name == where.name] or in_file or named
    plugins = " or ".join(f"{hook.key}={spec}" for hook, spec, _ in named)
    at = f" ({Path(where.filename).name}, line {where.lineno})" if where is not None else ""
    said = " ".join(str(error).split())  # the one line of a command's error
    return PluginError(f"plug-in {plugins} raised {type(error).__name__}: {said}{at}")
