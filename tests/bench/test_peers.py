"""The environment benchmark's anchors (museum_lab/bench/peers.py): each runs a few steps and returns
a positive finite rate, the VMAS museum keeps its rules, and `available()` reports a peer that does
not import. The anchors need the optional extra `peers` and are skipped without it (as in CI's
default venv); no speed is asserted."""

from __future__ import annotations

import importlib.util
import math
import sys

import pytest

from museum_lab.bench import peers
from museum_lab.config.schema import TargetsConfig, WorldConfig


def test_vmas_anchor_returns_a_rate():
    pytest.importorskip("vmas")
    rate = peers.vmas_steps_per_s(n_envs=4, steps=5)
    assert math.isfinite(rate) and rate > 0


def test_mpe2_anchor_times_live_episodes_only(monkeypatch):
    """A finished parallel env steps as a silent no-op: every timed call must hit a live episode."""
    pytest.importorskip("mpe2")
    from mpe2 import simple_spread_v4

    agents_at_step = []
    real = simple_spread_v4.parallel_env

    def counted(**kwargs):
        env = real(**kwargs)
        step = env.step

        def counting_step(actions):
            agents_at_step.append(len(env.agents))
            return step(actions)

        env.step = counting_step
        return env

    monkeypatch.setattr(simple_spread_v4, "parallel_env", counted)
    rate = peers.mpe2_steps_per_s(steps=30, max_cycles=4)  # 10 episodes with the warm-up
    assert math.isfinite(rate) and rate > 0
    assert agents_at_step == [3] * (peers.WARMUP + 30)


def test_vmas_museum_keeps_its_rules():
    """Reward = targets within the sensor radius of any robot (once however many see it); observation = own pos, vel, targets'
    relative positions; targets walk at the schema's speed, reflected by the walls of the arena."""
    vmas = pytest.importorskip("vmas")
    import torch

    from museum_lab.bench.vmas_museum import Museum

    w, t = WorldConfig(), TargetsConfig()
    env = vmas.make_env(scenario=Museum(), num_envs=16, device="cpu", continuous_actions=True, seed=3)
    env.reset()
    for i, agent in enumerate(env.agents):  # side by side, so that some targets are seen twice
        agent.set_pos(torch.tensor([0.2 * i, 0.0]), batch_index=None)
    rewarded, reflected = 0.0, 0
    targets = torch.stack([lm.state.pos for lm in env.world.landmarks], dim=1)
    for _ in range(200):
        before = targets.clone()
        obs, rews, _, _ = env.step([torch.rand(16, 2) * 2 - 1 for _ in env.agents])
        targets = torch.stack([lm.state.pos for lm in env.world.landmarks], dim=1)
        # each coordinate walks on at its new velocity, or was mirrored at a wall with its velocity reversed
        vel = env.scenario.target_vel * w.dt
        walked = torch.isclose(targets, before + vel, atol=1e-5)
        mirrored = torch.isclose(targets, targets.sign() * w.size - (before - vel), atol=1e-5)
        assert (walked | mirrored).all()
        reflected += int((mirrored & ~walked).sum())
        robots = torch.stack([a.state.pos for a in env.agents], dim=1)
        seen = [sum(any(math.dist(r, x) < w.sensor_range for r in robots[e].tolist()) for x in targets[e].tolist())
                for e in range(16)]
        assert all(r.tolist() == seen for r in rews)
        for agent, o in zip(env.agents, obs):
            own = torch.cat([agent.state.pos, agent.state.vel, (targets - agent.state.pos[:, None]).flatten(1)], 1)
            assert torch.equal(o, own)
        rewarded += sum(seen)
    assert targets.shape == (16, t.count, 2) and robots.shape[1] == w.robots
    assert targets.abs().max() <= w.size / 2
    speeds = env.scenario.target_vel.norm(dim=-1)
    assert torch.allclose(speeds, torch.full_like(speeds, t.speed))
    assert rewarded > 0 and reflected > 0, "no target was seen or none met a wall: the checks were vacuous"


@pytest.mark.parametrize("peer", peers.PEERS)
def test_available_reports_a_peer_that_does_not_import(monkeypatch, peer):
    monkeypatch.setitem(sys.modules, peer, None)  # `import peer` now raises ImportError
    assert peers.available()[peer] is False


def test_available_matches_what_is_installed():
    assert peers.available() == {p: importlib.util.find_spec(p) is not None for p in ("vmas", "mpe2")}


@pytest.mark.parametrize("call, bad", [(lambda: peers.vmas_steps_per_s(0, 5), "n_envs"),
                                       (lambda: peers.vmas_steps_per_s(4, 0), "steps"),
                                       (lambda: peers.mpe2_steps_per_s(10, max_cycles=0), "max_cycles")])
def test_bad_counts_are_refused_before_any_import(monkeypatch, call, bad):
    for peer in peers.PEERS:
        monkeypatch.setitem(sys.modules, peer, None)
    with pytest.raises(ValueError, match=f"{bad} must be an integer >= 1"):
        call()
