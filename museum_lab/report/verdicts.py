"""The paper's four claims (Section 3) as rules over episode tables, one definition for claims.md
(at the defaults: the Fig. 3-5 jobs) and for the robustness map (each interpretation's jobs).

A claim is split into parts; each part is a difference of means, paired by episode seed (every
policy and tracker faces the same targets for the same seed, `stats.contrast`), and holds, fails
or is not distinguishable at 95 %. A claim holds when every part holds, fails when any part fails,
and is otherwise not distinguishable. Claim 4 has two statements, kept apart: 4a the level
P ≈ 4.36, 4b the best good range ≈ 90 % of the sensor range.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from .paper import PAPER_BEST_GOOD_FRACTION, PAPER_BEST_P
from .stats import Diff, contrast, mean_ci, paired, sign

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
# The parts' short names (Part.short, in the map's cells), each pattern defined once for the map's
# header: m a memory policy, a and b policies or trackers, x a preference, g a good range.
PART_NAMES = {
    "1": [("growth (m)", "memory m's gain ss(baseline) − ss(m) at the highest preference − its gain at "
                         "preference 0 (pf ≈ 1), claimed > 0"),
          ("gain at 0 (m)", "memory m's gain at preference 0, claimed 0")],
    "2": [("a − b at x", "ss(a) − ss(b) at preference x, claimed > 0")],
    "3": [("a − b", "P(a) − P(b), claimed > 0")],
    "4a": [("P at g", f"P itself at the best good range g (one sample), claimed inside {BAND_TEXT}")],
    "4b": [("best − worst", "P at the best good range − P at the worst, claimed > 0"),
           ("best − g", f"P at the best good range − P at g = {PAPER_BEST_GOOD_FRACTION:.0%} of the sensor range, "
                        "claimed 0")],
}

POLICY, PREF = "search_policy.name", "targets.preference"
TRACKER, GOOD = "tracker.name", "tracker.good_range"


@dataclass(frozen=True)
class Part:
    what: str  # the difference, e.g. "ss(none) − ss(local) at preference 0"
    diff: Diff
    verdict: str
    short: str  # its name in a map cell, a pattern of PART_NAMES: e.g. "gain at 0 (local)"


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

    def describe(self, part: Part) -> str:
        """`what = estimate ± half (pairing, n = ..)`, the part as claims.md and the map list it."""
        return f"{part.what} = {part.diff.text(DIGITS[self.claim])}"


def _verdict(claim: str, parts: Sequence[Part], note: str = "") -> Verdict:
    verdicts = {p.verdict for p in parts}
    v = (UNTESTED if not parts else FAILS if FAILS in verdicts else HOLDS if verdicts == {HOLDS} else UNCLEAR)
    return Verdict(claim, v, tuple(parts), note)


def untested(claim: str, why: str) -> Verdict:
    return Verdict(claim, UNTESTED, (), why)


def greater(d: Diff) -> str:
    """A claimed difference > 0."""
    return {"higher": HOLDS, "lower": FAILS}.get(sign(d.est, d.half), UNCLEAR)


def null(d: Diff) -> str:
    """A claimed difference = 0: holds while the interval contains 0."""
    s = sign(d.est, d.half)
    return HOLDS if s == "not distinguishable" else UNCLEAR if s == "not enough data" else FAILS


def at(ep: pd.DataFrame, **where) -> pd.DataFrame:
    """The episodes whose config columns equal the values (keys with `__` for `.`)."""
    mask = np.ones(len(ep), dtype=bool)
    for key, value in where.items():
        mask &= (ep[key.replace("__", ".")] == value).to_numpy()
    return ep[mask]


def memory_claims(ep: pd.DataFrame, baseline: str) -> Tuple[Verdict, Verdict]:
    """Claims 1 and 2 from search episodes of `baseline` (a no-memory policy) and the local and
    shared memory policies at several preference levels; the gain is ss(baseline) − ss(memory)."""
    memories = [p for p in ("local", "shared") if len(at(ep, search_policy__name=p))]
    prefs = sorted(set(at(ep, search_policy__name=baseline)[PREF]))
    if not memories or len(prefs) < 2:
        why = f"needs {baseline} and a memory policy at two preference levels or more"
        return untested("1", why), untested("2", why)

    def ss(policy: str, pref: float) -> pd.DataFrame:
        return at(ep, search_policy__name=policy, targets__preference=pref)

    lo, hi = prefs[0], prefs[-1]
    parts1 = []
    for m in memories:
        gain = paired(ss(baseline, lo), ss(m, lo), "ss_mean")
        growth = contrast([ss(baseline, hi), ss(m, hi), ss(baseline, lo), ss(m, lo)], [1, -1, -1, 1], "ss_mean")
        # The growth first: when every part holds, the first (the cell the map shows) is the informative one.
        parts1 += [Part(f"gain at preference {hi:g} − gain at {lo:g} ({m})", growth, greater(growth),
                        f"growth ({m})"),
                   Part(f"gain ss({baseline}) − ss({m}) at preference {lo:g} (claimed 0)", gain, null(gain),
                        f"gain at {lo:g} ({m})")]
    note1 = "" if lo == 0 else f"the lowest preference swept is {lo:g}, not 0"
    if set(memories) != {"local", "shared"} or not any(x > 0 for x in prefs):
        return _verdict("1", parts1, note1), untested("2", f"needs {baseline}, local and shared at a preference > 0")
    parts2 = []
    for x in (x for x in prefs if x > 0):
        for a, b in ((baseline, "local"), ("local", "shared")):
            d = paired(ss(a, x), ss(b, x), "ss_mean")
            parts2.append(Part(f"ss({a}) − ss({b}) at preference {x:g}", d, greater(d), f"{a} − {b} at {x:g}"))
    v2 = _verdict("2", parts2, "at every preference > 0")
    return _verdict("1", parts1, note1), v2


def tracker_claim(ep: pd.DataFrame) -> Verdict:
    """Claim 3 from tracking episodes of the pure, weighted and conditional trackers (by name: the
    conditional option is Fig. 4's good range)."""
    arms = {t: at(ep, tracker__name=t) for t in ("pure", "weighted", "conditional")}
    if any(not len(a) for a in arms.values()):
        return untested("3", "needs pure, weighted and conditional episodes")
    gr = arms["conditional"][GOOD].iloc[0]
    parts = []
    for a, b in (("weighted", "pure"), ("conditional", "weighted")):
        d = paired(arms[a], arms[b], "P")
        parts.append(Part(f"P({a}) − P({b})", d, greater(d), f"{a} − {b}"))
    return _verdict("3", parts, f"conditional at good range {gr:.2f} m: Fig. 4's setting, not the best of Fig. 5")


def paper_good_range(good_ranges: Sequence[float], sensor: float) -> Optional[float]:
    """The good range among these that is the paper's ≈ 90 % of the sensor range, if any."""
    target = PAPER_BEST_GOOD_FRACTION * sensor
    return next((g for g in good_ranges if np.isclose(g, target)), None)


def goodrange_claims(ep: pd.DataFrame) -> Tuple[Verdict, Verdict]:
    """Claims 4a and 4b from conditional-tracker episodes at several good ranges. Best = the good
    range of the largest mean P."""
    if not len(ep) or ep[GOOD].isna().all():
        return untested("4a", "needs conditional episodes"), untested("4b", "needs conditional episodes")
    means = ep.groupby(GOOD)["P"].mean()
    best, worst = means.idxmax(), means.idxmin()
    sensor = float(ep["world.sensor_range"].iloc[0])
    m, half, n = mean_ci(at(ep, tracker__good_range=best)["P"])
    # P itself, not P − 4.36: the verdict is where its interval lies against the band, not a sign.
    level = Diff(m, half, n, "one sample: against the paper's band, no pairing", signed=False)
    lo, hi = BAND
    inside = (HOLDS if lo <= m - half and m + half <= hi else FAILS if m + half < lo or m - half > hi else UNCLEAR)
    v4a = _verdict("4a", [Part(f"P at the best good range {best:.2f} m", level, inside if np.isfinite(half) else UNCLEAR,
                               f"P at {best:.2f} m")],
                   f"holds when the whole 95 % interval of P lies in {BAND_TEXT}")
    paper = paper_good_range(list(means.index), sensor)
    if paper is None or len(means) < 2:
        return v4a, untested("4b", f"needs good ranges including {PAPER_BEST_GOOD_FRACTION:g} × the sensor range")
    d_paper = paired(at(ep, tracker__good_range=best), at(ep, tracker__good_range=paper), "P")
    d_worst = paired(at(ep, tracker__good_range=best), at(ep, tracker__good_range=worst), "P")
    v4b = _verdict("4b", [Part(f"P(best {best:.2f} m) − P(worst {worst:.2f} m)", d_worst, greater(d_worst),
                               "best − worst"),
                          Part(f"P(best {best:.2f} m) − P({paper:.2f} m) (claimed 0)", d_paper, null(d_paper),
                               f"best − {paper:.2f} m")],
                   f"best good range {best:.2f} m = {best / sensor:.0%} of the {sensor:g} m sensor range")
    return v4a, v4b


def conditional_family(ep: pd.DataFrame) -> pd.DataFrame:
    """The episodes of conditional trackers (Eq. 2's farther-robot weighting with a good range)."""
    return ep[(ep["tracker.weighting"] == "farther") & ep[GOOD].notna()]
