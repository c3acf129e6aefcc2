"""What the cold compile relies on (docs/performance.md, "Cold compile"): each compiled function
has one specialisation, and the callees `warm` has a second process compile are the very
specialisations the entry calls (a wrong argument type would compile an unused one)."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from museum_lab.config.schema import MuseumConfig
from museum_lab.engine import observe, vector

from museum_lab.engine.jit import compiled_functions
from museum_lab.engine.state import new_state
from museum_lab.engine.warm import params, tail, warm


def cached_signatures(fn):
    """The signatures in `fn`'s on-disk cache index."""
    return [key[0] for key in fn._cache._cache_file._load_index()]


@pytest.mark.xdist_group("env")  # with the environments' tests: one worker compiles their step
def test_every_compiled_function_has_one_specialisation_in_the_cache():
    warm()
    p = params()
    lay = observe.layout(MuseumConfig())
    museums = vector.Museums(p, lay, 1)
    museums.reset(np.arange(1), [1])
    museums.step(observe.params(lay))  # the environments' entry and its callees
    for fn in compiled_functions():
        if fn.targetoptions.get("inline") == "always":
            continue  # compiled into its callers only
        assert len(cached_signatures(fn)) == 1, (fn.py_func.__qualname__, cached_signatures(fn))


def test_warm_compiles_ahead_exactly_the_specialisations_the_entry_calls():
    warm()
    p = params()
    for fn, args in tail(p, new_state(p, 1)):
        sig = tuple(numba.typeof(a) for a in args)
        assert cached_signatures(fn) == [sig], fn.py_func.__qualname__
