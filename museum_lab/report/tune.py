"""Report the Optuna search of `+experiment=tune_goodrange`: the best good range found and how it
compares with the paper's "about 90 % of the sensor range".

    python -m museum_lab.tune [--select "episodes=10"] [--plot outputs/figures/tune_goodrange.png]

Reads the trials' job directories (one per distinct setting, with each trial's CI), not the
sqlite study, so it needs no `[tune]` extra and ignores duplicate trials of a resumed study.
Trials are compared only within one setting (same episodes, steps, world, ...): the one with the
most work among those matching --select.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..config.schema import MuseumConfig
from ..jobs import records, tree
from .paper import PAPER_BEST_GOOD_FRACTION

NAME = "tune_goodrange"


def _setting(c: MuseumConfig) -> str:
    """Hash of everything the study does not search."""
    return records.config_hash(replace(c, tracker=replace(c.tracker, good_range=None, reduction_ratio=0.0)))


def trials(exp_dir: Path, select: str = "") -> List[Dict]:
    jobs = [j for j in tree.complete_jobs(exp_dir, select) if j.config.tracker.good_range is not None]
    if not jobs:
        return []
    key = _setting(jobs[0].config)
    out = []
    for job in jobs:
        c = job.config
        if _setting(c) == key:
            s = job.record["summary"][c.metrics.headline]
            out.append({"good_range": c.tracker.good_range, "reduction_ratio": c.tracker.reduction_ratio,
                        "mean": s["mean"], "ci": s["ci"], "n": s["n"], "metric": c.metrics.headline,
                        "sensor_range": c.world.sensor_range, "episodes": c.episodes, "steps": c.steps,
                        "job_dir": str(job.dir)})
    return sorted(out, key=lambda t: t["good_range"])


def report(exp_dir: Path, select: str = "") -> Dict:
    """Best trial, the plateau of trials within the best one's CI, and the paper comparison."""
    ts = trials(exp_dir, select)
    if not ts:
        raise SystemExit(f"no complete tune trials under {exp_dir}")
    best = max(ts, key=lambda t: t["mean"])
    floor = best["mean"] - (best["ci"] if np.isfinite(best["ci"]) else 0.0)
    plateau = [t["good_range"] for t in ts if t["mean"] >= floor]
    sensor = best["sensor_range"]
    paper = PAPER_BEST_GOOD_FRACTION * sensor
    near = min(ts, key=lambda t: abs(t["good_range"] - paper))
    return {"n_trials": len(ts), "best": best, "plateau": (min(plateau), max(plateau)),
            "fraction_of_sensor": best["good_range"] / sensor, "paper_good_range": paper,
            "nearest_paper": near, "nearest_paper_on_plateau": near["mean"] >= floor, "trials": ts}


def format_report(r: Dict) -> str:
    b, near = r["best"], r["nearest_paper"]
    m, sensor = b["metric"], b["sensor_range"]
    lo, hi = r["plateau"]
    return "\n".join([
        f"{r['n_trials']} trials ({b['episodes']} episodes x {b['steps']} steps each)",
        f"best good range {b['good_range']:.3f} m = {100 * r['fraction_of_sensor']:.0f} % of the sensor range "
        f"({sensor:g} m), reduction ratio {b['reduction_ratio']:.3g}: {m} = {b['mean']:.3f} ± {b['ci']:.3f}",
        f"within that CI of the best: good ranges {lo:.3f}-{hi:.3f} m "
        f"({100 * lo / sensor:.0f}-{100 * hi / sensor:.0f} % of the sensor range)",
        f"paper: about {100 * PAPER_BEST_GOOD_FRACTION:.0f} % = {r['paper_good_range']:.3f} m; nearest trial "
        f"{near['good_range']:.3f} m: {m} = {near['mean']:.3f} ± {near['ci']:.3f}"
        f" ({'within' if r['nearest_paper_on_plateau'] else 'below'} the best trial's CI)",
    ])


def plot(exp_dir: Path, path: Path, select: str = "") -> Path:
    r = report(exp_dir, select)
    ts, b = r["trials"], r["best"]
    x = np.array([t["good_range"] for t in ts])
    y = np.array([t["mean"] for t in ts])
    ci = np.nan_to_num(np.array([t["ci"] for t in ts]))
    fig = Figure(figsize=(6.0, 4.0))
    ax = fig.subplots()
    ax.axvspan(*r["plateau"], color="0.9", label="within the best trial's CI")
    ax.errorbar(x, y, yerr=ci, fmt="o", ms=4, color="#2166ac", ecolor="#92c5de", label="trials (95 % CI)")
    ax.plot(b["good_range"], b["mean"], "*", ms=14, color="#b2182b", label=f"best: {b['good_range']:.3f} m")
    ax.axvline(r["paper_good_range"], ls="--", color="black", lw=1,
               label=f"paper: {100 * PAPER_BEST_GOOD_FRACTION:.0f} % of sensor range")
    ax.set_xlabel("good range (m)")
    ax.set_ylabel(f"{b['metric']} (mean over {b['episodes']} episodes)")
    ax.set_title(f"Optuna search of the good range ({r['n_trials']} trials)", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.tune", description=__doc__.split("\n\n")[0])
    ap.add_argument("--outputs", type=Path, default=records.outputs_root(), help="default: $MUSEUM_LAB_OUTPUTS or outputs/")
    ap.add_argument("--select", default="", help='only trials with these values, e.g. "episodes=10"')
    ap.add_argument("--plot", type=Path, help="also draw P against the good range into this PNG")
    a = ap.parse_args(argv)
    print(format_report(report(a.outputs / NAME, a.select)))
    if a.plot:
        print(plot(a.outputs / NAME, a.plot, a.select))
