"""The robustness map: its experiments compose to the intended jobs; the map's logic (a row per
interpretation, a column per claim, the verdicts, the page, claims.md quoting it) on hand-built
episode tables whose verdicts are known; and (slow, `make test-full`) a tiny real run of both
sweeps (two of the four clustering levels, two of the four memory readings and four of the seven trackers)
through the same map."""

from __future__ import annotations

import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from museum_lab.config import compose
from museum_lab.config.schema import Credit, Found, Update
from museum_lab.config.validate import to_schema
from museum_lab.jobs import records, tree
from museum_lab.report import aggregate, claims, figures, plots, robustness
from museum_lab.report import verdicts as V
from museum_lab.report.select import Selection

pytestmark = pytest.mark.xdist_group("test_robustness")  # one worker: `tiny_map` (module scope) is made once

EPISODES, STEPS = 2, 300
TINY = {"robustness_search": ["targets.preference=0.0,0.7"],
        "robustness_readings": ["targets.preference=0.0,0.7", "memory_reading=found_any,search_find"],
        "robustness_tracking": ["targets.preference=0.0,0.3", "tracker=pure,weighted,conditional_040,conditional"]}
SEARCH_ROWS = ["edge_pull=0, baseline=none", "edge_pull=0, baseline=walk",
               "edge_pull=1, baseline=none", "edge_pull=1, baseline=walk"]
READING_ROWS = [f"reading={r}, baseline={b}" for r in ("found_any", "search_find") for b in ("none", "walk")]
TRACKING_ROWS = [f"clustering={c}, motion={m}, kinematics={k}" for c in ("0.0", "0.3")
                 for m in ("random", "stopgo") for k in ("holonomic", "differential")]


def _map_written(fig: Path) -> pd.DataFrame:
    """The map's files in `fig`, its csv read: a row per interpretation, search's then tracking's."""
    for ext in (".csv", ".md", ".png", ".pdf"):
        assert (fig / f"robustness{ext}").stat().st_size > 0, ext
    rmap = pd.read_csv(fig / "robustness.csv")
    assert list(rmap["interpretation"]) == SEARCH_ROWS + READING_ROWS + TRACKING_ROWS
    assert list(rmap["family"]) == ["search"] * 4 + ["readings"] * 4 + ["tracking"] * 8
    assert set(rmap[rmap["family"] == "tracking"]["motion"]) == {"random", "stopgo"}
    return rmap


def _first_tracking_row_checked(rmap, res):
    """Tracking differences are paired (same seeds in every arm) and claim 4a compares with a
    constant; the csv's effect is the deciding part's, recomputed here from the episodes for the
    first tracking row, which is returned."""
    tracking = rmap[rmap["family"] == "tracking"]
    assert (tracking["claim_3_pairing"] == "paired").all()
    assert tracking["claim_4a_pairing"].str.startswith("one sample").all()
    row = tracking.iloc[0]
    ep = res["selections"]["tracking"].table
    here = ep[(ep["targets.preference"] == 0.0) & (ep["targets.pause_prob"] == 0) & (ep["world.kinematics"] == "holonomic")]
    v3 = V.tracker_claim(here)
    assert row["claim_3"] == v3.verdict and row["claim_3_effect"] == pytest.approx(v3.decisive.diff.est)
    return row


def test_robustness_experiments_compose_to_the_intended_jobs():
    search = compose.sweep_jobs(["+experiment=robustness_search"])
    readings = compose.sweep_jobs(["+experiment=robustness_readings"])
    tracking = compose.sweep_jobs(["+experiment=robustness_tracking"])
    assert len(search) == 2 * 4 * 4 and len(readings) == 4 * 4 * 4 and len(tracking) == 4 * 2 * 2 * 7
    s = compose.load(search[0])
    assert (s.world.robots, s.world.sensor_range, s.targets.count, s.episodes, s.steps) == (4, 0.8, 8, 50, 30000)
    # each reading job = the search default row's job (held edge pull) with its one reading changed
    changed = {"found_any": {"found": Found.any}, "update_searching": {"update": Update.searching},
               "search_find": {"credit": Credit.search_find}, "on_arrival": {"reselect_every": 0}}
    with compose.session():
        sweeps = {e: compose.Sweep(compose.multirun_config([f"+experiment={e}"]))
                  for e in ("robustness_search", "robustness_readings")}
        held = {(c.search_policy.name, c.targets.preference): c
                for c in (to_schema(sweeps["robustness_search"].config(job)) for job in search)
                if c.tracker.edge_pull == 1.0}
        for job in readings:
            reading, c = job[0].split("=")[1], to_schema(sweeps["robustness_readings"].config(job))
            default = held[(c.search_policy.name, c.targets.preference)]
            assert c == replace(default, name="robustness_readings",
                                search_policy=replace(default.search_policy, **changed[reading])), job
    # Each job as the pool (and `select`, which matches the map's jobs) composes it: Hydra once per
    # tracker, not once per job; the first and last job checked against a full compose.
    with compose.session():
        sweep = compose.Sweep(compose.multirun_config(["+experiment=robustness_tracking"]))
        assert sweep.jobs == tracking
        configs = [to_schema(sweep.config(job)) for job in tracking]
    assert configs[0] == compose.load(tracking[0]) and configs[-1] == compose.load(tracking[-1])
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
def tiny_map(sweep_in_process, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("outputs")
    for e, extra in TINY.items():  # `python -m museum_lab.sweep +experiment=E ...`, in this process
        sweep_in_process([f"+experiment={e}", f"episodes={EPISODES}", f"steps={STEPS}", *extra], out)
    return out


# ~15 s (both sweeps, then `select` composes all 144 jobs): by default, the map's logic is
# test_map_of_hand_built_tables_has_the_known_verdicts below, `select` test_aggregate.py's figures.
@pytest.mark.slow
def test_tiny_map_has_a_row_per_interpretation_and_a_column_per_claim(tiny_map):
    """The map from real sweep jobs: `select` composes both sweeps in full (144 jobs) to match them."""
    res = robustness.build(tiny_map, EPISODES, STEPS)
    fig = tree.figures_dir(tiny_map, EPISODES, STEPS)
    rmap = _map_written(fig)
    verdicts = {V.HOLDS, V.FAILS, V.UNCLEAR}
    for family, claims in (("search", ["1", "2"]), ("readings", ["1", "2"]), ("tracking", ["3", "4a", "4b"])):
        rows = rmap[rmap["family"] == family]
        for c in claims:
            for suffix in ("", "_effect", "_ci95", "_n", "_pairing", "_part", "_estimate", "_parts"):
                assert f"claim_{c}{suffix}" in rmap.columns
            assert set(rows[f"claim_{c}"]) <= verdicts, (family, c)
        others = [c for c in robustness.CLAIMS if c not in claims]
        assert rows[[f"claim_{c}" for c in others]].isna().all().all()
    row = _first_tracking_row_checked(rmap, res)
    page = (fig / "robustness.md").read_text()
    assert "quick run, NOT the paper's scale" in page and page.count("| clustering=") == 8
    assert "Missing: " in page and "targets.preference=0.1" in page  # the sweep's jobs not run here

    claims_md = (fig / "claims.md").read_text()
    assert claims_md.count("- Robustness map (robustness.md, quick run") == 5
    assert "run `make robustness`" not in claims_md
    (fig / "robustness.csv").unlink()
    figures.refresh(tiny_map, fig, fig, EPISODES, STEPS)
    assert (fig / "claims.md").read_text().count("run `make robustness`") == 5


# -- the map's logic on hand-built episode tables ---------------------------------------------------
SEEDS = [11, 12, 13, 14, 15, 16, 17, 18]  # every arm of an interpretation on the same seeds: paired differences
TRACKERS = {"pure": ("none", None), "weighted": ("farther", None), "conditional_040": ("farther", 0.40),
            "conditional": ("farther", 0.45)}
POLICIES = {"none": "none", "walk": "none", "local": "local", "shared": "shared"}


def _selection(experiment: str, jobs: list, missing: list) -> Selection:
    """A quick-run selection of hand-built jobs: (swept overrides label, episode columns, values
    per seed); `missing`: labels of sweep jobs without results."""
    expected = {f"h{i}": label for i, (label, _, _) in enumerate(jobs)}
    expected.update({f"m{i}": label for i, label in enumerate(missing)})
    rows = [{"experiment": experiment, "config_hash": f"h{i}", "episode": e, "episode_seed": str(seed), **columns,
             **{k: v[e] for k, v in values.items()}}
            for i, (_, columns, values) in enumerate(jobs) for e, seed in enumerate(SEEDS)]
    table = pd.DataFrame(rows)
    return Selection(experiment, EPISODES, STEPS, False, expected,
                     pd.DataFrame({"config_hash": [f"h{i}" for i in range(len(jobs))], "code_current": True}), table)


def hand_built_selections() -> dict:
    noise = np.array([0.0, 0.6, -0.4, 0.2, 0.3, -0.5, 0.1, -0.3])  # shared by the arms of a seed (the same targets)
    wobble = np.random.default_rng(7).normal(0.0, 0.05, (200, len(SEEDS)))  # each job's own
    search = []
    for edge in ("0", "1"):
        for policy, memory in POLICIES.items():
            for pref in ("0.0", "0.7"):
                # Memory gains at 0.7 only (claim 1 holds); edge_pull=0: shared best (claim 2 holds),
                # edge_pull=1: shared memory worse than local at 0.7 (claim 2 fails).
                ss = 100.0 if pref == "0.0" or memory == "none" else \
                    {"0": {"local": 80.0, "shared": 60.0}, "1": {"local": 80.0, "shared": 90.0}}[edge][policy]
                label = f"tracker.edge_pull={edge},search_policy={policy},targets.preference={pref}"
                search.append((label, {"search_policy.name": policy, "search_policy.memory": memory,
                                       "targets.preference": float(pref)},
                               # no job's own noise without preference: gains there exactly 0
                               {"ss_mean": ss + 10 * noise + (pref != "0.0") * wobble[len(search)]}))
    readings = []
    for reading in ("found_any", "search_find"):
        for policy, memory in POLICIES.items():
            for pref in ("0.0", "0.7"):
                # found_any: memory hurts without preference (claim 1 fails); both: shared best (claim 2 holds).
                hurt = reading == "found_any" and pref == "0.0" and memory != "none"
                ss = 130.0 if hurt else 100.0 if pref == "0.0" or memory == "none" else \
                    {"local": 80.0, "shared": 60.0}[policy]
                label = f"memory_reading={reading},search_policy={policy},targets.preference={pref}"
                readings.append((label, {"search_policy.name": policy, "search_policy.memory": memory,
                                         "targets.preference": float(pref)},
                                 {"ss_mean": ss + 10 * noise + (pref != "0.0" or hurt) * wobble[50 + len(readings)]}))
    tracking = []
    for pref in ("0.0", "0.3"):
        for motion in ("random", "stopgo"):
            for kin in ("holonomic", "differential"):
                reversed_ = (pref, motion, kin) == ("0.3", "stopgo", "differential")
                for tracker, (weighting, good) in TRACKERS.items():
                    # conditional > weighted > pure, reversed in one interpretation (claim 3 fails
                    # there); the conditional family's best P ≈ 4.36 at 0.45 m = 90 % of 0.5 m.
                    p = {"pure": 3.0, "weighted": 3.5, "conditional_040": 4.0, "conditional": 4.36}[tracker]
                    if reversed_ and tracker in ("pure", "weighted", "conditional"):
                        p = {"pure": 4.36, "weighted": 3.5, "conditional": 3.0}[tracker]
                    label = f"targets.preference={pref},targets={motion},world.kinematics={kin},tracker={tracker}"
                    tracking.append((label, {"tracker.name": tracker, "tracker.weighting": weighting,
                                             "tracker.good_range": good, "world.sensor_range": 0.5,
                                             "targets.preference": float(pref),
                                             "targets.pause_prob": 1.0 if motion == "stopgo" else 0.0,
                                             "world.kinematics": kin},
                                     {"P": p + 0.1 * noise + wobble[100 + len(tracking)]}))
    return {"robustness_search": _selection("robustness_search", search, []),
            "robustness_readings": _selection("robustness_readings", readings, []),
            "robustness_tracking": _selection("robustness_tracking", tracking,
                                              ["targets.preference=0.1,targets=random,world.kinematics=holonomic,"
                                               "tracker=pure"])}


@pytest.fixture(scope="module")
def hand_built_map(tmp_path_factory):
    """robustness.build on hand-built selections (`select` itself: test_aggregate.py's figures and,
    on real robustness jobs, the slow test above): its result, its folder, and the panels and
    marked rows it drew the png with."""
    sels, drawn, out = hand_built_selections(), {}, tmp_path_factory.mktemp("outputs")

    def heatmap(panels, title, stem, marked=None):
        drawn.update(panels=panels, marked=marked)
        return plots.verdict_heatmap(panels, title, stem, marked)

    with pytest.MonkeyPatch.context() as mp:  # one build for the module's tests
        mp.setattr(robustness, "select", lambda agg, experiment, episodes, steps: sels[experiment])
        mp.setattr(robustness, "verdict_heatmap", heatmap)
        res = robustness.build(out, EPISODES, STEPS)
    return res, tree.figures_dir(out, EPISODES, STEPS), drawn


def _md_table(page: str, family: str) -> pd.DataFrame:
    """A family's table of robustness.md, its cells as text."""
    block = page.split(f"## {family.capitalize()} (")[1].split("\n\n")[1]
    head, _, *body = [[c.strip() for c in line.strip("|").split(" | ")] for line in block.splitlines()]
    return pd.DataFrame(body, columns=head)


def test_every_cell_names_the_part_that_decides_it(hand_built_map):
    """md, csv and png: claim 2 holds by its first part where shared memory is best and fails by
    local − shared where it is worse; each cell reads `verdict: part = effect ± interval`."""
    res, fig, drawn = hand_built_map
    rmap = pd.read_csv(fig / "robustness.csv")
    search = rmap[rmap["family"] == "search"]
    assert list(search["claim_2_part"]) == ["none − local at 0.7", "walk − local at 0.7",
                                            "local − shared at 0.7", "local − shared at 0.7"]
    assert set(search["claim_1_part"]) == {"growth (local)"}
    page = (fig / "robustness.md").read_text()
    for family, fam in robustness.FAMILIES.items():
        rows = rmap[rmap["family"] == family].reset_index(drop=True)
        table = _md_table(page, family)
        (_, _, texts), = [p for p in drawn["panels"] if p[0].startswith(family)]
        for c in fam.claims:
            expected = [f"{r[f'claim_{c}']}: {r[f'claim_{c}_part']} = {r[f'claim_{c}_estimate']}"
                        for _, r in rows.iterrows()]
            md_col, = [col for col in table.columns if col.startswith(f"claim {c}")]
            # robustness.md also marks the cells whose verdict Holm's correction changes
            assert list(table[md_col]) == [e + (f" (Holm: {V.UNCLEAR})" if r[f"claim_{c}_holm"] != r[f"claim_{c}"] else "")
                                           for e, (_, r) in zip(expected, rows.iterrows())], (family, c)
            assert list(texts[robustness.SHORT[c]]) == [e.replace(": ", "\n", 1) for e in expected], (family, c)
    for c, names in V.PART_NAMES.items():  # each name's pattern defined in the header
        for name, meaning in names:
            assert f"**{name}**: {meaning}" in page, (c, name)


def test_claim_4a_cells_show_p_itself_and_the_papers_band(hand_built_map):
    res, fig, drawn = hand_built_map
    rmap = pd.read_csv(fig / "robustness.csv")
    tracking = rmap[rmap["family"] == "tracking"].reset_index(drop=True)
    # P at the best good range: ≈ 4.36 here (4.0 where the reversed trackers leave 0.40 m best), not P − 4.36.
    assert tracking["claim_4a_effect"].between(3.9, 4.5).all()
    band = "4.36 ± 10 % = [3.92, 4.80]"
    cells = _md_table((fig / "robustness.md").read_text(), "tracking")
    assert f"claim 4a (P inside {band})" in cells.columns
    for cell, (_, r) in zip(cells[f"claim 4a (P inside {band})"], tracking.iterrows()):
        pattern = rf"{r['claim_4a']}: P at 0\.\d\d m = {r['claim_4a_effect']:.3f} ± \d\.\d{{3}}"
        assert re.fullmatch(pattern, cell), cell
    (_, _, texts), = [p for p in drawn["panels"] if p[0].startswith("tracking")]
    assert band in robustness.SHORT["4a"] and robustness.SHORT["4a"] in texts.columns
    assert tracking["claim_4a_parts"].str.endswith(f"P lies in {band}").all()  # as claims.md lists the parts


def test_exactly_the_default_reading_is_marked(hand_built_map):
    """The row of each family whose settings are its experiment's config without the sweep."""
    res, fig, drawn = hand_built_map
    search = compose.load(["+experiment=robustness_search"])
    track = compose.load(["+experiment=robustness_tracking"])
    defaults = [f"edge_pull={search.tracker.edge_pull:g}, baseline={search.search_policy.name}",
                f"clustering={track.targets.preference:.1f}, motion=random, kinematics={track.world.kinematics.name}"]
    rmap = pd.read_csv(fig / "robustness.csv")
    assert list(rmap.loc[rmap["default"], "interpretation"]) == defaults
    page = (fig / "robustness.md").read_text()
    assert [line.split(" | ")[0] for line in page.splitlines() if line.startswith("| ") and "(default)" in line] == \
        [f"| {d} (default)" for d in defaults]
    marked = {"search": defaults[0], "tracking": defaults[1]}  # no reading is the default: none of its rows
    assert {title: label.replace("\n", " ") for title, label in drawn["marked"].items()} == \
        {f"{f} ({robustness.FAMILIES[f].experiment})": f"{d} (default)" for f, d in marked.items()}


def test_claims_md_counts_the_maps_verdicts_without_listing_every_interpretation():
    """However many interpretations, the line names a group only in a few words (the settings its
    interpretations alone share, or its one interpretation) and points to robustness.md for the rest."""
    labels = [f"clustering={c}, motion={m}, kinematics={k}" for c in ("0.0", "0.1", "0.2", "0.3")
              for m in ("random", "stopgo") for k in ("holonomic", "differential")]
    verdicts = [V.UNCLEAR] * 16
    verdicts[13] = V.HOLDS
    for i in (2, 5, 8, 11, 14):
        verdicts[i] = V.FAILS
    rmap = pd.DataFrame({"interpretation": labels, "claim_3": verdicts, "paper_scale": True})
    line = claims.map_line(rmap, "3")
    assert line == ("- Robustness map (robustness.md, paper scale): holds under 1 of 16 (clustering=0.3 and "
                    "motion=random and kinematics=differential); fails under 5 of 16; not distinguishable under 10 of 16. "
                    "Each interpretation's verdict: robustness.md.")
    kin = rmap.assign(claim_3=[V.HOLDS if "differential" in label else V.FAILS for label in labels])
    assert claims.map_line(kin, "3").endswith("holds under 8 of 16 (kinematics=differential); "
                                              "fails under 8 of 16 (kinematics=holonomic).")


def test_map_of_hand_built_tables_has_the_known_verdicts(hand_built_map, tmp_path):
    res, fig, drawn = hand_built_map
    rmap = _map_written(fig)
    for family, claims_ in (("search", ["1", "2"]), ("readings", ["1", "2"]), ("tracking", ["3", "4a", "4b"])):
        rows = rmap[rmap["family"] == family]
        for c in claims_:
            for suffix in ("", "_effect", "_ci95", "_n", "_pairing", "_part", "_estimate", "_parts"):
                assert f"claim_{c}{suffix}" in rmap.columns
            # claim 4 is tested on the odd episodes, its best chosen on the even ones
            assert (rows[f"claim_{c}_n"] == len(SEEDS) // (2 if c in ("4a", "4b") else 1)).all(), (family, c)
        others = [c for c in robustness.CLAIMS if c not in claims_]
        assert rows[[f"claim_{c}" for c in others]].isna().all().all()
    verdict = rmap.set_index("interpretation")
    assert list(verdict.loc[SEARCH_ROWS, "claim_1"]) == [V.HOLDS] * 4
    assert list(verdict.loc[SEARCH_ROWS, "claim_2"]) == [V.HOLDS, V.HOLDS, V.FAILS, V.FAILS]
    assert verdict.at[SEARCH_ROWS[2], "claim_2_part"] == "local − shared at 0.7"
    assert list(verdict.loc[READING_ROWS, "claim_1"]) == [V.FAILS, V.FAILS, V.HOLDS, V.HOLDS]
    assert list(verdict.loc[READING_ROWS, "claim_2"]) == [V.HOLDS] * 4
    reversed_row = "clustering=0.3, motion=stopgo, kinematics=differential"
    assert verdict.at[reversed_row, "claim_3"] == verdict.at[reversed_row, "claim_4b"] == V.FAILS
    assert "best good range 0.40 m = 80% of the 0.5 m sensor range" in verdict.at[reversed_row, "claim_4b_parts"]
    assert set(verdict.loc[[r for r in TRACKING_ROWS if r != reversed_row], "claim_4b"]) == {V.HOLDS}
    assert set(verdict.loc[[r for r in TRACKING_ROWS if r != reversed_row], "claim_3"]) == {V.HOLDS}
    assert set(verdict.loc[[r for r in TRACKING_ROWS if r != reversed_row], "claim_4a"]) == {V.HOLDS}
    row = _first_tracking_row_checked(rmap, res)  # when every part holds: weighted − pure, 0.5 targets
    assert row["claim_3_effect"] == pytest.approx(0.5, abs=0.1)
    assert verdict.at[reversed_row, "claim_3_effect"] == pytest.approx(-0.86, abs=0.1)  # weighted − pure
    page = (fig / "robustness.md").read_text()
    assert "quick run, NOT the paper's scale" in page and page.count("| clustering=") == 8
    assert "Missing: targets.preference=0.1,targets=random" in page

    # The equivalence margin (the default) in both headers, and the map's count of its comparisons.
    assert "inside the margin ±5 % of the baseline's mean" in page and "`--equivalence-margin 0.05`" in page
    cells = 2 * len(SEARCH_ROWS + READING_ROWS) + 3 * len(TRACKING_ROWS)  # claims 1, 2; 3, 4a, 4b
    assert f"Multiple comparisons: the map makes {cells} decisions, one per tested cell" in page
    claims_md = (fig / "claims.md").read_text()
    assert "inside the margin ±5 % of the baseline's mean" in claims_md and "`--equivalence-margin 0.05`" in claims_md
    assert claims_md.count("- Robustness map (robustness.md, quick run") == 5
    assert "holds under 7 of 8; fails under 1 of 8 (" in claims_md
    assert "fails under 1 of 8 (clustering=0.3 and motion=stopgo and kinematics=differential)" in claims_md
    assert "run `make robustness`" not in claims_md
    assert '<img src="robustness.png"' in (fig / "index.html").read_text()  # the page refreshed with the map
    work = shutil.copytree(fig, tmp_path / fig.name)  # the module's map left as built
    (work / "robustness.csv").unlink()
    figures.refresh(tmp_path, work, work, EPISODES, STEPS)
    assert (work / "claims.md").read_text().count("run `make robustness`") == 5
