"""Paired statistics and the claims' rules (report/stats.py, report/verdicts.py) on hand-built
episode tables: a hand-computed paired interval and TOST interval, pairing by seed rather than by
row, the Welch fallback, Holm's step-down, a claimed null holding only when equivalence is shown,
claim 4's best chosen on other episodes than it is tested on, and each claim holding, failing or
undecided where it should."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from museum_lab.report import claims, commands
from museum_lab.report import robustness
from museum_lab.report import verdicts as V
from museum_lab.report.stats import (Diff, contrast, equivalence_interval, holm, inside, lincomb, one_sample,
                                     p_differs, p_inside, paired)


def table(values, seeds=None, **config) -> pd.DataFrame:
    """An episode table: one row per value, the seeds s0, s1, ... unless given, config columns."""
    seeds = seeds if seeds is not None else [f"s{i}" for i in range(len(values))]
    return pd.DataFrame({"episode": range(len(values)), "episode_seed": seeds, "x": values, **config})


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
    assert d.est == pytest.approx(welch.est) and d.half < welch.half / 20
    lo, hi = stats.ttest_rel(a["x"], b["x"]).confidence_interval(0.95)
    assert (d.est - d.half, d.est + d.half) == pytest.approx((lo, hi))
    # A contrast of four settings pairs the same way: (a - b) - (b - a) per episode.
    assert contrast([a, b, b, a], [1, -1, -1, 1], "x").est == pytest.approx(2 * d.est)


def test_settings_on_different_seeds_fall_back_to_welch_and_say_so():
    a, b = table([1.0, 2.0, 3.0, 5.0]), table([0.0, 1.0, 1.5], seeds=["s0", "s1", "t9"])
    d = paired(a, b, "x")
    assert d.method.startswith("Welch") and "Welch" in d.text() and d.n == 7
    assert d == lincomb([a["x"], b["x"]], [1, -1])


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


def test_tost_interval_matches_a_hand_computed_example():
    diffs = [1.0, 2.0, 3.0, 4.0]  # per-episode differences: mean 2.5, sd 1.290994
    d = paired(table([11.0, 13.0, 15.0, 17.0]), table([10.0, 11.0, 12.0, 13.0]), "x")
    assert stats.t.ppf(0.95, 3) == pytest.approx(2.353363, abs=1e-6)
    half = 2.353363 * 1.290994 / 2  # t(0.95, 3) * sd / sqrt(4) = 1.5190: the 90 % interval
    assert equivalence_interval(d) == pytest.approx((2.5 - half, 2.5 + half), abs=1e-5)
    # Both one-sided tests at 5 % reject exactly when that interval lies inside ±margin (its top: 4.0190).
    assert inside(d, -4.02, 4.02) and not inside(d, -4.01, 4.01)
    for margin in (4.0, 4.5, 6.0):  # TOST's p: the larger one-sided p, as scipy's one-sided t-tests give them
        lower = stats.ttest_1samp(diffs, -margin, alternative="greater").pvalue
        upper = stats.ttest_1samp(diffs, margin, alternative="less").pvalue
        assert p_inside(d, -margin, margin) == pytest.approx(max(lower, upper))
    assert p_differs(d) == pytest.approx(stats.ttest_1samp(diffs, 0.0).pvalue)
    same = paired(table([1.0, 2.0, 3.0]), table([1.0, 2.0, 3.0]), "x")  # no spread: 0 exactly, no difference
    assert p_differs(same) == 1.0 and inside(same, -0.1, 0.1) and p_inside(same, -0.1, 0.1) == 0.0


def _diff(differences) -> Diff:
    """The paired difference whose per-episode differences are these."""
    return paired(table(np.asarray(differences, dtype=float)), table(np.zeros(len(differences))), "x")


def test_a_claimed_null_holds_only_when_equivalence_is_shown():
    wide = _diff([-30.0, 25.0, -10.0, 20.0, -5.0, 2.0])
    assert wide.est - wide.half < 0 < wide.est + wide.half  # the interval contains 0: it "held" before
    assert V.null("w", wide, "w", margin=5.0).verdict == V.UNCLEAR
    assert V.null("w", wide, "w", margin=50.0).verdict == V.HOLDS  # a margin its 90 % interval fits in
    narrow = V.null("n", _diff([-0.5, 0.5, 0.2, -0.1, 0.3, -0.4]), "n", margin=5.0)
    assert narrow.verdict == V.HOLDS and narrow.p < 0.05
    # A difference shown fails, however small against the margin.
    assert V.null("d", _diff([1.0, 2.0, 3.0, 4.0]), "d", margin=10.0).verdict == V.FAILS
    assert V.null("d", _diff([-1.0, -2.0, -3.0, -4.0]), "d", margin=10.0).verdict == V.FAILS
    # "As good as the best" (claim 4b): only a best above the paper's range contradicts it; below the
    # margin it holds, the paper's range better than the best included.
    assert V.null("b", _diff([1.0, 2.0, 3.0, 4.0]), "b", margin=10.0, either_way=False).verdict == V.FAILS
    better = V.null("b", _diff([-1.0, -2.0, -3.0, -4.0]), "b", margin=1.0, either_way=False)
    assert better.verdict == V.HOLDS and better.bounds == (-math.inf, 1.0)
    assert V.null("b", wide, "b", margin=5.0, either_way=False).verdict == V.UNCLEAR
    # In claim 1: no gain without preference, but a noisy one: not distinguishable at 5 % of ss(none)
    # (300 steps: ±15), holding at 50 %.
    rng = np.random.default_rng(4)
    noisy = search_table(lambda p, pref: 50.0 * pref, rng)
    at0 = noisy["targets.preference"] == 0
    noisy.loc[at0, "ss_mean"] += rng.normal(0, 40, at0.sum())
    gains = [p for p in V.memory_claims(noisy, "none")[0].parts if p.short.startswith("gain at 0")]
    assert [p.verdict for p in gains] == [V.UNCLEAR, V.UNCLEAR]
    assert all(p.diff.est - p.diff.half < 0 < p.diff.est + p.diff.half for p in gains)
    assert gains[0].bounds[1] == -gains[0].bounds[0] == pytest.approx(0.05 * noisy.loc[at0 & (noisy["search_policy.name"] == "none"),
                                                              "ss_mean"].mean())
    assert "its 90 % interval" in V.memory_claims(noisy, "none")[0].describe(gains[0])
    wider = [p for p in V.memory_claims(noisy, "none", margin=0.5)[0].parts if p.short.startswith("gain at 0")]
    assert [p.verdict for p in wider] == [V.HOLDS, V.HOLDS]


def goodrange_table(p, n=20, ranges=(0.30, 0.35, 0.40, 0.45, 0.50)) -> pd.DataFrame:
    """Conditional-tracker episodes at these good ranges (sensor 0.5 m): P = p(good range, episode)."""
    return pd.concat([pd.DataFrame({"episode": range(n), "episode_seed": [f"s{i}" for i in range(n)],
                                    "P": [p(g, e) for e in range(n)], "tracker.good_range": g,
                                    "tracker.weighting": "farther", "world.sensor_range": 0.5}) for g in ranges],
                     ignore_index=True)


def test_claim_4b_chooses_the_best_on_the_even_episodes_and_tests_it_on_the_odd():
    # 0.30 m leads by 0.2 on the even episodes only (the chance lead that makes it best in-sample);
    # on the odd ones every good range is the same.
    lead = goodrange_table(lambda g, e: 3.6 + 0.01 * e + (0.2 if g == 0.30 and e % 2 == 0 else 0.0))
    v4b = V.goodrange_claims(lead)[1]
    assert "0.30 m" in v4b.note and "10 even episodes" in v4b.note and "10 odd" in v4b.note
    assert "by construction" not in v4b.note and "by construction" in V.goodrange_claims(
        goodrange_table(lambda g, e: 3.6 - abs(g - 0.45)))[1].note  # the best is 0.45 m itself
    worst, paper = v4b.parts
    assert (worst.diff.n, paper.diff.n) == (10, 10) and worst.diff.est == paper.diff.est == 0
    # In-sample 0.45 m would be 0.1 behind the best (a fail) and the best ahead of the worst.
    assert (worst.verdict, paper.verdict, v4b.verdict) == (V.UNCLEAR, V.HOLDS, V.UNCLEAR)
    # Many equal, noisy good ranges: in-sample the best leads the worst by far; held out, by nothing.
    rng = np.random.default_rng(5)
    ranges = tuple(np.round(np.arange(0.05, 0.51, 0.05), 2))
    in_sample, held_out = [], []
    for _ in range(40):
        noise = rng.normal(0, 0.05, (len(ranges), 40))
        ep = goodrange_table(lambda g, e: 3.6 + noise[ranges.index(g), e], n=40, ranges=ranges)
        means = ep.groupby("tracker.good_range")["P"].mean()
        in_sample.append(means.max() - means.min())
        held_out.append(V.goodrange_claims(ep)[1].parts[0].diff.est)
    assert np.mean(in_sample) > 0.015  # a range of 10 means, each of sd 0.05 / sqrt(40) = 0.008: ≈ 0.024
    assert abs(np.mean(held_out)) < 3 * np.std(held_out) / np.sqrt(len(held_out))


def test_claim_4a_judges_p_on_the_odd_episodes_at_the_best_of_the_even_ones():
    # 0.30 m is lucky on the even episodes (4.6) and poor on the odd (3.5); 0.45 m is 4.3 on all.
    # In-sample 0.45 m is the best (4.40 against 4.15) and its P lies in the band: 4a would hold.
    # Held out, 0.30 m wins the even episodes and its odd ones lie below the band: 4a fails.
    def p(g, e):
        lucky = {0.30: 4.6 if e % 2 == 0 else 3.5, 0.45: 4.3}
        return lucky.get(g, 4.0) + 0.01 * e

    ep = goodrange_table(p)
    means = ep.groupby("tracker.good_range")["P"].mean()
    in_sample = one_sample(ep[ep["tracker.good_range"] == means.idxmax()]["P"], "all episodes")
    assert means.idxmax() == 0.45 and V.BAND[0] < in_sample.est - in_sample.half < in_sample.est + in_sample.half < V.BAND[1]

    v4a = V.goodrange_claims(ep)[0]
    (level,) = v4a.parts
    assert level.what == "P at the best good range 0.30 m" and level.short == "P at 0.30 m"
    assert (level.diff.n, level.diff.est) == (10, pytest.approx(3.6))  # 3.5 + 0.01 × the odd episodes' mean, 10
    assert (level.verdict, v4a.verdict) == (V.FAILS, V.FAILS)
    assert "chosen on the 10 even episodes, its P estimated on the 10 odd ones" in v4a.note


def test_a_good_range_reaching_the_sensor_range_is_marked_as_the_weighted_tracker():
    rising = goodrange_table(lambda g, e: 3.0 + g + 0.01 * e)  # best: 0.50 m, the sensor range
    v4a, v4b = V.goodrange_claims(rising)
    assert v4a.parts[0].what == "P at the best good range 0.50 m = weighted"
    assert v4b.parts[0].what == "P(best 0.50 m = weighted) − P(worst 0.30 m)"
    assert v4b.parts[1].what == "P(best 0.50 m = weighted) − P(0.45 m) (claimed ≤ 0 within +5 % of P(best))"
    assert (V.same_as(0.45, 0.5), V.same_as(0.5, 0.5)) == (None, "weighted")
    assert v4b.describe(v4b.parts[1]).endswith("below the margin +0.180")  # 5 % of P(0.50 m): 3.60 on the odd ones


def test_holm_steps_down_over_the_whole_family():
    assert holm([0.01, 0.04, 0.03, 0.005]) == [True, False, False, True]  # 0.005 <= .05/4, 0.01 <= .05/3, 0.03 > .05/2
    assert holm([0.03]) == [True] and holm([0.03, math.nan]) == [False, False]  # an undecided cell counts in m
    assert holm([0.01, math.nan]) == [True, False]


def test_the_maps_holm_column_and_header_name_the_verdicts_it_changes():
    rmap = pd.DataFrame({"family": "tracking", "interpretation": ["r1", "r2", "r3", "r4"],
                         "claim_3": [V.HOLDS, V.HOLDS, V.FAILS, V.UNCLEAR], "claim_3_p": [0.001, 0.03, 0.02, math.nan]})
    out = robustness.with_holm(rmap)
    # m = 4: 0.001 <= .05/4 stands; 0.02 > .05/3 stops the step-down.
    assert list(out["claim_3_holm"]) == [V.HOLDS, V.UNCLEAR, V.UNCLEAR, V.UNCLEAR]
    line = robustness.holm_line(out)
    assert "the map makes 4 decisions" in line and "(3 of them hold or fail)" in line
    assert "1 of the 3 stand and 2 become not distinguishable" in line
    assert line.endswith("tracking r2: claim 3 holds; tracking r3: claim 3 fails.")


def test_a_verdicts_p_is_its_parts_intersection_or_union():
    def part(verdict, p):
        return V.Part("x", Diff(1.0, 0.5, 10, "paired"), verdict, "x", p)

    assert V._verdict("3", [part(V.HOLDS, 0.01), part(V.HOLDS, 0.04)]).p == 0.04  # every part must hold
    fails = V._verdict("2", [part(V.HOLDS, 0.01), part(V.FAILS, 0.02), part(V.FAILS, 0.004)])
    assert fails.verdict == V.FAILS and fails.p == pytest.approx(3 * 0.004)  # any of the three may fail
    assert math.isnan(V._verdict("3", [part(V.HOLDS, 0.01), part(V.UNCLEAR, math.nan)]).p)


def test_the_report_commands_refuse_a_margin_outside_0_1_before_any_work(tmp_path, capsys):
    assert commands.EQUIVALENCE_MARGIN == V.MARGIN
    for command in (commands.figures, commands.robustness):
        with pytest.raises(SystemExit) as e:
            command(["--outputs", str(tmp_path), "--equivalence-margin", "0"])
        assert e.value.code == 2
        assert "--equivalence-margin must be > 0 and < 1" in capsys.readouterr().err


def test_claim_1_states_the_trail_mechanism_from_the_jobs_diagnostics():
    """claims.md's "why" line is read off Fig. 3's table, per policy at the lowest and highest
    preference; a policy without a diagnostic (none: no goals chosen by memory) is left out of it."""
    t = pd.DataFrame({"search_policy": ["none", "none", "local", "local"], "preference": [0.0, 0.7] * 2,
                      "trail_goal_share_mean": [np.nan, np.nan, 0.86, 0.5],
                      "fresh_rate_mean": [3.59, 3.46, 2.79, 2.28], "wall_time_share_mean": [0.1, 0.12, 0.34, 0.24]})
    line = claims._mechanism(t, 0.0, 0.7)
    assert "trail: local 86% / 50%; fresh ground" in line
    assert "none 3.59 / 3.46, local 2.79 / 2.28" in line and "wall: none 10% / 12%, local 34% / 24%." in line
