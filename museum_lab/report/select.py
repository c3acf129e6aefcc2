"""Which jobs a figure uses: exactly the ones its experiment's sweep would run now, at the chosen
scale. The sweep's jobs are the plan the sweep remembered when it ran (jobs/plans.py: valid only
while conf/, the sources and the rest it was composed from are unchanged), else the experiment
composed with Hydra (the experiment file's episodes/steps, or others for a quick run); each job's
config hash is looked up in the aggregate, so stale or off-scale results are never mixed in and
missing jobs can be named."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import pandas as pd
from omegaconf import OmegaConf

from ..config import compose
from ..config.validate import to_schema
from ..jobs import plans, records
from . import aggregate


@dataclass
class Selection:
    experiment: str
    episodes: Optional[int]  # None: as the experiment's own options set them (report/evaluate.py: per scenario)
    steps: Optional[int]
    paper_scale: bool  # episodes/steps are the experiment file's own
    expected: Dict[str, str]  # config_hash -> the sweep job's overrides
    jobs: pd.DataFrame
    table: Optional[pd.DataFrame]  # episode rows of the selected jobs; None when there are none

    @property
    def missing(self) -> List[str]:
        have = set(self.jobs["config_hash"]) if len(self.jobs) else set()
        return [label for h, label in self.expected.items() if h not in have]

    def command(self) -> str:
        """The sweep that runs this selection's jobs, at its scale."""
        return " ".join(["python -m museum_lab", f"+experiment={self.experiment}", *_scale(self.episodes, self.steps),
                         "-m"])

    def source(self) -> str:
        scale = "paper scale" if self.paper_scale else "quick run, NOT the paper's scale"
        found = (f"{len(self.jobs)} of {len(self.expected)} sweep jobs complete" if self.expected
                 else f"no complete jobs under outputs/{self.experiment}/")
        return (f"experiment `{self.experiment}`, {', '.join(_scale(self.episodes, self.steps)) or 'its own episodes and steps'} "
                f"({scale}); {found}{self.code()}")

    def code(self) -> str:
        """Which code computed the jobs: said wherever the jobs are, loudly when not all by this code."""
        if not len(self.jobs):
            return ""
        others = ~self.jobs["code_current"].astype(bool)
        if not others.any():
            return ", all computed by this code"
        other = list(self.jobs.loc[others, "job_dir"])
        named = ", ".join(f"`{d}`" for d in other[:3]) + (f" and {len(other) - 3} more" if len(other) > 3 else "")
        return (f"; **{len(other)} of {len(self.jobs)} computed by other code** (kept with reuse=any, or not rerun "
                f"since the code changed; {self.jobs['code'].nunique(dropna=False)} code fingerprints among the "
                f"jobs): {named}")


def scale_line(sels: Iterable[Selection]) -> str:
    """The first line of every page made from `sels`: which scale its numbers are."""
    sels = list(sels)
    if all(s.paper_scale for s in sels):
        return "**Scale: paper** (each experiment's own episodes and steps)."
    given = ", ".join(sorted({", ".join(_scale(s.episodes, s.steps)) for s in sels if not s.paper_scale}))
    return (f"**Scale: quick run ({given}), NOT the paper's: indicative only.** The paper-scale figures are in "
            "outputs/figures/.")


def experiment_scale(experiment: str) -> Tuple[Optional[int], Optional[int]]:
    """The experiment file's episodes and steps (None where its options set them)."""
    cfg = OmegaConf.load(Path(compose.CONF_DIR) / "experiment" / f"{experiment}.yaml")
    return cfg.get("episodes"), cfg.get("steps")


def _scale(episodes: Optional[int], steps: Optional[int]) -> List[str]:
    """The overrides of a scale (none for a value left to the experiment)."""
    return [f"{k}={v}" for k, v in (("episodes", episodes), ("steps", steps)) if v is not None]


def expected_jobs(experiment: str, episodes: Optional[int], steps: Optional[int], outputs: Optional[Path] = None,
                  extra: Sequence[str] = ()) -> Dict[str, str]:
    """config_hash -> swept overrides, for every job `+experiment=NAME episodes=.. steps=.. [extra]
    -m` runs: as its sweep remembered them under `outputs` if it did, else composed."""
    head = [f"+experiment={experiment}", *_scale(episodes, steps)]
    remembered = _remembered(head, extra, episodes, steps, outputs) if outputs is not None else None
    if remembered is not None:
        return remembered
    with compose.session():
        sweep = compose.Sweep(compose.multirun_config([*head, *extra]))
        return {records.config_hash(to_schema(sweep.config(overrides))): _label(overrides, head)
                for overrides in sweep.jobs}


def _label(overrides: List[str], head: List[str]) -> str:
    return ",".join(o for o in overrides if o not in head)  # the extra overrides name the jobs too


def _remembered(head: List[str], extra: Sequence[str], episodes: Optional[int], steps: Optional[int],
                outputs: Path) -> Optional[Dict[str, str]]:
    """The jobs of the sweep run as `head` + `extra` (a quick run's command line) or, at the
    experiment's own scale, as `+experiment=NAME` + `extra` (the paper's), from the plan it
    remembered; None without one. The plain sweep's jobs are the same only if all run at this
    scale: a sweep over episodes or steps is not."""
    for command in ([*head, *extra], [head[0], *extra]):
        plan = plans.recall(command, str(outputs))
        try:
            jobs = [(j["overrides"], records.config_from_dict(j["config"])) for j in plan["jobs"]]
        except (ValueError, KeyError, TypeError):  # none remembered, or a plan edited by hand
            continue
        if all(episodes in (None, c.episodes) and steps in (None, c.steps) for _, c in jobs):
            return {records.config_hash(c): _label(overrides, head) for overrides, c in jobs}
    return None


def select(agg: aggregate.Aggregate, experiment: str, episodes: Optional[int] = None,
           steps: Optional[int] = None, also: Sequence[Sequence[str]] = ()) -> Selection:
    """The experiment's jobs at this scale: its sweep's, and those of its sweep with each of `also`'s
    overrides on the command line (report/evaluate.py: each policy.impl evaluated)."""
    default_episodes, default_steps = experiment_scale(experiment)
    episodes, steps = episodes or default_episodes, steps or default_steps
    jobs = agg.jobs[agg.jobs["experiment"] == experiment] if len(agg.jobs) else agg.jobs
    # Composing costs ~0.15 s per combination of group choices: skip it when there is nothing to match.
    expected: Dict[str, str] = {}
    for extra in [(), *also] if len(jobs) else []:
        expected.update(expected_jobs(experiment, episodes, steps, agg.outputs, extra))
    jobs = jobs[jobs["config_hash"].isin(expected)] if len(jobs) else jobs
    table = agg.episodes[(agg.episodes["experiment"] == experiment)
                         & agg.episodes["config_hash"].isin(set(jobs["config_hash"]))] if len(jobs) else None
    paper = (episodes, steps) == (default_episodes, default_steps)
    return Selection(experiment, episodes, steps, paper, expected, jobs.reset_index(drop=True), table)
