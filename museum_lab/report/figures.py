"""Fig. 3-6 and claims.md from the aggregated job tables, written to outputs/figures/ (a quick run's
to a folder of its own, jobs.tree.figures_dir).

Per figure: its jobs (select.py: exactly the ones its sweep would run now at the chosen scale,
missing ones named), its table, the paired differences of the settings it compares and its page
(tables.py), its plot (plots.py); then the paper's claims against Fig. 3-5 and the robustness map
(claims.py); last, once the pictures are drawn, the report page index.html showing all of it
(page.py). Intervals are 95 % t-intervals over episodes (stats.py). Fig. 6 goes beyond the paper,
which tests search and tracking apart: both together in the door world.

`python -m museum_lab.figures --outputs outputs [--episodes N --steps N]` (its command line: commands.py)
"""

from __future__ import annotations

import contextlib
import fcntl
import filecmp
import multiprocessing
import os
import shutil
import tempfile
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Callable, Dict, Iterator, List, NamedTuple, Optional, Set, Tuple, Union

import pandas as pd

from ..jobs import forking, tree
from . import aggregate, claims, page
from . import verdicts as V
from .plots import FIG3_FRESH, fig3_plot, fig4_plot, fig5_plot, fig6_plot, fig7_plot, fig8_plot, use_theme
from .select import Selection, select
from .tables import (fig3_difference_tables, fig3_differences, fig3_table, fig4_differences, fig4_table,
                     fig5_differences, fig5_table, fig6_differences, fig6_table, fig7_differences, fig7_table,
                     fig8_differences, fig8_table, figure_md, markdown)


class Figure(NamedTuple):
    key: str
    experiment: str
    title: str
    caption: str
    table: Callable[[pd.DataFrame], pd.DataFrame]
    plot: Callable[[pd.DataFrame, Selection, Path], List[Path]]
    differences: Optional[Callable[[pd.DataFrame, pd.DataFrame], pd.DataFrame]] = None  # (episodes, table)
    companions: Tuple[Tuple[str, str], ...] = ()  # (stem, title) of the further pictures its plot draws
    layout: Callable[[pd.DataFrame], List[pd.DataFrame]] = lambda d: [d]  # its differences as fig*.md's tables


FIGURES = [
    Figure("fig3", "search_memory", "Fig. 3: search steps against measured preference level",
           "ss = steps from entering search to first sensing a target, averaged per episode over completed "
           "searches, then mean ± 95 % t-CI over episodes; pf measured from the targets' positions. "
           "`censored` = searches still open at episode end (not in ss). ss_new = search steps of the searches "
           "that ended on a target the robot did not track in its previous track phase; drift_fraction = track "
           "losses with the target still inside (out of range) / all losses; reacquisitions = searches per "
           "episode that ended on the target just lost. Search diagnostics, over searching robot-steps: "
           "fresh_rate = grids entering a searching robot's sensor range that it has not had in range for more "
           "than `metrics.fresh_after` steps, per 100 search steps (the companion plot); trail_goal_share = memory "
           "goal choices on a grid where the robot sensed a target in its last track phase (the departed target's "
           "trail; – without memory); wall_time_share / door_time_share = within 0.5 m of a wall / 0.7 m of a "
           "door centre; search_speed = mean speed / v_max.", fig3_table, fig3_plot, fig3_differences,
           ((FIG3_FRESH, "Fig. 3, companion: fresh ground against measured preference level"),),
           fig3_difference_tables),
    Figure("fig4", "tracking_algorithms", "Fig. 4: P per tracking algorithm",
           "P = mean number of targets within sensor range of at least one robot; mean ± 95 % t-CI over "
           "episodes.", fig4_table, fig4_plot, fig4_differences),
    Figure("fig5", "tracking_goodrange", "Fig. 5: P against good range (conditional weighted APF)",
           "P as in Fig. 4; good_range_fraction = good range / sensor range. `same_as` = weighted: a good range "
           "reaching the sensor range holds every sensed target, so the tracker is the weighted one (the same "
           "episodes as Fig. 4's weighted row). Differences: each good range against the paper's 90 % of the "
           "sensor range, and the best (largest mean P) against each other.",
           fig5_table, fig5_plot, fig5_differences),
    Figure("fig6", "museum", "Fig. 6 (beyond the paper): search and tracking together",
           "The door world of Fig. 3 (4 robots, 8 targets through 8 doors, sensor 0.8 m) with memory search and "
           "each tracker: P as in Fig. 4, ss_new and drift_fraction as in Fig. 3, pf (measured preference level) as "
           "in Fig. 3; finds_redundant = share of the completed searches ending on targets another robot senses "
           "too at that step (every target the finder senses), redundant_share = share of the tracking "
           "robot-steps whose every sensed target another robot senses too: neither adds to P; mean ± 95 % t-CI "
           "over episodes. Differences: each memory against none, per tracker and preference, of P, ss_new, "
           "finds_redundant and redundant_share.",
           fig6_table, fig6_plot, fig6_differences),
]
CLAIM_FIGURES = ("fig3", "fig4", "fig5")  # the paper's claims are checked on these
# Beyond the paper, written by `make robustness` (report/robustness.py) so `make figures` stays the
# paper's study and Fig. 6.
BEYOND = [
    Figure("fig7", "search_comm", "Fig. 7 (beyond the paper): shared memory over imperfect communication",
           "Shared memory (Eq. 1) in the door world of Fig. 3, each robot holding its own table and the last one "
           "received from each teammate: a message reaches only the teammates within `comm.range` of its sender "
           "(0 m: nobody, which is local memory exactly; ∞: everyone) and is lost with probability `comm.loss` "
           "(docs/model.md, \"Communication\"). ss_new as in Fig. 3, P as in Fig. 4; mean ± 95 % t-CI over episodes. "
           "Differences: each setting against range 0 (local memory) and against perfect sharing, paired by seed.",
           fig7_table, fig7_plot, fig7_differences),
    Figure("fig8", "museum_memory_designs", "Fig. 8 (beyond the paper): designs of the shared memory in the whole museum problem",
           "Fig. 6's door world, search and tracking together, with shared memory under each design of "
           "conf/memory_design/ (docs/model.md, \"Memory in the whole museum problem\"): none = no memory, paper = the "
           "paper's G and one team goal, searchers = G from searching robots' observations only, avoid = no grid a "
           "tracking robot observes is a goal, spread = each searcher the most promising grid no other searcher took, "
           "unwatched = a search ends only on a target no tracking robot senses (none+unwatched: without memory). "
           "P, ss_new, drift_fraction as in Fig. 6; finds_redundant = finds whose every sensed target another robot "
           "also senses / all finds. Differences: P of each design against none, against paper and (unwatched "
           "designs) against none+unwatched, paired by seed.",
           fig8_table, fig8_plot, fig8_differences),
]


def _selected(agg: aggregate.Aggregate, f: Figure, episodes: Optional[int], steps: Optional[int]
              ) -> Tuple[Selection, Optional[pd.DataFrame]]:
    sel = select(agg, f.experiment, episodes, steps)
    return sel, f.table(sel.table) if len(sel.jobs) else None


def write_claims(out: Path, sels: Dict[str, Selection], tables: Dict[str, Optional[pd.DataFrame]],
                 margin: float = V.MARGIN, beyond: Optional[Dict[str, Tuple[Selection, pd.DataFrame]]] = None
                 ) -> Tuple[Path, List[V.Verdict]]:
    """claims.md from the claim figures and, when `make robustness` made them, the robustness map
    and Fig. 8 (`beyond`: beyond_selections)."""
    text, verdicts = claims.document(sels, tables, claims.read_map(out), margin, (beyond or {}).get("fig8"))
    (out / "claims.md").write_text(text)
    return out / "claims.md", verdicts


def write_page(out: Path, home: Path, sels: Dict[str, Selection], verdicts: List[V.Verdict]) -> Path:
    """The report page in `out` from the files it holds (`home`: where it is read, page.write);
    `sels` may lack the figures beyond the paper (`make robustness` draws them)."""
    return page.write(out, home, FIGURES + BEYOND, sels, verdicts, claims.read_map(out))


def beyond_selections(outputs: Path, episodes: Optional[int], steps: Optional[int]
                      ) -> Dict[str, Tuple[Selection, pd.DataFrame]]:
    """The figures beyond the paper (BEYOND) that have jobs at this scale: selection and table."""
    agg = aggregate.collect(outputs, [f.experiment for f in BEYOND])
    picked = {f.key: _selected(agg, f, episodes, steps) for f in BEYOND}
    return {k: (sel, t) for k, (sel, t) in picked.items() if t is not None}


def beyond(outputs: Path, out: Path, episodes: Optional[int], steps: Optional[int]) -> List[Path]:
    """The figures beyond the paper in `out`, as `make robustness` draws them (one without jobs:
    its page saying so, no older picture left): the files written."""
    agg = aggregate.collect(outputs, [f.experiment for f in BEYOND])
    return [p for f in BEYOND for part in write_figure(f, *_selected(agg, f, episodes, steps), out) for p in part]


def refresh(outputs: Path, out: Path, home: Path, episodes: Optional[int] = None, steps: Optional[int] = None,
            margin: float = V.MARGIN) -> Tuple[List[Path], List[str]]:
    """Rewrite only claims.md and the report page in `out` (e.g. after the robustness map
    changed), figures untouched; return them and the verdicts' lines."""
    agg = aggregate.collect(outputs, list(dict.fromkeys(f.experiment for f in FIGURES)))
    picked = {f.key: _selected(agg, f, episodes, steps) for f in FIGURES}
    sels = {k: sel for k, (sel, _) in picked.items()}
    beyond = beyond_selections(outputs, episodes, steps)
    claims_md, verdicts = write_claims(out, {k: sels[k] for k in CLAIM_FIGURES}, {k: picked[k][1] for k in CLAIM_FIGURES},
                                       margin, beyond)
    sels.update({k: sel for k, (sel, _) in beyond.items()})
    return [claims_md, write_page(out, home, sels, verdicts)], [claims.line(v) for v in verdicts]


def build(outputs: Path, episodes: Optional[int] = None, steps: Optional[int] = None,
          pictures: bool = True, margin: float = V.MARGIN) -> Dict[str, object]:
    """Write fig3-6.{png,pdf,csv,md} (and fig*_differences.csv), claims.md, (with `pictures`)
    the episode animation and memory/trajectory pictures, and the report page index.html in the
    scale's figures folder; return the tables,
    selections, verdicts and the files written. All or nothing: everything is rendered into a copy of the folder first
    and moved in only once all of it was written, so a full disk or a kill half-way leaves the
    previous figures as they were, never some new and some old or missing. `margin`: the claims'
    equivalence margin (verdicts.MARGIN)."""
    figures = tree.figures_dir(outputs, episodes, steps)
    with staged(figures) as stage:
        res = _render(Path(outputs), stage, episodes, steps, pictures, margin)
        shown = {**res["selections"], **{k: sel for k, (sel, _) in res.pop("beyond").items()}}  # kept on the page
        res["written"].append(write_page(stage, figures, shown, res.pop("claims")))  # pictures drawn
        res["written"] = [figures / Path(p).relative_to(stage) for p in res["written"]]
    return res


@contextlib.contextmanager
def staged(figures: Path) -> Iterator[Path]:
    """A copy of the figures folder to build into, moved in once the block ends without an error
    (`_commit`); the copy is removed either way."""
    with _building(figures):
        stage, copied = _stage(figures)
        try:
            yield stage
            _commit(stage, figures, copied)
        finally:
            shutil.rmtree(stage, ignore_errors=True)


_STAGE_PREFIX, _BUILD_LOCK = ".build-", ".build.lock"


@contextlib.contextmanager
def _building(figures: Path) -> Iterator[None]:
    """Held by every build while its copy is in `figures` (a shared flock: builds may run at once,
    and the lock dies with its process, kill -9 too). Taken alone first when no other build holds
    it: then every copy there is a killed build's, and is removed."""
    figures.mkdir(parents=True, exist_ok=True)
    with open(figures / _BUILD_LOCK, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pass  # another build runs: its copy stays, and a killed one's waits for a run alone
        else:
            for left in figures.glob(f"{_STAGE_PREFIX}*"):
                shutil.rmtree(left, ignore_errors=True)
        fcntl.flock(lock, fcntl.LOCK_SH)
        yield


def _stage(figures: Path) -> Tuple[Path, Set[Path]]:
    """A private copy of `figures`, inside it (a dot folder, so the moves are renames on one file
    system): copies, not links, as some writers overwrite files in place. Copied with their
    times, which tell the pictures whether a GIF is older than its results."""
    stage = Path(tempfile.mkdtemp(prefix=_STAGE_PREFIX, dir=figures))
    shutil.copytree(figures, stage, dirs_exist_ok=True,
                    ignore=lambda _, names: [n for n in names if n.startswith(".")])  # other builds' copies
    return stage, _files(stage)


def _files(folder: Path) -> Set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*") if p.is_file()}


def _commit(stage: Path, figures: Path, copied: Set[Path]) -> None:
    """Move every file of the finished copy whose bytes changed into place (renames, which need
    no space) and remove what the build removed from it. A file made again the same keeps its
    time: what else is made from the folder (the figures and the robustness map each count the
    other's files as inputs, and both write claims.md) stays up to date."""
    made = _files(stage)
    for rel in sorted(made):
        if (figures / rel).is_file() and filecmp.cmp(stage / rel, figures / rel, shallow=False):
            continue
        (figures / rel).parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, figures / rel)
    for rel in copied - made:
        (figures / rel).unlink(missing_ok=True)


def _render(outputs: Path, out: Path, episodes: Optional[int], steps: Optional[int],
            pictures: bool, margin: float) -> Dict[str, object]:
    use_theme()
    if not pictures:
        return _tables_and_plots(outputs, out, episodes, steps, margin)
    from . import pictures as pics

    scale = " ".join(f"{k}={v}" for k, v in (("episodes", episodes), ("steps", steps)) if v is not None)
    # The animation, the other pictures and the plots need nothing this process makes after the
    # tables: more processes (forked, so they start with this one's imports and theme) draw them
    # meanwhile, the plots as their tables are made, each in a process of its own: queued behind
    # another, the last plot ended alone, a core idle. The animation is drawn in two halves
    # (`animate.save`): whole, it was the stage's longest chain and ended alone, a core idle ~1 s.
    # The pictures' jobs are picked and their episodes re-run once the first plot is being drawn:
    # before, a core idled while this process waited for them (~0.5 s). The pool forks all its
    # processes at its first task, so none is forked after the re-run's threads start.
    # Leaving the block waits for them, so nothing writes into the folder after build() has moved
    # or removed it.
    pictures_drawn: List[Future] = []

    def draw_pictures() -> None:
        if pictures_drawn:  # started at the first plot
            return
        animated = pics.animated_job(outputs, scale)
        runs = pics.episodes(outputs, out, scale, animated)
        pictures_drawn.extend([pool.submit(pics.make_stills, outputs, out, scale, animated, runs),
                               pool.submit(pics.make_animation, runs.animation, out)])

    # Each process dies with this one, however it ends (a `kill` of the command mid-drawing).
    with ProcessPoolExecutor(2 + len(FIGURES), mp_context=multiprocessing.get_context("fork"),
                             initializer=forking.die_with, initargs=(os.getpid(),)) as pool:
        res = _tables_and_plots(outputs, out, episodes, steps, margin, pool, draw_pictures)
        res["written"] += [path for drawn in pictures_drawn for path in drawn.result()]
    return res


def _tables_and_plots(outputs: Path, out: Path, episodes: Optional[int], steps: Optional[int], margin: float,
                      pool: Optional[ProcessPoolExecutor] = None,
                      drawing: Callable[[], None] = lambda: None) -> Dict[str, object]:
    """Each figure's table, differences, page and plot (drawn by `pool` if given), and claims.md;
    `drawing` is called as each plot is being drawn, and once more when all are."""
    # Each experiment's jobs read as its first figure's turn comes: the first plot starts before
    # the other experiments are read (a third of this process's work).
    aggs: Dict[str, aggregate.Aggregate] = {}
    tables: Dict[str, Optional[pd.DataFrame]] = {}
    sels: Dict[str, Selection] = {}
    files: Dict[str, List[Union[List[Path], Future]]] = {}  # per figure, in order; a plot's as it is drawn
    # Last figure first: Fig. 6's plot (nine panels) is the largest, and started last it ended alone.
    for f in reversed(FIGURES):
        written = files[f.key] = []
        if f.experiment not in aggs:
            aggs[f.experiment] = aggregate.collect(outputs, [f.experiment])
        sel, t = _selected(aggs[f.experiment], f, episodes, steps)
        sels[f.key], tables[f.key] = sel, t
        written += write_figure(f, sel, t, out, pool, drawing)
    drawing()
    beyond = beyond_selections(outputs, episodes, steps)  # drawn by `make robustness`, in claims.md and the page
    claims_md, verdicts = write_claims(out, {k: sels[k] for k in CLAIM_FIGURES}, {k: tables[k] for k in CLAIM_FIGURES},
                                       margin, beyond)
    parts = [part for f in FIGURES for part in files[f.key]] + [[claims_md]]
    written = [p for part in parts for p in (part.result() if isinstance(part, Future) else part)]
    return {"tables": {f.key: tables[f.key] for f in FIGURES}, "selections": {f.key: sels[f.key] for f in FIGURES},
            "verdicts": [claims.line(v) for v in verdicts], "claims": verdicts, "written": written, "beyond": beyond,
            "skipped": [skip for _, agg in sorted(aggs.items()) for skip in agg.skipped]}


def write_figure(f: Figure, sel: Selection, t: Optional[pd.DataFrame], out: Path,
                 pool: Optional[ProcessPoolExecutor] = None, drawing: Callable[[], None] = lambda: None
                 ) -> List[Union[List[Path], Future]]:
    """Figure f's files in `out` (its csv, differences, page and plot, drawn by `pool` if given,
    `drawing` called as it starts), or without data only its page saying so."""
    written: List[Union[List[Path], Future]] = []
    stem = out / f.key
    diffs_csv = stem.with_name(f"{f.key}_differences.csv")
    if t is None:
        stems = [f.key, *(name for name, _ in f.companions)]
        pictures = [stem.with_name(n).with_suffix(e) for n in stems for e in (".png", ".pdf")]
        for old in (*pictures, stem.with_suffix(".csv"), diffs_csv):
            old.unlink(missing_ok=True)  # never leave an older run's figure looking current
    else:
        t.to_csv(stem.with_suffix(".csv"), index=False)
        plot = f.plot(t, sel, stem) if pool is None else pool.submit(f.plot, t, sel, stem)
        written += [[stem.with_suffix(".csv")], plot]
        drawing()
    diffs = f.differences(sel.table, t) if t is not None and f.differences else None  # as the plot is drawn
    if diffs is not None:
        diffs.to_csv(diffs_csv, index=False)
        written.append([diffs_csv])
    stem.with_suffix(".md").write_text(figure_md(f.title, f.caption, sel, t, diffs, f.layout))
    written.append([stem.with_suffix(".md")])
    return written


def summary(res: Dict[str, object], folder: Path, verbose: bool = False) -> str:
    """What a build prints: the claims' verdicts, the files written and the report page; before
    them, with `verbose`, each figure's table, else only what a figure lacks (its tables are in
    its files either way)."""
    parts = []
    for f in FIGURES:
        t, sel = res["tables"][f.key], res["selections"][f.key]
        lacks = [*([f"missing: {', '.join(sel.missing)}"] if sel.missing else []),
                 *([] if t is not None else [f"NO DATA: run `{sel.command()}` first; figure not drawn."])]
        if verbose:
            table = [] if t is None else [markdown(t.drop(columns="jobs"))]
            parts += [f"\n## {f.title}\n{sel.source()}", *lacks, *table]
        else:
            parts += [f"{f.key}: {line}" for line in lacks]
    gap = "\n" if verbose else ""
    parts += [gap + "\n".join(res["verdicts"]), f"{gap}wrote {len(res['written'])} files to {folder}",
              page.said(folder)]
    return "\n".join(parts)
