"""A policy job (policy.impl set): checked before any episode runs (one line naming policy.impl,
nothing written), run through `engine.vector.run_policy` into the very tables of a kernel job,
whole or in pieces, and recomputed when its policy's file changes."""

from __future__ import annotations

import sys
import textwrap

import numpy as np
import pytest

from museum_lab.config import compose
from museum_lab.config.plugins import PluginError
from museum_lab.config.validate import ConfigError
from museum_lab.jobs import identity, records, run

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step

SMALL = ["episodes=3", "steps=300", "world.sensor_range=1.0", "progress=false"]

MINE = textwrap.dedent("""
    import numpy as np

    def make(spec):
        return lambda obs: np.full(obs.shape[:2] + (2,), 0.5)

    def raising(spec):
        raise RuntimeError("no such robot")

    def not_act(spec):
        return 3

    def flat(spec):
        return lambda obs: np.zeros(obs.shape[:2])

    def beyond(spec):
        return lambda obs: np.full(obs.shape[:2] + (2,), 2.0 * spec.action_limit)

    def late(spec):
        calls = []
        def act(obs):
            calls.append(1)
            if len(calls) > 5:
                raise ValueError("step six")
            return np.zeros(obs.shape[:2] + (2,))
        return act
""")


@pytest.fixture
def mine(tmp_path, monkeypatch):
    """`my_policies`, a user's module of policies, importable."""
    (tmp_path / "my_policies.py").write_text(MINE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_policies", raising=False)  # another test's copy
    identity._plugin.cache_clear()
    return tmp_path / "my_policies.py"


# id -> (overrides, what the one-line message says after the key)
STATIC = {
    "no colon": (["policy.impl=my_policies"], "policy.impl: cannot load policy 'my_policies'"),
    "no module": (["policy.impl=no_such_module:make"], "policy.impl: cannot load policy 'no_such_module:make'"),
    "no factory": (["policy.impl=my_policies:nothing"], "policy.impl: cannot load policy 'my_policies:nothing'"),
    "not callable": (["policy.impl=numpy:pi"], "policy.impl: policy 'numpy:pi' is not callable"),
    "trajectory": (["policy=pure", "metrics=trajectory"], "metrics.trajectory_every: must be 0 with a policy"),
    "plug-in": (["policy=pure", "tracker.impl=my_policies:make"],
                "policy.impl: a policy drives the robots instead of the rules"),
}
PROBE = {
    "factory raises": ("raising", "policy.impl: my_policies:raising: its factory raised RuntimeError: no such robot"),
    "no act": ("not_act", "policy.impl: my_policies:not_act: its factory returned int, not act(observations)"),
    "wrong shape": ("flat", "act on a probe observation (zeros of shape (1, 3, 78)): ActionError: actions have "
                            "shape (1, 3), expected (1, 3, 2)"),
    "beyond the limit": ("beyond", "robot_0: action [18.0, 18.0] is not in Box(-9, 9, (2,))"),
}


@pytest.mark.parametrize("case", list(STATIC))
def test_a_policy_config_that_cannot_be_built_is_refused_naming_the_key(case, mine):
    overrides, said = STATIC[case]
    with pytest.raises(ConfigError) as e:
        compose.load(overrides)
    assert str(e.value).startswith(said) and "\n" not in str(e.value), str(e.value)


@pytest.mark.parametrize("case", list(PROBE))
def test_a_policy_is_probed_before_any_episode_runs(case, mine):
    factory, said = PROBE[case]
    c = compose.load([f"policy.impl=my_policies:{factory}", *SMALL])
    for check in (run.checked, run.run):
        with pytest.raises(ConfigError) as e:
            check(c)
        assert said in str(e.value) and str(e.value).startswith("policy.impl: "), str(e.value)
    assert run.checked(compose.load(["policy.impl=my_policies:make"])).policy.impl == "my_policies:make"


def test_a_policy_failing_while_episodes_run_names_itself_and_the_episodes(mine):
    with pytest.raises(PluginError, match=r"^episodes 0-2: policy my_policies:late: ValueError: step six$"):
        run.run(compose.load(["policy.impl=my_policies:late", *SMALL]))


@pytest.mark.parametrize("world", [[], ["world=search", "targets=doors", "search_policy=shared"]],
                         ids=["tracking", "doors,shared"])
def test_a_policy_job_writes_the_tables_of_the_rules_job_whole_or_in_pieces(world, tmp_path):
    rules = run.run(compose.load([*world, *SMALL, "tracker=pure"]))
    c = compose.load([*world, *SMALL, "policy=pure"])
    whole = run.assemble(c, [run.piece(c, 0, 3, tmp_path)])
    pieces = run.assemble(c, [run.piece(c, first, n, tmp_path) for first, n in ((2, 1), (0, 2))])
    for res in (run.run(c), whole, pieces):
        assert res.episodes.to_csv(index=False) == rules.episodes.to_csv(index=False)
        assert sorted(res.arrays) == sorted(rules.arrays) == ["memory", "visits"]
        for k, a in rules.arrays.items():
            assert res.arrays[k].dtype == a.dtype and np.array_equal(res.arrays[k], a), k
        assert res.summary == rules.summary
    assert list(tmp_path.iterdir()) == []  # a policy batch keeps no episodes


def test_an_edit_of_a_policy_makes_its_jobs_other_code(mine, tmp_path):
    c = compose.load(["policy.impl=my_policies:make", *SMALL])
    res = run.run(c)
    records.write_job(tmp_path, c, res.episodes, res.summary, res.arrays, res.wall_s)
    assert records.check(tmp_path, c).complete
    assert identity.code(c)["files"]["policy my_policies:make"] == identity.code(compose.load(SMALL + [
        "policy.impl=my_policies:raising"]))["files"]["policy my_policies:raising"]  # the module's file
    mine.write_text(MINE.replace("0.5", "0.25"))
    identity._plugin.cache_clear()  # a process reads a module once; this test edits it in between
    status = records.check(tmp_path, c)
    assert status.other_code and status.reason == "computed by other code (policy my_policies:make changed)"


def test_the_command_line_refuses_a_bad_policy_in_one_line_writing_nothing(start_cli, finish_cli, tmp_path):
    """numpy.zeros is no factory: called with a spec it raises. A single run and a sweep with one
    such job, both started at once."""
    args = {"single": ["policy.impl=numpy:zeros", "episodes=1", "steps=10"],
            "sweep": ["-m", "policy.impl=museum_lab.policies:pure,numpy:zeros", "episodes=1", "steps=10"]}
    started = {k: start_cli(a, tmp_path / k) for k, a in args.items()}
    for k, proc in started.items():
        done = finish_cli(proc)
        assert done.returncode == 2, done.stdout + done.stderr
        assert "policy.impl: numpy:zeros: its factory raised TypeError" in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr, done.stderr
        assert list((tmp_path / k).iterdir()) == []
    assert "[sweep job:" in done.stderr


def test_a_policy_batch_is_sized_as_every_episodes_state_at_once():
    huge = ["world.robots=1000", "targets.count=10000", "episodes=40"]
    compose.load(huge)  # one episode's state at a time: within max_memory_gb
    with pytest.raises(ConfigError, match=r"^max_memory_gb: .*\(policy batch \(episodes x "):
        compose.load([*huge, "policy=pure"])
