"""Fig. 3-5 and claims.md from the aggregated job tables, written to outputs/figures/.

Per experiment, the jobs used are exactly the ones its sweep would run now: the experiment is
composed with Hydra at the chosen scale (the experiment file's episodes/steps, or --episodes/
--steps for a quick run) and each sweep job's config hash is looked up in the aggregate. Stale or
off-scale results are therefore never mixed in, and missing jobs are named, not papered over.

Intervals are 95 % t-intervals over episodes. Comparisons in claims.md use the 95 % Welch
t-interval of the difference of means: "not distinguishable" means that interval contains 0.

`python -m museum_lab.figures --outputs outputs [--episodes N --steps N]`
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from ..jobs import records
from . import aggregate
from .paper import PAPER_BEST_GOOD_FRACTION, PAPER_BEST_P, POLICY_LABEL, POLICY_ORDER, ordered
from .plots import fig3_plot, fig4_plot, fig5_plot, use_theme
from .select import Selection, select
from .stats import lincomb, mean_ci, sign
from .tables import fig3_table, fig4_table, fig5_table, figure_md, markdown


def _pm(mean: float, ci: float, digits: int = 3) -> str:
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {ci:.{digits}f}" if math.isfinite(ci) else f"{mean:.{digits}f} (no CI)"


# ---------------------------------------------------------------- claims

# Each claim is split into parts; a part is checked against the CI and gets one of these.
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


def _values(sel: Selection, column: str, **where) -> np.ndarray:
    mask = np.ones(len(sel.table), dtype=bool)
    for key, value in where.items():
        mask &= (sel.table[key] == value).to_numpy()
    return sel.table.loc[mask, column].to_numpy(dtype=float)


def _diff(a: np.ndarray, b: np.ndarray) -> Tuple[float, float, str]:
    est, half = lincomb([a, b], [1, -1])
    return est, half, sign(est, half)


def _ordering(sign: str) -> str:
    """A claimed `a > b` (as a difference a - b) checked against its CI."""
    return {"higher": YES, "lower": NO}.get(sign, NOT_SHOWN)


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


# ---------------------------------------------------------------- driver


class Figure(NamedTuple):
    key: str
    experiment: str
    title: str
    caption: str
    table: Callable[[pd.DataFrame], pd.DataFrame]
    plot: Callable[[pd.DataFrame, Selection, Path], List[Path]]


FIGURES = [
    Figure("fig3", "search_memory", "Fig. 3: search steps against measured preference level",
           "ss = steps from entering search to first sensing a target, averaged per episode over completed "
           "searches, then mean ± 95 % t-CI over episodes; pf measured from the targets' positions. "
           "`censored` = searches still open at episode end (not in ss).", fig3_table, fig3_plot),
    Figure("fig4", "tracking_algorithms", "Fig. 4: P per tracking algorithm",
           "P = mean number of targets within sensor range of at least one robot; mean ± 95 % t-CI over "
           "episodes.", fig4_table, fig4_plot),
    Figure("fig5", "tracking_goodrange", "Fig. 5: P against good range (conditional weighted APF)",
           "P as in Fig. 4; good_range_fraction = good range / sensor range.", fig5_table, fig5_plot),
]


def build(outputs: Path, episodes: Optional[int] = None, steps: Optional[int] = None,
          pictures: bool = True) -> Dict[str, object]:
    """Write fig3-5.{png,pdf,csv,md}, claims.md and (with `pictures`) the episode animation and
    memory/trajectory pictures under outputs/figures; return the tables."""
    outputs = Path(outputs)
    agg = aggregate.collect(outputs, [f.experiment for f in FIGURES])
    out = outputs / aggregate.FIGURES_DIR
    out.mkdir(parents=True, exist_ok=True)
    use_theme()
    tables: Dict[str, Optional[pd.DataFrame]] = {}
    sels: Dict[str, Selection] = {}
    written: List[Path] = []
    for f in FIGURES:
        sel = sels[f.key] = select(agg, f.experiment, episodes, steps)
        t = tables[f.key] = f.table(sel.table) if len(sel.jobs) else None
        stem = out / f.key
        if t is None:
            for ext in (".png", ".pdf", ".csv"):  # never leave an older run's figure looking current
                stem.with_suffix(ext).unlink(missing_ok=True)
        else:
            t.to_csv(stem.with_suffix(".csv"), index=False)
            written += [stem.with_suffix(".csv"), *f.plot(t, sel, stem)]
        stem.with_suffix(".md").write_text(figure_md(f.title, f.caption, sel, t))
        written.append(stem.with_suffix(".md"))
    text1, v1 = claim_memory(sels["fig3"], tables["fig3"])
    text3, v3 = claim_trackers(sels["fig4"], tables["fig4"])
    text4, v4 = claim_goodrange(sels["fig5"], tables["fig5"], tables["fig4"])
    header = ["# The paper's claims against this reproduction", "",
              "Generated by `python -m museum_lab.figures` from the job directories under `outputs/`. "
              "Intervals: 95 % t-intervals over episodes; a comparison is called \"not distinguishable\" "
              "when the 95 % Welch t-interval of the difference of means contains 0.", ""]
    for f in FIGURES:
        sel = sels[f.key]
        header.append(f"- {f.key}: {sel.source()}." + (f" Missing: {', '.join(sel.missing)}." if sel.missing else "")
                      + ("" if len(sel.jobs) else " **No data: figure not drawn.**"))
    if not all(s.paper_scale for s in sels.values()):
        header += ["", "**Quick run, not the paper's scale: the numbers below are indicative only.**"]
    claims = "\n".join(header) + "\n\n" + "\n\n".join([text1, text3, text4]) + "\n"
    (out / "claims.md").write_text(claims)
    written.append(out / "claims.md")
    if pictures:
        from .pictures import make_pictures

        scale = " ".join(f"{k}={v}" for k, v in (("episodes", episodes), ("steps", steps)) if v is not None)
        written += make_pictures(outputs, out, scale)
    return {"tables": tables, "selections": sels, "verdicts": v1 + v3 + v4, "written": written,
            "skipped": agg.skipped}


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.figures", description=__doc__.split("\n\n")[0])
    ap.add_argument("--outputs", help="outputs root (default: $MUSEUM_LAB_OUTPUTS or <repo>/outputs)")
    ap.add_argument("--episodes", type=int, help="select the jobs run with this many episodes (quick run)")
    ap.add_argument("--steps", type=int, help="select the jobs run with this many steps (quick run)")
    ap.add_argument("--no-pictures", action="store_true", help="skip the animation and memory pictures")
    args = ap.parse_args(argv)
    outputs = Path(args.outputs) if args.outputs else records.outputs_root()
    res = build(outputs, args.episodes, args.steps, pictures=not args.no_pictures)
    for f in FIGURES:
        t, sel = res["tables"][f.key], res["selections"][f.key]
        print(f"\n## {f.title}\n{sel.source()}")
        if sel.missing:
            print(f"missing: {', '.join(sel.missing)}")
        print(markdown(t.drop(columns="jobs")) if t is not None else
              f"NO DATA: run `python -m museum_lab +experiment={f.experiment} -m` first; figure not drawn.")
    print("\n" + "\n".join(res["verdicts"]))
    print(f"\nwrote {len(res['written'])} files to {outputs / aggregate.FIGURES_DIR}")
    return 0
