"""`--full`: `make figures` at paper scale (`python -m museum_lab.reproduce`, outputs in a temp
dir) into empty outputs and again with nothing to do, its sweeps' planning alone, and one sweep
alone (`python -m museum_lab +experiment=X -m`): job compute (the jobs' episodes' CPU time)
against everything else every process of the command spent, idle cores, and the goals of issue 12
as wall / allowed."""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Tuple

from ..config import compose as config_compose
from ..jobs import plans, records, tree
from ..report.commands import FIGURE_EXPERIMENTS
from .goals import GOAL_SLACK_S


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
    (every job composed, validated and checked: the planning a first run pays too). Then `python
    -m museum_lab +experiment=tracking_goodrange -m` alone into an empty root. Job compute is the
    jobs' episodes' CPU time (the kernel's time on an idle core); the rest of a command's wall time
    is overhead: start-up until the first job is handed to the workers, the workers' idle or
    non-episode time between the first job start and the last end (per job), and the figures
    after the last job's end."""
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

