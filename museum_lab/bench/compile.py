"""Compile and load, each in a new interpreter: the kernel's cold compile into a fresh cache
(MUSEUM_LAB_CACHE_DIR), split into the entry's own pipeline, its callees and LLVM, then import +
cache load from that cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from typing import Any, Dict


_PROBE = """
import json, sys, time
t0 = time.perf_counter()
{imports}
t1 = time.perf_counter()
from numba.core import event
from museum_lab.engine.warm import warm

class Phases(event.Listener):  # compile time by function (nested compiles apart) and in LLVM
    def __init__(self):
        self.open, self.self_s, self.llvm_s = [], {{}}, 0.0
    def on_start(self, e):
        self.open.append([e.kind, e.data.get("dispatcher") if e.kind == "numba:compile" else None,
                          time.perf_counter(), 0.0])
    def on_end(self, e):
        kind, fn, start, nested = self.open.pop()
        took = time.perf_counter() - start
        if kind == "numba:llvm_lock":
            self.llvm_s += took
            return
        name = fn.py_func.__qualname__
        self.self_s[name] = self.self_s.get(name, 0.0) + took - nested
        outer = [f for f in self.open if f[0] == "numba:compile"]
        if outer:
            outer[-1][3] += took

phases = Phases()
with event.install_listener("numba:compile", phases), event.install_listener("numba:llvm_lock", phases):
    w = warm()
entry = phases.self_s.pop("simulate_episode", 0.0)
print(json.dumps({{"import_s": t1 - t0, "first_call_s": w, "entry_s": entry, "callees": len(phases.self_s),
                   "callees_s": sum(phases.self_s.values()), "llvm_s": phases.llvm_s}}))
"""


def _probe(cache_dir: str, imports: str) -> Dict[str, float]:
    env = dict(os.environ, MUSEUM_LAB_CACHE_DIR=cache_dir)
    res = subprocess.run([sys.executable, "-c", _PROBE.format(imports=imports)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def bench_compile() -> Dict[str, Any]:
    """Cold compile in a fresh cache, then import + cache load from it, each in a new process.
    `kernel_only` imports just the kernel; `worker` first imports what a sweep job imports
    (museum_lab.jobs.run: pandas, scipy), whose modules numba's first use would otherwise pull in
    itself."""
    with tempfile.TemporaryDirectory(prefix="museum_lab_bench_cache_") as cache:
        cold = _probe(cache, "import museum_lab.engine.kernel")
        warm_kernel = _probe(cache, "import museum_lab.engine.kernel")
        warm_worker = _probe(cache, "import museum_lab.jobs.run")
    return {
        "cold_compile_s": cold["first_call_s"],
        "cold_phases": {k: cold[k] for k in ("entry_s", "callees", "callees_s", "llvm_s")},
        "kernel_only": {**warm_kernel, "total_s": warm_kernel["import_s"] + warm_kernel["first_call_s"]},
        "worker": {**warm_worker, "total_s": warm_worker["import_s"] + warm_worker["first_call_s"]},
    }
