"""The benchmark's results as the printed table: one block per section measured, then the goals."""

from __future__ import annotations

from typing import Any, Dict, Optional

from .goals import GOAL_SLACK_S, value_at


def _fmt(v: Optional[float]) -> str:
    """A timing in the scaling block, or '-' where a variant was not timed."""
    if v is None:
        return "-"
    return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"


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
                     f"{_fmt(value_at(r, ('all_pairs', 'ns_per_step'))):>10s} "
                     f"{_fmt(value_at(r, ('grid', 'ns_per_step'))):>10s} "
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
    return "\n".join(lines + ["", targets(res)])


def targets(res: Dict[str, Any]) -> str:
    lines = ["Targets"]
    for t in res["targets"]:
        op = "<=" if t["kind"] == "max" else ">="
        verdict = "met    " if t["met"] else "NOT met"
        lines.append(f"  {verdict} {t['target']:44s} {t['value']:10.3g} {op} {t['limit']}")
    return "\n".join(lines)
