"""Plug-in policies: a user's numba function named in YAML replaces a kernel rule; one that does not
fit its rule is refused before anything runs, one that fails while running stops its job."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from museum_lab.config import plugins as plugin_specs, schema
from museum_lab.engine import plugins
from museum_lab.jobs import records
from museum_lab.model import params, reference
from museum_lab.config.validate import ConfigError, validate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(autouse=True)
def examples_importable(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))


def config(**changes) -> schema.MuseumConfig:
    c = schema.MuseumConfig(steps=3000, episodes=1, progress=False)
    c.world.robots, c.world.sensor_range = 4, 0.8
    c.targets.kind, c.targets.count, c.targets.preference = schema.TargetKind.doors, 8, 0.4
    c.targets.absence_mean = 100.0
    c.search_policy.memory = schema.Memory.local
    for key, value in changes.items():
        group, field = key.split("__")
        setattr(getattr(c, group), field, value)
    return c


@pytest.mark.parametrize("spec, message", [
    ("custom_rules:no_such_rule", "cannot load plug-in"),
    ("no_such_module:rule", "cannot load plug-in"),
    ("custom_rules", "module:function"),
])
def test_bad_plugin_is_rejected_naming_the_key(spec, message):
    with pytest.raises(ConfigError, match=rf"tracker.impl: .*{message}"):
        validate(config(tracker__impl=spec))


# A user's module: rules that do not fit theirs, and one weight rule that misbehaves as
# tracker.reduction_ratio (its `ratio`) says, so that every failure at run time is one compiled variant.
RULES = textwrap.dedent("""
    import math

    def three_args(d, dmin, n_sensing):
        return 1.0

    def no_compile(d, dmin, n_sensing, rule, ratio):
        return d.no_such_attribute

    def pair(d, dmin, n_sensing, rule, ratio):
        return d, dmin

    def never_returns(d, dmin, n_sensing, rule, ratio):
        raise ValueError("always")

    def misbehaving(d, dmin, n_sensing, rule, ratio):
        if ratio == 0.25:
            return math.nan
        if ratio == 0.75:
            return -math.inf
        if ratio == 0.5:
            raise ValueError("no weight for you")
        while ratio == 0.125:  # forever
            d += 1.0
        return 1.0

    def score(f1, f2, tau):
        return f1 * f2 / tau
""")


@pytest.fixture(scope="module")
def rules_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("user_rules")
    (folder / "user_rules.py").write_text(RULES)
    return folder


@pytest.fixture
def user_rules(rules_dir, monkeypatch) -> Path:
    """`user_rules` importable here and by the CLIs a test starts."""
    monkeypatch.syspath_prepend(str(rules_dir))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(rules_dir), os.environ.get("PYTHONPATH")])))
    return rules_dir


@pytest.mark.parametrize("fn, problem", [
    ("three_args", "Signature mismatch: 5 argument types given, but function takes 3 arguments"),
    ("no_compile", "Unknown attribute 'no_such_attribute' of type float64 (user_rules.py, line 8)"),
    ("pair", "returns UniTuple(float64 x 2), not a float64 (user_rules.py, line 11)"),
    ("never_returns", "returns none, not a float64"),
])
def test_a_plugin_that_does_not_fit_its_rule_is_refused_naming_it_and_the_problem(user_rules, fn, problem):
    with pytest.raises(ConfigError) as refused:
        validate(config(tracker__impl=f"user_rules:{fn}"))
    assert str(refused.value) == (f"tracker.impl: plug-in 'user_rules:{fn}' does not compile as weight(d: float64, "
                                  "dmin: float64, n_sensing: int64, rule: int64, ratio: float64) -> float64: "
                                  f"{problem}")


def test_on_the_cli_a_plugin_of_the_wrong_types_is_one_line_exit_2_and_nothing_written(finish_cli, start_cli,
                                                                                        tmp_path, user_rules):
    runs = {tuple(mode): start_cli([*mode, "search_policy=local", "search_policy.impl=user_rules:misbehaving",
                             "episodes=1", "steps=10"], tmp_path / "out" / (mode[0] if mode else "run"))
            for mode in ([], ["-m"])}
    for mode, proc in runs.items():
        done = finish_cli(proc)
        assert done.returncode == 2 and len(done.stderr.splitlines()) == 1, done.stderr
        assert done.stderr.startswith(  # a sweep's adds the job's overrides
            "museum_lab: invalid config: search_policy.impl: plug-in 'user_rules:misbehaving' does not compile as "
            "local_score(f1: float64, f2: float64, tau: float64) -> float64: Signature mismatch: 3 argument types "
            "given, but function takes 5 arguments"), done.stderr
        assert list((tmp_path / "out" / (mode[0] if mode else "run")).iterdir()) == []


def test_a_plugin_raising_or_returning_nan_in_a_single_run_is_one_line_naming_it_and_the_episode(
        finish_cli, start_cli, tmp_path, user_rules):
    """The job is not written (a nan weight used to give a complete job, its numbers quietly off).
    Of two plug-ins from one module, the one raising is named."""
    out = tmp_path / "out"
    runs = {ratio: start_cli([f"name=r{ratio}", "tracker.impl=user_rules:misbehaving",
                              f"tracker.reduction_ratio={ratio}", "search_policy=local",
                              "search_policy.impl=user_rules:score", "episodes=2", "episode_offset=3", "steps=300"], out)
            for ratio in ("0.5", "0.25")}
    for ratio, problem in (("0.5", "raised ValueError: no weight for you (user_rules.py, line 22)"),
                           ("0.25", "returned nan")):
        done = finish_cli(runs[ratio])
        assert done.returncode == 1 and done.stderr.splitlines() == [
            f"museum_lab: episode 3: plug-in tracker.impl=user_rules:misbehaving {problem}; the job was not written"
        ], done.stderr
        (job,) = (out / f"r{ratio}").iterdir()
        assert not records.has_results(job)


@pytest.mark.slow
def test_on_the_pool_a_plugin_returning_nan_or_inf_fails_its_own_job_saying_so(finish_cli, start_cli, tmp_path,
                                                                               user_rules):
    out = tmp_path / "out"
    done = finish_cli(start_cli(["-m", "name=nonfinite", "tracker.impl=user_rules:misbehaving",
                                 "tracker.reduction_ratio=0.25,0.75,0.9", "episodes=2", "steps=300"], out))
    assert done.returncode == 1, done.stderr
    for ratio, value in (("0.25", "nan"), ("0.75", "inf or -inf")):
        (job,) = out.glob(f"nonfinite/*reduction_ratio={ratio}*")
        assert (f"[nonfinite] {job.name}: failed: PluginError: episode 0: plug-in tracker.impl=user_rules:misbehaving "
                f"returned {value}") in done.stderr.splitlines(), done.stderr
        assert not records.check(job).complete and not records.has_results(job)
    (fine,) = out.glob("nonfinite/*reduction_ratio=0.9*")
    assert records.check(fine).complete and "1 computed, 0 skipped, 2 incomplete" in done.stdout


def test_the_waiting_thread_takes_ctrl_c_while_a_plugin_episode_runs(monkeypatch):
    """A compiled loop that releases the GIL and never returns to the interpreter (as the variant's
    episode): Ctrl-C interrupts its caller while it still runs. Run in the caller, the interrupt
    would wait for the loop's end."""
    import numba

    @numba.njit(nogil=True)
    def spin(n):  # a second or two
        x = 0.0
        for i in range(n):
            x = (x + i) % 7.0
        return x

    monkeypatch.setattr(plugins, "variant", lambda *how: spin)
    spin(1)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own, as in a terminal
    threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
    try:
        with pytest.raises(KeyboardInterrupt):
            plugins.run(("", ""), (), "spin", (100_000_000,))
        assert any(t.name == "plug-in episode" and t.is_alive() for t in threading.enumerate())
    finally:
        signal.signal(signal.SIGINT, before)


@pytest.mark.slow
def test_ctrl_c_stops_a_single_run_whose_plugin_never_returns(start_cli, finish_cli, tmp_path, user_rules):
    out = tmp_path / "out"
    proc = start_cli(["name=loops", "tracker.impl=user_rules:misbehaving", "tracker.reduction_ratio=0.125",
                      "episodes=1", "steps=300"], out, start_new_session=True,
                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(30)  # compiled (a plug-in's variant: ~10 s) and in the loop
    assert proc.poll() is None
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C on a terminal
    done = finish_cli(proc)
    assert done.returncode == 130 and time.monotonic() - t0 < 10, done.stderr
    assert done.stderr.splitlines() == ["museum_lab: interrupted; complete jobs are kept, the same command resumes "
                                        "the rest"], done.stderr


def test_score_plugin_needs_local_memory():
    with pytest.raises(ConfigError, match="search_policy.impl: .*memory=local"):
        validate(config(search_policy__impl="custom_rules:recency_score", search_policy__memory=schema.Memory.shared))


def test_plugins_from_yaml_and_the_cli_run_compiled_as_the_reference_each_changing_the_robots(tmp_path):
    """A tracker plug-in named by a YAML option on the search path and a search plug-in given as an
    override: the CLI's job runs both compiled and records them, its stored episode is the
    reference's with both bit for bit, and each plug-in changes the robots (the reference without
    it differs), the targets not. One process compiles the variant: a plug-in variant is never
    cached, so each process running one compiles it (~10 s)."""
    conf = tmp_path / "conf" / "tracker"
    conf.mkdir(parents=True)
    (conf / "proportional.yaml").write_text(
        "defaults:\n  - conditional\nname: proportional\nimpl: custom_rules:proportional_weight\n")
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "out"), PYTHONPATH=str(EXAMPLES))
    # config()'s world: doors, memory search and tracking both at work
    out = subprocess.run([sys.executable, "-m", "museum_lab", "name=plugins", "world=search", "targets=doors",
                          "targets.preference=0.4", "targets.absence_mean=100", "search_policy=local",
                          "search_policy.impl=custom_rules:recency_score", "tracker=proportional", "episodes=1",
                          "steps=3000", "metrics.trajectory_every=1", f"hydra.searchpath=[file://{tmp_path / 'conf'}]"],
                         env=env, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    (job,) = (tmp_path / "out" / "plugins").iterdir()
    assert (job / "metrics.json").exists()
    stored_config = (job / ".hydra" / "config.yaml").read_text()
    assert "impl: custom_rules:proportional_weight" in stored_config and "impl: custom_rules:recency_score" in stored_config

    done = records.check(job).job
    c = done.config
    assert (c.tracker.impl, c.search_policy.impl) == ("custom_rules:proportional_weight", "custom_rules:recency_score")
    # The episodes ran in a thread of their own (Ctrl-C), their CPU time counted still: the
    # variant's compile there alone takes seconds.
    assert 1.0 <= done.record["provenance"]["cpu_s"] <= 1.1 * done.record["provenance"]["wall_s"]
    seed = params.episode_seed(c.seed, 0)

    def reference_without(*hooks):
        d = copy.deepcopy(c)
        for group in hooks:
            getattr(d, group).impl = None
        return reference.run_episode(params.pack(d), seed)

    both = reference_without()
    with np.load(job / "arrays.npz", allow_pickle=False) as stored:
        for i, name in ((1, "visits"), (2, "memory"), (3, "traj_robots"), (4, "traj_targets")):
            a = stored[name][0] if i < 3 else stored[name]
            assert a.shape == both[i].shape and np.array_equal(a, both[i], equal_nan=True), name
    for hook in ("tracker", "search_policy"):
        without = reference_without(hook)
        assert not np.array_equal(without[3], both[3]), f"the {hook} plug-in made no difference to the robots"
        assert np.array_equal(without[4], both[4]), "targets must not depend on the robots' rules"
