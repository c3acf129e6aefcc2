"""The evaluate experiment end to end, at a tiny scale: the controllers' sweep, a user's policy
given as policy.impl on the command line (it replaces the experiment's sweep of policy.impl), and
`python -m museum_lab.figures --evaluate`'s table: a row per scenario and policy, the user's
policy paired with each controller by episode seed."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from museum_lab.jobs import tree
from museum_lab.report import commands, evaluate

pytestmark = pytest.mark.xdist_group("env")  # its jobs step museums: one worker compiles that

REPO = Path(__file__).resolve().parents[2]
TINY = ["episodes=2", "steps=200"]
MINE = "examples.my_policy:make"


def test_the_evaluate_experiment_pairs_a_users_policy_with_the_controllers(sweep_in_process, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(REPO))  # `examples` importable, as from the repository's root
    said = sweep_in_process(["+experiment=evaluate", *TINY], tmp_path)
    assert "6 jobs validated" in said
    said = sweep_in_process(["+experiment=evaluate", *TINY, f"policy.impl={MINE}"], tmp_path)
    assert "2 jobs validated" in said  # the command line's policy.impl replaced the sweep's
    assert commands.figures(["--evaluate", "--outputs", str(tmp_path), "--episodes", "2", "--steps", "200"]) == 0

    figures = tree.figures_dir(tmp_path, 2, 200)
    t = pd.read_csv(figures / "evaluate.csv")
    assert list(zip(t["scenario"], t["policy"])) == [
        (s, p) for s in ("tracking", "doors") for p in ("pure", "weighted", "conditional", MINE)]
    assert (t["n_episodes"] == 2).all() and t["P_mean"].notna().all()
    assert t["ss_mean"].isna().iloc[:4].all()  # search steps only where targets come and go

    diffs = pd.read_csv(figures / "evaluate_differences.csv")
    mine = diffs[diffs["difference"].str.startswith(f"P({MINE})")]
    assert sorted(zip(mine["scenario"], mine["difference"])) == sorted(
        (s, f"P({MINE}) − P({b})") for s in ("tracking", "doors") for b in ("pure", "weighted", "conditional"))
    assert (mine["pairing"] == "paired").all() and (mine["n"] == 2).all()
    assert "P(weighted) − P(pure)" in set(diffs["difference"]) and "P(pure) − P(weighted)" not in set(diffs["difference"])
    page = (figures / "evaluate.md").read_text()
    assert f"| tracking | {MINE} |" in page and "8 of 8 sweep jobs complete" in page
    assert evaluate.named("museum_lab.policies:pure") == "pure"
