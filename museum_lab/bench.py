"""Kernel benchmark: `python -m museum_lab.bench [--json] [--quick] [--full]` (also `make bench`).

Everything is measured in one process and one run, so the ratios compare like with like on a
machine whose load changes from minute to minute: median ns/step over several repeats of the same
episode (same seed), for

- the tracking kernel at the paper's size (3 robots x 9 targets) for each tracker,
- the search kernel (4 x 8, doors, preference 0.3) for each search policy,
- the plain-Python reference model on the same configurations and random stream (shorter
  episodes; its outputs are checked bit for bit against the kernel's on those episodes),
- scaling over robots x targets at constant density (arena side 5 m * sqrt(robots / 3), doors
  scaled with it, memory grid kept at 10 x 10) and in the fixed 5 m arena, with the neighbour
  grid as chosen automatically and forced off/on,
- cold compile (fresh MUSEUM_LAB_CACHE_DIR) and import + cache load, each in a new interpreter,
- with `--full`: `make figures` at paper scale (`python -m museum_lab.sweep` over the figures'
  experiments, then `python -m museum_lab.figures`, outputs in a temp dir) into empty outputs and
  again with nothing to do, and one sweep alone (`python -m museum_lab +experiment=X -m`): job
  compute (the jobs' wall_s) against the overhead around it, start-up, figures and pictures, and
  the goals of issue 12 as wall / allowed.

No timing is asserted anywhere: speed targets are judged from this table (docs/performance.md).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .config import compose as config_compose
from .config.schema import MuseumConfig
from .config.validate import validate
from .engine import kernel, space
from .jobs import plans, records, tree
from .model import reference
from .model.params import I, KernelParams, episode_seed, pack
from .report.paper import POLICY_ORDER, TRACKER_ORDER

SIZES = ((3, 9), (10, 30), (50, 150), (200, 600))
EXPERIMENTS = ("search_memory", "tracking_algorithms", "tracking_goodrange")
SEARCH_PREFERENCE = 0.3  # mid-range of the Fig. 3 sweep
SEED = episode_seed(0, 0)


# -- configurations (composed from the real YAML groups) -----------------------------------------
def compose(*overrides: str) -> MuseumConfig:
    return config_compose.load(overrides)


def tracking_config(tracker: str) -> MuseumConfig:
    return compose(f"tracker={tracker}")


def search_config(policy: str) -> MuseumConfig:
    return compose("+experiment=search_memory", f"search_policy={policy}",
                   f"targets.preference={SEARCH_PREFERENCE}")


def scaled(base: MuseumConfig, robots: int, targets: int, size: float) -> MuseumConfig:
    """`base` with this many robots and targets in a size x size arena (doors scaled along)."""
    c = copy.deepcopy(base)
    k = size / c.world.size
    c.world.robots, c.targets.count, c.world.size = robots, targets, size
    c.world.doors = [[x * k, y * k] for x, y in c.world.doors]
    validate(c)
    return c


def with_steps(c: MuseumConfig, steps: int) -> KernelParams:
    c = copy.deepcopy(c)
    c.steps = steps
    return pack(c)


# -- timing --------------------------------------------------------------------------------------
Case = Tuple[KernelParams, int]  # kernel parameters, neighbours mode


def time_kernels(cases: Dict[Any, Case], repeats: int) -> Dict[Any, Dict[str, float]]:
    """Median and best ns/step of `repeats` runs of each case's episode. Repeats go round-robin
    over the cases, so a burst of load on the shared machine costs every case one repeat instead
    of costing one case all of them. A first run per case (compile or cache load) is discarded."""
    times: Dict[Any, List[float]] = {key: [] for key in cases}
    for p, neighbours in cases.values():
        kernel.run_episode(p, SEED, neighbours)
    for _ in range(repeats):
        for key, (p, neighbours) in cases.items():
            t0 = time.perf_counter()
            kernel.run_episode(p, SEED, neighbours)
            times[key].append(time.perf_counter() - t0)
    out = {}
    for key, (p, _) in cases.items():
        steps = int(p.ip[I.STEPS])
        med = statistics.median(times[key]) / steps * 1e9
        out[key] = {"ns_per_step": med, "ns_per_step_best": min(times[key]) / steps * 1e9,
                    "robot_steps_per_s": int(p.ip[I.ROBOTS]) / (med * 1e-9), "steps": steps,
                    "repeats": repeats}
    return out


def time_reference(p: KernelParams, repeats: int) -> Dict[str, Any]:
    """Median ns/step of the reference model, and whether the kernel's outputs on this very
    episode are identical to its outputs."""
    steps = int(p.ip[I.STEPS])
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = reference.run_episode(p, SEED)
        times.append(time.perf_counter() - t0)
    ker = kernel.run_episode(p, SEED)
    identical = all(np.array_equal(a, b, equal_nan=True) for a, b in zip(ker, out))
    return {"ns_per_step": statistics.median(times) / steps * 1e9, "steps": steps,
            "repeats": repeats, "identical": identical}


# -- sections ------------------------------------------------------------------------------------
def bench_models(quick: bool) -> Dict[str, Any]:
    """Kernel and reference per tracker (3 x 9) and per search policy (4 x 8 doors)."""
    steps = {"tracking": 5000 if quick else 45000, "search": 5000 if quick else 30000}
    ref_steps = 300 if quick else 3000
    repeats, ref_repeats = (5, 1) if quick else (15, 3)
    configs = {("tracking", t): tracking_config(t) for t in TRACKER_ORDER}
    configs.update({("search", s): search_config(s) for s in POLICY_ORDER})
    kernels = time_kernels({key: (with_steps(c, steps[key[0]]), space.NEIGHBOURS_AUTO)
                            for key, c in configs.items()}, repeats)
    out: Dict[str, Any] = {}
    for (kind, name), c in configs.items():
        ker = kernels[kind, name]
        ref = time_reference(with_steps(c, ref_steps), ref_repeats)
        out.setdefault(kind, {})[name] = {
            "robots": c.world.robots, "targets": c.targets.count, "kernel": ker, "reference": ref,
            "speedup": ref["ns_per_step"] / ker["ns_per_step"]}
    return out


def bench_scaling(quick: bool) -> List[Dict[str, Any]]:
    """Tracking (conditional) over swarm sizes, at constant density and in the fixed arena; the
    neighbour grid automatic, and forced off and on where an arena allows one."""
    base = tracking_config("conditional")
    rows, cases = [], {}
    for robots, targets in SIZES:
        work = robots * (targets + robots)  # pair tests per step without a grid
        steps = max(50, int(3e5 / work)) if quick else max(200, min(100_000, int(3e6 / work)))
        for layout, size in (("density", 5.0 * math.sqrt(robots / 3.0)), ("fixed", 5.0)):
            p = with_steps(scaled(base, robots, targets, size), steps)
            row = {"robots": robots, "targets": targets, "layout": layout, "size_m": size,
                   "grid_cells": space.neighbour_grid_size(p.fp, p.ip, space.NEIGHBOURS_AUTO)}
            modes = {"auto": space.NEIGHBOURS_AUTO}
            if space.neighbour_grid_size(p.fp, p.ip, space.NEIGHBOURS_GRID) > 1:
                modes.update(all_pairs=space.NEIGHBOURS_ALL, grid=space.NEIGHBOURS_GRID)
            cases.update({(len(rows), mode): (p, n) for mode, n in modes.items()})
            rows.append(row)
    for (k, mode), timing in time_kernels(cases, 2 if quick else 5).items():
        rows[k][mode] = timing
    return rows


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


def _jobs(sweep_dir: Path) -> List[Dict[str, float]]:
    """Per job: compute seconds, the episodes' CPU time (the wall time they would take on an idle
    core: other processes on the same core stretch their wall time, `wall_s`); when it was handed
    to the workers (the launcher writes .hydra/overrides.yaml as it starts a job) and when it ended
    (metrics.json is its last write). From metrics.json's provenance."""
    jobs = []
    for summary in sweep_dir.glob("*/" + records.SUMMARY_FILE):
        job = summary.parent
        made = records.read_job(job).record["provenance"]
        jobs.append({"compute_s": made.get("cpu_s", made["wall_s"]), "wall_s": made["wall_s"],
                     "start": (job / ".hydra" / "overrides.yaml").stat().st_mtime, "end": summary.stat().st_mtime})
    return jobs


def _compute(jobs: List[Dict[str, float]]) -> Dict[str, float]:
    return {"compute_s": sum(j["compute_s"] for j in jobs), "jobs_wall_s": sum(j["wall_s"] for j in jobs)}


# Issue 12's goals: wall <= 1.3 x compute / workers + this slack, per command.
GOAL_SLACK_S = {"warm": 3.0, "one_sweep": 2.0}


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cpu_account(wall_s: float, cpu_s: float, compute_s: float, workers: int, slack_s: float) -> Dict[str, float]:
    """Where a command's core-seconds (workers x wall) went: the jobs' episodes (`compute_s`), the
    rest of its CPU time (start-ups, planning, records, tables, drawing) and idle cores. Its goal,
    wall <= 1.3 x compute / workers + slack, holds exactly when rest + idle <= `allowed_s`."""
    return {"cpu_s": cpu_s, "rest_cpu_s": cpu_s - compute_s, "idle_core_s": workers * wall_s - cpu_s,
            "allowed_s": 0.3 * compute_s + workers * slack_s}


def bench_full() -> Dict[str, Any]:
    """`make figures` (`python -m museum_lab.reproduce`) at paper scale with a warm numba cache,
    twice into one temp outputs root: empty (its sweeps on one pool, then the figures) and with
    nothing to do; then its sweeps alone with nothing to do but their remembered plans deleted
    (every job composed, validated and checked: the planning a first run pays too). Then `python -m museum_lab +experiment=tracking_goodrange -m` alone
    into an empty root. Job compute is the jobs' episodes' CPU time (the kernel's time on an idle
    core); the rest of a command's wall time is overhead: start-up until the first
    job is handed to the workers, the workers' idle or non-episode time between the first job
    start and the last end (per job), and the figures after the last job's end."""
    from .report.commands import FIGURE_EXPERIMENTS

    experiments = list(FIGURE_EXPERIMENTS)
    workers = int(config_compose.compose([], hydra_config=True).hydra.launcher.n_jobs)
    out: Dict[str, Any] = {"experiments": experiments, "workers": workers}
    with tempfile.TemporaryDirectory(prefix="museum_lab_bench_outputs_") as tmp:
        env = dict(os.environ, MUSEUM_LAB_OUTPUTS=tmp)

        def run(*args: str) -> Tuple[float, float, float]:
            """Wall time, start time and CPU time of the command, every process it started
            included (each waits for its own children: the fork server for its workers)."""
            t0, w0, cpu0 = time.perf_counter(), time.time(), _children_cpu()
            subprocess.run([sys.executable, "-m", *args], env=env, cwd=tmp, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            return time.perf_counter() - t0, w0, _children_cpu() - cpu0

        sweeps = ["museum_lab.sweep", *(f"+experiment={e}" for e in experiments)]
        figures = ["museum_lab.figures", "--outputs", tmp]
        run("museum_lab.engine.warm")
        wall, launched, cpu = run("museum_lab.reproduce")
        jobs = {e: _jobs(Path(tmp) / e) for e in experiments}
        every = [j for js in jobs.values() for j in js]
        compute = _compute(every)["compute_s"]
        first, last = min(j["start"] for j in every), max(j["end"] for j in every)
        out["warm"] = {
            "total_s": wall, "sweeps_s": last - launched, "figures_s": launched + wall - last,
            "jobs": len(every), **_compute(every), **cpu_account(wall, cpu, compute, workers, GOAL_SLACK_S["warm"]),
            "startup_s": first - launched, "span_s": last - first, "span_efficiency": compute / (workers * (last - first)),
            "job_overhead_s": (workers * (last - first) - compute) / len(every),
            "per_experiment": {e: {"jobs": len(js), **_compute(js)} for e, js in jobs.items()}}
        out["unchanged"] = {"total_s": run("museum_lab.reproduce")[0]}
        shutil.rmtree(Path(tmp) / plans.PLANS_DIR)
        out["planning_s"] = run(*sweeps)[0]
        (Path(tmp) / tree.FIGURES_DIR / tree.STAMP_FILE).unlink()
        out["warm"]["figures_no_pictures_s"] = run(*figures, "--no-pictures")[0]
    with tempfile.TemporaryDirectory(prefix="museum_lab_bench_outputs_") as tmp:
        env = dict(os.environ, MUSEUM_LAB_OUTPUTS=tmp)
        wall, _, cpu = run("museum_lab", "+experiment=tracking_goodrange", "-m")
        one = _compute(_jobs(Path(tmp) / "tracking_goodrange"))
        out["one_sweep"] = {"experiment": "tracking_goodrange", "wall_s": wall, **one,
                            **cpu_account(wall, cpu, one["compute_s"], workers, GOAL_SLACK_S["one_sweep"])}
    w = out["warm"]
    w["efficiency"] = w["compute_s"] / (workers * w["total_s"])
    # issue 12's goals, as wall / allowed (met when <= 1); "_jobs_wall": against the jobs' wall
    # time, which the command's own CPU use stretches (the words; the lenient reading)
    o = out["one_sweep"]
    for key, wall, measured in (("warm", w["total_s"], w), ("one_sweep", o["wall_s"], o)):
        slack = GOAL_SLACK_S[key]
        out[f"goal_{key}"] = wall / (1.3 * measured["compute_s"] / workers + slack)
        out[f"goal_{key}_jobs_wall"] = wall / (1.3 * measured["jobs_wall_s"] / workers + slack)
    return out


# -- report --------------------------------------------------------------------------------------
TARGETS = (  # (label, path into the results, limit, "max"/"min"), from issues 5 and 12
    ("tracking kernel 3x9 conditional, ns/step",
     ("models", "tracking", "conditional", "kernel", "ns_per_step"), 150, "max"),
    ("search kernel 4x8 shared memory, ns/step",
     ("models", "search", "shared", "kernel", "ns_per_step"), 250, "max"),
    ("kernel / reference speed-up, worst case", ("speedup_min",), 30, "min"),
    ("200x600 constant density, us/step", ("scaling_200x600_density_us",), 50, "max"),
    ("cold compile, s", ("compile", "cold_compile_s"), 8, "max"),
    ("import + cache load (kernel only), s", ("compile", "kernel_only", "total_s"), 0.6, "max"),
    ("make figures warm / (1.3 x compute / workers + 3 s)", ("full", "goal_warm"), 1.0, "max"),
    ("make figures with nothing to do, s", ("full", "unchanged", "total_s"), 3.0, "max"),
    ("one sweep / (1.3 x compute / workers + 2 s)", ("full", "goal_one_sweep"), 1.0, "max"),
)


def _get(d: Dict[str, Any], path: Sequence[str]) -> Optional[float]:
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def check_targets(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    out = []
    for label, path, limit, kind in TARGETS:
        v = _get(res, path)
        if v is None:
            continue
        met = v <= limit if kind == "max" else v >= limit
        out.append({"target": label, "value": v, "limit": limit, "kind": kind, "met": bool(met)})
    return out


def machine() -> Dict[str, Any]:
    import numba

    return {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(),
            "load_avg_start": os.getloadavg()[0]}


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


def _fmt(v: Optional[float], unit: str = "") -> str:
    if v is None:
        return "-"
    return f"{v:,.0f}{unit}" if abs(v) >= 100 else f"{v:.3g}{unit}"


def table(res: Dict[str, Any]) -> str:
    m = res["machine"]
    lines = [f"museum_lab benchmark: {m['cpus']} CPUs, load {m['load_avg_start']:.1f} -> "
             f"{m['load_avg_end']:.1f}, python {m['python']}, numpy {m['numpy']}, numba {m['numba']}"
             f"{' (quick)' if res['quick'] else ''}", "",
             "Kernel vs reference (median ns/step; reference on shorter episodes of the same stream)",
             f"  {'scenario':9s} {'policy':12s} {'R x T':>7s} {'kernel':>8s} {'best':>8s} "
             f"{'robot-steps/s':>14s} {'reference':>10s} {'speed-up':>9s} {'identical':>9s}"]
    for kind, rows in res["models"].items():
        for name, r in rows.items():
            k, ref = r["kernel"], r["reference"]
            lines.append(f"  {kind:9s} {name:12s} {r['robots']:>3d} x {r['targets']:<3d}"
                         f"{k['ns_per_step']:>8.0f} {k['ns_per_step_best']:>8.0f} "
                         f"{k['robot_steps_per_s']:>14.3g} {ref['ns_per_step']:>10.0f} "
                         f"{r['speedup']:>8.0f}x {str(ref['identical']):>9s}")
    lines += ["", "Scaling, tracking (conditional): ns/step with the neighbour grid automatic / off / on",
              f"  {'R x T':>9s} {'layout':8s} {'arena m':>8s} {'cells':>6s} {'auto':>10s} "
              f"{'all pairs':>10s} {'grid':>10s} {'robot-steps/s':>14s}"]
    for r in res["scaling"]:
        lines.append(f"  {r['robots']:>4d} x {r['targets']:<4d}{r['layout']:8s} {r['size_m']:>8.1f} "
                     f"{r['grid_cells']:>6d} {_fmt(r['auto']['ns_per_step']):>10s} "
                     f"{_fmt(_get(r, ('all_pairs', 'ns_per_step'))):>10s} "
                     f"{_fmt(_get(r, ('grid', 'ns_per_step'))):>10s} "
                     f"{r['auto']['robot_steps_per_s']:>14.3g}")
    if "compile" in res:
        c = res["compile"]
        lines += ["", "Compile and load (fresh interpreters)",
                  f"  cold compile (fresh cache):        {c['cold_compile_s']:.2f} s"]
        if "cold_phases" in c:
            ph = c["cold_phases"]
            lines.append(f"    in this process: entry {ph['entry_s']:.2f} s, {ph['callees']} callees "
                         f"{ph['callees_s']:.2f} s (the rest from the second process's cache), LLVM "
                         f"{ph['llvm_s']:.2f} s of these; numba start-up and waiting "
                         f"{c['cold_compile_s'] - ph['entry_s'] - ph['callees_s']:.2f} s")
        for key, label in (("kernel_only", "import kernel + cache load:"),
                           ("worker", "import jobs.run + cache load:")):
            lines.append(f"  {label:34s} {c[key]['total_s']:.2f} s (import {c[key]['import_s']:.2f} + "
                         f"load {c[key]['first_call_s']:.2f})")
    if "full" in res:
        f = res["full"]
        w, u, o = f["warm"], f["unchanged"], f["one_sweep"]
        lines += ["", f"make figures at paper scale, warm numba cache, {f['workers']} workers "
                      f"({', '.join(f['experiments'])})",
                  f"  empty outputs:    {w['total_s']:5.1f} s = sweeps {w['sweeps_s']:.1f} + figures "
                  f"{w['figures_s']:.1f} after the last job ({w['figures_no_pictures_s']:.1f} alone with "
                  f"--no-pictures); {w['jobs']} jobs, "
                  f"compute {w['compute_s']:.1f} s of CPU (ideal {w['compute_s'] / f['workers']:.1f} s; the "
                  f"jobs' wall {w['jobs_wall_s']:.1f} s), efficiency {w['efficiency']:.2f}",
                  f"    sweeps: start-up {w['startup_s']:.1f} s to the first job handed out, span "
                  f"{w['span_s']:.1f} s (workers {100 * w['span_efficiency']:.0f} % in episodes), per-job "
                  f"overhead {w['job_overhead_s']:.2f} s",
                  f"    CPU {w['cpu_s']:.1f} s = episodes {w['compute_s']:.1f} + the rest {w['rest_cpu_s']:.1f} "
                  f"(start-ups, planning, records, tables, drawing); cores idle {w['idle_core_s']:.1f} s; "
                  f"the goal allows rest + idle {w['allowed_s']:.1f} s (0.3 x episodes + {f['workers']} x {GOAL_SLACK_S['warm']:g} s)",
                  f"    planning alone (compose, validate, check every job; nothing to run): {f['planning_s']:.1f} s",
                  f"  nothing to do:    {u['total_s']:5.1f} s",
                  f"  one sweep ({o['experiment']}, python -m museum_lab ... -m): {o['wall_s']:.1f} s, "
                  f"compute {o['compute_s']:.1f} s of CPU (the jobs' wall {o['jobs_wall_s']:.1f} s); the rest "
                  f"{o['rest_cpu_s']:.1f} s + idle {o['idle_core_s']:.1f} s against {o['allowed_s']:.1f} s allowed"]
        for e, x in w["per_experiment"].items():
            lines.append(f"    {e:20s} {x['jobs']:3d} jobs  compute {x['compute_s']:5.1f} s")
        lines.append(f"  the goals below against the jobs' wall time instead (their CPU time stretched by the "
                     f"command's own): warm {f['goal_warm_jobs_wall']:.2f}, one sweep {f['goal_one_sweep_jobs_wall']:.2f}")
    lines += ["", "Targets"]
    for t in res["targets"]:
        op = "<=" if t["kind"] == "max" else ">="
        verdict = "met    " if t["met"] else "NOT met"
        lines.append(f"  {verdict} {t['target']:44s} {t['value']:10.3g} {op} {t['limit']}")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON instead of the table")
    ap.add_argument("--quick", action="store_true", help="short episodes and few repeats (seconds)")
    ap.add_argument("--full", action="store_true", help="also time the paper-scale reproduction (minutes)")
    ap.add_argument("--no-compile", action="store_true",
                    help="skip the cold-compile and cache-load interpreters")
    a = ap.parse_args(argv)
    res = measure(quick=a.quick, compile_times=not a.no_compile, full=a.full)
    print(json.dumps(res, indent=1) if a.json else table(res), flush=True)
    return res


if __name__ == "__main__":
    main()
