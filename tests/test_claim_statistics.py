"""Paired statistics (report/stats.py) on hand-built episode tables: a hand-computed paired
interval, pairing by seed rather than by row, the Welch fallback."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from museum_lab.report.stats import contrast, lincomb, paired


def table(values, seeds=None, **config) -> pd.DataFrame:
    """An episode table: one row per value, the seeds s0, s1, ... unless given, config columns."""
    seeds = seeds if seeds is not None else [f"s{i}" for i in range(len(values))]
    return pd.DataFrame({"episode_seed": seeds, "x": values, **config})


def test_paired_difference_matches_a_hand_computed_example():
    # Per-episode differences 1, 2, 3, 4 once rows are matched by seed; b lists its seeds in another
    # order, so row by row they would be -2, 1, 4, 7 (same mean, a wider interval).
    a = table([11.0, 13.0, 15.0, 17.0])
    b = table([13.0, 12.0, 11.0, 10.0], seeds=["s3", "s2", "s1", "s0"])
    d = paired(a, b, "x")
    assert d.method == "paired" and d.n == 4
    assert d.est == pytest.approx(2.5)
    assert d.half == pytest.approx(3.182446 * 1.290994 / 2, abs=1e-5)  # t(0.975, 3) * sd / sqrt(4) = 2.0543
    # Pairing is by seed, not by row: shuffling b's rows changes nothing, a missing value drops its pair.
    assert paired(a, b.sample(frac=1, random_state=1), "x") == d
    a.loc[0, "x"] = math.nan  # s0, whose difference was 1
    assert paired(a, b, "x").n == 3 and paired(a, b, "x").est == pytest.approx(3.0)


def test_pairing_removes_the_episode_variance_settings_share():
    rng = np.random.default_rng(0)
    shared = rng.normal(0, 1.0, 30)  # the same targets in both settings
    a, b = table(3.65 + shared + rng.normal(0, 0.01, 30)), table(3.6 + shared + rng.normal(0, 0.01, 30))
    d = paired(a, b, "x")
    welch = lincomb([a["x"], b["x"]], [1, -1])
    assert d.est == pytest.approx(welch[0]) and d.half < welch[1] / 20
    lo, hi = stats.ttest_rel(a["x"], b["x"]).confidence_interval(0.95)
    assert (d.est - d.half, d.est + d.half) == pytest.approx((lo, hi))
    # A contrast of four settings pairs the same way: (a - b) - (b - a) per episode.
    assert contrast([a, b, b, a], [1, -1, -1, 1], "x").est == pytest.approx(2 * d.est)


def test_settings_on_different_seeds_fall_back_to_welch_and_say_so():
    a, b = table([1.0, 2.0, 3.0, 5.0]), table([0.0, 1.0, 1.5], seeds=["s0", "s1", "t9"])
    d = paired(a, b, "x")
    assert d.method.startswith("Welch") and "Welch" in d.text() and d.n == 7
    assert (d.est, d.half) == pytest.approx(lincomb([a["x"], b["x"]], [1, -1]))
