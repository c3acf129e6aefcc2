"""Paired statistics and the claims' rules (report/stats.py, report/verdicts.py) on hand-built
episode tables: a hand-computed paired interval, pairing by seed rather than by row, the Welch
fallback, and each claim holding, failing or undecided where it should."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from museum_lab.report import verdicts as V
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


def search_table(gain, rng, n=20, prefs=(0.0, 0.7)) -> pd.DataFrame:
    """ss per episode for none/local/shared at each preference: ss(none) − ss(memory) = gain(policy,
    pref), on a large episode effect the policies share."""
    rows = []
    for pref in prefs:
        effect = rng.normal(0, 80, n)
        for policy in ("none", "local", "shared"):
            ss = 300 + effect - gain(policy, pref) + rng.normal(0, 2, n)
            rows.append(table(ss, **{"search_policy.name": policy, "targets.preference": pref}))
    return pd.concat(rows, ignore_index=True).rename(columns={"x": "ss_mean"})


def tracking_table(p, rng, n=20, noise=0.005) -> pd.DataFrame:
    """P per episode for pure, weighted and conditional at five good ranges, named as in the map's
    sweep (conditional = 0.45 m): mean p(tracker, good range)."""
    effect = rng.normal(0, 0.3, n)
    arms = [("pure", "none", None), ("weighted", "farther", None),
            *[("conditional" if g == 0.45 else f"conditional_0{round(g * 100)}", "farther", g)
              for g in (0.30, 0.35, 0.40, 0.45, 0.50)]]
    rows = [table(p(name, g) + effect + rng.normal(0, noise, n), **{"tracker.name": name, "tracker.weighting": w,
                                                                     "tracker.good_range": g, "world.sensor_range": 0.5})
            for name, w, g in arms]
    return pd.concat(rows, ignore_index=True).rename(columns={"x": "P"})


def test_claim_rules_hold_fail_or_cannot_tell():
    rng = np.random.default_rng(1)
    as_paper = search_table(lambda p, pref: {"none": 0, "local": 50, "shared": 80}[p] * pref, rng)
    v1, v2 = V.memory_claims(as_paper, "none")
    assert (v1.verdict, v2.verdict) == (V.HOLDS, V.HOLDS)
    helps_without_preference = search_table(lambda p, pref: {"none": 0, "local": 30, "shared": 60}[p], rng)
    v1, v2 = V.memory_claims(helps_without_preference, "none")
    assert v1.verdict == V.FAILS and v1.decisive.what.startswith("gain ss(none) − ss(local) at preference 0")
    assert V.memory_claims(as_paper, "none")[0].decisive.what.startswith("gain at preference 0.7 − gain at 0")
    assert v2.verdict == V.HOLDS
    shared_worse = search_table(lambda p, pref: {"none": 0, "local": 50, "shared": 20}[p] * pref, rng)
    assert V.memory_claims(shared_worse, "none")[1].verdict == V.FAILS
    noise = search_table(lambda p, pref: 0.0, rng)
    noise["ss_mean"] += rng.normal(0, 200, len(noise))  # no shared effect left to pair away
    assert [v.verdict for v in V.memory_claims(noise, "none")] == [V.UNCLEAR, V.UNCLEAR]

    def peaked(at, level):
        return lambda name, g: (level - 0.1 if name == "pure" else level - 0.05 if name == "weighted"
                                else level - 2 * abs(g - at))

    v3 = V.tracker_claim(tracking_table(peaked(0.45, 4.36), rng))
    assert v3.verdict == V.HOLDS and "0.45" in v3.note
    assert V.tracker_claim(tracking_table(lambda n, g: {"pure": 3.7}.get(n, 3.6), rng)).verdict == V.FAILS
    v4a, v4b = V.goodrange_claims(V.conditional_family(tracking_table(peaked(0.45, 4.36), rng)))
    assert (v4a.verdict, v4b.verdict) == (V.HOLDS, V.HOLDS)
    v4a, v4b = V.goodrange_claims(V.conditional_family(tracking_table(peaked(0.30, 3.6), rng)))
    assert (v4a.verdict, v4b.verdict) == (V.FAILS, V.FAILS) and "0.30" in v4b.note
    # Exactly flat (with noise the best of five is chosen from the noise and may beat 0.45 by chance).
    flat = V.goodrange_claims(V.conditional_family(tracking_table(lambda n, g: 3.6, rng, noise=0.0)))[1]
    assert flat.verdict == V.UNCLEAR and flat.decisive.what.startswith("P(best 0.30 m) − P(worst")


def test_the_t_quantile_is_scipy_stats_own():
    # jobs.run.t_quantile stands in for scipy.stats.t.ppf (a sweep's process never imports scipy.stats).
    from museum_lab.jobs.run import t_quantile

    for df in (1, 2.5, 9, 47.3, 300):
        assert t_quantile(0.975, df) == stats.t.ppf(0.975, df)
