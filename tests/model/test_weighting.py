"""Eq. 2 weights and the conditional rule (paper 2.3) on hand-built situations.

farther (paper, Fig. 2b): only the robot farther from a target than another robot sensing it gets
w = reduction_ratio; nearby (Parker): every robot whose target another robot also senses; none:
pure field. Conditional: the weighted sum if some sensed target is within good range, else follow
the nearest sensed target only (avoids "hesitation").
"""

from __future__ import annotations

import math

import pytest

from museum_lab.model import params
from museum_lab.config.schema import Weighting
from museum_lab.model.rules import attraction, weight

C = 2.5  # arena centre: no wall repulsion
IN = params.Where.INSIDE


def att(ep, d):
    fp = ep.fp
    return attraction(d, fp[params.F.RO1], fp[params.F.RO2], fp[params.F.RO3], fp[params.F.SENSOR], fp[params.F.EDGE])


@pytest.fixture
def two_robots_one_target(hand_episode):
    """Robot 0 is 0.2 m left of the target, robot 1 0.35 m right; the robots are 0.55 m apart
    (beyond Rr2, so no repulsion) and both sense the target."""
    return lambda *overrides: hand_episode(*overrides, robots=[(C - 0.2, C), (C + 0.35, C)], targets=[(C, C, IN)])


@pytest.mark.parametrize("rule, d, dmin, n, expected", [
    (Weighting.farther, 0.3, 0.2, 2, 0.1), (Weighting.farther, 0.2, 0.2, 2, 1.0),  # nearest keeps 1
    (Weighting.farther, 0.3, 0.3, 1, 1.0),
    (Weighting.nearby, 0.2, 0.2, 2, 0.1), (Weighting.nearby, 0.3, 0.2, 3, 0.1), (Weighting.nearby, 0.3, 0.3, 1, 1.0),
    (Weighting.none, 0.3, 0.2, 2, 1.0),
])
def test_eq2_weight_rules(rule, d, dmin, n, expected):
    assert weight(d, dmin, n, rule, 0.1) == expected


@pytest.mark.parametrize("tracker", ["weighted", "conditional"])
def test_only_farther_robot_weight_drops(two_robots_one_target, forces_now, tracker):
    ep = two_robots_one_target(f"tracker={tracker}")
    r = ep.fp[params.F.RATIO]
    assert r == pytest.approx(0.1)
    (f0x, f0y), (f1x, f1y) = forces_now(ep)
    assert (f0x, f0y) == pytest.approx((att(ep, 0.2), 0.0), abs=1e-12)  # nearer: full weight
    assert (f1x, f1y) == pytest.approx((-r * att(ep, 0.35), 0.0), abs=1e-12)  # farther: reduced


def test_nearby_weight_drops_for_both_robots(two_robots_one_target, forces_now):
    ep = two_robots_one_target("tracker=parker")
    r = ep.fp[params.F.RATIO]
    assert forces_now(ep) == [pytest.approx((r * att(ep, 0.2), 0.0), abs=1e-12),
                              pytest.approx((-r * att(ep, 0.35), 0.0), abs=1e-12)]


def test_pure_field_reduces_no_weight(two_robots_one_target, forces_now):
    ep = two_robots_one_target("tracker=pure")
    assert forces_now(ep) == [pytest.approx((att(ep, 0.2), 0.0), abs=1e-12),
                              pytest.approx((-att(ep, 0.35), 0.0), abs=1e-12)]


def test_reduction_ratio_is_config_data(two_robots_one_target, forces_now):
    ep = two_robots_one_target("tracker=weighted", "tracker.reduction_ratio=0.5")
    assert forces_now(ep)[1] == pytest.approx((-0.5 * att(ep, 0.35), 0.0), abs=1e-12)


@pytest.mark.parametrize("tracker, reduced", [("weighted", False), ("parker", True)])
def test_equidistant_robots_keep_full_weight_under_farther_not_under_nearby(forces_now, hand_episode, tracker, reduced):
    ep = hand_episode(f"tracker={tracker}", robots=[(C - 0.3, C), (C + 0.3, C)], targets=[(C, C, IN)])
    w = ep.fp[params.F.RATIO] if reduced else 1.0
    assert forces_now(ep) == [pytest.approx((w * att(ep, 0.3), 0.0), abs=1e-12),
                              pytest.approx((-w * att(ep, 0.3), 0.0), abs=1e-12)]


def test_nearby_counts_only_robots_that_sense_the_target(forces_now, hand_episode):
    # robot 1 is 0.6 m from the target: beyond the 0.5 m sensor, so it does not "find it nearby"
    ep = hand_episode("tracker=parker", robots=[(C - 0.2, C), (C, C + 0.6)], targets=[(C, C, IN)])
    assert forces_now(ep)[0] == pytest.approx((att(ep, 0.2), 0.0), abs=1e-12)


def test_farther_weight_is_decided_per_target(forces_now, hand_episode):
    # target 0: robot 0 is nearer; target 1: robot 1 is nearer; both robots sense both targets
    t1 = (C + 0.15, C + 0.3)
    ep = hand_episode("tracker=weighted", robots=[(C - 0.2, C), (C + 0.35, C)], targets=[(C, C, IN), (*t1, IN)])
    r = ep.fp[params.F.RATIO]
    d01, d11 = math.hypot(0.35, 0.3), math.hypot(0.2, 0.3)
    assert d01 <= 0.5 and d11 < d01
    f0, f1 = forces_now(ep)
    assert f0 == pytest.approx((att(ep, 0.2) + r * att(ep, d01) * 0.35 / d01,
                                r * att(ep, d01) * 0.3 / d01), abs=1e-12)
    assert f1 == pytest.approx((-r * att(ep, 0.35) - att(ep, d11) * 0.2 / d11,
                                att(ep, d11) * 0.3 / d11), abs=1e-12)


def test_conditional_uses_weighted_sum_when_a_target_is_within_good_range(forces_now, hand_episode):
    targets = [(C + 0.2, C, IN), (C, C + 0.48, IN)]  # 0.2 m within good range 0.45, 0.48 m not
    cond = hand_episode("tracker=conditional", robots=[(C, C)], targets=targets)
    assert cond.fp[params.F.GOOD2] == pytest.approx(0.45 ** 2)
    weighted = hand_episode("tracker=weighted", robots=[(C, C)], targets=targets)
    assert forces_now(cond)[0] == pytest.approx((att(cond, 0.2), att(cond, 0.48)), abs=1e-12)
    assert forces_now(cond) == forces_now(weighted)


@pytest.mark.parametrize("good_range, expected", [
    (0.45, lambda a: (0.0, a(0.47))),  # neither target within good range: nearest only
    (0.48, lambda a: (a(0.48), a(0.47))),  # the 0.47 m one is within: weighted sum of both
])
def test_conditional_falls_back_to_nearest_target_when_none_within_good_range(forces_now, hand_episode, good_range, expected):
    targets = [(C + 0.48, C, IN), (C, C + 0.47, IN)]
    ep = hand_episode("tracker=conditional", f"tracker.good_range={good_range}", robots=[(C, C)], targets=targets)
    assert forces_now(ep)[0] == pytest.approx(expected(lambda d: att(ep, d)), abs=1e-9)


def test_hesitation_weighted_sum_cancels_conditional_follows_one_target(forces_now, hand_episode):
    # two targets pulling opposite ways at the sensor edge (0.48 of 0.5 m), beyond good range
    targets = [(C + 0.48, C, IN), (C - 0.48, C, IN)]
    for tracker in ("pure", "weighted"):
        (fx, fy), = forces_now(hand_episode(f"tracker={tracker}", robots=[(C, C)], targets=targets))
        assert math.hypot(fx, fy) < 1e-9, f"{tracker}: opposite pulls should cancel"
    ep = hand_episode("tracker=conditional", robots=[(C, C)], targets=targets)
    (fx, fy), = forces_now(ep)
    assert abs(fx) == pytest.approx(att(ep, 0.48), abs=1e-9) and att(ep, 0.48) > 0.1
    assert fy == 0.0
    # ...towards the nearer of the two (in floats one of them is nearer)
    nearer = min(targets, key=lambda t: abs(t[0] - C))
    assert math.copysign(1.0, fx) == math.copysign(1.0, nearer[0] - C)
