"""The report stage's command lines, `python -m museum_lab.figures` (and its `--evaluate`),
`.robustness` and `.aggregate`: their options, and for the two that make things from the outputs tree the check that
what they made is up to date (`jobs.tree.Made`). The check reads file names, sizes and times only,
so a rerun with nothing changed answers before pandas, matplotlib and scipy are imported (1.5-3 s,
most of such a run): each builder is imported only when there is something to build."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable, Dict, Optional, Sequence, Tuple

from ..jobs import records, tree
from ..jobs.tree import EVALUATE_STAMP, EVALUATE_STEM, FIGURES_DIR, ROBUSTNESS_STAMP, ROBUSTNESS_STEM


# The experiments the figures are made from (report/figures.py's FIGURES, tested), in the order
# `make figures` runs their sweeps: named here, so a command line need not import the figures for them.
FIGURE_EXPERIMENTS = ("search_memory", "tracking_algorithms", "tracking_goodrange", "museum")


def load_figure_libraries() -> None:
    """Import what building the figures uses (matplotlib, seaborn, scipy.stats: 1.5-2 s), e.g. while
    the sweeps' workers run; in the main thread, as `jobs.run.load_table_libraries`."""
    from . import figures, pictures  # noqa: F401


def outputs_arg(ap: argparse.ArgumentParser, value: Optional[str]) -> Path:
    """A report command's --outputs (default: $MUSEUM_LAB_OUTPUTS or <repo>/outputs), refused with
    exit 2 when it is no folder: a typo would otherwise read as an empty outputs root."""
    outputs = Path(value) if value else records.outputs_root()
    if not outputs.is_dir():
        ap.exit(2, f"{ap.prog}: --outputs {outputs}: no such folder (the sweeps write their jobs there)\n")
    return outputs


def scale_options(ap: argparse.ArgumentParser, what: str = "select the jobs run with") -> None:
    """--episodes and --steps, a quick run's scale (`scale` reads them back)."""
    ap.add_argument("--episodes", type=int, help=f"{what} this many episodes (quick run)")
    ap.add_argument("--steps", type=int, help=f"{what} this many steps (quick run)")


def scale(ap: argparse.ArgumentParser, args: argparse.Namespace) -> Dict[str, int]:
    """The --episodes/--steps given, refused with exit 2 below 1."""
    given = {key: getattr(args, key) for key in ("episodes", "steps") if getattr(args, key) is not None}
    for key, value in given.items():
        if value < 1:
            ap.exit(2, f"{ap.prog}: --{key} must be >= 1, got {value}\n")
    return given


def verbose_option(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--verbose", action="store_true", help="print the full tables too (they are in the files "
                    "written either way)")


# verdicts.MARGIN, named here so that a command line need not import the report's libraries for it
# (tested equal).
EQUIVALENCE_MARGIN = 0.05


def margin_option(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--equivalence-margin", type=float, default=EQUIVALENCE_MARGIN, metavar="F",
                    help="a claimed difference of 0 holds when equivalent within ±F × the baseline's mean "
                    f"(TOST; default {EQUIVALENCE_MARGIN})")


def margin(ap: argparse.ArgumentParser, args: argparse.Namespace) -> float:
    """The --equivalence-margin given, refused with exit 2 unless 0 < F < 1."""
    if not 0 < args.equivalence_margin < 1:
        ap.exit(2, f"{ap.prog}: --equivalence-margin must be > 0 and < 1 (a fraction of the baseline's mean), "
                f"got {args.equivalence_margin}\n")
    return args.equivalence_margin


def _parser(prog: str, description: str) -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog, description=description)
    ap.add_argument("--outputs", help="outputs root (default: $MUSEUM_LAB_OUTPUTS or <repo>/outputs)")
    scale_options(ap)
    margin_option(ap)
    verbose_option(ap)
    return ap


def _parse(ap: argparse.ArgumentParser, argv: Optional[Sequence[str]]) -> Tuple[argparse.Namespace, Path]:
    args = ap.parse_args(argv)
    outputs = outputs_arg(ap, args.outputs)
    scale(ap, args)
    margin(ap, args)
    return args, outputs


def _folder(outputs: Path, args: argparse.Namespace) -> Path:
    """The figures folder of the run's scale (a quick run's own: `tree.figures_dir`)."""
    return tree.figures_dir(outputs, args.episodes, args.steps)


def _make(made: tree.Made, what: str, build: Callable[[], Tuple[dict, str]], doing: str) -> int:
    """Build what `made` stands for unless it is up to date (`build`: its result and what to
    print; `doing`: what to say first, as a build takes seconds), then stamp what was written."""
    if made.up_to_date():
        print(f"{what}: up to date (no result, source or option changed since it was built)")
        return 0
    print(f"{doing} ...", flush=True)
    res, said = build()
    print(said)
    made.stamp(res["written"])
    return 0


def figures(argv: Optional[Sequence[str]] = None) -> int:
    ap = _parser("python -m museum_lab.figures",
                 "Fig. 3-6 and claims.md from the aggregated job tables, written to outputs/figures/ (a quick run's "
                 "to outputs/figures-quick-e<episodes>-s<steps>/).")
    ap.add_argument("--no-pictures", action="store_true", help="skip the animation and memory pictures")
    ap.add_argument("--evaluate", action="store_true", help="instead, the evaluate experiment's table: every "
                    "policy evaluated against the paper's controllers (outputs/figures/evaluate.md)")
    args, outputs = _parse(ap, argv)
    if args.evaluate:
        return _evaluate(args, outputs)
    made = tree.Made(outputs, _folder(outputs, args), args.episodes, args.steps, args.no_pictures,
                     args.equivalence_margin)

    def build() -> Tuple[dict, str]:
        from . import figures as built

        try:
            res = built.build(outputs, args.episodes, args.steps, pictures=not args.no_pictures,
                              margin=args.equivalence_margin)
        except OSError as e:  # build() left the previous figures as they were
            if e.filename is not None and not _inside(Path(e.filename), made.folder):  # a job's file, say
                ap.exit(1, f"{ap.prog}: cannot read {e.filename} ({e.strerror or e}); none of the figures was "
                        "changed\n")
            ap.exit(1, f"{ap.prog}: cannot write the figures ({e.strerror or e}: {e.filename}); none was changed\n")
        return res, built.summary(res, made.folder, args.verbose)

    return _make(made, str(made.folder), build, f"drawing the figures into {made.folder}")


def _evaluate(args: argparse.Namespace, outputs: Path) -> int:
    made = tree.Made(outputs, _folder(outputs, args), args.episodes, args.steps, stamp=EVALUATE_STAMP)

    def build() -> Tuple[dict, str]:
        from . import evaluate as built

        res = built.build(outputs, args.episodes, args.steps)
        return res, built.summary(res, made.folder)

    return _make(made, f"{made.folder / EVALUATE_STEM}.md", build, f"evaluating into {made.folder}")


def robustness(argv: Optional[Sequence[str]] = None) -> int:
    ap = _parser("python -m museum_lab.robustness",
                 "The robustness map (beyond the paper): the paper's claims under every interpretation of the "
                 "choices it leaves unstated, from the `robustness_search`, `robustness_readings` and "
                 "`robustness_tracking` sweeps.")
    args, outputs = _parse(ap, argv)
    made = tree.Made(outputs, _folder(outputs, args), args.episodes, args.steps, args.equivalence_margin,
                     stamp=ROBUSTNESS_STAMP)

    def build() -> Tuple[dict, str]:
        from . import page
        from . import robustness as built

        res = built.build(outputs, args.episodes, args.steps, args.equivalence_margin)
        said = built.summary(res, made.folder)
        if not args.verbose:  # the verdicts at the defaults and the files written: its last two lines
            said = "\n".join(said.splitlines()[-2:])
        return res, f"{said}\n{page.said(made.folder)}"

    return _make(made, f"{made.folder / ROBUSTNESS_STEM}.*", build, f"drawing the robustness map into {made.folder}")


def _inside(path: Path, folder: Path) -> bool:
    path, folder = path.resolve(), folder.resolve()
    return path == folder or folder in path.parents


def aggregate(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m museum_lab.aggregate",
                                 description="Aggregate job directories into two tidy tables: one row per job and "
                                 "one row per episode.")
    ap.add_argument("--outputs", help="outputs root (default: $MUSEUM_LAB_OUTPUTS or <repo>/outputs)")
    ap.add_argument("--experiments", nargs="+", help="only these experiment folders")
    ap.add_argument("--out", type=Path, help="write the jobs table here (CSV) and the episodes table "
                    "next to it as <name>_episodes.csv")
    args = ap.parse_args(argv)
    outputs = outputs_arg(ap, args.outputs)
    if args.out and _inside(args.out, outputs) and not _inside(args.out, outputs / FIGURES_DIR):
        ap.error(f"--out {args.out}: inside {outputs} only {outputs / FIGURES_DIR}/ may be written "
                 "(anything else there would be scanned as a foreign directory)")
    import pandas as pd

    from .aggregate import collect

    agg = collect(outputs, args.experiments)
    print(f"{len(agg.jobs)} jobs, {len(agg.episodes)} episodes, {len(agg.skipped)} skipped under {outputs}")
    if len(agg.jobs):
        cols = [c for c in ["job_dir", "n_episodes", "P_mean", "P_ci", "ss_mean_mean", "ss_mean_ci", "pf_mean"]
                if c in agg.jobs.columns]
        with pd.option_context("display.width", 200, "display.max_colwidth", 80, "display.max_rows", 500):
            print(agg.jobs[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        agg.jobs.to_csv(args.out, index=False)
        episodes_out = args.out.with_name(f"{args.out.stem}_episodes.csv")
        agg.episodes.to_csv(episodes_out, index=False)
        print(f"wrote {args.out} and {episodes_out}")
    return 0
