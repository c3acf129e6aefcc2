"""Fig. 1 force magnitudes (Parker's piecewise-linear shapes) and their directions (paper 2.2):
attraction towards the target, repulsion away from the other robot, walls and obstacles; motion at
v_max * min(1, |F|) along F."""

from __future__ import annotations

import math

import numpy as np
import pytest

from museum_lab.model import params
from museum_lab.model.rules import attraction, repulsion

# paper 3.3 (tracking sensor radius), with the tail read as Parker's taper (edge pull 0)
PAPER_RO = dict(ro1=0.1, ro2=0.3, ro3=0.4, sensor=0.5, edge=0.0)
ODD_RO = dict(ro1=0.2, ro2=0.5, ro3=0.6, sensor=1.0, edge=0.0)  # none of the paper's numbers: no hard-coding
C = 2.5  # arena centre: more than Rr2 from every wall, so walls add nothing


@pytest.mark.parametrize("ro, d, expected", [
    # [0, Ro1]: -1 -> 0 (too close pushes away)
    (PAPER_RO, 0.0, -1.0), (PAPER_RO, 0.05, -0.5), (PAPER_RO, 0.1, 0.0),
    # [Ro1, Ro2]: 0 -> 1
    (PAPER_RO, 0.15, 0.25), (PAPER_RO, 0.2, 0.5), (PAPER_RO, 0.3, 1.0),
    # [Ro2, Ro3]: 1
    (PAPER_RO, 0.35, 1.0), (PAPER_RO, 0.4, 1.0),
    # [Ro3, sensor]: 1 -> 0, and 0 beyond the sensor range
    (PAPER_RO, 0.45, 0.5), (PAPER_RO, 0.475, 0.25), (PAPER_RO, 0.5, 0.0), (PAPER_RO, 0.6, 0.0),
    (PAPER_RO, 7.0, 0.0),
    (ODD_RO, 0.0, -1.0), (ODD_RO, 0.1, -0.5), (ODD_RO, 0.2, 0.0), (ODD_RO, 0.35, 0.5),
    (ODD_RO, 0.5, 1.0), (ODD_RO, 0.55, 1.0), (ODD_RO, 0.6, 1.0), (ODD_RO, 0.8, 0.5),
    (ODD_RO, 1.0, 0.0), (ODD_RO, 1.2, 0.0),
    # search world: same breakpoints, sensor 0.8 m stretches the tail
    (dict(PAPER_RO, sensor=0.8), 0.6, 0.5), (dict(PAPER_RO, sensor=0.8), 0.8, 0.0),
    # the tail held at full strength to the sensor edge (edge pull 1, the default) ...
    (dict(PAPER_RO, edge=1.0), 0.45, 1.0), (dict(PAPER_RO, edge=1.0), 0.5, 1.0),
    (dict(PAPER_RO, edge=1.0), 0.2, 0.5), (dict(PAPER_RO, edge=1.0), 0.5 + 1e-9, 0.0),
    (dict(PAPER_RO, sensor=0.8, edge=1.0), 0.795, 1.0),
    # ... and in between: linear from 1 at Ro3 to the edge pull at the sensor edge
    (dict(PAPER_RO, edge=0.4), 0.45, 0.7), (dict(PAPER_RO, edge=0.4), 0.5, 0.4),
    (dict(ODD_RO, edge=0.5), 0.8, 0.75), (dict(ODD_RO, edge=0.5), 1.0, 0.5),
])
def test_attraction_fig1a_piecewise_linear_values(ro, d, expected):
    assert attraction(d, ro["ro1"], ro["ro2"], ro["ro3"], ro["sensor"], ro["edge"]) == pytest.approx(expected, abs=1e-12)


def test_edge_pull_zero_is_the_taper_bit_for_bit():
    """edge 0 must give Parker's (sensor - d) / (sensor - ro3) exactly: results of the taper
    reading stay comparable with earlier runs."""
    for d in np.linspace(0.4, 0.5, 101):
        assert attraction(d, 0.1, 0.3, 0.4, 0.5, 0.0) == (0.5 - d) / (0.5 - 0.4) or d <= 0.4


@pytest.mark.parametrize("rr1, rr2, d, expected", [
    (0.2, 0.5, 0.0, 1.0), (0.2, 0.5, 0.1, 1.0), (0.2, 0.5, 0.2, 1.0),  # [0, Rr1]: 1
    (0.2, 0.5, 0.275, 0.75), (0.2, 0.5, 0.35, 0.5), (0.2, 0.5, 0.425, 0.25),  # [Rr1, Rr2]: 1 -> 0
    (0.2, 0.5, 0.5, 0.0), (0.2, 0.5, 0.8, 0.0),  # 0 beyond Rr2
    (0.4, 0.6, 0.3, 1.0), (0.4, 0.6, 0.5, 0.5), (0.4, 0.6, 0.6, 0.0),
])
def test_repulsion_fig1b_piecewise_linear_values(rr1, rr2, d, expected):
    assert repulsion(d, rr1, rr2) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("ro", [PAPER_RO, ODD_RO])
def test_attraction_is_continuous_and_shaped_rise_plateau_fall(ro):
    f = lambda d: attraction(d, ro["ro1"], ro["ro2"], ro["ro3"], ro["sensor"], ro["edge"])  # noqa: E731
    for b in (ro["ro1"], ro["ro2"], ro["ro3"], ro["sensor"]):
        assert f(b - 1e-9) == pytest.approx(f(b + 1e-9), abs=1e-7), f"jump at breakpoint {b}"
    rise = [f(d) for d in np.linspace(0.0, ro["ro2"], 50)]
    plateau = [f(d) for d in np.linspace(ro["ro2"], ro["ro3"], 20)]
    fall = [f(d) for d in np.linspace(ro["ro3"], ro["sensor"], 50)]
    assert np.all(np.diff(rise) > 0) and np.all(np.diff(fall) < 0)
    assert plateau == pytest.approx([1.0] * len(plateau))


def test_repulsion_is_continuous_and_non_increasing():
    for b in (0.2, 0.5):
        assert repulsion(b - 1e-9, 0.2, 0.5) == pytest.approx(repulsion(b + 1e-9, 0.2, 0.5), abs=1e-7)
    assert np.all(np.diff([repulsion(d, 0.2, 0.5) for d in np.linspace(0.0, 1.0, 101)]) <= 0)


@pytest.mark.parametrize("angle", np.linspace(0.0, 2 * math.pi, 8, endpoint=False))
@pytest.mark.parametrize("d", [0.05, 0.2, 0.35, 0.45])
def test_attraction_points_to_target_and_away_inside_ro1(forces_now, hand_episode, angle, d):
    ux, uy = math.cos(angle), math.sin(angle)
    ep = hand_episode("tracker=pure", robots=[(C, C)], targets=[(C + d * ux, C + d * uy, params.Where.INSIDE)])
    (fx, fy), = forces_now(ep)
    fp = ep.fp
    a = attraction(d, fp[params.F.RO1], fp[params.F.RO2], fp[params.F.RO3], fp[params.F.SENSOR], fp[params.F.EDGE])
    assert (fx, fy) == pytest.approx((a * ux, a * uy), abs=1e-9)
    # inside Ro1 the "attraction" is negative: the robot backs away from a target too close
    assert (fx * ux + fy * uy > 0) == (d > 0.1)


def test_repulsion_points_away_from_the_other_robot(forces_now, hand_episode):
    ep = hand_episode("tracker=pure", robots=[(C, C), (C + 0.21, C + 0.28)])  # 0.35 m apart
    (f0x, f0y), (f1x, f1y) = forces_now(ep)
    r = repulsion(0.35, 0.2, 0.5)
    assert (f0x, f0y) == pytest.approx((-r * 0.6, -r * 0.8), abs=1e-9)
    assert (f1x, f1y) == pytest.approx((r * 0.6, r * 0.8), abs=1e-9)


def test_robots_beyond_rr2_do_not_repel(forces_now, hand_episode):
    ep = hand_episode("tracker=pure", robots=[(C, C), (C + 0.55, C)])
    assert forces_now(ep) == [pytest.approx((0.0, 0.0), abs=1e-12)] * 2


@pytest.mark.parametrize("x, y, expected", [
    (0.1, C, (1.0, 0.0)),  # left wall 0.1 m away: full repulsion, to the right
    (4.65, C, (-0.5, 0.0)),  # right wall 0.35 m away: half, to the left
    (C, 0.35, (0.0, 0.5)),  # bottom wall
    (C, 4.9, (0.0, -1.0)),  # top wall
    (0.35, 4.65, (0.5, -0.5)),  # corner: both walls
])
def test_walls_repel_inward_with_the_repulsion_shape(forces_now, hand_episode, x, y, expected):
    ep = hand_episode("tracker=pure", robots=[(x, y)])
    assert forces_now(ep)[0] == pytest.approx(expected, abs=1e-9)


def test_obstacles_repel_away_from_their_centre_by_surface_distance(forces_now, hand_episode):
    ep = hand_episode("tracker=pure", "world.obstacles=[[2.5,2.5,0.3]]", robots=[(C + 0.39, C + 0.52)])
    # centre distance 0.65, surface distance 0.35 -> half strength along (0.6, 0.8)
    assert forces_now(ep)[0] == pytest.approx((0.5 * 0.6, 0.5 * 0.8), abs=1e-9)


def test_searching_robot_is_pulled_towards_its_goal_with_unit_force(forces_now, hand_episode):
    ep = hand_episode("tracker=pure", robots=[(C, C)])
    ep.gx[0], ep.gy[0] = C + 1.2, C - 1.6
    assert forces_now(ep)[0] == pytest.approx((0.6, -0.8), abs=1e-12)


@pytest.mark.parametrize("f, step_fraction", [((0.3, 0.4), 0.5), ((0.6, 0.8), 1.0), ((3.0, 4.0), 1.0)])
def test_robot_moves_at_vmax_times_min_one_force_along_force(hand_episode, f, step_fraction):
    ep = hand_episode("tracker=pure", robots=[(C, C)])
    vmax = ep.fp[params.F.VMAX]
    ep.step_robots([f])
    mag = math.hypot(*f)
    expected = (C + vmax * step_fraction * f[0] / mag, C + vmax * step_fraction * f[1] / mag)
    assert (ep.rx[0], ep.ry[0]) == pytest.approx(expected, abs=1e-15)


def test_rim_normal_puts_a_point_inside_an_obstacle_back_on_its_rim():
    from museum_lab.model.rules import rim_normal

    nx, ny = rim_normal(1.1, 1.0, 1.0, 1.0, 0.5)  # inside, to the right of the centre
    assert (nx, ny) == (1.0, 0.0)
    nx, ny = rim_normal(1.0 + 0.3, 1.0 + 0.4, 1.0, 1.0, 1.0)
    assert (nx, ny) == pytest.approx((0.6, 0.8))
    assert rim_normal(2.0, 1.0, 1.0, 1.0, 0.5) == (0.0, 0.0)  # outside: untouched
    assert rim_normal(1.0, 1.0, 1.0, 1.0, 0.5) == (0.0, 0.0)  # at the centre: no direction
