"""A result always comes from the code that claims it: a job's identity is its config and the
code that computed it (jobs/identity.py). An edit to a rule, to jobs/run.py or to a plug-in makes
a rerun recompute, saying what changed; `reuse=any` keeps the old result; episodes kept by other
code are never taken up; the record names the code; the figures' pages say when jobs were
computed by other code."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from museum_lab.config import compose
from museum_lab.jobs import identity, records, run
from museum_lab.report import aggregate, select

REPO = Path(__file__).resolve().parents[2]
ARGS = ["name=code", "episodes=2", "steps=300", "world.sensor_range=2.0"]
JOB = "episodes=2,steps=300,world.sensor_range=2.0"
WEIGHT = "def weight(d: float, dmin: float, n_sensing: int, rule: int, ratio: float) -> float:"


@pytest.fixture
def copy(tmp_path):
    """A copy of the package and conf/ a test may edit, run as plain Python (NUMBA_DISABLE_JIT:
    the numbers are the compiled kernel's, tests/engine checks that; no compile of the copy)."""
    repo = tmp_path / "repo"
    shutil.copytree(REPO / "museum_lab", repo / "museum_lab",
                    ignore=shutil.ignore_patterns(".numba_cache", "__pycache__"))
    shutil.copytree(REPO / "conf", repo / "conf")
    return repo


def cli(repo: Path, out: Path, *args: str, pythonpath: str = "", jit: bool = False) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(repo), pythonpath) if p),
               MUSEUM_LAB_OUTPUTS=str(out), **({} if jit else {"NUMBA_DISABLE_JIT": "1"}))
    done = subprocess.run([sys.executable, "-m", "museum_lab", *ARGS, *args], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done


def written(job_dir: Path, c, ran=None) -> None:
    """A complete job of `c` in `job_dir`, as a sweep writes it, with the episodes of `ran` (default `c`)."""
    res = run.run(c if ran is None else ran, progress=False)
    records.write_job(job_dir, c, res.episodes, res.summary, res.arrays, res.wall_s)
    (job_dir / ".hydra").mkdir()
    (job_dir / ".hydra" / "config.yaml").write_text(json.dumps(records.config_dict(c)))  # JSON is YAML


def edit(path: Path, anchor: str, new: str) -> None:
    text = path.read_text()
    assert text.count(anchor) == 1, anchor
    path.write_text(text.replace(anchor, new))


def test_a_rule_edit_recomputes_saying_what_changed_and_reuse_any_keeps_the_old_result(copy, tmp_path):
    out = tmp_path / "outputs"
    job = out / "code" / JOB
    cli(copy, out)
    before = (job / "episodes.csv").read_text()
    assert "complete, skipped" in cli(copy, out).stdout

    # Eq. 2's weight of a robot sharing a target with a nearer one: halved again
    edit(copy / "museum_lab" / "model" / "rules.py", WEIGHT, WEIGHT + "\n    ratio = ratio * 0.5")
    kept = cli(copy, out, "reuse=any")
    assert "complete, skipped" in kept.stdout and (job / "episodes.csv").read_text() == before

    again = cli(copy, out)
    assert "computed by other code (model/rules.py changed), recomputing" in again.stdout, again.stdout
    assert (job / "episodes.csv").read_text() != before
    assert "complete, skipped" in cli(copy, out).stdout


def test_an_edit_of_the_code_that_assembles_the_tables_recomputes(copy, tmp_path):
    out = tmp_path / "outputs"
    cli(copy, out)
    edit(copy / "museum_lab" / "jobs" / "run.py", "LONG_JOB_S = 60.0", "LONG_JOB_S = 60.0  # edited")
    assert "computed by other code (jobs/run.py changed), recomputing" in cli(copy, out).stdout


PLUG_IN = textwrap.dedent("""
    def weight(d, dmin, n_sensing, rule, ratio):
        return 1.0 if n_sensing < 2 or d <= dmin else 0.5
""")


def test_a_plug_in_edit_makes_its_jobs_other_code(tmp_path, monkeypatch):
    rule = tmp_path / "my_rules.py"
    rule.write_text(PLUG_IN)
    monkeypatch.syspath_prepend(str(tmp_path))
    c = compose.load([*ARGS, "tracker.impl=my_rules:weight"])
    # The numbers of the config without the plug-in: what is checked is the record's code, and
    # running the plug-in would compile its kernel variant here (the CLI test below does, slow).
    written(tmp_path / "job", c, ran=compose.load(ARGS))
    assert records.check(tmp_path / "job", c).complete
    edit(rule, "else 0.5", "else 0.25")
    identity._plugin.cache_clear()  # a process reads a plug-in once; this test edits it in between
    status = records.check(tmp_path / "job", c)
    assert status.other_code and status.reason == "computed by other code (plug-in my_rules:weight changed)"


@pytest.mark.slow  # compiles the plug-in's kernel in each of three processes
def test_a_plug_in_edit_recomputes_on_the_cli(tmp_path):
    out, plugins = tmp_path / "outputs", tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "my_rules.py").write_text(PLUG_IN)
    args = ("tracker.impl=my_rules:weight",)
    cli(REPO, out, *args, pythonpath=str(plugins), jit=True)
    assert "complete, skipped" in cli(REPO, out, *args, pythonpath=str(plugins), jit=True).stdout
    edit(plugins / "my_rules.py", "else 0.5", "else 0.25")
    again = cli(REPO, out, *args, pythonpath=str(plugins), jit=True)
    assert "computed by other code (plug-in my_rules:weight changed), recomputing" in again.stdout, again.stdout


def test_episodes_kept_by_other_code_are_discarded_not_taken_up(tmp_path, monkeypatch):
    c = compose.load(ARGS)
    own = tmp_path / f".episodes-{records.job_key(c)}"
    own.mkdir()
    monkeypatch.setattr(identity, "_package", lambda: {"model/rules.py": "another"})
    assert records.job_key(c) != own.name.removeprefix(".episodes-")
    kept = run.keeping(c, tmp_path, say=False)
    assert not kept.take_up and not own.exists()


def test_the_record_names_the_code_the_commit_and_whether_the_tree_was_dirty(tmp_path):
    c = compose.load(ARGS)
    written(tmp_path, c)
    provenance = json.loads((tmp_path / records.SUMMARY_FILE).read_text())["provenance"]
    assert provenance["code"]["fingerprint"] == identity.fingerprint(c)
    assert {"model/rules.py", "engine/kernel.py", "config/schema.py", "jobs/run.py"} <= set(provenance["code"]["files"])
    assert set(provenance["code"]["versions"]) == {"numpy", "numba", "llvmlite"}
    assert "git_commit" in provenance and provenance["git_dirty"] in (True, False, None)
    assert records.check(tmp_path, c).complete

    record = json.loads((tmp_path / records.SUMMARY_FILE).read_text())
    record["provenance"]["code"]["files"]["model/motion.py"] = "0" * 16
    record["provenance"]["code"]["fingerprint"] = "0" * 16
    (tmp_path / records.SUMMARY_FILE).write_text(json.dumps(record))
    status = records.check(tmp_path, c)
    assert not status.complete and status.other_code and "model/motion.py changed" in status.reason
    assert records.check(tmp_path).complete  # a reader takes it, and says which code computed it


def test_the_pages_say_when_jobs_were_computed_by_other_code(tmp_path):
    for seed, name in enumerate(("a", "b")):
        written(tmp_path / "exp" / name, compose.load([*ARGS, f"seed={seed}"]))
    summary = tmp_path / "exp" / "b" / records.SUMMARY_FILE
    record = json.loads(summary.read_text())
    record["provenance"]["code"]["fingerprint"] = "0" * 16
    summary.write_text(json.dumps(record))

    jobs = aggregate.collect(tmp_path).jobs
    assert list(jobs["job_dir"]) == ["exp/a", "exp/b"] and list(jobs["code_current"]) == [True, False]
    sel = select.Selection("exp", 2, 300, False, dict(zip(jobs["config_hash"], "ab")), jobs, None)
    assert "**1 of 2 computed by other code**" in sel.source() and "`exp/b`" in sel.source()
    current = select.Selection("exp", 2, 300, False, {jobs["config_hash"][0]: "a"}, jobs.iloc[:1], None)
    assert current.source().endswith("all computed by this code")


def test_every_module_a_worker_runs_episodes_with_is_in_the_fingerprint_or_decides_no_numbers():
    """A new module the episodes depend on must join identity.NUMBERS (or be named here as one that
    decides no numbers): else editing it would silently reuse old results."""
    # compose and validate make the config: its hash covers what they decide
    decides_nothing = {"__init__.py", "config/__init__.py", "config/compose.py", "config/validate.py", "config/plugins.py",
                       "jobs/__init__.py", "jobs/records.py", "jobs/identity.py", "model/__init__.py"}
    probe = textwrap.dedent("""
        import sys
        from museum_lab.config import compose
        from museum_lab.jobs import run
        c = compose.load(["episodes=1", "steps=20", "search_policy=shared", "targets=doors", "world=search"])
        run.assemble(c, [run.episodes(c, 0, 1)])
        print("\\n".join(m.__file__ for n, m in sys.modules.items() if n.startswith("museum_lab") and m.__file__))
    """)
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, NUMBA_DISABLE_JIT="1"))
    assert done.returncode == 0, done.stderr
    loaded = {str(Path(f).resolve().relative_to(identity.PACKAGE)) for f in done.stdout.split()}
    loaded -= {str(p.relative_to(identity.PACKAGE)) for p in identity.NUMBERS}
    assert loaded - decides_nothing == set()
