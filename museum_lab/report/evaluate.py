"""The evaluate experiment's table (beyond the paper): every policy evaluated, in each scenario,
against the paper's controllers it was run with (conf/experiment/evaluate.yaml).

Its jobs are the experiment's sweep (the controllers) and that sweep with each other policy.impl
found among its job folders on the command line (select.py: exactly those jobs, at the chosen
scale). A row per scenario and policy: P and, where targets come and go (the door world), the
search steps ss, mean ± 95 % t-interval over episodes; then each policy against each controller,
paired by episode seed (every policy faces the same targets for the same seed, `stats.paired`).
Written as outputs/figures/evaluate.{md,csv} (a quick run's: its own folder) and evaluate_differences.csv by
`python -m museum_lab.figures --evaluate`.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, List, Optional

from omegaconf import OmegaConf

from ..config import compose
from ..jobs.tree import EVALUATE_STEM, figures_dir
from . import aggregate
from .figures import staged
from .select import Selection, select
from .tables import evaluate_differences, evaluate_table, figure_md, markdown

EXPERIMENT = "evaluate"
POLICY = "policy.impl"
OURS = "museum_lab.policies:"  # the paper's controllers' factories: named by their own name
TITLE = "Evaluate a policy (beyond the paper): each policy against the paper's controllers"
CAPTION = ("P = mean number of targets within sensor range of at least one robot; ss = search steps (from "
           "entering search to first sensing a target), in the door world where targets come and go; mean ± "
           "95 % t-CI over episodes. The controllers (pure, weighted, conditional) run as policies with the "
           "rules jobs' numbers; every policy faces the same targets for the same seed.")


def swept(key: str) -> List[str]:
    """The values the experiment sweeps `key` over: policy.impl (the controllers), scenario."""
    cfg = OmegaConf.load(Path(compose.CONF_DIR) / "experiment" / f"{EXPERIMENT}.yaml")
    return str(cfg.hydra.sweeper.params[key]).split(",")


def named(impl: str) -> str:
    """A policy's name in the table: the controller's (pure), else its factory (module:factory)."""
    return impl.removeprefix(OURS)


def selection(agg: aggregate.Aggregate, episodes: Optional[int], steps: Optional[int]) -> Selection:
    """The controllers' jobs and those of every other policy evaluated (found in the job folders)."""
    found = agg.jobs.loc[agg.jobs["experiment"] == EXPERIMENT, POLICY] if len(agg.jobs) else []
    others = sorted(set(found.dropna()) - set(swept(POLICY))) if len(found) else []
    return select(agg, EXPERIMENT, episodes, steps, also=[[f"{POLICY}={impl}"] for impl in others])


def _scenarios(ep: pd.DataFrame, sel: Selection) -> pd.DataFrame:
    """The episodes with their scenario and policy's name (as the sweep named the job)."""
    scenario = {h: re.search(r"(?:^|,)scenario=([^,]+)", label).group(1) for h, label in sel.expected.items()}
    return ep.assign(scenario=ep["config_hash"].map(scenario), policy=ep[POLICY].map(named))


def build(outputs: Path, episodes: Optional[int] = None, steps: Optional[int] = None) -> Dict[str, object]:
    """Write evaluate.{md,csv} and evaluate_differences.csv (with data) into the scale's figures folder."""
    agg = aggregate.collect(outputs, [EXPERIMENT])
    sel = selection(agg, episodes, steps)
    ep = _scenarios(sel.table, sel) if len(sel.jobs) else None
    controllers = [named(impl) for impl in swept(POLICY)]
    t, diffs = ((evaluate_table(ep, swept("scenario"), controllers), evaluate_differences(ep, controllers))
                if ep is not None else (None, None))
    folder = figures_dir(outputs, episodes, steps)
    with staged(folder) as out:  # all or nothing, as the figures are built
        stem = out / EVALUATE_STEM
        csvs = [stem.with_suffix(".csv"), stem.with_name(f"{EVALUATE_STEM}_differences.csv")]
        if t is None:
            for old in csvs:
                old.unlink(missing_ok=True)  # never leave an older table looking current
        else:
            t.to_csv(csvs[0], index=False)
            diffs.to_csv(csvs[1], index=False)
        stem.with_suffix(".md").write_text(figure_md(TITLE, CAPTION, sel, t, diffs))
        written = [folder / p.relative_to(out) for p in [*(csvs if t is not None else []), stem.with_suffix(".md")]]
    return {"table": t, "differences": diffs, "selection": sel, "written": written, "skipped": agg.skipped}


def summary(res: Dict[str, object], folder: Path) -> str:
    """What a build printed: where its jobs came from, its table and differences, the files written."""
    sel, t = res["selection"], res["table"]
    parts = [f"## {TITLE}", sel.source()]
    if sel.missing:
        parts.append(f"missing: {', '.join(sel.missing)}")
    if t is None:
        parts.append(f"NO DATA: run `{sel.command()}` first.")
    else:
        parts += [markdown(t.drop(columns="jobs")), "", markdown(res["differences"])]
    parts.append(f"\nwrote {len(res['written'])} files to {folder}")
    return "\n".join(parts)
