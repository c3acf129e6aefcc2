"""The paper's four claims at the defaults (the Fig. 3-5 jobs) and across the robustness map:
claims.md.

The verdicts are verdicts.py's rules, the ones the map applies to each interpretation, so the
defaults' verdict and the map's row for the same setting agree. Each claim's section ends with
where the map says it holds, fails or is not distinguishable (robustness.csv, when it exists).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pandas as pd

from . import verdicts as V
from .paper import DESIGN_ORDER, PAPER_BEST_P, POLICY_ORDER, UNWATCHED, design_baseline, ordered
from .select import Selection, scale_line
from .stats import mean_ci, paired
from .tables import fig8_differences, markdown

MAP_FILE = "robustness.csv"


def _pm(mean: float, ci: float, digits: int = 3) -> str:
    """`mean ± ci` as text."""
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {ci:.{digits}f}" if math.isfinite(ci) else f"{mean:.{digits}f} (no CI)"


def _where(group: pd.DataFrame, rows: pd.DataFrame) -> Optional[str]:
    """The interpretations of `group` in few words: the settings they share when no other row
    shares them (e.g. `kinematics=differential`), or the one interpretation; None when only a list
    would name them (robustness.md has it)."""
    def settings(label: str) -> List[str]:
        return label.split(", ")

    common = [s for s in settings(group["interpretation"].iloc[0])
              if all(s in settings(label) for label in group["interpretation"])]
    sharing = [label for label in rows["interpretation"] if set(common) <= set(settings(label))]
    if len(sharing) == len(group):
        return " and ".join(common) if common else "every interpretation"
    return group["interpretation"].iloc[0] if len(group) == 1 else None


def map_line(rmap: Optional[pd.DataFrame], claim: str) -> str:
    """Where the robustness map says `claim` holds, fails or is not distinguishable: a count per
    verdict, with the interpretations only where a few words name them, so the line stays short
    however many there are."""
    if rmap is None:
        return "- Robustness map: not built yet — run `make robustness`."
    col = f"claim_{claim}"
    rows = rmap[rmap[col].notna() & (rmap[col] != V.UNTESTED)] if col in rmap else rmap.iloc[:0]
    if not len(rows):
        return "- Robustness map: no interpretation tests this claim."
    scale = "paper scale" if rows["paper_scale"].all() else "quick run, NOT the paper's scale"
    groups = [(verdict, g, _where(g, rows)) for verdict in (V.HOLDS, V.FAILS, V.UNCLEAR)
              for g in [rows[rows[col] == verdict]] if len(g)]
    bits = [f"{verdict} under {len(g)} of {len(rows)}" + (f" ({where})" if where else "")
            for verdict, g, where in groups]
    listed = "" if all(where for _, _, where in groups) else " Each interpretation's verdict: robustness.md."
    return f"- Robustness map (robustness.md, {scale}): " + "; ".join(bits) + "." + listed


Section = Tuple[str, V.Verdict]  # a claim's text in claims.md and its verdict at the defaults


def _section(v: V.Verdict, body: List[str], rmap: Optional[pd.DataFrame]) -> Section:
    head = f"## Claim {v.claim}: {V.CLAIMS[v.claim]}"
    return "\n".join([head, f"**Verdict at the defaults: {v.verdict}.**", "", *body,
                      *[f"- {v.describe(p)} → {p.verdict}" for p in v.parts],
                      *([f"- Note: {v.note}."] if v.note else []), map_line(rmap, v.claim)]), v


def memory_sections(sel: Selection, t: Optional[pd.DataFrame], rmap: Optional[pd.DataFrame],
                    margin: float = V.MARGIN) -> List[Section]:
    """Claims 1 and 2, from the Fig. 3 jobs (no-memory baseline: random waypoint)."""
    if t is None:
        why = "needs complete `search_memory` jobs"
        return [_section(V.untested(c, why), [], rmap) for c in ("1", "2")]
    v1, v2 = V.memory_claims(sel.table, "none", margin)
    memories = [p for p in ordered(t["search_policy"], POLICY_ORDER) if p != "none"]
    pf = t[t["search_policy"] == "none"].set_index("preference")["pf"]
    ep = sel.table
    rows = []
    for pref in sorted(set(t["preference"])):
        at = {p: V.at(ep, search_policy__name=p, targets__preference=pref) for p in ["none", *memories]}
        row = {"preference": pref, "pf (none)": pf.get(pref, math.nan)}
        row.update({f"ss {p}": _pm(*mean_ci(g["ss_mean"])[:2], 1) for p, g in at.items()})
        row.update({f"gain {p}": paired(at["none"], at[p], "ss_mean").text(1) for p in memories})
        rows.append(row)
    body1 = ["Search steps (mean ± 95 % CI over episodes) and the memory gain ss(none) − ss(memory), paired by "
             "episode seed, per preference:", "", markdown(pd.DataFrame(rows)), ""]
    lo = min(t["preference"])
    if abs(pf.get(lo, math.nan) - 1) > 0.2:
        body1.append(f"- Caution: at preference {lo:g} the measured pf is {pf.get(lo, math.nan):.2f}, not ≈ 1.")
    for col, what in (("censored_fraction", "Censored searches (still open at episode end, not in ss)"),
                      ("drift_fraction_mean", "Drift losses (target still inside, out of range) per all losses")):
        per = t.groupby("search_policy")[col].mean()
        body1.append(f"- {what}, mean fraction per policy: " + ", ".join(
            f"{p} {per[p]:.1%}" if math.isfinite(per[p]) else f"{p} –" for p in ordered(per.index, POLICY_ORDER)) + ".")
    body1.append(_mechanism(t, lo, max(t["preference"])))
    return [_section(v1, body1, rmap), _section(v2, [], rmap)]


def _mechanism(t: pd.DataFrame, lo: float, hi: float) -> str:
    """The search diagnostics that explain claim 1's verdict, per policy at the lowest and highest
    preference (docs/model.md, "the departed target's trail")."""
    at = t.set_index(["search_policy", "preference"])

    def per_policy(col: str, fmt: str) -> str:
        return ", ".join(f"{p} " + " / ".join(fmt.format(at.at[(p, x), col]) for x in (lo, hi))
                         for p in ordered(t["search_policy"].unique(), POLICY_ORDER)
                         if all(math.isfinite(at.at[(p, x), col]) for x in (lo, hi)))

    return (f"- Why (docs/model.md, \"the departed target's trail\"), at preference {lo:g} / {hi:g}: memory goals on "
            f"the last track phase's trail: {per_policy('trail_goal_share_mean', '{:.0%}')}; fresh ground (grids "
            f"unseen for long entering range, per 100 search steps): {per_policy('fresh_rate_mean', '{:.2f}')}; "
            f"search time within 0.5 m of a wall: {per_policy('wall_time_share_mean', '{:.0%}')}.")


def tracker_section(sel: Selection, t: Optional[pd.DataFrame], rmap: Optional[pd.DataFrame]) -> Section:
    """Claim 3, from the Fig. 4 jobs."""
    if t is None:
        return _section(V.untested("3", "needs complete `tracking_algorithms` jobs"), [], rmap)
    body = [f"- {r.tracker}: P = {_pm(r.P_mean, r.P_ci95)} (n = {r.n_episodes})" for r in t.itertuples()]
    return _section(V.tracker_claim(sel.table), body, rmap)


def goodrange_sections(sel: Selection, t: Optional[pd.DataFrame], t4: Optional[pd.DataFrame],
                       rmap: Optional[pd.DataFrame], margin: float = V.MARGIN) -> List[Section]:
    """Claims 4a and 4b, from the Fig. 5 jobs."""
    if t is None:
        return [_section(V.untested(c, "needs complete `tracking_goodrange` jobs"), [], rmap) for c in ("4a", "4b")]
    v4a, v4b = V.goodrange_claims(sel.table, margin)
    body_a = ["- P by good range: " + "; ".join(f"{g:.2f} m: {_pm(p, c)}" for g, p, c in
                                                zip(t["good_range"], t["P_mean"], t["P_ci95"])) + ".",
              f"- The speeds were calibrated toward {PAPER_BEST_P} (docs/model.md), so a match is not independent "
              "evidence."]
    if t4 is not None and "conditional" in set(t4["tracker"]):
        c = t4.set_index("tracker").loc["conditional"]
        body_a.append(f"- Fig. 4's conditional job (good range {c['good_range']:.2f} m) gives P = "
                      f"{_pm(c['P_mean'], c['P_ci95'])}.")
    return [_section(v4a, body_a, rmap), _section(v4b, [], rmap)]


def read_map(folder: Path) -> Optional[pd.DataFrame]:
    """The robustness map's table in a figures folder; None when `make robustness` did not write it."""
    return pd.read_csv(folder / MAP_FILE) if (folder / MAP_FILE).is_file() else None


def line(v: V.Verdict) -> str:
    """A verdict as a build prints it."""
    return f"claim {v.claim}: {v.verdict}"


def equivalence_rule(margin: float) -> str:
    """How a part claiming a difference of 0 is decided, with the margin's value (claims.md's and
    robustness.md's headers)."""
    return (f"A part claiming no difference (claim 1's \"useless without preference\", claim 4b's \"as good as the "
            f"best\") **holds** only when that is shown: claim 1 by two one-sided t-tests at {V.percent(V.ALPHA)} "
            f"(TOST), i.e. its {V.percent(1 - 2 * V.ALPHA)} interval inside the margin ±{V.percent(margin)} of the "
            f"baseline's mean, ss(baseline) at that preference; claim 4b by the upper one alone (non-inferiority: "
            f"P(best) − P(0.45 m) below +{V.percent(margin)} of P at the best; 0.45 m better than the best does not "
            f"contradict it); `--equivalence-margin {margin:g}`. Such a part **fails** when its 95 % interval "
            "excludes 0 (4b: lies above 0), and is **not distinguishable** otherwise. Claim 4's best good range "
            "(and 4b's worst) is chosen on the even episodes and judged on the odd ones: 4a's P there, 4b's "
            "differences paired by seed; a good range reaching the sensor range is marked \"= weighted\" (it is "
            "that tracker).")


def museum_section(sel: Selection, t: pd.DataFrame) -> str:
    """claims.md's section beyond the paper: whether shared memory raises P in the whole museum
    problem under the paper's rule and each design (Fig. 8), each against no memory with the same
    end of a search (design_baseline), with the redundancy that explains it."""
    d = fig8_differences(sel.table, t)
    parts = d["difference"].str.extract(r"^P\((.*)\) − P\((.*)\)$")
    d = d.assign(design=parts[0], base=parts[1]).dropna(subset=["design"])
    over_paper = d[d["base"] == "paper"].groupby("design")["estimate"].mean()
    word = {1: "raises", -1: "lowers", 0: "n.d."}

    def side(r) -> int:
        return 1 if r["estimate"] - r["ci95"] > 0 else -1 if r["estimate"] + r["ci95"] < 0 else 0

    def table(rows: pd.DataFrame) -> str:
        designs = ordered(rows["design"], DESIGN_ORDER)
        cells = [{"tracker": tracker, "preference": f"{pref:.2f}",
                  **{r["design"]: f"{r['estimate']:+.3f} ± {r['ci95']:.3f} ({word[side(r)]})"
                     for _, r in g.iterrows()}}
                 for (tracker, pref), g in rows.groupby(["tracker", "preference"], sort=False)]
        return markdown(pd.DataFrame(cells, columns=["tracker", "preference", *designs]))

    matched = d[d["base"] == d["design"].map(design_baseline)]
    sides = {k: [side(r) for _, r in g.iterrows()] for k, g in matched.groupby("design")}
    designs = [k for k in ordered(matched["design"], DESIGN_ORDER) if not k.startswith("none")]
    counts = "; ".join(f"{k}{'' if design_baseline(k) == 'none' else f' (against {design_baseline(k)})'}: raises "
                       f"in {sides[k].count(1)}, lowers in {sides[k].count(-1)} of {len(sides[k])}" for k in designs)
    serving = [k for k in designs if 1 in sides[k] and -1 not in sides[k]]
    verdict = (f"**{' and '.join(serving)}** raise{'s' if len(serving) == 1 else ''} P above no memory with the same "
               "end of a search somewhere and lower it nowhere." if serving else "**No design raises P above no "
               "memory with the same end of a search without lowering it elsewhere.**")
    share = t.groupby("search_policy")["finds_redundant_mean"].mean()
    lines = [
        "## Beyond the paper: memory in the whole museum problem", "",
        f"Fig. 8 ({sel.source()}): search and tracking together in the door world, shared memory under the paper's "
        "rule and each design of conf/memory_design/ (docs/model.md, \"Memory in the whole museum problem\"), "
        "against no memory. P(design) − P(none), paired by episode seed, 95 % intervals:", "",
        table(d[d["base"] == "none"]), ""]
    alone = "none+" + UNWATCHED
    if (d["base"] == alone).any():
        lines += [f"A design that ends a search only on an unwatched target is measured against {alone}, no memory "
                  f"with that end (its column above: what the end alone does). P(design) − P({alone}):", "",
                  table(d[d["base"] == alone]), ""]
    lines += [
        f"- Per design: {counts}. {verdict}",
        "- Why: under the paper's rule every searcher goes to the one team goal, and a find of a target that "
        "another robot already senses adds nothing to P. Finds whose every sensed target another robot senses "
        "too (finds_redundant, mean over the cells): "
        + ", ".join(f"{k} {share[k]:.2f}" for k in DESIGN_ORDER if k in share)
        + ". Against the paper's rule (P(design) − P(paper), mean over the cells): "
        + ", ".join(f"{k} {over_paper[k]:+.3f}" for k in designs if k in over_paper) + "."]
    end = d[(d["design"] == alone) & (d["base"] == "none")]
    if len(end):
        ends = [side(r) for _, r in end.iterrows()]
        lines.append(f"- The end of a search alone, without memory: P({alone}) − P(none) raises P in {ends.count(1)} "
                     f"and lowers it in {ends.count(-1)} of {len(ends)} cells (mean {end['estimate'].mean():+.3f}).")
    return "\n".join([*lines, ""])


def document(sels: Dict[str, Selection], tables: Dict[str, Optional[pd.DataFrame]],
             rmap: Optional[pd.DataFrame] = None, margin: float = V.MARGIN,
             museum: Optional[Tuple[Selection, pd.DataFrame]] = None) -> Tuple[str, List[V.Verdict]]:
    """claims.md and its verdicts, from the fig3-5 selections and tables (keyed by figure), the
    robustness map's table (None when it was not built), the equivalence margin and, when
    `make robustness` ran it, Fig. 8's selection and table (the section beyond the paper)."""
    sections = [*memory_sections(sels["fig3"], tables["fig3"], rmap, margin),
                tracker_section(sels["fig4"], tables["fig4"], rmap),
                *goodrange_sections(sels["fig5"], tables["fig5"], tables["fig4"], rmap, margin)]
    header = [scale_line(sels[k] for k in ("fig3", "fig4", "fig5")), "",
              "# The paper's claims against this reproduction", "",
              "Generated by `python -m museum_lab.figures` (and refreshed by `python -m museum_lab.robustness`) from "
              "the job directories under `outputs/`. Intervals: 95 % t-intervals over episodes. Settings compared "
              "at one setting of everything else are paired by episode seed (every policy and tracker faces the "
              "same targets): the interval is that of the per-episode difference. Where seeds differ the Welch "
              "interval is used and the line says so; a comparison with the paper's own number has no pairing.",
              "", "A part **holds** when its 95 % interval supports it, **fails** when the interval contradicts it, "
              "and is **not distinguishable** otherwise; a claim holds when all its parts hold and fails when any "
              "fails. The rules are those of the robustness map (`robustness.md`, docs/model.md).", "",
              equivalence_rule(margin), ""]
    for key in ("fig3", "fig4", "fig5"):
        sel = sels[key]
        header.append(f"- {key}: {sel.source()}." + (f" Missing: {', '.join(sel.missing)}." if sel.missing else "")
                      + ("" if len(sel.jobs) else " **No data: figure not drawn.**"))
    beyond = [museum_section(*museum)] if museum is not None else []
    return ("\n".join(header) + "\n\n" + "\n\n".join([*(text for text, _ in sections), *beyond]) + "\n",
            [v for _, v in sections])
