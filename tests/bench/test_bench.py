"""`python -m museum_lab.bench` runs and emits well-formed JSON. Only the shape is checked: speed is
judged from the benchmark itself (docs/performance.md), never asserted in tests."""

from __future__ import annotations

import json
import math
import subprocess
import sys

from museum_lab.bench import goals, kernel, reproduction
from museum_lab.bench.table import table
from museum_lab.report import paper


def bench_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "museum_lab.bench", *args], capture_output=True, text=True,
                          timeout=300)


def _numbers(d):
    """Every leaf value of a nested dict/list."""
    if isinstance(d, dict):
        for v in d.values():
            yield from _numbers(v)
    elif isinstance(d, list):
        for v in d:
            yield from _numbers(v)
    else:
        yield d


def test_quick_bench_emits_complete_json():
    done = bench_cli("--quick", "--no-compile", "--json")
    assert done.returncode == 0, done.stderr
    res = json.loads(done.stdout)

    assert set(res["models"]) == {"tracking", "search"}
    assert set(res["models"]["tracking"]) == set(paper.TRACKER_ORDER)
    assert set(res["models"]["search"]) == set(paper.POLICY_ORDER)
    for kind in res["models"].values():
        for row in kind.values():
            assert row["kernel"]["ns_per_step"] > 0 and row["reference"]["ns_per_step"] > 0
            assert row["speedup"] == row["reference"]["ns_per_step"] / row["kernel"]["ns_per_step"]
            assert row["reference"]["identical"] is True  # the kernel matched the reference's run

    sizes = {(r["robots"], r["targets"], r["layout"]) for r in res["scaling"]}
    assert sizes == {(r, t, layout) for r, t in kernel.SIZES for layout in ("density", "fixed")}
    for r in res["scaling"]:
        assert r["grid_cells"] >= 1 and r["auto"]["robot_steps_per_s"] > 0
        if r["grid_cells"] > 1:  # a grid was chosen, so both forced variants were timed too
            assert "all_pairs" in r and "grid" in r

    labels = {t["target"] for t in res["targets"]}
    assert {label for label, *_ in goals.TARGETS if label.startswith(("tracking", "search"))} <= labels
    assert all(isinstance(t["met"], bool) for t in res["targets"])
    assert "compile" not in res and "full" not in res  # skipped by the flags
    assert all(isinstance(v, (bool, str)) or math.isfinite(v) for v in _numbers(res))


def test_table_renders_every_section():
    res = {"machine": {"cpus": 2, "load_avg_start": 0.1, "load_avg_end": 0.2, "python": "3",
                       "numpy": "2", "numba": "0"}, "quick": True,
           "models": {"tracking": {"conditional": {
               "robots": 3, "targets": 9, "speedup": 100.0,
               "kernel": {"ns_per_step": 150.0, "ns_per_step_best": 140.0, "robot_steps_per_s": 2e7},
               "reference": {"ns_per_step": 15000.0, "identical": True}}}},
           "scaling": [{"robots": 3, "targets": 9, "layout": "fixed", "size_m": 5.0, "grid_cells": 1,
                        "auto": {"ns_per_step": 150.0, "robot_steps_per_s": 2e7}}],
           "compile": {"cold_compile_s": 9.0,
                       "cold_phases": {"entry_s": 4.0, "callees": 20, "callees_s": 2.0, "llvm_s": 3.0},
                       "kernel_only": {"import_s": 0.3, "first_call_s": 0.3, "total_s": 0.6},
                       "worker": {"import_s": 1.0, "first_call_s": 0.2, "total_s": 1.2}},
           "full": {"experiments": ["search_memory"], "workers": 2, "planning_s": 1.5,
                    "warm": {"total_s": 14.0, "sweeps_s": 11.0, "figures_s": 3.0, "figures_no_pictures_s": 2.0,
                             "jobs": 18, "compute_s": 20.0, "jobs_wall_s": 21.0, "efficiency": 0.71, "startup_s": 0.8, "span_s": 10.1,
                             **reproduction.cpu_account(14.0, 26.5, 20.0, 2, 3),
                             "span_efficiency": 0.99, "job_overhead_s": 0.01,
                             "per_experiment": {"search_memory": {"jobs": 18, "compute_s": 20.0}}},
                    "unchanged": {"total_s": 2.0},
                    "one_sweep": {"experiment": "tracking_goodrange", "wall_s": 4.0, "compute_s": 4.0, "jobs_wall_s": 4.5,
                                  **reproduction.cpu_account(4.0, 6.0, 4.0, 2, 2)},
                    "goal_warm": 0.8, "goal_one_sweep": 0.9, "goal_warm_jobs_wall": 0.7,
                    "goal_one_sweep_jobs_wall": 0.85}}
    res["targets"] = goals.check_targets(res)
    text = table(res)
    for heading in ("Kernel vs reference", "Scaling", "Compile and load", "make figures at paper scale", "Targets"):
        assert heading in text
    assert "met     tracking kernel" in text and "NOT met cold compile" in text
    assert "in this process: entry 4.00 s, 20 callees 2.00 s" in text
    assert "met     make figures with nothing to do" in text
    assert "make figures warm / (1.3 x compute / workers + 3 s)" in text
    assert "one sweep / (1.3 x compute / workers + 2 s)" in text
    assert "against the jobs' wall time instead" in text and "warm 0.70, one sweep 0.85" in text
    assert ("CPU 26.5 s = episodes 20.0 + the rest 6.5 (start-ups, planning, records, tables, drawing); "
            "cores idle 1.5 s; the goal allows rest + idle 12.0 s (0.3 x episodes + 2 x 3 s)") in text
    assert "the rest 2.0 s + idle 2.0 s against 5.2 s allowed" in text


def test_the_cpu_account_allows_what_the_goal_allows():
    """rest + idle <= allowed exactly when wall <= 1.3 x compute / workers + slack (the goal)."""
    cases = ((50.0, 95.0, 70.0, 2, 3), (48.5, 90.0, 70.0, 2, 3), (40.0, 75.0, 70.0, 2, 3),
             (10.0, 18.0, 12.0, 2, 2), (6.0, 20.0, 16.0, 4, 2))  # over, at, under the goal ...
    for wall, cpu, compute, workers, slack in cases:
        a = reproduction.cpu_account(wall, cpu, compute, workers, slack)
        assert a["rest_cpu_s"] + compute == cpu and a["idle_core_s"] + cpu == workers * wall
        goal = wall / (1.3 * compute / workers + slack)
        assert (a["rest_cpu_s"] + a["idle_core_s"] <= a["allowed_s"] + 1e-9) == (goal <= 1 + 1e-12)


def test_an_unknown_option_stops_before_measuring():
    done = bench_cli("--quick", "--fulll")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines()[-1] == "python -m museum_lab.bench: error: unrecognized arguments: --fulll"
