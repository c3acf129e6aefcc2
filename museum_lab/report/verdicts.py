"""The paper's four claims (Section 3) as rules over episode tables, one definition for claims.md
(at the defaults: the Fig. 3-5 jobs) and for the robustness map (each interpretation's jobs).

A claim is split into parts; each part is a difference of means, paired by episode seed (every
policy and tracker faces the same targets for the same seed, `stats.contrast`), and holds, fails
or is not distinguishable at 95 %. A part claiming a difference of 0 holds only when equivalence
within a margin is shown (TOST; claim 4b's "as good as the best": not worse by more than the
margin), fails when its 95 % interval contradicts it. A claim holds when
every part holds, fails when any part fails, and is otherwise not distinguishable. Claim 4 has two
statements, kept apart: 4a the level P ≈ 4.36 at the best good range, 4b that best ≈ 90 % of the
sensor range; both choose the best on the even episodes and judge it on the odd ones (the
in-sample best is biased up). Each decision carries its p-value, for the robustness map's Holm
correction.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from .paper import PAPER_BEST_GOOD_FRACTION, PAPER_BEST_P
from .stats import (ALPHA, Diff, contrast, equivalence_interval, inside, mean_ci, one_sample, p_differs, p_inside,
                    p_outside, paired, sign)

HOLDS, FAILS, UNCLEAR, UNTESTED = "holds", "fails", "not distinguishable", "not tested"
_RANK = {FAILS: 0, UNCLEAR: 1, HOLDS: 2}

CLAIMS = {
    "1": "memory helps more as the preference grows and is useless without preference",
    "2": "shared memory < local memory < no memory in search steps, given a preference",
    "3": "conditional weighted > weighted > pure APF in P",
    "4a": f"best conditional P ≈ {PAPER_BEST_P} (within ±10 %)",
    "4b": f"best good range ≈ {PAPER_BEST_GOOD_FRACTION:.0%} of the sensor range",
}
DIGITS = {"1": 1, "2": 1, "3": 3, "4a": 3, "4b": 3}  # decimals of the effects: ss in steps, P in targets
LEVEL_TOLERANCE = 0.10  # claim 4a: the calibration tolerance (docs/model.md)
BAND = ((1 - LEVEL_TOLERANCE) * PAPER_BEST_P, (1 + LEVEL_TOLERANCE) * PAPER_BEST_P)
BAND_TEXT = f"{PAPER_BEST_P} ± {LEVEL_TOLERANCE * 100:g} % = [{BAND[0]:.2f}, {BAND[1]:.2f}]"
# A part claiming a difference of 0 holds when equivalence within ±MARGIN × the baseline's mean is
# shown (claim 1: ss(baseline) at that preference, 4b: P at the best); `--equivalence-margin`.
MARGIN = 0.05
EPISODE = "episode"  # the episode's index in its job: claim 4's best is chosen on the even ones


def percent(x: float) -> str:
    """`5 %`, `2.5 %`: a fraction as the report writes it, never rounded to whole percents."""
    return f"{round(x * 100, 6):g} %"
# The parts' short names (Part.short, in the map's cells), each pattern defined once for the map's
# header: m a memory policy, a and b policies or trackers, x a preference, g a good range.
PART_NAMES = {
    "1": [("growth (m)", "memory m's gain ss(baseline) − ss(m) at the highest preference − its gain at "
                         "preference 0 (pf ≈ 1), claimed > 0"),
          ("gain at 0 (m)", "memory m's gain at preference 0, claimed 0: within ±margin × ss(baseline) there")],
    "2": [("a − b at x", "ss(a) − ss(b) at preference x, claimed > 0")],
    "3": [("a − b", "P(a) − P(b), claimed > 0")],
    "4a": [("P at g", "P itself at the best good range g, chosen on the even episodes, on the odd ones (one "
                      f"sample), claimed inside {BAND_TEXT}")],
    "4b": [("best − worst", "P at the best good range − P at the worst, both chosen on the even episodes and "
                            "compared on the odd ones, claimed > 0"),
           ("best − g", f"P at that best good range − P at g = {PAPER_BEST_GOOD_FRACTION:.0%} of the sensor range, "
                        "on the odd episodes, claimed ≤ 0 (as good as the best): below +margin × P(best)")],
}

POLICY, PREF = "search_policy.name", "targets.preference"
TRACKER, GOOD = "tracker.name", "tracker.good_range"


@dataclass(frozen=True)
class Part:
    what: str  # the difference, e.g. "ss(none) − ss(local) at preference 0"
    diff: Diff
    verdict: str
    short: str  # its name in a map cell, a pattern of PART_NAMES: e.g. "gain at 0 (local)"
    p: float = math.nan  # the p-value of the verdict's decision (holds or fails); nan when none was made
    bounds: Tuple[float, float] = (math.nan, math.nan)  # a claimed-0 part's equivalence margins, in its unit


@dataclass(frozen=True)
class Verdict:
    claim: str  # a key of CLAIMS
    verdict: str
    parts: Tuple[Part, ...] = ()
    note: str = ""  # a choice the rule made, or why it was not tested

    @property
    def decisive(self) -> Optional[Part]:
        """The part that decides the verdict: the first one with the worst verdict."""
        return min(self.parts, key=lambda p: _RANK[p.verdict]) if self.parts else None

    @property
    def p(self) -> float:
        """The p-value of the claim's verdict (the robustness map's Holm correction): holds, the
        largest of its parts' (each must hold: an intersection-union test needs no correction
        within the claim); fails, the smallest of its failing parts' times the number of parts (any
        one may fail: Bonferroni within the claim); nan when not distinguishable or not tested."""
        if self.verdict == HOLDS:
            return max(p.p for p in self.parts)
        if self.verdict == FAILS:
            return min(1.0, len(self.parts) * min(p.p for p in self.parts if p.verdict == FAILS))
        return math.nan

    def describe(self, part: Part) -> str:
        """`what = estimate ± half (pairing, n = ..)`, the part as claims.md and the map list it; a
        claimed-0 part adds its TOST interval against the margins."""
        digits = DIGITS[self.claim]
        text = f"{part.what} = {part.diff.text(digits)}"
        low, high = part.bounds
        if math.isnan(high):
            return text
        lo, hi = equivalence_interval(part.diff)
        where, margin = ("inside", f"±{high:.{digits}f}") if low == -high else ("below", f"+{high:.{digits}f}")
        shown = where if inside(part.diff, low, high) else f"not {where}"
        return (text + f"; its {percent(1 - 2 * ALPHA)} interval [{lo:+.{digits}f}, {hi:+.{digits}f}] {shown} the "
                f"margin {margin}")


def _verdict(claim: str, parts: Sequence[Part], note: str = "") -> Verdict:
    verdicts = {p.verdict for p in parts}
    v = (UNTESTED if not parts else FAILS if FAILS in verdicts else HOLDS if verdicts == {HOLDS} else UNCLEAR)
    return Verdict(claim, v, tuple(parts), note)


def untested(claim: str, why: str) -> Verdict:
    return Verdict(claim, UNTESTED, (), why)


def greater(what: str, d: Diff, short: str) -> Part:
    """A part claiming a difference > 0: holds when its 95 % interval lies above 0, fails below."""
    verdict = {"higher": HOLDS, "lower": FAILS}.get(sign(d.est, d.half), UNCLEAR)
    return Part(what, d, verdict, short, p_differs(d) if verdict != UNCLEAR else math.nan)


def null(what: str, d: Diff, short: str, margin: float, either_way: bool = True) -> Part:
    """A part claiming a difference of 0: fails when its 95 % interval excludes 0 (a difference is
    shown), holds when equivalence within ±margin is (TOST: both one-sided tests at ALPHA, i.e. the
    90 % interval inside ±margin), and is not distinguishable otherwise: an interval merely
    containing 0 may be too wide to say anything. Not `either_way`: a claim that the difference is
    not above 0 (claim 4b: the paper's good range as good as the best), which only a difference
    above 0 contradicts and which non-inferiority shows (the 90 % interval below +margin: TOST's
    upper test; the lower one asks whether it is better, which the claim does not deny)."""
    bounds = (-margin if either_way else -math.inf, margin)
    s = sign(d.est, d.half)
    if s == "higher" or (s == "lower" and either_way):
        verdict, p = FAILS, p_differs(d)
    elif inside(d, *bounds):
        verdict, p = HOLDS, p_inside(d, *bounds)
    else:
        verdict, p = UNCLEAR, math.nan
    return Part(what, d, verdict, short, p, bounds)


def at(ep: pd.DataFrame, **where) -> pd.DataFrame:
    """The episodes whose config columns equal the values (keys with `__` for `.`)."""
    mask = np.ones(len(ep), dtype=bool)
    for key, value in where.items():
        mask &= (ep[key.replace("__", ".")] == value).to_numpy()
    return ep[mask]


def memory_claims(ep: pd.DataFrame, baseline: str, margin: float = MARGIN) -> Tuple[Verdict, Verdict]:
    """Claims 1 and 2 from search episodes of `baseline` (a no-memory policy) and the local and
    shared memory policies at several preference levels; the gain is ss(baseline) − ss(memory),
    claimed 0 without preference within ±margin × ss(baseline) there."""
    memories = [p for p in ("local", "shared") if len(at(ep, search_policy__name=p))]
    prefs = sorted(set(at(ep, search_policy__name=baseline)[PREF]))
    if not memories or len(prefs) < 2:
        why = f"needs {baseline} and a memory policy at two preference levels or more"
        return untested("1", why), untested("2", why)

    def ss(policy: str, pref: float) -> pd.DataFrame:
        return at(ep, search_policy__name=policy, targets__preference=pref)

    lo, hi = prefs[0], prefs[-1]
    bound = margin * mean_ci(ss(baseline, lo)["ss_mean"])[0]
    parts1 = []
    for m in memories:
        gain = paired(ss(baseline, lo), ss(m, lo), "ss_mean")
        growth = contrast([ss(baseline, hi), ss(m, hi), ss(baseline, lo), ss(m, lo)], [1, -1, -1, 1], "ss_mean")
        # The growth first: when every part holds, the first (the cell the map shows) is the informative one.
        parts1 += [greater(f"gain at preference {hi:g} − gain at {lo:g} ({m})", growth, f"growth ({m})"),
                   null(f"gain ss({baseline}) − ss({m}) at preference {lo:g} (claimed 0 within ±{percent(margin)} of "
                        f"ss({baseline}))", gain, f"gain at {lo:g} ({m})", bound)]
    note1 = "" if lo == 0 else f"the lowest preference swept is {lo:g}, not 0"
    if set(memories) != {"local", "shared"} or not any(x > 0 for x in prefs):
        return _verdict("1", parts1, note1), untested("2", f"needs {baseline}, local and shared at a preference > 0")
    parts2 = []
    for x in (x for x in prefs if x > 0):
        for a, b in ((baseline, "local"), ("local", "shared")):
            parts2.append(greater(f"ss({a}) − ss({b}) at preference {x:g}", paired(ss(a, x), ss(b, x), "ss_mean"),
                                  f"{a} − {b} at {x:g}"))
    v2 = _verdict("2", parts2, "at every preference > 0")
    return _verdict("1", parts1, note1), v2


def tracker_claim(ep: pd.DataFrame) -> Verdict:
    """Claim 3 from tracking episodes of the pure, weighted and conditional trackers (by name: the
    conditional option is Fig. 4's good range)."""
    arms = {t: at(ep, tracker__name=t) for t in ("pure", "weighted", "conditional")}
    if any(not len(a) for a in arms.values()):
        return untested("3", "needs pure, weighted and conditional episodes")
    gr = arms["conditional"][GOOD].iloc[0]
    parts = [greater(f"P({a}) − P({b})", paired(arms[a], arms[b], "P"), f"{a} − {b}")
             for a, b in (("weighted", "pure"), ("conditional", "weighted"))]
    return _verdict("3", parts, f"conditional at good range {gr:.2f} m: Fig. 4's setting, not the best of Fig. 5")


def paper_good_range(good_ranges: Sequence[float], sensor: float) -> Optional[float]:
    """The good range among these that is the paper's ≈ 90 % of the sensor range, if any."""
    target = PAPER_BEST_GOOD_FRACTION * sensor
    return next((g for g in good_ranges if np.isclose(g, target)), None)


def same_as(good_range: float, sensor: float) -> Optional[str]:
    """The tracker a conditional one is at this good range, if another: reaching the sensor range,
    the good range holds every sensed target, so the tracker is the weighted one, episode for
    episode."""
    return "weighted" if good_range >= sensor else None


def _range(good_range: float, sensor: float) -> str:
    """`0.45 m`, or `0.50 m = weighted`."""
    alias = same_as(good_range, sensor)
    return f"{good_range:.2f} m" + (f" = {alias}" if alias else "")


def halves(ep: pd.DataFrame) -> Tuple[pd.DataFrame, pd.DataFrame]:
    """The even episodes (where claim 4's best is chosen) and the odd ones (where it is tested)."""
    even = (ep[EPISODE] % 2 == 0).to_numpy()
    return ep[even], ep[~even]


def goodrange_claims(ep: pd.DataFrame, margin: float = MARGIN) -> Tuple[Verdict, Verdict]:
    """Claims 4a and 4b from conditional-tracker episodes at several good ranges. The best and the
    worst good range by their mean P on the even episodes, judged on the odd ones (chosen and judged
    on the same episodes, the best's P and its lead would be biased up by the choice). 4a: P at the
    best against the paper's band. 4b: the best ahead of the worst, and claimed no better than 90 %
    of the sensor range by more than margin × P(best)."""
    if not len(ep) or ep[GOOD].isna().all():
        return untested("4a", "needs conditional episodes"), untested("4b", "needs conditional episodes")
    sensor = float(ep["world.sensor_range"].iloc[0])
    chosen, tested = halves(ep)
    if not len(chosen):
        return untested("4a", "needs even episodes"), untested("4b", "needs even episodes")
    means = chosen.groupby(GOOD)["P"].mean()
    best, worst = means.idxmax(), means.idxmin()
    # P itself, not P − 4.36: the verdict is where its interval lies against the band, not a sign.
    level = one_sample(at(tested, tracker__good_range=best)["P"], "one sample: against the paper's band, no pairing",
                       signed=False)
    lo, hi = BAND
    m, half = level.est, level.half
    placed = (HOLDS if lo <= m - half and m + half <= hi else FAILS if m + half < lo or m - half > hi else UNCLEAR)
    placed = placed if np.isfinite(half) else UNCLEAR
    # Its 95 % interval inside (outside) the band is two one-sided tests at ALPHA / 2 each: p doubled.
    p = {HOLDS: 2 * p_inside(level, lo, hi), FAILS: 2 * p_outside(level, lo, hi)}.get(placed, math.nan)
    even, odd = f"the {len(set(chosen[EPISODE]))} even episodes", f"the {len(set(tested[EPISODE]))} odd ones"
    v4a = _verdict("4a", [Part(f"P at the best good range {_range(best, sensor)}", level, placed,
                               f"P at {best:.2f} m", min(p, 1.0))],
                   f"best good range {best:.2f} m chosen on {even}, its P estimated on {odd}; holds when the whole "
                   f"95 % interval of P lies in {BAND_TEXT}")
    paper = paper_good_range(list(means.index), sensor)
    if paper is None or len(means) < 2:
        return v4a, untested("4b", f"needs good ranges including {PAPER_BEST_GOOD_FRACTION:g} × the sensor range "
                                   "on the even episodes")
    arm = {g: at(tested, tracker__good_range=g) for g in (best, worst, paper)}
    bound = margin * mean_ci(arm[best]["P"])[0]
    v4b = _verdict("4b", [greater(f"P(best {_range(best, sensor)}) − P(worst {_range(worst, sensor)})",
                                  paired(arm[best], arm[worst], "P"), "best − worst"),
                          null(f"P(best {_range(best, sensor)}) − P({_range(paper, sensor)}) (claimed ≤ 0 within "
                               f"+{percent(margin)} of P(best))", paired(arm[best], arm[paper], "P"),
                               f"best − {paper:.2f} m", bound, either_way=False)],
                   f"best good range {best:.2f} m = {best / sensor:.0%} of the {sensor:g} m sensor range, chosen "
                   f"with the worst on {even} and compared on {odd}, paired by seed"
                   + ("; the best is the paper's good range itself: its second part is 0 by construction"
                      if best == paper else ""))
    return v4a, v4b


def conditional_family(ep: pd.DataFrame) -> pd.DataFrame:
    """The episodes of conditional trackers (Eq. 2's farther-robot weighting with a good range)."""
    return ep[(ep["tracker.weighting"] == "farther") & ep[GOOD].notna()]
