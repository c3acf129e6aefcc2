"""examples/learned_policy.py: the committed weights load and drive the robots within the action
space, the policy space holds the paper's weighted field exactly, and training is reproducible."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest

from museum_lab.config.validate import to_schema
from museum_lab.engine import kernel, observe, vector
from museum_lab.model import params

pytestmark = pytest.mark.xdist_group("env")  # one worker compiles the environments' step


@pytest.fixture
def lp(monkeypatch):
    """The example imported as `policy.impl=examples.learned_policy:make` names it (from the repository root)."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[2]))
    return importlib.import_module("examples.learned_policy")

TINY = ("+experiment=tracking_algorithms", "steps=100")
FIG1A = np.array([-1.0, 0.0, 0.5, 1.0, 1.0, 1.0])  # Fig. 1a at the knots 0, 0.1, ..., 0.5 m


def spec_of(compose_cfg, *overrides):
    return vector.policy_spec(to_schema(compose_cfg(*TINY, *overrides)))


def test_the_committed_weights_drive_every_robot_within_the_action_space(compose_cfg, lp):
    spec = spec_of(compose_cfg, "env.action_limit=0.5")
    assert lp.load_weights()["weights"].shape == (len(lp.FEATURES),)
    seen, policy = [], lp.make(spec)

    def act(obs):
        seen.append(policy(obs))
        return seen[-1]

    vector.run_policy(spec, lp.seeds(5, 2), act)  # which checks every action too
    a = np.stack(seen)
    assert a.shape == (100, 2, 3, 2) and np.isfinite(a).all() and np.abs(a).max() <= 0.5
    assert (np.abs(a) == 0.5).any(), "the limit never bit: the test would pass without the clip"


def test_a_target_pulls_by_its_sharing_case_profile(lp):
    """Three targets on knots, one per sharing case, another robot 0.25 m along +y, the goal along
    +y: each target pulls by its case's profile (the nearest also by `first`), the robot term
    pushes along -y, the goal pulls by goal_track (0), not goal_search, as targets are sensed."""
    T = observe.TARGET
    lay = observe.Layout(max_targets=4, max_robots=1, memory=0, cells=0)
    obs = np.zeros((1, 1, lay.size))
    obs[0, 0, observe.SELF.GOAL_DY] = 3.0
    rows = lay.target_rows(obs)[0, 0]
    slots = [T.PRESENT, T.DX, T.DY, T.D, T.SENSING, T.DMIN]
    rows[0, slots] = 1.0, 0.2, 0.0, 0.2, 1.0, 0.2  # alone, knot 2, +x
    rows[1, slots] = 1.0, -0.3, 0.0, 0.3, 2.0, 0.1  # another robot nearer, knot 3, -x
    rows[2, slots] = 1.0, 0.0, 0.4, 0.4, 2.0, 0.4  # shared, this robot the nearest, knot 4, +y
    r = lay.robot_rows(obs)[0, 0, 0]
    r[[observe.ROBOT.PRESENT, observe.ROBOT.DY, observe.ROBOT.D]] = 1.0, 0.25, 0.25
    weights = {"alone_2": 1.0, "first_2": 0.5, "farther_3": 0.25, "nearest_4": 0.5, "robots": 2.0}
    unmet = ("nearest_2", "farther_2", "alone_3", "nearest_3", "first_3", "alone_4", "farther_4", "goal_search")
    w = np.array([weights.get(f, 7.0 if f in unmet else 0.0) for f in lp.FEATURES])
    assert np.allclose(lp.drive(obs, lay, 0.5, w[None]), [[[1.5 - 0.25, 0.5 - 1.0]]])


def test_the_weighted_field_is_a_point_of_the_policy_space(compose_cfg, lp):
    """Eq. 2 with Fig. 1a's profile (docstring): the same episodes as the engine's weighted tracker."""
    w = np.concatenate([FIG1A, FIG1A, 0.1 * FIG1A, np.zeros(6), [1.0, 0.0, 0.0]])
    spec = spec_of(compose_cfg, "tracker=weighted", "steps=300")
    seeds = lp.seeds(5, 2)
    got = lp.scores(spec, w[None], seeds, threads=1)[0]
    p = params.pack(spec.config)
    assert got == np.mean([kernel.run_episode(p, s)[0][params.M.P] for s in seeds])


def test_one_cem_iteration_is_reproducible(compose_cfg, lp):
    spec = spec_of(compose_cfg)
    a, b, c = (lp.cem(spec, iterations=1, population=4, museums=2, seed=s) for s in (1000, 1000, 1001))
    assert a.shape == (len(lp.FEATURES),) and np.isfinite(a).all()
    assert np.array_equal(a, b) and not np.array_equal(a, c)
