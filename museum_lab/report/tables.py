"""The Fig. 3-5 tables (one row per plotted point, with the jobs it comes from) and their
markdown: fig*.md pages and the tables in claims.md."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
import pandas as pd

from .paper import POLICY_ORDER, TRACKER_ORDER, ordered
from .select import Selection
from .stats import mean_ci


def _jobs(g: pd.DataFrame) -> str:
    return ";".join(sorted(set(g["job_dir"])))


def fig3_table(ep: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (policy, pref), g in ep.groupby(["search_policy.name", "targets.preference"]):
        pf, pf_ci, _ = mean_ci(g["pf"])
        ss, ss_ci, n_ss = mean_ci(g["ss_mean"])
        done, open_ = float(g["n_searches"].sum()), float(g["n_censored"].sum())
        rows.append({"search_policy": policy, "preference": pref, "pf": pf, "pf_ci95": pf_ci,
                     "ss_mean": ss, "ss_ci95": ss_ci, "n_episodes": len(g), "n_ss_episodes": n_ss,
                     "searches": int(done), "censored": int(open_),
                     "censored_fraction": open_ / (done + open_) if done + open_ else math.nan,
                     "censored_steps_mean": mean_ci(g["censored_steps_mean"])[0], "jobs": _jobs(g)})
    t = pd.DataFrame(rows)
    order = {p: i for i, p in enumerate(ordered(t["search_policy"], POLICY_ORDER))}
    return t.sort_values(["search_policy", "preference"], key=lambda s: s.map(order) if s.name == "search_policy"
                         else s, ignore_index=True)


def fig4_table(ep: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for tracker, g in ep.groupby("tracker.name"):
        p, ci, _ = mean_ci(g["P"])
        rows.append({"tracker": tracker, "weighting": g["tracker.weighting"].iloc[0],
                     "good_range": g["tracker.good_range"].iloc[0], "P_mean": p, "P_ci95": ci,
                     "n_episodes": len(g), "jobs": _jobs(g)})
    t = pd.DataFrame(rows)
    order = ordered(t["tracker"], TRACKER_ORDER)
    return t.set_index("tracker").loc[order].reset_index()


def fig5_table(ep: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for gr, g in ep.groupby("tracker.good_range"):
        p, ci, _ = mean_ci(g["P"])
        sensor = float(g["world.sensor_range"].iloc[0])
        rows.append({"good_range": gr, "good_range_fraction": gr / sensor, "P_mean": p, "P_ci95": ci,
                     "n_episodes": len(g), "jobs": _jobs(g)})
    return pd.DataFrame(rows).sort_values("good_range", ignore_index=True)


_FORMATS = {"preference": ".2f", "pf": ".3f", "pf_ci95": ".3f", "ss_mean": ".1f", "ss_ci95": ".1f",
            "censored_fraction": ".3f", "censored_steps_mean": ".0f", "good_range": ".2f",
            "good_range_fraction": ".2f"}


def markdown(df: pd.DataFrame) -> str:
    """A pipe table, numbers formatted per column, "–" for a missing value."""
    def cell(col: str, v) -> str:
        if isinstance(v, (float, np.floating)):
            return "–" if not math.isfinite(v) else format(v, _FORMATS.get(col, ".3f"))
        return "–" if v is None else str(v)

    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(c, v) for c, v in zip(df.columns, row)) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines)


def figure_md(title: str, caption: str, sel: Selection, t: Optional[pd.DataFrame]) -> str:
    """A figure's fig*.md: caption, where its jobs came from, its table (or why there is none)."""
    parts = [f"# {title}", "", caption, "", f"Source: {sel.source()}."]
    if sel.missing:
        parts.append(f"Missing jobs (not in this table): {', '.join(sel.missing)}.")
    if t is None:
        parts += ["", f"**No complete jobs: this figure was not drawn.** Run "
                      f"`python -m museum_lab +experiment={sel.experiment} episodes={sel.episodes} "
                      f"steps={sel.steps} -m` first."]
    else:
        parts += ["", markdown(t.drop(columns="jobs")), "", "Jobs (relative to outputs/):", ""]
        parts += [f"- `{j}`" for j in sorted(set(sel.jobs["job_dir"]))]
    return "\n".join(parts) + "\n"
