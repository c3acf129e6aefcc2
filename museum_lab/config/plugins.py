"""Plug-in specs: a user's rule named in YAML as `module:function` (the engine compiles it;
museum_lab/engine/plugins.py has the signatures)."""

from __future__ import annotations

import importlib
from typing import Callable, Optional


def resolve(spec: str) -> Callable:
    """`module:function` -> the function (import errors propagate)."""
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ValueError(f"{spec!r} is not of the form 'module:function'")
    return getattr(importlib.import_module(module), name)


def check(spec: str) -> Optional[str]:
    """Why `spec` cannot be used, or None. Called by validate before any simulation."""
    try:
        fn = resolve(spec)
    except (ValueError, ImportError, AttributeError) as e:
        return f"cannot load plug-in {spec!r}: {e}"
    if not callable(fn):
        return f"plug-in {spec!r} is not callable"
    return None
