"""The report page, outputs/figures/index.html: every picture the folder holds with what it shows
and how to read it, the claims' verdicts, the metric definitions, the run's scale, and links to
the tables and to docs/model.md.

Static and self-contained: plain HTML with inline CSS, pictures by relative path, no script, so
it opens from the file system in any browser. It reuses what the report already made: the
figures' titles and definitions (figures.py's FIGURES, also atop each fig*.md), the verdicts of
claims.md and the robustness map's line per claim (claims.py); it computes nothing.
"""

from __future__ import annotations

import html
import os
import re
from pathlib import Path
from typing import Dict, List, Optional, Protocol, Sequence, Tuple

import pandas as pd

from . import verdicts as V
from .claims import map_line
from .select import Selection

PAGE = "index.html"
MODEL_DOC = Path(__file__).resolve().parents[2] / "docs" / "model.md"
TABLE_SUFFIXES = (".csv", ".md")


class Described(Protocol):
    """What the page needs of a figure (figures.py's Figure)."""
    key: str
    title: str
    caption: str
    companions: Tuple[Tuple[str, str], ...]  # (stem, title) of its further pictures


# What each picture shows and how to read it, by file name; the figures' titles are FIGURES'.
READING = {
    "fig3.png": "Search steps against the measured preference level pf, one line per search policy. Each point is "
                "one swept preference: mean ± 95 % interval over episodes (vertical bars: ss, horizontal bars: pf). "
                "The policies share each pf (their targets move alike) and are set slightly side by side so none "
                "hides another. Lower is faster search; the dotted line at pf = 1 is no preference. The paper's "
                "claims 1 and 2: the gap between no memory and memory grows with pf, shared below local below none.",
    "fig3_fresh.png": "Fig. 3's episodes by the fresh ground their searches see: grids entering a searching robot's "
                      "range that it has not had in range for long (`metrics.fresh_after` steps), per 100 search "
                      "steps, one line per search policy against pf as in Fig. 3. Higher is more new ground per "
                      "step; where a memory's line lies below none's, that memory walks back over ground it watched "
                      "moments earlier (the departed target's trail: trail_goal_share in fig3.md).",
    "fig4.png": "P, the mean number of targets within range of at least one robot, per tracking algorithm. Dots are "
                "single episodes, the red marker their mean ± 95 % interval; the dashed line is the paper's best "
                "conditional P. Higher is better; claim 3 orders conditional > weighted > pure.",
    "fig5.png": "P of the conditional weighted tracker against its good range. Dots are single episodes, the red "
                "line their mean ± 95 % interval per good range; the dashed line is the paper's best P and the "
                "dotted one 90 % of the sensor range, where the paper puts the best good range (claims 4a, 4b). "
                "A good range marked \"= weighted\" reaches the sensor range: every sensed target is inside it, so "
                "that point is the weighted tracker of Fig. 4, episode for episode.",
    "fig6.png": "Beyond the paper: search and tracking together in the door world. A column per tracker, a row per "
                "metric (P, ss_new, drift losses / all losses, finds of a target another robot already senses / "
                "all finds), a line per search policy against the measured preference level pf (preferred-area "
                "visits / uniform expectation, 1 = none), the policies set slightly side by side as in Fig. 3; "
                "mean ± 95 % interval over episodes. Pure and conditional "
                "trackers lose almost no target by drift: their three lines coincide at 0, as the panels say. "
                "fig6.md gives each memory against none, paired by episode seed.",
    "fig7.png": "Beyond the paper: shared memory when the robots' messages do not always arrive. A panel per "
                "preference level, the search steps to a new target (ss_new) against how far from its sender a "
                "message reaches (0: nobody, which is local memory), a line per probability of losing a message; "
                "mean ± 95 % interval over episodes. The dashed line is local memory, the dotted one perfect "
                "sharing: where a line rises above the dashed one, sharing no longer pays. fig7.md pairs each "
                "setting with both, by episode seed.",
    "fig8.png": "Beyond the paper: which design of the shared memory serves the whole museum problem. As Fig. 6 (a "
                "column per tracker, a row per metric against pf), a line per design: none is no memory, paper the "
                "paper's shared memory, the others change where its searchers go or (unwatched) end their search "
                "only on a target no teammate tracks; none+unwatched is that end without memory (docs/model.md). Where "
                "a line lies above none's in the P row, that design raises P; the last row shows why the paper's does "
                "not: its searchers find targets a teammate already senses. fig8.md pairs each design with none, with "
                "paper and (unwatched designs) with none+unwatched.",
    "robustness.png": "The paper's claims under each reading of what it leaves unstated: a row per interpretation, a "
                      "column per claim, green holds, red fails, grey not distinguishable. A cell names the part that "
                      "decides the verdict (its short names: robustness.md's header) and its effect ± its paired "
                      "95 % interval (claim 4a: P itself, against the paper's band); the outlined row is the "
                      "default reading. The cells are uncorrected: robustness.md's header says which verdicts "
                      "Holm's correction over the whole map changes, and lists every part.",
    "search_memory_episode.gif": "One search episode as it runs: robots by mode with their trails, the targets, and "
                                 "the team memory G as a heatmap behind them.",
    "search_memory_memory_vs_visits.png": "Left, the team memory G at episode end (Eq. 1), on a colour scale "
                                          "symmetric about 0 (green: targets found there, purple: seen empty "
                                          "lately); right, where the targets actually were (share of target-steps "
                                          "per grid). Both show the doors and the preferred area. Memory that "
                                          "learned the targets' preference looks like the right panel; the title "
                                          "gives their rank correlation.",
    "tracking_algorithms_paths.png": "Robot and target paths over the last two minutes of one episode per "
                                     "tracker, in Fig. 4's order, each titled with the episode shown and its own P "
                                     "(Fig. 4 has the mean over episodes): robots coloured by mode (the legend "
                                     "lists the modes that occur), targets in grey. The episode has the same seed "
                                     "for every tracker, so the targets' paths are the same and the robots, "
                                     "following them, draw much alike.",
    "tune_goodrange.png": "The tuning study of the good range: each trial's P against the good range it tried.",
}
_VERDICT_CLASS = {V.HOLDS: "holds", V.FAILS: "fails", V.UNCLEAR: "unclear", V.UNTESTED: "untested"}

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222;
       line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
.scale { padding: .6em 1em; border-radius: 4px; background: #e8f4e8; }
.scale.quick { background: #fde8d8; font-weight: 600; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { margin-top: .4em; } .source { color: #555; font-size: .9em; }
table { border-collapse: collapse; width: 100%; font-size: .92em; }
th, td { border: 1px solid #ccc; padding: .35em .5em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
.claims td:nth-child(2) { width: 22%; } .claims td:nth-child(4) { width: 26%; }
.verdict { font-weight: 600; white-space: nowrap; padding: .1em .4em; border-radius: 3px; }
.holds { background: #cdeac0; } .fails { background: #f4c7c0; } .unclear { background: #e4e4e4; }
.untested { background: #fff; border: 1px dashed #999; }
code { background: #f3f3f3; padding: 0 .2em; }
dt { font-weight: 600; margin-top: .8em; }
"""


def _inline(text: str) -> str:
    """The report's one-line markdown (`code`, **bold**) as HTML, escaped."""
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _scale_text(sels: Dict[str, Selection]) -> str:
    scales = sorted({(s.episodes, s.steps) for s in sels.values()}, key=str)
    return ", ".join(f"{e} episodes × {s} steps" for e, s in scales)


def _pictures(folder: Path, figures: Sequence[Described], sels: Dict[str, Selection]) -> List[str]:
    titles = {f"{f.key}.png": f.title for f in figures}
    titles.update({f"{name}.png": title for f in figures for name, title in f.companions})
    titles.update({"robustness.png": "Robustness map (beyond the paper)", "search_memory_episode.gif": "An episode",
                   "search_memory_memory_vs_visits.png": "Memory against where the targets were",
                   "tracking_algorithms_paths.png": "Paths per tracker", "tune_goodrange.png": "Good-range tuning"})
    sources = {f"{name}.png": sels[f.key].source() for f in figures if f.key in sels
               for name in (f.key, *(stem for stem, _ in f.companions))}
    parts = []
    for name, reading in READING.items():
        if not (folder / name).is_file():
            continue
        source = f'<br><span class="source">Source: {_inline(sources[name])}.</span>' if name in sources else ""
        parts.append(f'<figure id="{Path(name).stem}"><h3>{html.escape(titles[name])}</h3>'
                     f'<img src="{html.escape(name)}" alt="{html.escape(titles[name])}">'
                     f"<figcaption>{html.escape(reading)}{source}</figcaption></figure>")
    return parts


def _claims(verdicts: Sequence[V.Verdict], rmap: Optional[pd.DataFrame]) -> List[str]:
    rows = ['<table class="claims"><tr><th>claim</th><th>statement</th><th>verdict at the defaults</th>'
            "<th>deciding part (paired 95 % interval)</th><th>across the robustness map</th></tr>"]
    for v in verdicts:
        d = v.decisive
        part = v.describe(d) if d else v.note
        rows.append(f"<tr><td>{html.escape(v.claim)}</td><td>{html.escape(V.CLAIMS[v.claim])}</td>"
                    f'<td><span class="verdict {_VERDICT_CLASS[v.verdict]}">{html.escape(v.verdict)}</span></td>'
                    f"<td>{_inline(part)}</td><td>{_inline(map_line(rmap, v.claim).removeprefix('- '))}</td></tr>")
    return [*rows, "</table>"]


def _tables(folder: Path, home: Path) -> List[str]:
    files = sorted(p.name for p in folder.iterdir() if p.is_file() and p.suffix in TABLE_SUFFIXES)
    doc = os.path.relpath(MODEL_DOC, home)
    links = [f'<li><a href="{html.escape(n)}">{html.escape(n)}</a></li>' for n in files]
    return ["<ul>", *links, f'<li><a href="{html.escape(doc)}">docs/model.md</a>: the model, the verdict rules '
            "and their caveats</li>", "</ul>"]


def write(folder: Path, home: Path, figures: Sequence[Described], sels: Dict[str, Selection],
          verdicts: Sequence[V.Verdict], rmap: Optional[pd.DataFrame]) -> Path:
    """index.html in `folder` from the files it holds; `home` is where the page will be read
    (`folder` itself, or the figures folder a staged build moves it to): the link to
    docs/model.md is relative to it."""
    paper = all(s.paper_scale for s in sels.values())
    scale = (f'<p class="scale">Paper scale: {_scale_text(sels)} per point.</p>' if paper else
             f'<p class="scale quick">Quick run, NOT the paper\'s scale ({_scale_text(sels)} per point): '
             "the numbers are indicative only.</p>")
    definitions = [f"<dt>{html.escape(f.title)}</dt><dd>{_inline(f.caption)}</dd>" for f in figures
                   if f.key in sels or (folder / f"{f.key}.png").is_file()]
    body = ["<h1>museum_lab: the reproduction's results</h1>", scale,
            "<p>Intervals are 95 % t-intervals over episodes; settings compared at one setting of everything else "
            "are paired by episode seed. A claim <strong>holds</strong> when every part's interval supports it, "
            "<strong>fails</strong> when one contradicts it, and is <strong>not distinguishable</strong> otherwise; "
            "a part claiming no difference holds only when equivalence within the margin claims.md states is "
            "shown (claims.md has every part).</p>",
            "<h2>The paper's claims</h2>", *_claims(verdicts, rmap),
            "<h2>Figures</h2>", *_pictures(folder, figures, sels),
            "<h2>Metric definitions</h2>", "<dl>", *definitions, "</dl>",
            "<h2>Tables</h2>", *_tables(folder, home)]
    page = folder / PAGE
    page.write_text("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                    "<title>museum_lab results</title>"
                    f"<style>{_CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    return page


def said(folder: Path) -> str:
    """The line a build ends with: where its results are read."""
    return f"report page: {folder / PAGE}"
