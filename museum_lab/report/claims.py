"""The paper's four claims checked against the Fig. 3-5 jobs: claims.md.

Each claim is split into parts; a part compares means through the 95 % Welch t-interval of their
difference (or linear combination) and reproduces, is not shown (the interval contains 0) or does
not reproduce. A claim's verdict sums up its parts.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Tuple

import numpy as np
import pandas as pd

from .paper import PAPER_BEST_GOOD_FRACTION, PAPER_BEST_P, POLICY_LABEL, POLICY_ORDER, ordered
from .select import Selection
from .stats import lincomb, mean_ci, sign
from .tables import markdown


# The verdict of one part of a claim.
YES, NOT_SHOWN, NO = "reproduces", "not shown", "does not reproduce"


def overall(parts: List[str]) -> str:
    n, yes, no = len(parts), parts.count(YES), parts.count(NO)
    if not n:
        return "NOT TESTED"
    if yes == n:
        return "REPRODUCES"
    if no:
        return f"DOES NOT REPRODUCE ({no} of {n} parts contradicted, {yes} reproduce)"
    if yes:
        return f"PARTLY REPRODUCES ({yes} of {n} parts reproduce, the other {n - yes} not distinguishable)"
    return f"NOT SHOWN (none of the {n} parts is distinguishable at this number of episodes)"


def _pm(mean: float, ci: float, digits: int = 3) -> str:
    """`mean ± ci` as text."""
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {ci:.{digits}f}" if math.isfinite(ci) else f"{mean:.{digits}f} (no CI)"


def _values(sel: Selection, column: str, **where) -> np.ndarray:
    """Per-episode `column` of the selected episodes where each config column equals its value."""
    mask = np.ones(len(sel.table), dtype=bool)
    for key, value in where.items():
        mask &= (sel.table[key] == value).to_numpy()
    return sel.table.loc[mask, column].to_numpy(dtype=float)


def _diff(a: np.ndarray, b: np.ndarray) -> Tuple[float, float, str]:
    est, half = lincomb([a, b], [1, -1])
    return est, half, sign(est, half)


def _ordering(direction: str) -> str:
    """A claimed `a > b` (as a difference a - b) checked against its CI."""
    return {"higher": YES, "lower": NO}.get(direction, NOT_SHOWN)


def _not_tested(heads: List[str], why: str) -> Tuple[str, List[str]]:
    text = "\n\n".join(f"{h}\n**Verdict: NOT TESTED** ({why})." for h in heads)
    return text, [f"claim {h.split()[2].rstrip(':')}: NOT TESTED" for h in heads]


def claim_memory(sel: Selection, t: Optional[pd.DataFrame]) -> Tuple[str, List[str]]:
    """Claims 1 and 2, from the Fig. 3 jobs."""
    c1 = "## Claim 1: memory helps more as the preference level grows; with no preference it is useless"
    c2 = "## Claim 2: shared memory < local memory < no memory in search steps, given a preference"
    policies = set(t["search_policy"]) if t is not None else set()
    if "none" not in policies or len(policies) < 2:
        return _not_tested([c1, c2], "needs complete `search_memory` jobs with no memory and a memory policy")
    memories = [p for p in ordered(t["search_policy"], POLICY_ORDER) if p != "none"]
    prefs = sorted(set(t["preference"]))
    lo, hi = prefs[0], prefs[-1]
    pf = t[t["search_policy"] == "none"].set_index("preference")["pf"]

    def ss(policy, pref):
        return _values(sel, "ss_mean", **{"search_policy.name": policy, "targets.preference": pref})

    rows = []
    for pref in prefs:
        row = {"preference": pref, "pf (none)": pf.get(pref, math.nan)}
        for p in ["none", *memories]:
            row[f"ss {p}"] = _pm(*mean_ci(ss(p, pref))[:2], 1)
        for p in memories:
            row[f"benefit {p}"] = _pm(*_diff(ss("none", pref), ss(p, pref))[:2], 1)
        rows.append(row)
    parts, notes = [], []
    for p in memories:
        b_lo, b_hi = _diff(ss("none", lo), ss(p, lo)), _diff(ss("none", hi), ss(p, hi))
        grow = lincomb([ss("none", hi), ss(p, hi), ss("none", lo), ss(p, lo)], [1, -1, -1, 1])
        # "useless" is a null claim: it holds unless memory is better beyond the CI.
        useless = NO if b_lo[2] == "higher" else YES if b_lo[2] != "not enough data" else NOT_SHOWN
        grows = _ordering(sign(*grow))
        parts += [useless, grows]
        notes.append(
            f"- {POLICY_LABEL.get(p, p)}: benefit ss(none) − ss({p}) = {_pm(*b_lo[:2], 1)} steps at preference "
            f"{lo:g} (pf {pf.get(lo, math.nan):.2f}) → \"useless without preference\" {useless} "
            f"(benefit {b_lo[2]} {'than 0' if b_lo[2] in ('higher', 'lower') else 'from 0'}); "
            f"{_pm(*b_hi[:2], 1)} steps at preference {hi:g} (pf {pf.get(hi, math.nan):.2f}); "
            f"growth {_pm(*grow, 1)} steps → \"helps more with preference\" {grows}.")
    if abs(pf.get(lo, math.nan) - 1) > 0.2:
        notes.append(f"- Caution: at preference {lo:g} the measured pf is {pf.get(lo, math.nan):.2f}, not ≈ 1.")
    cens = t.groupby("search_policy")["censored_fraction"].mean()
    notes.append("- Censored searches (still open at episode end, not in ss), mean fraction per policy: "
                 + ", ".join(f"{p} {cens[p]:.1%}" for p in ordered(cens.index, POLICY_ORDER)) + ".")
    v1 = overall(parts)
    text1 = [c1, f"**Verdict: {v1}.**", "", "Search steps (mean ± 95 % CI over episodes) and the memory "
             "benefit ss(none) − ss(memory) (± 95 % Welch CI), per preference:", "", markdown(pd.DataFrame(rows)),
             "", *notes]

    pairs = [(a, b) for a, b in [("none", "local"), ("local", "shared")] if {a, b} <= policies]
    parts, lines = [], []
    for pref in [x for x in prefs if x > 0] if len(pairs) == 2 else []:
        bits = []
        for a, b in pairs:
            est, half, s = _diff(ss(a, pref), ss(b, pref))
            parts.append(_ordering(s))
            bits.append(f"ss({a}) − ss({b}) = {_pm(est, half, 1)}: {_ordering(s)}")
        lines.append(f"- preference {pref:g} (pf {pf.get(pref, math.nan):.2f}): " + "; ".join(bits))
    v2 = overall(parts) if parts else "NOT TESTED (needs none, local and shared at a preference > 0)"
    text2 = [c2, f"**Verdict: {v2}.**", "", *lines]
    return "\n".join(text1) + "\n\n" + "\n".join(text2), [f"claim 1: {v1}", f"claim 2: {v2}"]


def claim_trackers(sel: Selection, t: Optional[pd.DataFrame]) -> Tuple[str, List[str]]:
    head = "## Claim 3: conditional weighted > weighted > pure APF in P"
    if t is None or not {"pure", "weighted", "conditional"} <= set(t["tracker"]):
        return _not_tested([head], "needs complete pure, weighted and conditional `tracking_algorithms` jobs")
    row = t.set_index("tracker")
    lines = [f"- {tr}: P = {_pm(row.at[tr, 'P_mean'], row.at[tr, 'P_ci95'])} (n = {row.at[tr, 'n_episodes']})"
             for tr in t["tracker"]]
    parts = []
    for a, b in [("conditional", "weighted"), ("weighted", "pure")]:
        est, half, s = _diff(_values(sel, "P", **{"tracker.name": a}), _values(sel, "P", **{"tracker.name": b}))
        parts.append(_ordering(s))
        lines.append(f"- P({a}) − P({b}) = {_pm(est, half)} → \"{a} > {b}\" {_ordering(s)}")
    v = overall(parts)
    return "\n".join([head, f"**Verdict: {v}.**", "", *lines]), [f"claim 3: {v}"]


def claim_goodrange(sel: Selection, t: Optional[pd.DataFrame], t4: Optional[pd.DataFrame]) -> Tuple[str, List[str]]:
    head = (f"## Claim 4: best conditional P ≈ {PAPER_BEST_P}; the best good range is about "
            f"{PAPER_BEST_GOOD_FRACTION:.0%} of the sensor range")
    if t is None:
        return _not_tested([head], "no complete `tracking_goodrange` jobs")
    sensor = float(sel.jobs["world.sensor_range"].iloc[0])
    best = t.loc[t["P_mean"].idxmax()]
    rel = best["P_mean"] / PAPER_BEST_P - 1
    inside = abs(best["P_mean"] - PAPER_BEST_P) <= best["P_ci95"]
    part_a = YES if abs(rel) <= 0.10 else NO
    lines = ["- P by good range: " + "; ".join(f"{g:.2f} m: {_pm(p, c)}" for g, p, c in
                                               zip(t["good_range"], t["P_mean"], t["P_ci95"])) + ".",
             f"- (a) best P = {_pm(best['P_mean'], best['P_ci95'])} at good range {best['good_range']:.2f} m "
             f"vs the paper's {PAPER_BEST_P}: {rel:+.1%}, {PAPER_BEST_P} {'inside' if inside else 'outside'} "
             f"the 95 % CI → {part_a} (criterion: within ±10 %, the calibration tolerance; the speeds were "
             "calibrated toward this value, see docs/model.md, so a match is not independent evidence)."]
    if t4 is not None and "conditional" in set(t4["tracker"]):
        c = t4.set_index("tracker").loc["conditional"]
        lines.append(f"- Fig. 4's conditional job (good range {c['good_range']:.2f} m) gives P = "
                     f"{_pm(c['P_mean'], c['P_ci95'])}.")
    target = PAPER_BEST_GOOD_FRACTION * sensor
    best_v = _values(sel, "P", **{"tracker.good_range": best["good_range"]})
    tied = [g for g in t["good_range"] if g == best["good_range"]
            or _diff(best_v, _values(sel, "P", **{"tracker.good_range": g}))[2] != "higher"]
    part_b = (YES if np.isclose(best["good_range"], target) and len(tied) == 1
              else NOT_SHOWN if any(np.isclose(g, target) for g in tied) else NO)
    lines.append(f"- (b) best good range = {best['good_range']:.2f} m = {best['good_range'] / sensor:.0%} of the "
                 f"{sensor:g} m sensor range (paper ≈ {PAPER_BEST_GOOD_FRACTION:.0%} = {target:.2f} m); good ranges "
                 f"not distinguishable from the best: {', '.join(f'{g:.2f}' for g in tied)} m → {part_b}.")
    v = overall([part_a, part_b])
    return "\n".join([head, f"**Verdict: {v}.**", "", *lines]), [f"claim 4: {v}"]


def document(sels: Dict[str, Selection], tables: Dict[str, Optional[pd.DataFrame]]) -> Tuple[str, List[str]]:
    """claims.md and its one-line verdicts, from the fig3-5 selections and tables (keyed by figure,
    in the order the header lists them)."""
    text1, v1 = claim_memory(sels["fig3"], tables["fig3"])
    text3, v3 = claim_trackers(sels["fig4"], tables["fig4"])
    text4, v4 = claim_goodrange(sels["fig5"], tables["fig5"], tables["fig4"])
    header = ["# The paper's claims against this reproduction", "",
              "Generated by `python -m museum_lab.figures` from the job directories under `outputs/`. "
              "Intervals: 95 % t-intervals over episodes; a comparison is called \"not distinguishable\" "
              "when the 95 % Welch t-interval of the difference of means contains 0.", ""]
    for key, sel in sels.items():
        header.append(f"- {key}: {sel.source()}." + (f" Missing: {', '.join(sel.missing)}." if sel.missing else "")
                      + ("" if len(sel.jobs) else " **No data: figure not drawn.**"))
    if not all(s.paper_scale for s in sels.values()):
        header += ["", "**Quick run, not the paper's scale: the numbers below are indicative only.**"]
    return "\n".join(header) + "\n\n" + "\n\n".join([text1, text3, text4]) + "\n", v1 + v3 + v4
