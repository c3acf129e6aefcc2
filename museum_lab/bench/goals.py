"""The goals each result is judged against (issues 5 and 12), and the check."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

# Issue 12's goals: wall <= 1.3 x compute / workers + this slack, per command.
GOAL_SLACK_S = {"warm": 3.0, "one_sweep": 2.0}

TARGETS = (  # (label, path into the results, limit, "max"/"min")
    ("tracking kernel 3x9 conditional, ns/step",
     ("models", "tracking", "conditional", "kernel", "ns_per_step"), 150, "max"),
    ("search kernel 4x8 shared memory, ns/step",
     ("models", "search", "shared", "kernel", "ns_per_step"), 250, "max"),
    ("kernel / reference speed-up, worst case", ("speedup_min",), 30, "min"),
    ("200x600 constant density, us/step", ("scaling_200x600_density_us",), 50, "max"),
    ("cold compile, s", ("compile", "cold_compile_s"), 8, "max"),
    ("import + cache load (kernel only), s", ("compile", "kernel_only", "total_s"), 0.6, "max"),
    (f"make figures warm / (1.3 x compute / workers + {GOAL_SLACK_S['warm']:g} s)",
     ("full", "goal_warm"), 1.0, "max"),
    ("make figures with nothing to do, s", ("full", "unchanged", "total_s"), 3.0, "max"),
    (f"one sweep / (1.3 x compute / workers + {GOAL_SLACK_S['one_sweep']:g} s)",
     ("full", "goal_one_sweep"), 1.0, "max"),
    ("vector env / VMAS env-steps/s at N = 1024", ("env", "ratio_vs_vmas", "1024"), 50, "min"),
    ("parallel env / MPE2 env-steps/s", ("env", "ratio_parallel_vs_mpe2"), 3, "min"),
)


def value_at(res: Dict[str, Any], path: Sequence[str]) -> Optional[float]:
    """The result at `path` (keys into nested dicts), None where a section was not measured."""
    for k in path:
        if not isinstance(res, dict) or k not in res:
            return None
        res = res[k]
    return res


def check_targets(res: Dict[str, Any]) -> List[Dict[str, Any]]:
    out = []
    for label, path, limit, kind in TARGETS:
        v = value_at(res, path)
        if v is None:
            continue
        met = v <= limit if kind == "max" else v >= limit
        out.append({"target": label, "value": v, "limit": limit, "kind": kind, "met": bool(met)})
    return out
