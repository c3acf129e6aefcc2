"""Fig. 7 (beyond the paper): shared memory over imperfect communication. Its experiment composes to
the intended jobs, and a tiny run of it aggregates through `make robustness`'s build into the
figure, its differences and the report page."""

from __future__ import annotations

import pandas as pd
import pytest

from museum_lab.config.schema import Memory
from museum_lab.jobs import tree
from museum_lab.report import figures, robustness

pytestmark = pytest.mark.xdist_group("test_fig7")  # one worker: `tiny` (module scope) is made once

EPISODES, STEPS = 2, 5000


def test_search_comm_sweeps_shared_memory_over_range_loss_and_preference(experiment_configs):
    configs = experiment_configs("search_comm")
    assert len(configs) == 5 * 3 * 2
    assert {c.search_policy.memory for c in configs} == {Memory.shared}
    assert {(c.comm.range, c.comm.loss) for c in configs} == {(r, loss) for r in (0.0, 0.8, 1.6, 3.2, None)
                                                               for loss in (0.0, 0.5, 0.9)}
    assert {c.targets.preference for c in configs} == {0.0, 0.7}
    assert {(c.episodes, c.steps) for c in configs} == {(50, 30000)}


@pytest.fixture(scope="module")
def tiny(sweep_in_process, tmp_path_factory):
    out = tmp_path_factory.mktemp("outputs")
    sweep_in_process(["+experiment=search_comm", f"episodes={EPISODES}", f"steps={STEPS}", "comm.range=0,1.6,null",
                      "comm.loss=0,0.5"], out)
    return out, robustness.build(out, EPISODES, STEPS)


def test_make_robustness_draws_fig7_and_the_page_shows_it(tiny):
    out, res = tiny
    fig = tree.figures_dir(out, EPISODES, STEPS)
    for name in ("fig7.png", "fig7.pdf", "fig7.csv", "fig7.md", "fig7_differences.csv"):
        assert (fig / name).stat().st_size > 0, name
        assert fig / name in res["written"]
    assert 'src="fig7.png"' in (fig / "index.html").read_text()
    t = pd.read_csv(fig / "fig7.csv")
    assert len(t) == 2 * 3 * 2 and (t["n_episodes"] == EPISODES).all()
    assert "| 0.00 | ∞ | 0.5 |" in (fig / "fig7.md").read_text()  # unlimited range, in the csv as inf
    nobody = t[t["range"] == 0.0]  # nobody receives: the loss cannot matter
    assert nobody.groupby("preference")["P_mean"].nunique().eq(1).all()


def test_fig7_differences_pair_each_setting_with_local_and_perfect_sharing(tiny):
    out, _ = tiny
    d = pd.read_csv(tree.figures_dir(out, EPISODES, STEPS) / "fig7_differences.csv")
    assert (d["pairing"] == "paired").all() and (d["n"] == EPISODES).all()
    per_pref = d[d["preference"] == 0.0]["difference"].tolist()
    against_local = [x for x in per_pref if x.endswith("− ss_new(range 0 m (= local))")]
    against_perfect = [x for x in per_pref if x.endswith("− ss_new(range unlimited, loss 0)")]
    # 1.6 m and unlimited, each at loss 0 and 0.5, against local; local and the three others against perfect
    assert len(against_local) == 4 and len(against_perfect) == 4
    assert "ss_new(range 0 m (= local)) − ss_new(range unlimited, loss 0)" in against_perfect


def test_make_figures_after_make_robustness_keeps_fig7_on_the_page(tiny):
    """`make figures` redraws the page without drawing Fig. 7: it keeps it, with its source."""
    out, _ = tiny
    figures.build(out, EPISODES, STEPS, pictures=False)
    page = (tree.figures_dir(out, EPISODES, STEPS) / "index.html").read_text()
    assert 'src="fig7.png"' in page and "experiment <code>search_comm</code>" in page
