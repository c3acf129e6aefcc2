"""Fig. 8 (beyond the paper): the memory designs in the whole museum problem. Its experiment
composes to the intended jobs, and a tiny run aggregates through `make robustness`'s build into
the figure, its differences and claims.md's section beyond the paper, whose words follow the
intervals."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from museum_lab.config.schema import EndsOn, Goals, Memory, Occupied, Update
from museum_lab.jobs import tree
from museum_lab.report import robustness

pytestmark = pytest.mark.xdist_group("test_fig8")  # one worker: `tiny` (module scope) is made once

EPISODES, STEPS = 3, 4000


def test_museum_memory_designs_sweeps_each_design_tracker_and_preference(experiment_configs):
    configs = experiment_configs("museum_memory_designs")
    assert len(configs) == 9 * 3 * 3
    designs = {(c.search_policy.memory, c.search_policy.update, c.search_policy.goals, c.search_policy.occupied,
                c.search_policy.ends_on) for c in configs}
    none, shared, paper, any_, unwatched = ((Memory.none, Update.always), (Memory.shared, Update.always),
                                            (Goals.team, Occupied.ignore), EndsOn.any, EndsOn.unwatched)
    assert designs == {(*none, *paper, any_), (*shared, *paper, any_), (Memory.shared, Update.searching, *paper, any_),
                       (*shared, Goals.team, Occupied.avoid, any_), (*shared, Goals.spread, Occupied.ignore, any_),
                       (*shared, Goals.spread, Occupied.avoid, any_), (*none, *paper, unwatched),
                       (*shared, *paper, unwatched), (*shared, Goals.spread, Occupied.avoid, unwatched)}
    assert {c.tracker.name for c in configs} == {"pure", "weighted", "conditional"}
    assert {(c.episodes, c.steps, c.world.robots, c.targets.count) for c in configs} == {(50, 30000, 4, 8)}


@pytest.fixture(scope="module")
def tiny(sweep_in_process, tmp_path_factory):
    out = tmp_path_factory.mktemp("outputs")
    sweep_in_process(["+experiment=museum_memory_designs", f"episodes={EPISODES}", f"steps={STEPS}",
                      "memory_design=none,paper,spread_avoid,none_unwatched,unwatched", "tracker=pure,conditional",
                      "targets.preference=0.0"],
                     out)
    robustness.build(out, EPISODES, STEPS)
    return tree.figures_dir(out, EPISODES, STEPS)


def test_make_robustness_draws_fig8(tiny):
    for name in ("fig8.png", "fig8.pdf", "fig8.csv", "fig8.md", "fig8_differences.csv"):
        assert (tiny / name).stat().st_size > 0, name
    t = pd.read_csv(tiny / "fig8.csv")
    assert list(t["search_policy"].drop_duplicates()) == ["none", "paper", "spread+avoid", "none+unwatched",
                                                          "unwatched"]
    d = pd.read_csv(tiny / "fig8_differences.csv")
    assert {"P(paper) − P(none)", "P(spread+avoid) − P(none)", "P(spread+avoid) − P(paper)",
            "P(none+unwatched) − P(none)", "P(unwatched) − P(none+unwatched)",
            "finds_redundant(paper) − finds_redundant(none)"} <= set(d["difference"])
    # a design that keeps the paper's end of a search has no other baseline than none
    assert "P(paper) − P(none+unwatched)" not in set(d["difference"])
    assert 'src="fig8.png"' in (tiny / "index.html").read_text()


def test_claims_md_says_per_cell_whether_each_design_raises_p(tiny):
    text = (tiny / "claims.md").read_text()
    section = text.split("## Beyond the paper: memory in the whole museum problem")[1]
    cells = re.findall(r"([+-]\d+\.\d+) ± (\d+\.\d+) \((raises|lowers|n\.d\.)\)", section)
    # two trackers at one preference: four designs against none, then unwatched against none+unwatched
    assert len(cells) == 2 * 4 + 2 * 1
    for estimate, half, word in cells:
        lo, hi = float(estimate) - float(half), float(estimate) + float(half)
        assert word == ("raises" if lo > 0 else "lowers" if hi < 0 else "n.d."), (estimate, half, word)
    assert "paper: raises in" in section and "unwatched (against none+unwatched): raises in" in section
    assert "finds_redundant" in section and "P(none+unwatched) − P(none) raises P in" in section
