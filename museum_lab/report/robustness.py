"""The robustness map (beyond the paper): the paper's claims under every interpretation of the
choices it leaves unstated, from the `robustness_search`, `robustness_readings` and
`robustness_tracking` sweeps.

A row per interpretation: every swept key except the claim's own axes (search: the edge pull, and
the no-memory baseline each memory is compared with; readings: the memory rule's reading, and the
baseline; tracking: clustering x target motion x kinematics). A column per claim: its verdict by
verdicts.py's rules (holds / fails / not distinguishable), the part that decides it (the first part with the worst verdict) by its short
name, and that part's effect with its paired 95 % interval (claim 4a: P itself, against the
paper's band). The row of the readings the toolkit uses by default (the experiment's own config,
composed without its sweep) is marked. The map makes one decision per cell: Holm's correction
over all of them gives each cell's verdict under a family-wise 5 % too (`claim_N_holm`; the page's
header counts the cells and names those whose verdict Holm changes). Writes outputs/figures/robustness.{csv,md,png} (a quick
run's: its own folder), then rewrites claims.md, which quotes the map, and the report page, which shows it.

`python -m museum_lab.robustness [--outputs DIR] [--episodes N --steps N] [--equivalence-margin F]` (its command
line: commands.py)
"""

from __future__ import annotations

import enum
import itertools
import textwrap
import math
from pathlib import Path
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

import pandas as pd

from omegaconf import OmegaConf

from ..config import compose
from ..jobs.tree import ROBUSTNESS_STEM, figures_dir
from . import aggregate, figures
from . import verdicts as V
from .paper import ordered
from .plots import use_theme, verdict_heatmap
from .claims import equivalence_rule
from .select import Selection, scale_line, select
from .stats import ALPHA, holm
from .tables import markdown

# A row's settings by config key -> their names in the map (search's baseline: the search policy
# its memories are compared with).
DIM_NAMES = {"tracker.edge_pull": "edge_pull", "targets.preference": "clustering", "targets": "motion",
             "world.kinematics": "kinematics", "search_policy": "baseline", "memory_reading": "reading"}
SHORT = {"1": "1: memory gain grows\nwith preference", "2": "2: shared < local\n< none", "3": "3: conditional >\nweighted > pure",
         "4a": f"4a: best P inside\n{V.BAND_TEXT}", "4b": "4b: best good range\n≈ 90 % of sensor"}  # heatmap column labels
COLUMNS = {"4a": f"claim 4a (P inside {V.BAND_TEXT})"}  # robustness.md's column heads other than `claim N`
LABEL_WIDTH = 32  # characters per line of the png's row labels
DEFAULT_MARK = " (default)"  # after the default row's interpretation in robustness.md and the png
SWEPT = "swept:"  # prefix of the columns holding a job's swept values as its overrides spell them


class Family(NamedTuple):
    experiment: str
    axes: Tuple[str, ...]  # swept keys the claims compare along (not part of an interpretation)
    claims: Tuple[str, ...]
    # an interpretation's episodes and the equivalence margin -> (extra interpretation columns, its
    # verdicts) per row
    judge: Callable[[pd.DataFrame, float], List[Tuple[Dict[str, str], List[V.Verdict]]]]


def _search(ep: pd.DataFrame, margin: float) -> List[Tuple[Dict[str, str], List[V.Verdict]]]:
    baselines = ordered(ep.loc[ep["search_policy.memory"] == "none", V.POLICY], ["none", "walk"])
    return [({"baseline": b}, list(V.memory_claims(ep, b, margin))) for b in baselines]


def _tracking(ep: pd.DataFrame, margin: float) -> List[Tuple[Dict[str, str], List[V.Verdict]]]:
    return [({}, [V.tracker_claim(ep), *V.goodrange_claims(V.conditional_family(ep), margin)])]


FAMILIES = {"search": Family("robustness_search", ("search_policy", "targets.preference"), ("1", "2"), _search),
            # the memory rule's readings, each once at the default edge pull (not crossed with it)
            "readings": Family("robustness_readings", ("search_policy", "targets.preference"), ("1", "2"), _search),
            "tracking": Family("robustness_tracking", ("tracker",), ("3", "4a", "4b"), _tracking)}
CLAIMS = list(dict.fromkeys(c for f in FAMILIES.values() for c in f.claims))


def _swept(sel: Selection) -> Tuple[pd.DataFrame, Dict[str, List[str]]]:
    """The selected episodes with each job's swept values, and each swept key's values in the
    order the sweep lists them."""
    values = {h: dict(o.split("=", 1) for o in label.split(",")) for h, label in sel.expected.items()}
    order: Dict[str, List[str]] = {}
    for v in values.values():
        for k, x in v.items():
            order.setdefault(k, [])
            if x not in order[k]:
                order[k].append(x)
    swept = pd.DataFrame([{"config_hash": h, **{SWEPT + k: x for k, x in v.items()}} for h, v in values.items()])
    return sel.table.merge(swept, on="config_hash", how="left"), order


def _cells(v: V.Verdict) -> Dict[str, object]:
    d = v.decisive
    cells = {"": v.verdict, "_effect": d.diff.est if d else math.nan, "_ci95": d.diff.half if d else math.nan,
             "_n": d.diff.n if d else 0, "_pairing": d.diff.method if d else "",
             "_part": d.short if d else "", "_estimate": d.diff.estimate(V.DIGITS[v.claim]) if d else "",
             "_p": v.p,
             "_parts": "; ".join(f"{v.describe(p)}: {p.verdict}" for p in v.parts)
             + (f"; note: {v.note}" if v.note else "")}
    return {f"claim_{v.claim}{k}": x for k, x in cells.items()}


def default_reading(experiment: str) -> Dict[str, str]:
    """The value of every swept key in the experiment's config composed without its sweep (a
    group: the option chosen), as the sweep's overrides spell values; by the map's names."""
    cfg = compose.compose([f"+experiment={experiment}"], hydra_config=True)
    choices = cfg.hydra.runtime.choices
    values = {}
    for key, name in DIM_NAMES.items():
        value = choices[key] if key in choices else OmegaConf.select(cfg, key)
        values[name] = value.name if isinstance(value, enum.Enum) else str(value)  # as overrides spell it
    return values


def _same(text: str, value: str) -> bool:
    """An override's value and a config's: equal as numbers (`1` and `1.0`) or as text."""
    try:
        return float(text) == float(value)
    except ValueError:
        return text == value


def family_rows(name: str, sel: Selection, margin: float = V.MARGIN) -> List[Dict[str, object]]:
    """The map's rows of one family: one per interpretation, the claim cells of its verdicts, and
    whether it is the default reading."""
    fam = FAMILIES[name]
    if sel.table is None:
        return []
    ep, order = _swept(sel)
    default = default_reading(fam.experiment)
    dims = [k for k in order if k not in fam.axes]
    rows = []
    for values in itertools.product(*(order[k] for k in dims)):
        mask = pd.Series(True, index=ep.index)
        for k, v in zip(dims, values):
            mask &= ep[SWEPT + k] == v
        group = ep[mask]
        if not len(group):
            continue
        interpretation = {DIM_NAMES.get(k, k): v for k, v in zip(dims, values)}
        for extra, verdicts in fam.judge(group, margin):
            label = {**interpretation, **extra}
            rows.append({"family": name, "interpretation": ", ".join(f"{k}={v}" for k, v in label.items()),
                         **label, "default": all(_same(v, default[k]) for k, v in label.items()),
                         "episodes": sel.episodes, "steps": sel.steps, "paper_scale": sel.paper_scale,
                         **{k: x for v in verdicts for k, x in _cells(v).items()}})
    return rows


HOLM = "_holm"  # suffix of a claim's column holding its verdict under Holm's correction


def _tested(rmap: pd.DataFrame) -> List[Tuple[int, str]]:
    """The map's tested cells, (row index, claim): Holm's family."""
    return [(i, c) for c in CLAIMS if f"claim_{c}" in rmap for i in rmap.index
            if rmap.at[i, f"claim_{c}"] in (V.HOLDS, V.FAILS, V.UNCLEAR)]


def with_holm(rmap: pd.DataFrame) -> pd.DataFrame:
    """The map with each cell's verdict under Holm's correction over every tested cell of the map
    (`claim_N_holm`): a holds or fails whose p (`claim_N_p`, verdicts.Verdict.p) Holm does not
    reject becomes not distinguishable."""
    out = rmap.copy()
    cells = _tested(out)
    for c in CLAIMS:
        if f"claim_{c}" in out:
            out[f"claim_{c}{HOLM}"] = out[f"claim_{c}"]
    for (i, c), kept in zip(cells, holm([out.at[i, f"claim_{c}_p"] for i, c in cells])):
        if not kept:
            out.at[i, f"claim_{c}{HOLM}"] = V.UNCLEAR
    return out


def _changed(rmap: pd.DataFrame, i: int, claim: str) -> bool:
    return rmap.at[i, f"claim_{claim}"] != rmap.at[i, f"claim_{claim}{HOLM}"]


def holm_line(rmap: pd.DataFrame) -> str:
    """robustness.md's count of the map's comparisons and of the verdicts Holm's correction changes."""
    cells = _tested(rmap)
    decided = [(i, c) for i, c in cells if rmap.at[i, f"claim_{c}"] != V.UNCLEAR]
    changed = [(i, c) for i, c in decided if _changed(rmap, i, c)]
    named = "; ".join(f"{rmap.at[i, 'family']} {rmap.at[i, 'interpretation']}: claim {c} "
                      f"{rmap.at[i, f'claim_{c}']}" for i, c in changed)
    return (f"Multiple comparisons: the map makes {len(cells)} decisions, one per tested cell, each at 95 % "
            f"uncorrected ({len(decided)} of them hold or fail). Under Holm's correction over all {len(cells)} "
            f"(family-wise {V.percent(ALPHA)}; a cell's p: docs/model.md), {len(decided) - len(changed)} of the "
            f"{len(decided)} stand and {len(changed)} become not distinguishable"
            + (f" (marked \"Holm: not distinguishable\" below): {named}." if changed else "."))


def _cell_text(row: pd.Series, claim: str, line_break: str) -> str:
    """`holds` + the deciding part's short name and its effect ± its interval."""
    verdict = row.get(f"claim_{claim}")
    if not isinstance(verdict, str):
        return ""
    part = row[f"claim_{claim}_part"]
    if not (isinstance(part, str) and part):  # not tested: no part decided it
        return verdict
    return f"{verdict}{line_break}{part} = {row[f'claim_{claim}_estimate']}"


def _labels(rows: pd.DataFrame) -> List[str]:
    """The rows' interpretations, the default one marked."""
    return [r["interpretation"] + (DEFAULT_MARK if r["default"] else "") for _, r in rows.iterrows()]


def page(rmap: pd.DataFrame, sels: Dict[str, Selection], margin: float = V.MARGIN) -> str:
    """robustness.md: how to read it, the equivalence margin, the multiple comparisons, a table per
    family, every part of every verdict."""
    lines = [scale_line(sels.values()), "", "# Robustness map: the paper's claims under each interpretation", "",
             "Generated by `python -m museum_lab.robustness` (`make robustness`). Beyond the paper: the claims of "
             "Section 3 re-checked under each reading of what the paper leaves unstated (docs/model.md, "
             "\"Robustness map\").", ""]
    lines += [f"- {name}: {sel.source()}." + (f" Missing: {', '.join(sel.missing)}." if sel.missing else "")
              for name, sel in sels.items()]
    lines += ["", "Each cell: the verdict, the part that decides it (the first part with the worst verdict) by its "
              "name below, and that part's effect ± its 95 % interval, paired by episode seed (the same targets) "
              "unless the parts at the end say otherwise. **holds**: every part holds; **fails**: a part is "
              "contradicted beyond its interval; **not distinguishable**: nothing contradicted, but some part's "
              f"interval does not settle it. The row marked{DEFAULT_MARK} is the reading the toolkit uses by default "
              "(its experiment's config composed without the sweep).", "",
              "Claims: " + "; ".join(f"**{c}** {V.CLAIMS[c]}" for c in CLAIMS) + ". Claim 2 is tested at every "
              "preference > 0; claim 3 uses the conditional field at 0.45 m (Fig. 4's setting); the best good range "
              "is the one of the largest mean P on the even episodes, judged on the odd ones (4a and 4b).", "",
              equivalence_rule(margin), "", holm_line(rmap), "",
              "The parts, as the cells name them (ss: search steps, P: targets observed):", "",
              *[f"- claim {c}: " + "; ".join(f"**{name}**: {meaning}" for name, meaning in V.PART_NAMES[c])
                for c in CLAIMS]]
    for name, fam in FAMILIES.items():
        rows = rmap[rmap["family"] == name]
        lines += ["", f"## {name.capitalize()} (`{fam.experiment}`)", ""]
        if not len(rows):
            lines.append(f"No complete jobs: run `{sels[name].command()}` first.")
            continue
        t = pd.DataFrame({"interpretation": _labels(rows),
                          **{COLUMNS.get(c, f"claim {c}"): [_cell_text(r, c, ": ")
                                                            + (f" (Holm: {V.UNCLEAR})" if _changed(rmap, i, c) else "")
                                                            for i, r in rows.iterrows()]
                             for c in fam.claims}})
        lines.append(markdown(t))
    lines += ["", "## Every part", ""]
    for _, r in rmap.iterrows():
        parts = [f"  - claim {c}: {r[f'claim_{c}_parts']}" for c in CLAIMS if isinstance(r.get(f"claim_{c}"), str)]
        lines += [f"- {r['family']}: {r['interpretation']}", *parts]
    return "\n".join(lines) + "\n"


def heatmap(rmap: pd.DataFrame, stem: Path) -> List[Path]:
    panels, marked = [], {}
    for name, fam in FAMILIES.items():
        rows = rmap[rmap["family"] == name]
        if len(rows):
            # Wrapped: the labels' width is taken from the cells, whose part names need it.
            rows = rows.set_axis([textwrap.fill(label, LABEL_WIDTH) for label in _labels(rows)])
            texts = pd.DataFrame({SHORT[c]: [_cell_text(r, c, "\n") for _, r in rows.iterrows()] for c in fam.claims},
                                 index=rows.index)
            verdicts = rows[[f"claim_{c}" for c in fam.claims]].set_axis(texts.columns, axis=1)
            title = f"{name} ({fam.experiment})"
            panels.append((title, verdicts, texts))
            marked.update({title: label for label, d in zip(rows.index, rows["default"]) if d})
    return verdict_heatmap(panels, "Where the paper's claims hold (paired 95 % intervals; the deciding part, named as "
                           "in robustness.md, and its effect)", stem, marked)


def build(outputs: Path, episodes: Optional[int] = None, steps: Optional[int] = None,
          margin: float = V.MARGIN) -> Dict[str, object]:
    """Write robustness.{csv,md,png} (the png only with data) and the figures beyond the paper
    (figures.BEYOND: Fig. 7), and refresh claims.md and the report page; `margin`: the claims'
    equivalence margin (verdicts.MARGIN)."""
    outputs = Path(outputs)
    agg = aggregate.collect(outputs, [f.experiment for f in FAMILIES.values()])
    sels = {name: select(agg, f.experiment, episodes, steps) for name, f in FAMILIES.items()}
    rows = [r for name, sel in sels.items() for r in family_rows(name, sel, margin)]
    rmap = with_holm(pd.DataFrame(rows, columns=list(dict.fromkeys(["family", "interpretation",
                                                                    *(k for r in rows for k in r)]))))
    folder = figures_dir(outputs, episodes, steps)
    with figures.staged(folder) as out:  # all or nothing, as the figures are built
        stem = out / ROBUSTNESS_STEM
        written = [stem.with_suffix(".csv"), stem.with_suffix(".md")]
        rmap.to_csv(written[0], index=False)
        written[1].write_text(page(rmap, sels, margin))
        if len(rmap):
            use_theme()
            written += heatmap(rmap, stem)
        else:
            for ext in (".png", ".pdf"):  # never leave an older map looking current
                stem.with_suffix(ext).unlink(missing_ok=True)
        written += figures.beyond(outputs, out, episodes, steps)
        refreshed, verdicts = figures.refresh(outputs, out, folder, episodes, steps, margin)
        written = [folder / p.relative_to(out) for p in [*written, *refreshed]]
    return {"map": rmap, "selections": sels, "written": written, "verdicts": verdicts, "margin": margin}


def summary(res: Dict[str, object], folder: Path) -> str:
    """What a build printed: the map's page up to its parts, the claims' verdicts, the files written."""
    return "\n".join([page(res["map"], res["selections"], res["margin"]).split("\n## Every part")[0],
                      "claims.md at the defaults: " + "; ".join(res["verdicts"]),
                      f"wrote {len(res['written'])} files to {folder}"])
