"""The paper's controllers as policies over the robots' observations, and the protocol every
policy follows.

THE POLICY PROTOCOL. `policy.impl: "module:factory"` names a factory, called once per batch of
episodes with an `engine.vector.PolicySpec`: `spec.config` is the job's config narrowed to the
batch (museum k of the batch runs episode `spec.config.episode_offset + k`, `spec.config.episodes`
museums), `spec.layout` says where each slot sits in an observation row (engine/observe.py) and
`spec.action_limit` bounds the actions. It returns `act(obs) -> actions`: `obs` (N, R, D) float64,
one row per robot, `actions` (N, R, 2), each robot's drive force (fx, fy), every component within
[-spec.action_limit, spec.action_limit]. An action replaces only the drive (the tracking drive or
the pull to the search goal): the world's speed law, kinematics, walls, obstacles and robot
repulsion act on it as on the rules' drive. Search goals stay with the world's configured search
rule (search_policy): the observation carries the goal (SELF.GOAL_DX, GOAL_DY).

The factories here apply model/rules.py's own functions to the observation rows, summing as the
episode kernel sums (engine/robots.py: sense, attract, drive_force): Eq. 2 terms in target index
order for every listed target at d > 0, the nearest the first of the nearest in index order, and
a robot that lists no target pulls towards its search goal. With observation caps that hide
nothing (env.max_targets null) a job driven by `rules` (or by `pure` where tracker=pure, ...) has
the rules job's metrics bit for bit. A cap that hides targets (env.max_targets below the targets a
robot senses) hides them from the policy too: its Eq. 2 sum then lacks their terms, and the
numbers may differ from the rules job's (docs/model.md, "Policies and the environment").
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable, NamedTuple

import numpy as np

from ..config.schema import MuseumConfig, Weighting
from ..engine.observe import SELF, TARGET
from ..engine.vector import PolicySpec
from ..model.params import F, I, pack
from ..model.rules import eq2_term, goal_pull, tracking_drive, weight, within_good_range

Act = Callable[[np.ndarray], np.ndarray]
GOAL = slice(SELF.GOAL_DX, SELF.GOAL_DY + 1)  # a row's offset to its search goal

# The paper's trackers as conf/tracker/<name>.yaml defines them (weighting, good range in m):
# here, so that a policy job's numbers are fixed by this file (jobs/identity.py fingerprints it),
# held to those files by tests/policies/test_policies.py.
TRACKERS = {
    "pure": (Weighting.none, None),
    "weighted": (Weighting.farther, None),
    "conditional": (Weighting.farther, 0.45),
    "parker": (Weighting.nearby, None),
}


class Tracker(NamedTuple):
    """A tracker's parameters as the kernel reads them (the packed config: scaled breakpoints)."""
    weighting: int
    conditional: int
    ratio: float
    good2: float
    shape: tuple  # ro1, ro2, ro3, sensor range, edge pull: Fig. 1a's attraction

    @classmethod
    def of(cls, c: MuseumConfig) -> "Tracker":
        fp, ip = pack(c)[:2]
        return cls(int(ip[I.WEIGHTING]), int(ip[I.CONDITIONAL]), float(fp[F.RATIO]), float(fp[F.GOOD2]),
                   tuple(float(fp[k]) for k in (F.RO1, F.RO2, F.RO3, F.SENSOR, F.EDGE)))

    def drive(self, goal: list, targets: list) -> tuple:
        """One robot's drive force from its search goal's offset and its listed targets' rows."""
        listed = sorted((t for t in targets if t[TARGET.PRESENT] == 1.0), key=lambda t: t[TARGET.INDEX])
        if not listed:  # the offset is gx - x exactly: goal_pull's own difference from (0, 0)
            return goal_pull(goal[0], goal[1], 0.0, 0.0)
        ax, ay, good, near = 0.0, 0.0, False, (math.inf, 0.0, 0.0)
        for t in listed:
            d, dx, dy = t[TARGET.D], t[TARGET.DX], t[TARGET.DY]
            good = good or within_good_range(d, self.good2)
            if d < near[0]:
                near = (d, dx, dy)
            if d > 0.0:
                w = weight(d, t[TARGET.DMIN], int(t[TARGET.SENSING]), self.weighting, self.ratio)
                tx, ty = eq2_term(d, dx, dy, w, *self.shape)
                ax += tx
                ay += ty
        return tracking_drive(self.conditional, good, ax, ay, *near, *self.shape)

    def act(self, spec: PolicySpec) -> Act:
        lay = spec.layout

        def act(obs: np.ndarray) -> np.ndarray:
            # as Python floats: the kernel's arithmetic, at a fraction of numpy scalars' cost
            goals, targets = obs[..., GOAL].tolist(), lay.target_rows(obs).tolist()
            return np.array([[self.drive(goal, mine) for goal, mine in zip(*museum)] for museum in zip(goals, targets)])

        return act


def rules(spec: PolicySpec) -> Act:
    """The config's own tracker (tracker.weighting, tracker.good_range, its breakpoints)."""
    return Tracker.of(spec.config).act(spec)


def tracker(name: str, spec: PolicySpec) -> Act:
    """Tracker `name` of TRACKERS with the config's breakpoints, reduction ratio and edge pull."""
    weighting, good_range = TRACKERS[name]
    c = spec.config
    return Tracker.of(replace(c, tracker=replace(c.tracker, weighting=weighting, good_range=good_range))).act(spec)


def pure(spec: PolicySpec) -> Act:
    """The pure potential field (every attraction at weight 1). See the module docstring: a cap
    on the listed targets (env.max_targets) hides targets from this policy."""
    return tracker("pure", spec)


def weighted(spec: PolicySpec) -> Act:
    """The weighted potential field (Eq. 2). A cap on the listed targets hides targets from it."""
    return tracker("weighted", spec)


def conditional(spec: PolicySpec) -> Act:
    """The conditional weighted field (good range 0.45 m, scaled as the config scales it). A cap
    on the listed targets hides targets from it."""
    return tracker("conditional", spec)


def parker(spec: PolicySpec) -> Act:
    """Parker's weighting (reduced whenever another robot senses the target). A cap on the listed
    targets hides targets from it."""
    return tracker("parker", spec)


def random(spec: PolicySpec) -> Act:
    """A uniform drive in [-1, 1]^2 per robot and step. Each episode draws from a generator of its
    own, seeded from (config seed, episode index) as a child of the episode's seed sequence (a
    stream apart from the robots' and targets'), so a job's numbers do not depend on how its
    episodes are split into batches."""
    c = spec.config
    streams = [np.random.default_rng(np.random.SeedSequence([c.seed, e]).spawn(1)[0])
               for e in range(c.episode_offset, c.episode_offset + c.episodes)]
    robots = c.world.robots

    def act(obs: np.ndarray) -> np.ndarray:
        return np.stack([g.uniform(-1.0, 1.0, (robots, 2)) for g in streams])

    return act
