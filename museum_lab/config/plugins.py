"""Plug-in specs: a user's rule named in YAML as `module:function`, checked by compiling it for
the types the kernel calls it with (museum_lab/engine/plugins.py runs it)."""

from __future__ import annotations

import functools
import importlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Tuple


@dataclass(frozen=True)
class Hook:
    """A kernel rule a plug-in may replace, and how the kernel calls it."""
    rule: str  # its name in model/rules.py and in the engine's namespaces
    key: str  # the config key naming the plug-in
    args: Tuple[Tuple[str, str], ...]  # (name, numba type) of each argument, in order; it returns a float64

    @property
    def signature(self) -> str:
        return f"float64({', '.join(t for _, t in self.args)})"

    def __str__(self) -> str:
        return f"{self.rule}({', '.join(f'{n}: {t}' for n, t in self.args)}) -> float64"


# In KernelParams.plugins order (model/params.py); the types of the calls in engine/robots.py
# (attract) and engine/memory.py (select_goals).
HOOKS = (
    Hook("weight", "tracker.impl",
         (("d", "float64"), ("dmin", "float64"), ("n_sensing", "int64"), ("rule", "int64"), ("ratio", "float64"))),
    Hook("local_score", "search_policy.impl", (("f1", "float64"), ("f2", "float64"), ("tau", "float64"))),
)


class PluginError(RuntimeError):
    """A plug-in failed while episodes ran (raised, or returned nan or inf); the message names it."""


def resolve(spec: str) -> Callable:
    """`module:function` -> the function (import errors propagate)."""
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ValueError(f"{spec!r} is not of the form 'module:function'")
    return getattr(importlib.import_module(module), name)


@functools.lru_cache(maxsize=None)  # validation and the kernel variants of a process share one compile
def compiled(spec: str, signature: str):
    """The plug-in compiled by numba for exactly `signature` (its own numba options kept), so the
    kernel calls what validation checked. Numba's errors propagate."""
    import numba

    fn = resolve(spec)
    if isinstance(fn, numba.core.dispatcher.Dispatcher):
        options = {k: v for k, v in fn.targetoptions.items() if k != "nopython"}
        return numba.njit(signature, **options)(fn.py_func)
    return numba.njit(signature)(fn)


_COLOUR = re.compile(r"\x1b\[[0-9;]*m")
_WHERE = re.compile(r'File "(?P<file>[^"]+)", line (?P<line>\d+)')
_RETURNS = re.compile(r"No conversion from (?P<type>.+) to float64 for '\$\w*return_value[\w.]*'.*")


def _one_line(e: Exception) -> str:
    """Numba's many-line compile error as its problem and where: the first line after the
    pipeline's header (with the next when it ends in ':', a call's types), and the first source
    location."""
    lines = [s.strip() for s in _COLOUR.sub("", str(e)).splitlines() if s.strip()]
    body = [s for s in lines if not s.startswith("Failed in ")] or [type(e).__name__]
    problem = body[0] + (f" {body[1]}" if body[0].endswith(":") and len(body) > 1 else "")
    problem = _RETURNS.sub(r"returns \g<type>, not a float64", problem)
    where = next((m for m in map(_WHERE.search, lines) if m), None)
    return problem + (f" ({Path(where['file']).name}, line {where['line']})" if where else "")


def load_error(spec: str, what: str) -> Optional[str]:
    """Why `spec` names no callable (`what` it is meant to be: "plug-in", "policy"), or None."""
    try:
        fn = resolve(spec)
    except Exception as e:  # noqa: BLE001  importing the user's module runs the user's code
        return f"cannot load {what} {spec!r}: {type(e).__name__}: {e}"
    if not callable(fn):
        return f"{what} {spec!r} is not callable"
    return None


def check(spec: str, hook: Hook) -> Optional[str]:
    """Why `spec` cannot replace `hook`'s rule, or None. Called by validate before any simulation."""
    err = load_error(spec, "plug-in")
    if err:
        return err
    try:
        (signature,) = compiled(spec, hook.signature).nopython_signatures
    except Exception as e:  # noqa: BLE001  whatever numba's compiler raises, it is the plug-in's
        return f"plug-in {spec!r} does not compile as {hook}: {_one_line(e)}"
    if str(signature.return_type) != "float64":  # numba casts any return value: none is a body that never returns one
        return f"plug-in {spec!r} does not compile as {hook}: returns {signature.return_type}, not a float64"
    return None
