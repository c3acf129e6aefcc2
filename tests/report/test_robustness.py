"""The robustness map: its experiments compose to the intended jobs, and a tiny run of them
(through the real CLI; two of the four clustering levels and four of the seven trackers, to keep it
under a minute) aggregates into a map with a row per interpretation and a column per claim, which
claims.md then quotes."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from museum_lab.config import compose
from museum_lab.engine.warm import warm
from museum_lab.jobs import records
from museum_lab.report import aggregate, figures, robustness
from museum_lab.report import verdicts as V

EPISODES, STEPS = 2, 300
TINY = {"robustness_search": ["targets.preference=0.0,0.7"],
        "robustness_tracking": ["targets.preference=0.0,0.3", "tracker=pure,weighted,conditional_040,conditional"]}
SEARCH_ROWS = ["edge_pull=0, baseline=none", "edge_pull=0, baseline=walk",
               "edge_pull=1, baseline=none", "edge_pull=1, baseline=walk"]
TRACKING_ROWS = [f"clustering={c}, motion={m}, kinematics={k}" for c in ("0.0", "0.3")
                 for m in ("random", "stopgo") for k in ("holonomic", "differential")]


def test_robustness_experiments_compose_to_the_intended_jobs():
    search = compose.sweep_jobs(["+experiment=robustness_search"])
    tracking = compose.sweep_jobs(["+experiment=robustness_tracking"])
    assert len(search) == 2 * 4 * 4 and len(tracking) == 4 * 2 * 2 * 7
    s = compose.load(search[0])
    assert (s.world.robots, s.world.sensor_range, s.targets.count, s.episodes, s.steps) == (4, 0.8, 8, 50, 30000)
    configs = [compose.load(job) for job in tracking]
    assert len({records.config_hash(c) for c in configs}) == len(configs)  # no job runs twice
    t = configs[0]
    assert (t.world.robots, t.world.sensor_range, t.targets.count, t.episodes, t.steps) == (3, 0.5, 9, 40, 45000)
    settings = {(c.targets.preference, c.targets.pause_prob, c.world.kinematics) for c in configs}
    assert len(settings) == 16
    for setting in settings:
        trackers = [(c.tracker.weighting.name, c.tracker.good_range) for c in configs
                    if (c.targets.preference, c.targets.pause_prob, c.world.kinematics) == setting]
        assert sorted(trackers, key=str) == sorted([("none", None), ("farther", None)]
                                                   + [("farther", g) for g in (0.3, 0.35, 0.4, 0.45, 0.5)], key=str)


@pytest.fixture(scope="module")
def tiny_map(finish_cli, start_cli, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("outputs")
    warm()
    procs = [start_cli([f"+experiment={e}", f"episodes={EPISODES}", f"steps={STEPS}", *extra, "-m"], out)
             for e, extra in TINY.items()]
    for p in procs:
        done = finish_cli(p)
        assert done.returncode == 0, done.stdout + done.stderr
    return out


def test_tiny_map_has_a_row_per_interpretation_and_a_column_per_claim(tiny_map):
    res = robustness.build(tiny_map, EPISODES, STEPS)
    fig = tiny_map / aggregate.FIGURES_DIR
    for ext in (".csv", ".md", ".png", ".pdf"):
        assert (fig / f"robustness{ext}").stat().st_size > 0, ext
    rmap = pd.read_csv(fig / "robustness.csv")
    assert list(rmap["interpretation"]) == SEARCH_ROWS + TRACKING_ROWS
    assert list(rmap["family"]) == ["search"] * 4 + ["tracking"] * 8
    assert set(rmap[rmap["family"] == "tracking"]["motion"]) == {"random", "stopgo"}
    verdicts = {V.HOLDS, V.FAILS, V.UNCLEAR}
    for family, claims in (("search", ["1", "2"]), ("tracking", ["3", "4a", "4b"])):
        rows = rmap[rmap["family"] == family]
        for c in claims:
            for suffix in ("", "_effect", "_ci95", "_n", "_pairing", "_part", "_parts"):
                assert f"claim_{c}{suffix}" in rmap.columns
            assert set(rows[f"claim_{c}"]) <= verdicts, (family, c)
        others = [c for c in robustness.CLAIMS if c not in claims]
        assert rows[[f"claim_{c}" for c in others]].isna().all().all()
    # Tracking differences are paired (same seeds in every arm); claim 4a compares with a constant.
    tracking = rmap[rmap["family"] == "tracking"]
    assert (tracking["claim_3_pairing"] == "paired").all()
    assert tracking["claim_4a_pairing"].str.startswith("one sample").all()
    # The csv's effect is the deciding part's, recomputed here from the episodes for one row.
    row = tracking.iloc[0]
    ep = res["selections"]["tracking"].table
    here = ep[(ep["targets.preference"] == 0.0) & (ep["targets.pause_prob"] == 0) & (ep["world.kinematics"] == "holonomic")]
    v3 = V.tracker_claim(here)
    assert row["claim_3"] == v3.verdict and row["claim_3_effect"] == pytest.approx(v3.decisive.diff.est)
    page = (fig / "robustness.md").read_text()
    assert "quick run, NOT the paper's scale" in page and page.count("| clustering=") == 8
    assert "Missing: " in page and "targets.preference=0.1" in page  # the sweep's jobs not run here

    claims_md = (fig / "claims.md").read_text()
    assert claims_md.count("- Robustness map (robustness.md, quick run") == 5
    assert "run `make robustness`" not in claims_md
    (fig / "robustness.csv").unlink()
    figures.refresh_claims(tiny_map, EPISODES, STEPS)
    assert (fig / "claims.md").read_text().count("run `make robustness`") == 5
