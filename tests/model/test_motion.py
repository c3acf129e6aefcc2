"""Robot kinematics and target motion options (the paper's unstated choices, docs/model.md):
the speed law, differential drive's bounded turning, waypoint legs and stop-and-go pauses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from museum_lab.config.schema import Kinematics
from museum_lab.model import motion
from museum_lab.model.params import F, I

NO_OBSTACLES = np.zeros((0, 3))


@pytest.fixture
def robot(make_params):
    """The (ip, fp) lists a robot step reads, for `python -m museum_lab <overrides>`."""
    def packed(*overrides: str):
        p = make_params(*overrides)
        return [int(v) for v in p.ip], [float(v) for v in p.fp]

    return packed


@pytest.mark.parametrize("force, fraction", [((0.3, 0.4), 0.5), ((0.6, 0.8), 1.0), ((3.0, 4.0), 1.0)])
def test_proportional_law_moves_vmax_times_min_one_force_constant_law_vmax(robot, force, fraction):
    for law, expected in (("proportional", fraction), ("constant", 1.0)):
        ip, fp = robot(f"world.speed_law={law}")
        x, y, _ = motion.step_robot(2.5, 2.5, 0.0, *force, ip, fp, NO_OBSTACLES)
        assert math.hypot(x - 2.5, y - 2.5) == pytest.approx(fp[F.VMAX] * expected, abs=1e-15), law
        assert (x - 2.5) * force[1] == pytest.approx((y - 2.5) * force[0], abs=1e-15)  # along F


@pytest.mark.parametrize("angle", [0.5, 1.5, -2.0, 3.0])
def test_differential_drive_turns_at_most_the_turn_limit_per_step(robot, angle):
    ip, fp = robot("world.kinematics=differential", "world.turn_rate_max=1.0")
    limit = fp[F.TURN_MAX]
    assert limit == pytest.approx(1.0 * 0.032)
    fx, fy = math.cos(angle), math.sin(angle)
    x, y, th = motion.step_robot(2.5, 2.5, 0.0, fx, fy, ip, fp, NO_OBSTACLES)
    assert th == pytest.approx(math.copysign(min(abs(angle), limit), angle), abs=1e-15)
    # forward along the new heading, slowed by the angle still between heading and force
    v = fp[F.VMAX] * max(0.0, math.cos(angle - th))
    assert (x, y) == pytest.approx((2.5 + v * math.cos(th), 2.5 + v * math.sin(th)), abs=1e-15)


def test_differential_drive_turns_in_place_towards_a_force_behind_it_then_drives(robot):
    ip, fp = robot("world.kinematics=differential", "world.turn_rate_max=3.0")
    x, y, th = 2.5, 2.5, 0.0
    headings = []
    for _ in range(40):
        x, y, th = motion.step_robot(x, y, th, -1.0, 0.0, ip, fp, NO_OBSTACLES)  # force straight behind
        headings.append(th)
        if abs(abs(th) - math.pi) > math.pi / 2:
            assert (x, y) == (2.5, 2.5), "moved while the force was still behind the heading"
    steps_to_turn = math.ceil(math.pi / fp[F.TURN_MAX])
    assert abs(headings[steps_to_turn - 1]) == pytest.approx(math.pi, abs=1e-12)
    assert np.all(np.abs(np.diff(headings[:steps_to_turn])) <= fp[F.TURN_MAX] + 1e-12)
    assert x < 2.5 - 10 * fp[F.VMAX]  # then drives along F


def test_holonomic_robot_keeps_its_heading_state_untouched(robot):
    ip, fp = robot()
    assert ip[I.KINEMATICS] == Kinematics.holonomic
    assert motion.step_robot(2.5, 2.5, 0.7, 0.0, 1.0, ip, fp, NO_OBSTACLES)[2] == 0.7


def paused_fraction(traj: np.ndarray) -> float:
    moving = np.any(np.diff(traj[:, :, :2], axis=0) != 0.0, axis=2)
    return 1.0 - moving.mean()


@pytest.mark.parametrize("prob, mean", [(1.0, 300), (0.5, 300), (1.0, 50)])
def test_stop_and_go_targets_pause_the_expected_fraction_of_time(make_params, run_kernel, prob, mean):
    """A target pauses at a leg's end with probability p for an exponential time of mean M; legs
    last ceil(Exp(1 / turn rate)) steps, so the paused fraction is p E[pause] / (p E[pause] + E[leg])."""
    steps = 150_000
    p = make_params("targets=stopgo", f"targets.pause_prob={prob}", f"targets.pause_mean={mean}",
                    f"steps={steps}", "metrics.trajectory_every=1")
    leg = 1.0 / p.fp[F.TURN] + 0.5  # E[ceil(Exp)] ~ mean + 1/2
    expected = prob * (mean + 0.5) / (prob * (mean + 0.5) + leg)
    measured = np.mean([paused_fraction(run_kernel(p, seed)["traj_targets"]) for seed in (1, 2)])
    assert measured == pytest.approx(expected, abs=0.04)


def test_waypoint_legs_head_for_points_and_cover_the_arena(make_params, run_kernel):
    p = make_params("targets.legs=waypoint", "steps=60000", "metrics.trajectory_every=1")
    t = run_kernel(p, 3)["traj_targets"]
    v = np.diff(t[:, :, :2], axis=0)
    turns = np.any(np.abs(np.diff(v, axis=0)) > 1e-12, axis=2).sum()
    assert turns > 50  # new legs happen
    speed = np.hypot(v[..., 0], v[..., 1])
    assert np.median(speed) == pytest.approx(p.fp[F.TSPEED], rel=1e-9)  # straight legs at constant speed
    hist, _, _ = np.histogram2d(t[:, :, 0].ravel(), t[:, :, 1].ravel(), bins=5, range=[[0, 5], [0, 5]])
    assert hist.min() > 0  # every fifth of the arena visited
