"""`python -m museum_lab.bench --env`: the environments' rates and the anchors' in one run. Only
the shape is checked (speed is judged from the benchmark, never in tests)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from museum_lab.bench import env, peers

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step


def test_bench_env_measures_each_size_and_says_which_peers_are_missing(monkeypatch):
    monkeypatch.setattr(peers, "available", lambda: {"vmas": False, "mpe2": False})
    res = env.bench_env(quick=True, sizes=(1, 4))
    assert set(res["vector"]) == {"1", "4"} and set(res["vector"]["4"]) == {"1 thread", f"{res['threads']} threads"}
    rates = [v for row in res["vector"].values() for v in row.values()] + [res["parallel"]]
    assert all(math.isfinite(v) and v > 0 for v in rates)
    assert res["peers"] == {"vmas": peers.NOT_INSTALLED, "mpe2": peers.NOT_INSTALLED}
    assert res["ratio_vs_vmas"] == {} and "ratio_parallel_vs_mpe2" not in res


@pytest.mark.slow  # the whole quick benchmark, the peers included where installed
def test_quick_env_bench_measures_every_size_and_says_which_peers_are_missing():
    done = subprocess.run([sys.executable, "-m", "museum_lab.bench", "--env", "--quick", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    res = json.loads(done.stdout)["env"]
    assert set(res["vector"]) == {str(n) for n in env.SIZES}
    rates = [v for row in res["vector"].values() for v in row.values()] + [res["parallel"]]
    assert all(math.isfinite(v) and v > 0 for v in rates)
    have = peers.available()
    for name in peers.PEERS:
        assert res["peers"][name] is True if have[name] else res["peers"][name] == peers.NOT_INSTALLED
    assert set(res["ratio_vs_vmas"]) == (set(res["vector"]) if have["vmas"] else set())


def test_the_table_names_each_environment_and_the_ratios():
    res = {"machine": {"cpus": 2, "load_avg_start": 0.5, "load_avg_end": 0.7}, "quick": False,
           "env": {"threads": 2, "vector": {"1024": {"1 thread": 2e6, "2 threads": 3e6}},
                   "vmas": {"1024": 5e5}, "parallel": 3e4, "mpe2": 3e3,
                   "peers": {"vmas": True, "mpe2": True}, "ratio_vs_vmas": {"1024": 6.0},
                   "ratio_parallel_vs_mpe2": 10.0}}
    text = env.env_table(res)
    assert "| 1024 | 2,000,000 / 3,000,000 | 6.00x VMAS |" in text
    assert "10.00x MPE2" in text and "not installed" not in text
    res["env"]["peers"]["mpe2"] = peers.NOT_INSTALLED
    assert env.env_table(res).endswith(f"mpe2: {peers.NOT_INSTALLED}")
