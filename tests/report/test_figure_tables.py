"""The figures' tables and differences on tiny synthetic episode tables (no simulation): which
rows each holds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from museum_lab.report import figures, tables
from museum_lab.report.select import Selection
from museum_lab.report.stats import SEED
from museum_lab.report.verdicts import GOOD, POLICY, PREF, TRACKER

SEEDS = [11, 12, 13]


def episodes(**swept) -> pd.DataFrame:
    """Three seeded episodes per combination of the swept values, P and ss_new drawn at random."""
    rng = np.random.default_rng(0)
    index = pd.MultiIndex.from_product([*swept.values(), SEEDS], names=[*swept, SEED])
    ep = index.to_frame(index=False)
    ep["job_dir"] = "job"
    for metric in ("P", "ss_new", "drift_fraction", "pf", "losses_exit", "losses_drift", "finds_redundant",
                   "redundant_share"):
        ep[metric] = rng.random(len(ep))
    return ep


def test_fig4_differences_compare_every_tracker_parker_too_with_the_ones_before_it():
    ep = episodes(**{TRACKER: ["parker", "pure", "conditional", "weighted"]})
    d = tables.fig4_differences(ep, None)
    assert list(d["difference"]) == [
        "P(weighted) − P(pure)", "P(conditional) − P(pure)", "P(conditional) − P(weighted)",
        "P(parker) − P(pure)", "P(parker) − P(weighted)", "P(parker) − P(conditional)"]
    assert set(d["pairing"]) == {"paired"}


def test_fig5_marks_the_good_ranges_reaching_the_sensor_range_as_the_weighted_tracker():
    ep = episodes(**{GOOD: [0.3, 0.45, 0.5, 0.6]})
    ep["world.sensor_range"] = 0.5
    t = tables.fig5_table(ep)
    assert list(t["same_as"].fillna("")) == ["", "", "weighted", "weighted"]
    ep["world.sensor_range"] = 0.8  # read from the config, not a fixed number
    assert tables.fig5_table(ep)["same_as"].isna().all()


def test_fig6_md_holds_each_memory_against_none_per_tracker_and_preference_paired_by_seed():
    ep = episodes(**{POLICY: ["shared", "none", "local"], TRACKER: ["weighted", "pure"], PREF: [0.0, 0.7]})
    fig6 = next(f for f in figures.FIGURES if f.key == "fig6")
    t = fig6.table(ep)
    d = fig6.differences(ep, t)
    assert list(d.columns[:3]) == ["tracker", "preference", "difference"]
    # each metric's rows per tracker and preference (4 cells), the redundancy shares after P and ss_new
    metrics = ("P", "ss_new", "finds_redundant", "redundant_share")
    assert list(d["difference"]) == [f"{m}({p}) − {m}(none)" for m in metrics for _ in range(4)
                                     for p in ("local", "shared")]
    assert list(d["tracker"][:8]) == ["pure"] * 4 + ["weighted"] * 4  # Fig. 4's order
    assert list(d["preference"][:4]) == [0.0, 0.0, 0.7, 0.7] and set(d["pairing"]) == {"paired"}
    at = (ep[TRACKER] == "pure") & (ep[PREF] == 0.0)
    shared, none = (ep[at & (ep[POLICY] == p)].set_index(SEED)["P"] for p in ("shared", "none"))
    assert d.at[1, "estimate"] == pytest.approx((shared - none).mean())
    shared, none = (ep[at & (ep[POLICY] == p)].set_index(SEED)["finds_redundant"] for p in ("shared", "none"))
    assert d.at[17, "estimate"] == pytest.approx((shared - none).mean())  # finds_redundant's first shared row
    row = t[(t["search_policy"] == "shared") & (t["tracker"] == "pure") & (t["preference"] == 0.0)].iloc[0]
    assert row["finds_redundant_mean"] == pytest.approx(shared.mean()) and row["redundant_share_ci95"] > 0

    jobs = pd.DataFrame({"config_hash": ["h"], "job_dir": ["museum/job"], "code_current": [True]})
    sel = Selection("museum", 3, 300, False, {"h": "job"}, jobs, ep)
    md = tables.figure_md(fig6.title, fig6.caption, sel, t, d)
    assert "Differences, paired by episode seed" in md and "| pure | 0.00 | P(local) − P(none) |" in md


def test_fig3_differences_pair_each_search_diagnostic_by_seed_with_its_sign():
    ep = episodes(**{POLICY: ["none", "local", "shared"], PREF: [0.0, 0.5]})
    # Per seed, far apart (10 × seed), so only pairing by seed gives the differences set here:
    # local − none = 1, 2, 3 (mean 2, sd 1) and shared − none = −1 everywhere, at either preference.
    offset = {"none": np.zeros(3), "local": np.array([1.0, 2.0, 3.0]), "shared": -np.ones(3)}
    for m in ("ss_mean", *tables.FIG3_DIAGNOSTICS):
        ep[m] = 10.0 * ep[SEED] + np.concatenate([offset[p] for p in ep[POLICY][::3]])
    ep.loc[ep[POLICY] == "none", "trail_goal_share"] = np.nan  # no memory goals without memory
    ep = ep.drop(columns="door_time_share").sample(frac=1, random_state=1)  # an older result's columns, any order
    d = tables.fig3_differences(ep, None).set_index(["preference", "difference"])

    half = stats.t.ppf(0.975, 2) / np.sqrt(3)  # the 95 % t half-width of 1, 2, 3
    for pref in (0.0, 0.5):
        local, shared, between = (d.loc[(pref, f"fresh_rate({a}) − fresh_rate({b})")] for a, b in tables.FIG3_PAIRS)
        assert (local["estimate"], local["ci95"], local["n"], local["pairing"]) == (pytest.approx(2.0),
                                                                                   pytest.approx(half), 3, "paired")
        assert (shared["estimate"], shared["ci95"]) == (pytest.approx(-1.0), pytest.approx(0.0))
        assert between["estimate"] == pytest.approx(-3.0)
        assert d.loc[(pref, "search_speed(local) − search_speed(none)"), "estimate"] == pytest.approx(2.0)
    names = set(d.index.get_level_values("difference"))
    assert not any(n.startswith("door_time_share") for n in names)  # absent column: skipped
    assert {n for n in names if n.startswith("trail_goal_share")} == {"trail_goal_share(shared) − trail_goal_share(local)"}
    assert len(d) == 2 * 3 * 4 + 2 * 1  # ss and fresh_rate, wall_time_share, search_speed per pair; trail once

    ss, wide = tables.fig3_difference_tables(d.reset_index())
    assert list(ss["difference"]) == [f"ss_mean({a}) − ss_mean({b})" for a, b in tables.FIG3_PAIRS] * 2
    assert list(wide.columns) == ["preference", "pair", "fresh_rate", "trail_goal_share", "wall_time_share",
                                  "search_speed", "n"]
    assert list(wide["pair"]) == ["local − none", "shared − none", "shared − local"] * 2
    assert wide.iloc[0]["fresh_rate"] == f"+2.000 ± {half:.3f}" and wide.iloc[1]["fresh_rate"] == "-1.000 ± 0.000"
    assert tables.markdown(wide).splitlines()[2].startswith(f"| 0.00 | local − none | +2.000 ± {half:.3f} | – |")


def test_fig6_of_results_from_before_the_redundancy_metrics_leaves_them_blank():
    ep = episodes(**{POLICY: ["shared", "none"], TRACKER: ["pure"], PREF: [0.0]}).drop(columns=list(tables.REDUNDANCY))
    t = tables.fig6_table(ep)
    assert t["finds_redundant_mean"].isna().all() and t["P_mean"].notna().all()
    d = tables.fig6_differences(ep, t)
    assert d.loc[d["difference"].str.startswith("redundant_share"), "estimate"].isna().all()
