"""The Fig. 3-6 tables (one row per plotted point, with the jobs it comes from) and the evaluate
experiment's, the paired differences between the settings each compares, and their markdown:
fig*.md and evaluate.md pages and the tables in claims.md."""

from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from .paper import DESIGN_ORDER, POLICY_ORDER, TRACKER_ORDER, UNWATCHED, design_baseline, ordered
from .select import Selection, scale_line
from .stats import Diff, mean_ci, paired
from .verdicts import GOOD, POLICY, PREF, TRACKER, paper_good_range, same_as


def _jobs(g: pd.DataFrame) -> str:
    return ";".join(sorted(set(g["job_dir"])))


def _estimate(g: pd.DataFrame, metric: str, name: str) -> Dict[str, float]:
    """{name: mean, <name without _mean>_ci95: t half-width} of a metric over the episodes."""
    m, ci, _ = mean_ci(g[metric])
    return {name: m, f"{name.removesuffix('_mean')}_ci95": ci}


def _sort(t: pd.DataFrame, orders: Dict[str, List[str]], then: Sequence[str]) -> pd.DataFrame:
    """Rows by the named variants' paper order, then by the numeric columns `then`."""
    rank = {col: {v: i for i, v in enumerate(ordered(t[col], order))} for col, order in orders.items()}
    return t.sort_values([*orders, *then], key=lambda s: s.map(rank[s.name]) if s.name in rank else s,
                         ignore_index=True)


def _with(ep: pd.DataFrame, metrics: Sequence[str]) -> pd.DataFrame:
    """`ep` with a NaN column for each of `metrics` it lacks: results kept from before a metric
    existed (reuse=any)."""
    return ep.reindex(columns=ep.columns.union(metrics, sort=False))


# per-episode search diagnostics Fig. 3's table gives the mean of (fresh_rate also its interval)
DIAGNOSTICS = ("trail_goal_share", "wall_time_share", "door_time_share", "search_speed")


def fig3_table(ep: pd.DataFrame) -> pd.DataFrame:
    ep = _with(ep, ["fresh_rate", *DIAGNOSTICS])
    rows = []
    for (policy, pref), g in ep.groupby([POLICY, PREF]):
        done, open_ = float(g["n_searches"].sum()), float(g["n_censored"].sum())
        rows.append({"search_policy": policy, "preference": pref, **_estimate(g, "pf", "pf"),
                     **_estimate(g, "ss_mean", "ss_mean"), "n_episodes": len(g),
                     "n_ss_episodes": mean_ci(g["ss_mean"])[2], **_estimate(g, "ss_new", "ss_new_mean"),
                     "drift_fraction_mean": mean_ci(g["drift_fraction"])[0],
                     "reacquisitions_mean": mean_ci(g["reacquisitions"])[0],
                     **_estimate(g, "fresh_rate", "fresh_rate_mean"),
                     **{f"{d}_mean": mean_ci(g[d])[0] for d in DIAGNOSTICS},
                     "searches": int(done), "censored": int(open_),
                     "censored_fraction": open_ / (done + open_) if done + open_ else math.nan,
                     "censored_steps_mean": mean_ci(g["censored_steps_mean"])[0], "jobs": _jobs(g)})
    return _sort(pd.DataFrame(rows), {"search_policy": POLICY_ORDER}, ["preference"])


def fig4_table(ep: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for tracker, g in ep.groupby(TRACKER):
        rows.append({"tracker": tracker, "weighting": g["tracker.weighting"].iloc[0],
                     "good_range": g[GOOD].iloc[0], **_estimate(g, "P", "P_mean"),
                     "n_episodes": len(g), "jobs": _jobs(g)})
    return _sort(pd.DataFrame(rows), {"tracker": TRACKER_ORDER}, [])


def fig5_table(ep: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for gr, g in ep.groupby(GOOD):
        sensor = float(g["world.sensor_range"].iloc[0])
        rows.append({"good_range": gr, "good_range_fraction": gr / sensor,
                     "same_as": same_as(gr, sensor), **_estimate(g, "P", "P_mean"),
                     "n_episodes": len(g), "jobs": _jobs(g)})
    return pd.DataFrame(rows).sort_values("good_range", ignore_index=True)


# the redundancy metrics: shares of the finds and of the tracking that add nothing to P (model/metrics.py)
REDUNDANCY = ("finds_redundant", "redundant_share")


def fig6_table(ep: pd.DataFrame, order: Sequence[str] = POLICY_ORDER) -> pd.DataFrame:
    """Fig. 6's rows: a search policy (named by POLICY, in `order`), tracker and preference each."""
    ep = _with(ep, REDUNDANCY)
    rows = []
    for (policy, tracker, pref), g in ep.groupby([POLICY, TRACKER, PREF]):
        rows.append({"search_policy": policy, "tracker": tracker, "preference": pref, **_estimate(g, "pf", "pf"),
                     **_estimate(g, "P", "P_mean"), **_estimate(g, "ss_new", "ss_new_mean"),
                     **_estimate(g, "drift_fraction", "drift_fraction_mean"),
                     "losses_exit_mean": mean_ci(g["losses_exit"])[0],
                     "losses_drift_mean": mean_ci(g["losses_drift"])[0],
                     **_estimate(g, "finds_redundant", "finds_redundant_mean"),
                     **_estimate(g, "redundant_share", "redundant_share_mean"),
                     "n_episodes": len(g), "jobs": _jobs(g)})
    return _sort(pd.DataFrame(rows), {"search_policy": list(order), "tracker": TRACKER_ORDER}, ["preference"])


def _named(metric: str, a: str, b: str) -> str:
    """A difference's name in the tables: `ss_mean(local) − ss_mean(none)`."""
    return f"{metric}({a}) − {metric}({b})"


def differences(ep: pd.DataFrame, key: str, pairs: Sequence[Tuple[object, object]], metric: str,
                within: Sequence[str] = (), label: str = "{}") -> pd.DataFrame:
    """One row per pair (a, b) (per combination of the `within` columns' values): mean(a) − mean(b)
    of `metric` over the episodes whose `key` is a resp. b, paired by episode seed (`stats.paired`
    says when it cannot)."""
    # tracker.name -> tracker, targets.preference -> preference
    head = [w.removesuffix(".name").rsplit(".", 1)[-1] for w in within]
    rows = []
    for w, g in ep.groupby(list(within)) if within else [((), ep)]:
        for a, b in pairs:
            ga, gb = g[g[key] == a], g[g[key] == b]
            if len(ga) and len(gb):
                d = paired(ga, gb, metric)
                rows.append({**dict(zip(head, w)),
                             "difference": _named(metric, label.format(a), label.format(b)),
                             "estimate": d.est, "ci95": d.half, "n": d.n, "pairing": d.method})
    return pd.DataFrame(rows, columns=[*head, "difference", "estimate", "ci95", "n", "pairing"])


FIG3_PAIRS = [("local", "none"), ("shared", "none"), ("shared", "local")]
FIG3_DIAGNOSTICS = ("fresh_rate", *DIAGNOSTICS)


def fig3_differences(ep: pd.DataFrame, t: pd.DataFrame) -> pd.DataFrame:
    """Each pair of policies per preference: ss, then each search diagnostic. A diagnostic absent
    from the episodes (results kept from before it existed) is left out, and so is a pair no
    episode has it for in both settings (trail_goal_share: no memory goals without memory)."""
    diagnostics = [differences(ep, POLICY, FIG3_PAIRS, m, [PREF]) for m in FIG3_DIAGNOSTICS if m in ep]
    return pd.concat([differences(ep, POLICY, FIG3_PAIRS, "ss_mean", [PREF]), *(d[d["n"] > 0] for d in diagnostics)],
                     ignore_index=True)


def fig3_difference_tables(d: pd.DataFrame) -> List[pd.DataFrame]:
    """fig3.md's differences: ss as a row per pair, then the diagnostics a column each, a row per
    preference and pair (`estimate ± ci95`, the pairing named where the seeds differ; n = the
    pairs, a range where the diagnostics' differ)."""
    pairs = [f"{a} − {b}" for a, b in FIG3_PAIRS]
    named = {_named(m, a, b): (m, pair) for m in FIG3_DIAGNOSTICS for (a, b), pair in zip(FIG3_PAIRS, pairs)}
    diag = d[d["difference"].isin(named)]
    rows = []
    pair_of = pd.Categorical(diag["difference"].map(lambda x: named[x][1]), categories=pairs)  # sorted as FIG3_PAIRS
    for (pref, pair), g in diag.groupby([diag["preference"].to_numpy(), pair_of], observed=True):
        cells = {named[r.difference][0]: Diff(r.estimate, r.ci95, r.n, r.pairing).estimate()
                 + ("" if r.pairing == "paired" else f" ({r.pairing})") for r in g.itertuples()}
        lo, hi = g["n"].min(), g["n"].max()
        rows.append({"preference": pref, "pair": pair, **cells, "n": str(lo) if lo == hi else f"{lo}–{hi}"})
    if not rows:
        return [d]
    present = [m for m in FIG3_DIAGNOSTICS if any(m in row for row in rows)]
    return [d.drop(diag.index), pd.DataFrame(rows, columns=["preference", "pair", *present, "n"])]


def fig4_differences(ep: pd.DataFrame, t: pd.DataFrame) -> pd.DataFrame:
    """Each tracker against each before it in Fig. 4's order."""
    order = ordered(ep[TRACKER], TRACKER_ORDER)
    return differences(ep, TRACKER, [(b, a) for i, b in enumerate(order) for a in order[:i]], "P")


def fig5_differences(ep: pd.DataFrame, t: pd.DataFrame) -> pd.DataFrame:
    """Each good range against the paper's 90 % of the sensor range, and the best against each other."""
    grs = list(t["good_range"])
    best = t.loc[t["P_mean"].idxmax(), "good_range"]
    paper = paper_good_range(grs, float(ep["world.sensor_range"].iloc[0]))
    pairs = [(g, paper) for g in grs if paper is not None and g != paper] + [(best, g) for g in grs if g != best]
    return differences(ep, GOOD, list(dict.fromkeys(pairs)), "P", label="{:.2f} m")  # best − 0.45 once


def fig6_differences(ep: pd.DataFrame, t: pd.DataFrame) -> pd.DataFrame:
    """Each memory against none, per tracker and preference: P, ss_new (the search a tracker leads
    to), then the redundancy shares (what the finds and the tracking add to P)."""
    pairs = [(p, "none") for p in ordered(ep[POLICY], POLICY_ORDER) if p != "none"]
    ep = _with(ep, REDUNDANCY)
    return pd.concat([_sort(differences(ep, POLICY, pairs, metric, [TRACKER, PREF]), {"tracker": TRACKER_ORDER},
                            ["preference"]) for metric in ("P", "ss_new", *REDUNDANCY)], ignore_index=True)


# Fig. 8: the memory designs (conf/memory_design/), named from the keys each sets
_DESIGN_KEYS = (("search_policy.update", "searching", "searchers"), ("search_policy.goals", "spread", "spread"),
                ("search_policy.occupied", "avoid", "avoid"), ("search_policy.ends_on", "unwatched", "unwatched"))


def designed(ep: pd.DataFrame) -> pd.DataFrame:
    """The episodes with POLICY naming their memory design: none, paper, or the designs' keys set
    (without memory only the end of a search: none, none+unwatched)."""
    def name(row) -> str:
        if row["search_policy.memory"] == "none":
            return "none+" + UNWATCHED if row.get("search_policy.ends_on") == UNWATCHED else "none"
        return "+".join(label for key, value, label in _DESIGN_KEYS if row.get(key) == value) or "paper"

    return ep.assign(**{POLICY: ep.apply(name, axis=1)})


def fig8_table(ep: pd.DataFrame) -> pd.DataFrame:
    return fig6_table(designed(ep), DESIGN_ORDER)


def fig8_differences(ep: pd.DataFrame, t: pd.DataFrame) -> pd.DataFrame:
    """P of each design against no memory, against the paper's rule and, for a design that changes
    the end of a search, against no memory with that end (design_baseline); then finds_redundant
    against no memory. Per tracker and preference: which design makes shared memory raise P."""
    ep = _with(designed(ep), REDUNDANCY)
    present = ordered(ep[POLICY], DESIGN_ORDER)
    memory = [d for d in present if not d.startswith("none")]
    parts = [("none", "P", [d for d in present if d != "none"]),
             ("paper", "P", [d for d in memory if d != "paper"]),
             ("none+" + UNWATCHED, "P", [d for d in memory if design_baseline(d) != "none"]),
             ("none", "finds_redundant", [d for d in present if d != "none"])]
    return pd.concat([_sort(differences(ep, POLICY, [(d, b) for d in designs], metric, [TRACKER, PREF]),
                            {"tracker": TRACKER_ORDER}, ["preference"])
                      for b, metric, designs in parts if b in present and designs], ignore_index=True)


RANGE, LOSS = "comm.range", "comm.loss"


def comm_range(ep: pd.DataFrame) -> pd.Series:
    """comm.range with null (unlimited) as inf, so it groups, sorts and plots as a number."""
    return pd.to_numeric(ep[RANGE], errors="coerce").fillna(math.inf)


def fig7_table(ep: pd.DataFrame) -> pd.DataFrame:
    """Shared memory over imperfect communication: a row per preference, range and loss."""
    ep = ep.assign(**{RANGE: comm_range(ep)})
    rows = []
    for (pref, r, loss), g in ep.groupby([PREF, RANGE, LOSS]):
        rows.append({"preference": pref, "range": r, "loss": loss, **_estimate(g, "pf", "pf"),
                     **_estimate(g, "ss_new", "ss_new_mean"), **_estimate(g, "ss_mean", "ss_mean"),
                     **_estimate(g, "P", "P_mean"), "n_episodes": len(g), "jobs": _jobs(g)})
    return pd.DataFrame(rows).sort_values(["preference", "range", "loss"], ignore_index=True)


def fig7_differences(ep: pd.DataFrame, t: pd.DataFrame) -> pd.DataFrame:
    """ss_new of each range and loss against range 0 (nobody receives: local memory exactly, so
    its losses are one setting) and against perfect communication (unlimited range, no loss),
    per preference, paired by seed: where sharing stops paying."""
    r = comm_range(ep)
    keys = sorted(set(zip(r, ep[LOSS])))
    nobody = [k for k in keys if k[0] == 0.0][:1]  # one of range 0's equal jobs
    keep = (r > 0.0) | (ep[LOSS] == (nobody[0][1] if nobody else math.nan))
    ep = ep[keep].assign(setting=[_comm_setting(a, b) for a, b in zip(r[keep], ep[LOSS][keep])])
    sending = [k for k in keys if k[0] > 0.0]
    perfect = [k for k in keys if k == (math.inf, 0.0)]
    pairs = [(k, b) for b in nobody for k in sending] + [(k, b) for b in perfect for k in nobody + sending if k != b]
    pairs = [(_comm_setting(*k), _comm_setting(*b)) for k, b in pairs]
    return _sort(differences(ep, "setting", pairs, "ss_new", [PREF]), {}, ["preference"])


def _comm_setting(r: float, loss: float) -> str:
    return "range 0 m (= local)" if r == 0.0 else f"range {'unlimited' if math.isinf(r) else f'{r:g} m'}, loss {loss:g}"


SEARCHING = "doors"  # targets.kind where targets come and go: search steps count there


def evaluate_table(ep: pd.DataFrame, scenarios: Sequence[str], controllers: Sequence[str]) -> pd.DataFrame:
    """A row per scenario and policy (columns `scenario`, `policy`: report/evaluate.py), in the
    sweep's order, the controllers first: P, and ss where targets come and go."""
    rows = []
    for (scenario, policy), g in ep.groupby(["scenario", "policy"]):
        ss = _estimate(g, "ss_mean", "ss_mean") if (g["targets.kind"] == SEARCHING).all() else {}
        rows.append({"scenario": scenario, "policy": policy, **_estimate(g, "P", "P_mean"), **ss,
                     "n_episodes": len(g), "jobs": _jobs(g)})
    return _sort(pd.DataFrame(rows), {"scenario": list(scenarios), "policy": list(controllers)}, [])


def evaluate_differences(ep: pd.DataFrame, controllers: Sequence[str]) -> pd.DataFrame:
    """Each policy against each of `controllers` (a controller against those before it), per
    scenario: P, and ss where targets come and go."""
    later = {b: controllers[:i] for i, b in enumerate(controllers)}
    pairs = [(p, b) for p in ordered(ep["policy"], list(controllers)) for b in later.get(p, controllers)]
    return pd.concat([differences(ep, "policy", pairs, "P", within=["scenario"]),
                      differences(ep[ep["targets.kind"] == SEARCHING], "policy", pairs, "ss_mean", within=["scenario"])],
                     ignore_index=True)


_FORMATS = {"preference": ".2f", "pf": ".3f", "pf_ci95": ".3f", "ss_mean": ".1f", "ss_ci95": ".1f",
            "ss_new_mean": ".1f", "ss_new_ci95": ".1f", "reacquisitions_mean": ".1f",
            "fresh_rate_mean": ".2f", "fresh_rate_ci95": ".2f",
            "losses_exit_mean": ".1f", "losses_drift_mean": ".1f",
            "censored_fraction": ".3f", "censored_steps_mean": ".0f", "good_range": ".2f",
            "good_range_fraction": ".2f", "range": ".1f", "loss": ".1f"}


def markdown(df: pd.DataFrame) -> str:
    """A pipe table, numbers formatted per column, "–" for a missing value, "∞" for an unlimited one."""
    def cell(col: str, v) -> str:
        if isinstance(v, (float, np.floating)):
            if math.isinf(v):
                return "∞" if v > 0 else "−∞"
            return "–" if math.isnan(v) else format(v, _FORMATS.get(col, ".3f"))
        return "–" if v is None else str(v)

    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(c, v) for c, v in zip(df.columns, row)) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines)


def figure_md(title: str, caption: str, sel: Selection, t: Optional[pd.DataFrame],
              diffs: Optional[pd.DataFrame] = None,
              layout: Callable[[pd.DataFrame], List[pd.DataFrame]] = lambda d: [d]) -> str:
    """A figure's fig*.md: caption, where its jobs came from, its table (or why there is none) and
    the paired differences between the settings it compares, in the tables `layout` makes of them."""
    parts = [scale_line([sel]), "", f"# {title}", "", caption, "", f"Source: {sel.source()}."]
    if sel.missing:
        parts.append(f"Missing jobs (not in this table): {', '.join(sel.missing)}.")
    if t is None:
        parts += ["", f"**No complete jobs: this figure was not drawn.** Run `{sel.command()}` first."]
        return "\n".join(parts) + "\n"
    parts += ["", markdown(t.drop(columns="jobs"))]
    if diffs is not None:
        unpaired = diffs[diffs["pairing"] != "paired"]
        parts += ["", "Differences, paired by episode seed (every setting faces the same targets for the same "
                      "seed): mean of the per-episode difference ± 95 % t-interval, n = pairs."
                  + (f" **{len(unpaired)} rows could not be paired** (the seeds differ): Welch interval of "
                     "independent samples, as `pairing` says." if len(unpaired) else ""),
                  *(part for table in layout(diffs) for part in ("", markdown(table)))]
    parts += ["", "Jobs (relative to outputs/):", ""]
    parts += [f"- `{j}`" for j in sorted(set(sel.jobs["job_dir"]))]
    return "\n".join(parts) + "\n"
