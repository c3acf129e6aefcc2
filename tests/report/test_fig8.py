"""Fig. 8 (beyond the paper): the memory designs in the whole museum problem. Its experiment
composes to the intended jobs, and a tiny run aggregates through `make robustness`'s build into
the figure, its differences and claims.md's section beyond the paper, whose words follow the
intervals."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from museum_lab.config.schema import Goals, Memory, Occupied, Update
from museum_lab.jobs import tree
from museum_lab.report import robustness

pytestmark = pytest.mark.xdist_group("test_fig8")  # one worker: `tiny` (module scope) is made once

EPISODES, STEPS = 3, 4000


def test_museum_memory_designs_sweeps_each_design_tracker_and_preference(experiment_configs):
    configs = experiment_configs("museum_memory_designs")
    assert len(configs) == 6 * 3 * 3
    designs = {(c.search_policy.memory, c.search_policy.update, c.search_policy.goals, c.search_policy.occupied)
               for c in configs}
    shared = (Memory.shared, Update.always)
    assert designs == {(Memory.none, Update.always, Goals.team, Occupied.ignore), (*shared, Goals.team, Occupied.ignore),
                       (Memory.shared, Update.searching, Goals.team, Occupied.ignore),
                       (*shared, Goals.team, Occupied.avoid), (*shared, Goals.spread, Occupied.ignore),
                       (*shared, Goals.spread, Occupied.avoid)}
    assert {c.tracker.name for c in configs} == {"pure", "weighted", "conditional"}
    assert {(c.episodes, c.steps, c.world.robots, c.targets.count) for c in configs} == {(50, 30000, 4, 8)}


@pytest.fixture(scope="module")
def tiny(sweep_in_process, tmp_path_factory):
    out = tmp_path_factory.mktemp("outputs")
    sweep_in_process(["+experiment=museum_memory_designs", f"episodes={EPISODES}", f"steps={STEPS}",
                      "memory_design=none,paper,spread_avoid", "tracker=pure,conditional", "targets.preference=0.0"],
                     out)
    robustness.build(out, EPISODES, STEPS)
    return tree.figures_dir(out, EPISODES, STEPS)


def test_make_robustness_draws_fig8(tiny):
    for name in ("fig8.png", "fig8.pdf", "fig8.csv", "fig8.md", "fig8_differences.csv"):
        assert (tiny / name).stat().st_size > 0, name
    t = pd.read_csv(tiny / "fig8.csv")
    assert list(t["search_policy"].drop_duplicates()) == ["none", "paper", "spread+avoid"]
    d = pd.read_csv(tiny / "fig8_differences.csv")
    assert {"P(paper) − P(none)", "P(spread+avoid) − P(none)", "P(spread+avoid) − P(paper)",
            "finds_redundant(paper) − finds_redundant(none)"} <= set(d["difference"])
    assert 'src="fig8.png"' in (tiny / "index.html").read_text()


def test_claims_md_says_per_cell_whether_each_design_raises_p(tiny):
    text = (tiny / "claims.md").read_text()
    section = text.split("## Beyond the paper: memory in the whole museum problem")[1]
    cells = re.findall(r"([+-]\d+\.\d+) ± (\d+\.\d+) \((raises|lowers|n\.d\.)\)", section)
    assert len(cells) == 2 * 2  # two trackers at one preference, two designs against none
    for estimate, half, word in cells:
        lo, hi = float(estimate) - float(half), float(estimate) + float(half)
        assert word == ("raises" if lo > 0 else "lowers" if hi < 0 else "n.d."), (estimate, half, word)
    assert "paper: raises in" in section and "finds_redundant" in section
