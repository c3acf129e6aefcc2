"""Kernel benchmark: `python -m museum_lab.bench [--json] [--quick] [--full] [--env]` (also `make bench`).

Every section is measured in this one process and run, so the ratios compare like with like on a
machine whose load changes from minute to minute."""

from __future__ import annotations

import argparse
import json
import os
import platform
from typing import Any, Dict, Optional, Sequence

import numpy as np

from .compile import bench_compile
from .env import bench_env, env_table
from .goals import check_targets
from .kernel import bench_models, bench_scaling
from .reproduction import bench_full
from .table import table, targets


def machine() -> Dict[str, Any]:
    import numba

    return {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
            "load_avg_start": os.getloadavg()[0]}


def measure_env(quick: bool = False) -> Dict[str, Any]:
    res: Dict[str, Any] = {"machine": machine(), "quick": quick, "env": bench_env(quick)}
    res["machine"]["load_avg_end"] = os.getloadavg()[0]
    res["targets"] = check_targets(res)
    return res


def measure(quick: bool = False, compile_times: bool = True, full: bool = False) -> Dict[str, Any]:
    res: Dict[str, Any] = {"machine": machine(), "quick": quick}
    res["models"] = bench_models(quick)
    res["speedup_min"] = min(v["speedup"] for kind in res["models"].values() for v in kind.values())
    res["scaling"] = bench_scaling(quick)
    for row in res["scaling"]:
        if (row["robots"], row["layout"]) == (200, "density"):
            res["scaling_200x600_density_us"] = row["auto"]["ns_per_step"] / 1e3
    if compile_times:
        res["compile"] = bench_compile()
    if full:
        res["full"] = bench_full()
    res["machine"]["load_avg_end"] = os.getloadavg()[0]
    res["targets"] = check_targets(res)
    return res


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON instead of the table")
    ap.add_argument("--quick", action="store_true", help="short episodes and few repeats (seconds)")
    ap.add_argument("--full", action="store_true", help="also time the paper-scale reproduction (minutes)")
    ap.add_argument("--no-compile", action="store_true",
                    help="skip the cold-compile and cache-load interpreters")
    ap.add_argument("--env", action="store_true",
                    help="the environments instead: env-steps/s beside VMAS and MPE2 (the extra [peers])")
    a = ap.parse_args(argv)
    if a.env:
        res = measure_env(quick=a.quick)
        print(json.dumps(res, indent=1) if a.json else env_table(res) + "\n\n" + targets(res), flush=True)
        return
    res = measure(quick=a.quick, compile_times=not a.no_compile, full=a.full)
    print(json.dumps(res, indent=1) if a.json else table(res), flush=True)


if __name__ == "__main__":
    main()
