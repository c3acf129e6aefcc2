"""The Fig. 3-6 plots and the robustness heatmap, PNG and PDF, drawn from the tables and the
selected episodes."""

from __future__ import annotations

import math

import sys
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import matplotlib

matplotlib.use("Agg")  # files only; works without a display

# The PDF backend is imported with the figures' libraries, not by the first PDF saved: each plot is
# saved by a process forked after they were imported, which would import it again (~0.25 s each).
import matplotlib.backends.backend_pdf  # noqa: E402,F401
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def _scipy_gaussian_kde(*args, **kwargs):
    from scipy.stats import gaussian_kde

    return gaussian_kde(*args, **kwargs)


class _ScipyHierarchy:
    """scipy.cluster.hierarchy, imported when seaborn's clustermap first uses it."""

    def __getattr__(self, name: str):
        from scipy.cluster import hierarchy

        return getattr(hierarchy, name)


def _import_seaborn():
    """seaborn without scipy.stats (~1 s of CPU) and scipy.cluster (~0.2 s), which it imports for
    its KDE and its clustermap alone: these figures draw neither. They get scipy's gaussian_kde and
    hierarchy when they are first used, as they would have."""
    blocked = [m for m in ("scipy.stats", "scipy.cluster") if m not in sys.modules and "seaborn" not in sys.modules]
    for m in blocked:
        sys.modules[m] = None  # seaborn falls back (its own KDE, no clustering), replaced below
    try:
        import seaborn
        from seaborn import _statistics, matrix
    finally:
        for m in blocked:
            del sys.modules[m]
    if "scipy.stats" in blocked:
        _statistics.gaussian_kde, _statistics._no_scipy = _scipy_gaussian_kde, False
    if "scipy.cluster" in blocked:
        matrix.hierarchy, matrix._no_scipy = _ScipyHierarchy(), False
    return seaborn


sns = _import_seaborn()

from .paper import (DESIGN_ORDER, PAPER_BEST_GOOD_FRACTION, PAPER_BEST_P, POLICY_LABEL, POLICY_ORDER,  # noqa: E402
                    TRACKER_ORDER, ordered)
from .select import Selection  # noqa: E402
from .verdicts import FAILS, HOLDS, UNCLEAR  # noqa: E402


def use_theme() -> None:
    """The figures' seaborn style; global, so the pictures drawn after them share it."""
    sns.set_theme(style="whitegrid", context="notebook")


def _setting(sel: Selection) -> str:
    j = sel.jobs.iloc[0]
    return (f"{int(j['world.robots'])} robots, {int(j['targets.count'])} targets, "
            f"sensor {j['world.sensor_range']:g} m, {sel.steps} steps/episode")


def _n_text(n: pd.Series) -> str:
    lo, hi = int(n.min()), int(n.max())
    return f"n = {lo}" if lo == hi else f"n = {lo}–{hi}"


def _legend(ax, title: Optional[str] = None) -> None:
    """Legend outside the axes (never over data), one entry per label."""
    handles, names = ax.get_legend_handles_labels()
    keep = dict(zip(names, handles))  # a label drawn by several artists gets one entry
    ax.legend(keep.values(), keep.keys(), title=title, fontsize=9, loc="upper left", bbox_to_anchor=(1.02, 1),
              borderaxespad=0)


def _episodes(ax, x: np.ndarray, y: np.ndarray, jitter: float) -> None:
    """One grey dot per episode, shifted sideways by up to ±jitter with a fixed-seed generator, so
    the files are the same on every run (seaborn's stripplot jitters with numpy's global state)."""
    rng = np.random.default_rng(0)
    ax.scatter(np.asarray(x, dtype=float) + rng.uniform(-jitter, jitter, len(x)), y, color="0.6", alpha=0.5,
               s=3.5 ** 2, linewidths=0, label="one episode")


def _save(fig, stem: Path) -> List[Path]:
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    # The tight box laid out once for both files: bbox_inches="tight" draws each file twice.
    box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(plt.rcParams["savefig.pad_inches"])
    fig.savefig(paths[0], dpi=150, bbox_inches=box)
    fig.savefig(paths[1], bbox_inches=box, metadata={"CreationDate": None})
    plt.close(fig)
    return paths


DODGE = 0.09  # sideways step between policies drawn at one pf, as a share of the gap between pf values
POLICY_MARKERS = ["o", "s", "^", "D", "v"]  # told apart where the lines coincide (Fig. 6's drift row)
PF_LABEL = "measured preference level pf (preferred-area visits / uniform expectation; 1 = none)"


def dodged(t: pd.DataFrame, order: List[str]) -> np.ndarray:
    """Each row's pf shifted sideways by its policy's place in `order`, centred on pf: the
    policies share their pf (their targets move alike), and undodged their points hide each other."""
    pfs = np.unique(t["pf"])
    gap = np.diff(pfs).min() if len(pfs) > 1 else 1.0
    place = t["search_policy"].map({p: i for i, p in enumerate(order)}).to_numpy()
    return t["pf"].to_numpy() + (place - (len(order) - 1) / 2) * DODGE * gap


def _policy_lines(ax, t: pd.DataFrame, col: str, policies: List[str], palette: dict, **style) -> None:
    """One line per policy at its dodged pf: mean ± 95 % CI of `col` (vertical) and of pf (horizontal)."""
    x = dodged(t, policies)
    for p, marker in zip(policies, POLICY_MARKERS * len(policies)):
        at = (t["search_policy"] == p).to_numpy()
        g = t[at]
        ax.errorbar(x[at], g[col], yerr=g[col.removesuffix("_mean") + "_ci95"], xerr=g["pf_ci95"], fmt="-",
                    marker=marker, color=palette[p], label=POLICY_LABEL.get(p, p), **style)


def _policies_against_pf(t: pd.DataFrame, sel: Selection, stem: Path, col: str, ylabel: str, title: str
                         ) -> List[Path]:
    """Fig. 3's picture of `col`: a line per search policy against the measured pf."""
    policies = ordered(t["search_policy"], POLICY_ORDER)
    palette = dict(zip(policies, sns.color_palette("colorblind", len(policies))))
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    _policy_lines(ax, t, col, policies, palette, ms=6, capsize=3, lw=1.3, elinewidth=1)
    ax.axvline(1.0, ls=":", color="0.5", lw=1)
    _legend(ax, title=f"search policy\n({_n_text(t['n_episodes'])} episodes/point)")
    ax.set_xlabel(PF_LABEL)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title} (mean ± 95 % CI)\n{_setting(sel)}", fontsize=11)
    return _save(fig, stem)


FIG3_FRESH = "fig3_fresh"  # Fig. 3's companion: the fresh ground that ranks the policies


def fig3_plot(t: pd.DataFrame, sel: Selection, stem: Path) -> List[Path]:
    """Fig. 3, and next to it FIG3_FRESH: the fresh-ground rate of the same episodes."""
    after = sel.jobs["metrics.fresh_after"].iloc[0] if "metrics.fresh_after" in sel.jobs else "metrics.fresh_after"
    return [*_policies_against_pf(t, sel, stem, "ss_mean", "search steps ss (simulation steps)",
                                  "Fig. 3: search steps vs preference level"),
            *_policies_against_pf(t, sel, stem.with_name(FIG3_FRESH), "fresh_rate_mean",
                                  f"fresh ground: grids unseen > {after} steps\nentering range, per 100 search steps",
                                  "Fig. 3, companion: fresh ground vs preference level")]


def fig4_plot(t: pd.DataFrame, sel: Selection, stem: Path) -> List[Path]:
    order = list(t["tracker"])
    fig, ax = plt.subplots(figsize=(7, 4.8))
    _episodes(ax, sel.table["tracker.name"].map({tr: i for i, tr in enumerate(order)}), sel.table["P"], 0.2)
    ax.errorbar(range(len(order)), t["P_mean"], yerr=t["P_ci95"], fmt="o", color="C3", ms=7, capsize=8,
                lw=2, label="mean ± 95 % CI")
    ax.axhline(PAPER_BEST_P, ls="--", color="C0", lw=1, label=f"paper: best conditional\nP = {PAPER_BEST_P}")
    ax.set_xticks(range(len(order)), [f"{tr}\n(n = {n})" for tr, n in zip(order, t["n_episodes"])])
    ax.set_xlabel("tracking algorithm (n = episodes)")
    ax.set_ylabel("P: targets tracked (mean over steps)")
    _legend(ax)
    ax.set_title(f"Fig. 4: tracking performance per algorithm\n{_setting(sel)}", fontsize=11)
    return _save(fig, stem)


def fig5_plot(t: pd.DataFrame, sel: Selection, stem: Path) -> List[Path]:
    sensor = float(sel.jobs["world.sensor_range"].iloc[0])
    fig, ax = plt.subplots(figsize=(7, 4.8))
    spacing = np.diff(t["good_range"]).min() if len(t) > 1 else 0.05
    _episodes(ax, sel.table["tracker.good_range"], sel.table["P"], 0.25 * spacing)
    sns.lineplot(data=t, x="good_range", y="P_mean", color="C3", errorbar=None, ax=ax)
    ax.errorbar(t["good_range"], t["P_mean"], yerr=t["P_ci95"], fmt="o", color="C3", ms=7, capsize=6, lw=2,
                label=f"mean ± 95 % CI\n({_n_text(t['n_episodes'])} episodes/point)")
    ax.axhline(PAPER_BEST_P, ls="--", color="C0", lw=1, label=f"paper: best P = {PAPER_BEST_P}")
    ax.axvline(PAPER_BEST_GOOD_FRACTION * sensor, ls=":", color="0.3", lw=1,
               label=f"paper: best good range\n≈ {PAPER_BEST_GOOD_FRACTION:g} × sensor range")
    ax.set_xlabel(f"good range (m); from the sensor range ({sensor:g} m) on, the weighted tracker")
    ax.set_ylabel("P: targets tracked (mean over steps)")
    ax.set_xticks(t["good_range"], [f"{gr:.2f}" + ("\n= weighted" if same else "")
                                    for gr, same in zip(t["good_range"], t["same_as"].notna())])
    _legend(ax)
    ax.set_title(f"Fig. 5: conditional weighted APF, P vs good range\n{_setting(sel)}", fontsize=11)
    return _save(fig, stem)


FIG6_PANELS = [("P_mean", "P: targets tracked"), ("ss_new_mean", "ss_new: steps to a new target"),
               ("drift_fraction_mean", "drift losses / all losses"),
               ("finds_redundant_mean", "finds of a target a\nteammate senses / all finds")]
NEAR_ZERO = 0.02  # a panel's values below this share of its row's largest are one line at 0 on its scale


def fig6_plot(t: pd.DataFrame, sel: Selection, stem: Path) -> List[Path]:
    return _museum_panels(t, sel, stem, POLICY_ORDER, "search policy", "Fig. 6: search and tracking together")


def fig8_plot(t: pd.DataFrame, sel: Selection, stem: Path) -> List[Path]:
    return _museum_panels(t, sel, stem, DESIGN_ORDER, "memory design",
                          "Fig. 8 (beyond the paper): designs of the shared memory, search and tracking together")


def _museum_panels(t: pd.DataFrame, sel: Selection, stem: Path, order: List[str], what: str, title: str
                   ) -> List[Path]:
    """A row per FIG6_PANELS metric, a column per tracker, a line per search policy (a memory
    design in Fig. 8: t's search_policy column names it) against pf."""
    policies, trackers = ordered(t["search_policy"], order), ordered(t["tracker"], TRACKER_ORDER)
    palette = dict(zip(policies, sns.color_palette("colorblind", len(policies))))
    fig, axes = plt.subplots(len(FIG6_PANELS), len(trackers), figsize=(3.4 * len(trackers), 2.85 * len(FIG6_PANELS)),
                             sharex=True, sharey="row", squeeze=False)
    # Kept although pure's and conditional's drift fractions lie at 0: weighted's are the row's
    # finding. Dodged and with a marker each, the policies at 0 stay apart, and the panel says
    # that its lines coincide there.
    for row, (col, label) in zip(axes, FIG6_PANELS):
        top = t[col].abs().max()
        for ax, tracker in zip(row, trackers):
            g = t[t["tracker"] == tracker]
            _policy_lines(ax, g, col, policies, palette, ms=5, capsize=3, lw=1.3, elinewidth=1)
            low = g[col].abs().max()
            if top > 0 and low < NEAR_ZERO * top:
                ax.text(0.5, 0.12, f"all lines ≤ {low:.1g}: they coincide", transform=ax.transAxes,
                        ha="center", fontsize=9, color="0.3")
        row[0].set_ylabel(label)
    for ax, tracker in zip(axes[0], trackers):
        ax.set_title(f"tracker: {tracker}", fontsize=10)
    fig.supxlabel(PF_LABEL, fontsize=10, y=0.04)
    # Below the panels, not beside them: the tight box then stays centred under the title.
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, title=f"{what} ({_n_text(t['n_episodes'])} episodes/point)", fontsize=9,
               loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=len(policies))
    fig.suptitle(f"{title}, mean ± 95 % CI\n{_setting(sel)}", fontsize=11)
    return _save(fig, stem)


def fig7_plot(t: pd.DataFrame, sel: Selection, stem: Path) -> List[Path]:
    """Fig. 7: a panel per preference level, ss_new against the communication range (0 m: local
    memory, nobody receiving), a line per loss; local memory and perfect sharing as reference lines."""
    ranges = sorted(t["range"].unique())
    losses = sorted(t["loss"].unique())
    prefs = sorted(t["preference"].unique())
    palette = dict(zip(losses, sns.color_palette("rocket_r", len(losses) + 1)[1:]))
    fig, axes = plt.subplots(1, len(prefs), figsize=(5.2 * len(prefs), 4.6), sharey=True, squeeze=False)
    for ax, pref in zip(axes[0], prefs):
        g = t[t["preference"] == pref]
        place = g["range"].map({r: i for i, r in enumerate(ranges)}).to_numpy(dtype=float)
        for k, (loss, marker) in enumerate(zip(losses, POLICY_MARKERS * len(losses))):
            at = (g["loss"] == loss).to_numpy()
            ax.errorbar(place[at] + (k - (len(losses) - 1) / 2) * 0.08, g["ss_new_mean"][at], yerr=g["ss_new_ci95"][at],
                        fmt="-", marker=marker, color=palette[loss], ms=6, capsize=3, lw=1.3, elinewidth=1,
                        label=f"loss {loss:g}")
        for r, name, ls in ((0.0, "local memory (range 0)", "--"), (math.inf, "perfect sharing", ":")):
            ref = g[(g["range"] == r) & (g["loss"] == 0.0)]
            if len(ref):
                ax.axhline(ref["ss_new_mean"].iloc[0], ls=ls, color="0.4", lw=1, label=name)
        ax.set_xticks(range(len(ranges)), ["0\n(local)" if r == 0 else "∞" if math.isinf(r) else f"{r:g}"
                                           for r in ranges])
        ax.set_xlabel("communication range (m from the sender)")
        ax.set_title(f"preference {pref:g} (pf = {g['pf'].mean():.2f})", fontsize=11)
    axes[0][0].set_ylabel("ss_new: search steps to a new target")
    _legend(axes[0][-1], title=f"message loss\n({_n_text(t['n_episodes'])} episodes/point)")
    fig.suptitle(f"Fig. 7 (beyond the paper): shared memory over imperfect communication (mean ± 95 % CI)\n"
                 f"{_setting(sel)}", fontsize=11, y=1.06)  # above the panels' own titles
    return _save(fig, stem)


def verdict_heatmap(panels: List[Tuple[str, pd.DataFrame, pd.DataFrame]], title: str, stem: Path,
                    marked: Optional[Dict[str, str]] = None) -> List[Path]:
    """One heatmap per panel (title, verdicts: interpretation x claim, cell texts of the same shape),
    coloured by verdict; an empty verdict (claim not tested there) is left blank. `marked`: panel
    title -> the row to outline, its label in bold (the default reading)."""
    marked = marked or {}
    colours = {FAILS: "#d6604d", UNCLEAR: "#d9d9d9", HOLDS: "#4dac26"}
    code = {v: i for i, v in enumerate(colours)}
    heights = [len(v) + 1.5 for _, v, _ in panels]
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 0.42 * sum(heights) + 1.5), squeeze=False,
                             gridspec_kw={"height_ratios": heights})
    for ax, (name, verdicts, texts) in zip(axes[:, 0], panels):
        values = verdicts.apply(lambda s: s.map(code)).astype(float)
        sns.heatmap(values, mask=values.isna(), cmap=ListedColormap(list(colours.values())), vmin=-0.5,
                    vmax=len(colours) - 0.5, annot=texts.to_numpy(), fmt="", cbar=False, linewidths=1,
                    linecolor="white", annot_kws={"fontsize": 7.5}, ax=ax)
        ax.set_title(name, fontsize=10, loc="left")
        ax.set(xlabel="", ylabel="")
        ax.tick_params(axis="y", rotation=0, labelsize=8)
        ax.tick_params(axis="x", labelsize=8, top=True, labeltop=True, bottom=False, labelbottom=False)
        if name in marked:
            row = list(verdicts.index).index(marked[name])
            ax.add_patch(Rectangle((0, row), verdicts.shape[1], 1, fill=False, edgecolor="black", linewidth=2.5,
                                   clip_on=False))
            for label in ax.get_yticklabels():
                if label.get_text() == marked[name]:
                    label.set_fontweight("bold")
    handles = [Patch(color=c, label=v) for v, c in colours.items()]
    if marked:
        handles.append(Patch(facecolor="none", edgecolor="black", linewidth=2, label="default reading"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, fontsize=9)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return _save(fig, stem)
