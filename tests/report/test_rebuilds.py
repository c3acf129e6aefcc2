"""What is made from outputs/ (the figures, the robustness map) takes a sweep's jobs from its
remembered plan and is rebuilt only when something it is made from changed."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from museum_lab.config import compose
from museum_lab.jobs import records, tree


def test_the_figures_take_a_sweeps_jobs_from_its_remembered_plan_while_it_holds(tmp_path, monkeypatch, InlineExecutor):
    import shutil

    from museum_lab import app
    from museum_lab.jobs import batch, plans
    from museum_lab.report import aggregate, select

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    experiment, quick = "tracking_goodrange", ["episodes=2", "steps=300"]
    assert app.sweeps_main([f"+experiment={experiment}", *quick]) == 0
    composed = select.expected_jobs(experiment, 2, 300)  # no outputs root: no plan to read
    agg = aggregate.collect(tmp_path)

    def refused(*args, **kwargs):
        raise AssertionError("composed")

    real = compose.multirun_config
    monkeypatch.setattr(compose, "multirun_config", refused)
    sel = select.select(agg, experiment, 2, 300)
    assert list(sel.expected.items()) == list(composed.items()) and len(sel.jobs) == len(composed) == 5
    with pytest.raises(AssertionError, match="composed"):
        select.select(agg, experiment, 3, 300)  # another scale: another sweep, never remembered
    # The plain command's plan serves only a selection at the scale all its jobs ran at.
    plan = plans.recall([f"+experiment={experiment}", *quick], str(tmp_path))
    shutil.rmtree(tmp_path / plans.PLANS_DIR)
    plans.remember([f"+experiment={experiment}"], str(tmp_path), plan)
    assert select.select(agg, experiment, 2, 300).expected == composed
    with pytest.raises(AssertionError, match="composed"):
        select.select(agg, experiment)  # the experiment file's own scale: the plan's jobs ran at another
    # A changed conf/ (or source) is another composition: the plan no longer holds.
    conf = tmp_path / "conf"
    shutil.copytree(compose.CONF_DIR, conf)
    monkeypatch.setattr(tree, "CONF_DIR", str(conf))
    plans.remember([f"+experiment={experiment}"], str(tmp_path), plan)  # as planned from the copy
    assert select.select(agg, experiment, 2, 300).expected == composed
    (conf / "tracker" / "conditional.yaml").write_text((conf / "tracker" / "conditional.yaml").read_text() + "\n")
    with pytest.raises(AssertionError, match="composed"):
        select.select(agg, experiment, 2, 300)
    monkeypatch.setattr(compose, "multirun_config", real)
    assert select.select(agg, experiment, 2, 300).expected == composed


@pytest.mark.parametrize("maker, options, own", [("figures", ["--no-pictures"], "fig5.png"),
                                                  ("robustness", [], "robustness.csv")])
def test_what_is_made_from_the_outputs_is_rebuilt_only_when_something_it_is_made_from_changed(
        tmp_path, monkeypatch, capsys, maker, options, own, InlineExecutor):
    import importlib

    from museum_lab import app
    from museum_lab.jobs import batch
    from museum_lab.report import commands

    report = importlib.import_module(f"museum_lab.report.{maker}")
    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    assert app.sweeps_main(["+experiment=tracking_goodrange", "episodes=2", "steps=300"]) == 0
    built = []
    real = report.build
    monkeypatch.setattr(report, "build", lambda *a, **k: built.append(a) or real(*a, **k))
    args = ["--outputs", str(tmp_path), "--episodes", "2", "--steps", "300", *options]

    def rebuilt() -> bool:
        before = len(built)
        assert getattr(commands, maker)(args) == 0
        return len(built) > before

    assert rebuilt()
    assert not rebuilt() and "up to date" in capsys.readouterr().out
    # ... said by the command line before it imports what builds (1.5-3 s of a 2-3 s run)
    said = subprocess.run([sys.executable, "-c", f"import sys; from museum_lab.report import commands; "
                           f"commands.{maker}({args!r}); print(sorted({{'pandas', 'matplotlib', 'scipy'}} & set(sys.modules)))"],
                          capture_output=True, text=True, timeout=120, check=True).stdout
    assert "up to date" in said and said.splitlines()[-1] == "[]"
    job = next(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    summary = job / records.SUMMARY_FILE
    os.utime(summary, ns=(summary.stat().st_atime_ns, summary.stat().st_mtime_ns + 1))  # a result replaced
    assert rebuilt() and not rebuilt()
    (tree.figures_dir(tmp_path, 2, 300) / own).unlink()  # what was built is gone
    assert rebuilt() and not rebuilt()
    (tree.figures_dir(tmp_path, 2, 300) / "claims.md").write_text("rewritten by another build")  # both write it
    assert rebuilt() and not rebuilt()
    args += ["--equivalence-margin", "0.1"]  # another margin: other verdicts, stated in claims.md
    assert rebuilt() and not rebuilt()
    assert "inside the margin ±10 % of the baseline's mean" in (tree.figures_dir(tmp_path, 2, 300) / "claims.md").read_text()
    args[3] = "3"  # other options (--episodes): other figures
    assert rebuilt()


def test_the_figures_and_the_robustness_map_made_in_turn_settle(tmp_path, monkeypatch, capsys, InlineExecutor):
    """Each counts the other's files as inputs and both write claims.md: a file made again the
    same is not replaced, so after one round neither needs making again."""
    from museum_lab import app
    from museum_lab.jobs import batch
    from museum_lab.report import commands

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
    assert app.sweeps_main(["+experiment=tracking_goodrange", "episodes=2", "steps=300"]) == 0
    args = {"figures": ["--no-pictures"], "robustness": []}

    def make(maker: str) -> str:
        capsys.readouterr()
        assert getattr(commands, maker)(["--outputs", str(tmp_path), "--episodes", "2", "--steps", "300",
                                         *args[maker]]) == 0
        return capsys.readouterr().out

    for maker in ("figures", "robustness", "figures"):
        make(maker)
    for maker in ("robustness", "figures", "robustness", "figures"):
        assert "up to date" in make(maker), maker
