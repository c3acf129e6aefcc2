"""The figures' tables and differences on tiny synthetic episode tables (no simulation): which
rows each holds."""

from __future__ import annotations

import numpy as np
import pandas as pd

from museum_lab.report import tables
from museum_lab.report.stats import SEED
from museum_lab.report.verdicts import GOOD, POLICY, PREF, TRACKER

SEEDS = [11, 12, 13]


def episodes(**swept) -> pd.DataFrame:
    """Three seeded episodes per combination of the swept values, P and ss_new drawn at random."""
    rng = np.random.default_rng(0)
    index = pd.MultiIndex.from_product([*swept.values(), SEEDS], names=[*swept, SEED])
    ep = index.to_frame(index=False)
    ep["job_dir"] = "job"
    for metric in ("P", "ss_new", "drift_fraction", "pf"):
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
