"""Config schema: the dataclasses Hydra composes into, one per config group.

Choices are IntEnums: their values are the codes the model and the engine compare against.

Each group's dataclass is stored in Hydra's ConfigStore as that group's base (`base_world`,
`base_targets`, ...), so an option YAML under conf/<group>/ starts with `defaults: [base_<group>]`
and holds only what differs from the defaults here. Hydra/OmegaConf reject unknown keys and wrong
types against these dataclasses; `validate.py` adds the checks a type cannot express.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import List, Optional


class TargetKind(IntEnum):
    random = 0  # tracking scenario: always inside, random headings, reflecting walls
    doors = 1  # searching scenario: enter/leave through doors


class Weighting(IntEnum):
    none = 0  # pure potential field: every attraction has weight 1
    farther = 1  # paper: reduce only the robot farther than another robot sensing the target
    nearby = 2  # Parker: reduce whenever another robot senses the target


class Memory(IntEnum):
    none = 0  # random-waypoint search
    local = 1  # each robot's own F
    shared = 2  # global G (Eq. 1)


class TieBreak(IntEnum):
    nearest = 0  # nearest grid centre, then lowest index
    index = 1  # lowest grid index


# Readings of Section 1.2.1's update rule (docs/model.md, "Searching"); the first of each is the default.
class Found(IntEnum):
    cell = 0  # "target is found" in grid ij: a sensed target is in grid ij
    any = 1  # any sensed target: every observable grid of the robot counts as found


class Update(IntEnum):
    always = 0  # every robot every step ("F is updated in each simulation step")
    searching = 1  # only robots in search mode


class Credit(IntEnum):
    observed = 0  # every observation of a target credits
    search_find = 1  # only the step a search ends on a target credits; other sightings count as none found


# Designs of the shared memory beyond the paper (docs/model.md, "Memory in the whole museum problem").
class Goals(IntEnum):
    team = 0  # paper: every searching robot goes to the one most promising grid
    spread = 1  # each to the most promising grid no other searcher's new goal holds (robot index order)


class Occupied(IntEnum):
    ignore = 0  # paper: every grid may be the goal
    avoid = 1  # a grid a tracking teammate observes is occupied: never a shared-memory goal


class EndsOn(IntEnum):
    any = 0  # paper: a searching robot that senses a target tracks it
    unwatched = 1  # only a target no tracking robot senses ends a search; the others are passed by


class SpeedLaw(IntEnum):
    proportional = 0  # v_max * min(1, |F|) along F: slows down as the forces balance
    constant = 1  # v_max whenever |F| > 0


class Kinematics(IntEnum):
    holonomic = 0  # moves along F directly
    differential = 1  # differential-wheel (Webots): turns towards F at a bounded rate, drives forward


class Reuse(IntEnum):
    same_code = 0  # a complete job counts only when this code computed it (jobs/identity.py)
    any = 1  # whatever code computed it (the figures say so)


class Legs(IntEnum):
    heading = 0  # a random heading kept for an exponential time (Poisson heading changes)
    waypoint = 1  # straight to a uniform random point of the arena


class Baseline(IntEnum):
    waypoint = 0  # a uniform random goal, a new one on arrival or after reselect_every steps
    walk = 1  # a random walk like the targets': a heading changed at Poisson times, walls reflect


class TimeDistribution(IntEnum):
    fixed = 0
    uniform = 1  # mean * U[1 - spread, 1 + spread]
    exponential = 2


def _default_doors() -> List[List[float]]:
    # Two doors per wall at 1/3 and 2/3 of a 5 m wall, counter-clockwise from the bottom wall.
    a, b, s = 5.0 / 3.0, 10.0 / 3.0, 5.0
    return [[a, 0.0], [b, 0.0], [s, a], [s, b], [b, s], [a, s], [0.0, b], [0.0, a]]


@dataclass
class WorldConfig:
    size: float = 5.0  # m, side of the square museum
    grid: int = 10  # cells per side (10 x 10 = the paper's 100 grids)
    dt: float = 0.032  # s per simulation step (Webots' basic time step); speeds below are per second
    robots: int = 3
    sensor_range: float = 0.5  # m, panoramic sensor radius
    robot_speed: float = 0.3  # m/s, v_max
    robot_radius: float = 0.035  # m, used only for the "closer than a robot diameter" count
    doors: List[List[float]] = field(default_factory=_default_doors)  # [x, y] on a wall, m
    obstacles: List[List[float]] = field(default_factory=list)  # [x, y, radius], m
    robot_starts: List[List[float]] = field(default_factory=list)  # [x, y]; empty = uniform random
    speed_law: SpeedLaw = SpeedLaw.proportional
    kinematics: Kinematics = Kinematics.holonomic
    turn_rate_max: float = 3.0  # rad/s, differential drive's largest turn rate


@dataclass
class TargetsConfig:
    kind: TargetKind = TargetKind.random
    count: int = 9
    speed: float = 0.1  # m/s, constant
    turn_rate: float = 0.1  # 1/s, Poisson rate of heading changes (legs=heading)
    legs: Legs = Legs.heading  # what a leg that does not head to the preferred area is
    pause_prob: float = 0.0  # probability of a pause at the end of a leg (visitors stop at exhibits)
    pause_mean: float = 800.0  # steps, mean of the exponential pause
    preference: float = 0.0  # probability that a leg heads to a waypoint in the preferred area
    preferred_area: List[int] = field(default_factory=lambda: [5, 7, 5, 7])  # row0,row1,col0,col1
    stay_mean: float = 1500.0  # steps inside before walking to a door
    absence_mean: float = 1200.0  # steps outside before re-entering
    time_distribution: TimeDistribution = TimeDistribution.uniform
    time_spread: float = 0.5  # for `uniform`: half-width as a fraction of the mean


@dataclass
class TrackerConfig:
    name: str = "conditional"
    weighting: Weighting = Weighting.farther
    reduction_ratio: float = 0.1
    good_range: Optional[float] = 0.45  # m; null = unconditional weighted sum
    ro1: float = 0.1  # m, attraction breakpoints (Fig. 1a)
    ro2: float = 0.3
    ro3: float = 0.4
    rr1: float = 0.2  # m, repulsion breakpoints (Fig. 1b)
    rr2: float = 0.5
    # Fig. 1a's tail between ro3 and the sensor edge (the figure is missing): the pull at the edge,
    # 1 = held at full strength to the edge, 0 = Parker's taper to 0; linear in between.
    edge_pull: float = 1.0
    # m: the sensor range ro1-ro3 and good_range are given for; with it they scale with
    # world.sensor_range (null: absolute metres, as the paper gives them for its 0.5 m sensor)
    scale_to_sensor: Optional[float] = None
    impl: Optional[str] = None  # "module:function": a user's weight rule (museum_lab/engine/plugins.py)


@dataclass
class SearchPolicyConfig:
    name: str = "none"
    memory: Memory = Memory.none
    preference_add: float = 0.1
    preference_sub: float = 0.05
    communication: bool = True  # shared memory without communication falls back to local
    tie_break: TieBreak = TieBreak.nearest
    found: Found = Found.cell  # which observable grids a sensed target credits
    update: Update = Update.always  # which robots update F
    credit: Credit = Credit.observed  # which sightings credit F
    goals: Goals = Goals.team  # shared memory: one team goal or spread over the most promising grids
    occupied: Occupied = Occupied.ignore  # shared memory: whether grids tracking teammates observe may be goals
    ends_on: EndsOn = EndsOn.any  # which sensed targets end a search
    reselect_every: int = 25  # steps between goal re-selections while searching; 0 = only on arrival
    arrive_radius: Optional[float] = None  # m; null = half a grid cell
    baseline: Baseline = Baseline.waypoint  # what memory=none searches by
    walk_turn_rate: float = 0.1  # 1/s, Poisson rate of heading changes of baseline=walk
    impl: Optional[str] = None  # "module:function": a user's local selection score (plugins.py)


@dataclass
class CommConfig:
    """Beyond the paper: the intercommunication shared memory relies on (docs/model.md,
    "Communication"). Every step each robot sends its table F, position, mode and whether it is
    due for a goal to each teammate; the defaults are the paper's perfect communication."""
    name: str = "perfect"
    range: Optional[float] = None  # m; only teammates this close to the sender receive (null = unlimited)
    loss: float = 0.0  # probability that one message to one teammate is lost
    delay: int = 0  # steps a message takes to arrive

    def imperfect(self) -> bool:
        """Whether this differs from the paper's perfect communication (then the engine sends messages)."""
        return self.range is not None or self.loss > 0.0 or self.delay > 0


METRIC_NAMES = (
    "P",  # mean number of targets within sensor range of at least one robot
    "A",  # Parker's normalised observation, P / targets
    "inside_mean",  # mean number of targets inside the museum
    "per_robot_mean",  # mean number of targets a robot senses
    "track_fraction",  # fraction of robot-steps spent tracking
    "min_robot_dist",  # m, smallest robot-robot distance seen
    "close_steps",  # robot-pair steps closer than a robot diameter
    "ss_mean",  # mean search steps over completed searches
    "n_searches",  # completed searches
    "n_censored",  # searches still open at episode end
    "censored_steps_mean",  # mean open duration of the censored searches
    "pf",  # measured preference factor from the targets' real positions
    "ss_new",  # mean steps of the searches that ended on a target not tracked in the last track phase
    "n_new",  # how many searches ended on such a new target
    "reacquisitions",  # searches that ended on a target tracked in the robot's last track phase
    "ss_exit",  # mean steps of the completed searches begun because a tracked target left
    "losses_exit",  # track phases ended because a tracked target left the museum
    "losses_drift",  # track phases ended with every tracked target still inside (out of range)
    "drift_fraction",  # losses_drift / all losses
    "track_phase_mean",  # mean steps of the completed track phases
    "first_find_mean",  # mean step of each robot's first sensed target (robots that found one)
    # search diagnostics, over searching robot-steps (model/metrics.py)
    "fresh_rate",  # grids entering a searching robot's range unseen by it > metrics.fresh_after steps, per 100
    "trail_goal_share",  # memory goal choices on a grid where the robot sensed a target since its last track phase began
    "wall_time_share",  # share of searching robot-steps within 0.5 m of a wall
    "door_time_share",  # share of searching robot-steps within 0.7 m of a door centre
    "search_speed",  # mean speed of searching robots / v_max
    # redundancy: a robot whose every sensed target another robot senses too adds nothing to P that step
    "finds_redundant",  # share of completed searches whose every found target another robot senses at that step
    "redundant_share",  # share of tracking robot-steps whose every sensed target another robot senses too
)


@dataclass
class MetricsConfig:
    headline: str = "P"  # printed per job
    record: List[str] = field(default_factory=lambda: list(METRIC_NAMES))
    ci_level: float = 0.95
    trajectory_every: int = 0  # record positions every k steps for plots (0 = off)
    fresh_after: int = 1000  # steps: a grid not in a robot's range for longer is fresh ground again (fresh_rate)


class ObservedMemory(IntEnum):
    none = 0  # no memory grid in the observation
    own = 1  # the robot's own table F (f1 per grid): search_policy.memory local or shared
    team = 2  # the team table G (Eq. 1): shared memory with communication


class Reward(IntEnum):
    observed = 0  # targets sensed this step: by the robot (its reward), by the team (P's per-step term)
    A = 1  # the same over targets.count (Parker's A)


@dataclass
class EnvConfig:
    """What museum_lab.env shows a policy (docs/model.md, "The environment")."""
    max_targets: Optional[int] = None  # sensed targets listed per robot, nearest first; null = targets.count
    max_robots: Optional[int] = None  # robots within sensor range listed, nearest first; null = world.robots - 1
    memory: ObservedMemory = ObservedMemory.none
    reward: Reward = Reward.observed
    action_limit: Optional[float] = None  # |action component| bound; null = targets.count (every Eq. 2 sum fits)


@dataclass
class PolicyConfig:
    """Who drives the robots: the configured rules (impl null), or a policy over the env's
    observations, `module:callable` (museum_lab/policies/__init__.py says what it is called with)."""
    name: str = "rules"
    impl: Optional[str] = None


@dataclass
class MuseumConfig:
    world: WorldConfig = field(default_factory=WorldConfig)
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    search_policy: SearchPolicyConfig = field(default_factory=SearchPolicyConfig)
    comm: CommConfig = field(default_factory=CommConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    name: str = "single"  # experiment name: the first level under outputs/
    episodes: int = 40
    episode_offset: int = 0  # first episode index; seeds depend on (seed, index) only
    steps: int = 45000
    seed: int = 0
    force: bool = False  # recompute even when complete results exist
    reuse: Reuse = Reuse.same_code  # which complete results resume keeps: computed by this code, or any
    dry_run: bool = False  # validate and list the jobs the command would run; run none
    progress: bool = True  # progress bar over episodes on a terminal
    max_memory_gb: float = 4.0  # refuse a job whose arrays would take more (validate.memory_bytes)


GROUPS = {"world": WorldConfig, "targets": TargetsConfig, "search_policy": SearchPolicyConfig, "comm": CommConfig,
          "tracker": TrackerConfig, "metrics": MetricsConfig, "policy": PolicyConfig}


def register() -> None:
    """The primary schema and one base per group (what an option's `defaults: [base_<group>]` names)."""
    from hydra.core.config_store import ConfigStore  # here: the engine imports this module, not Hydra

    cs = ConfigStore.instance()
    cs.store(name="museum_schema", node=MuseumConfig)
    for group, node in GROUPS.items():
        cs.store(group=group, name=f"base_{group}", node=node)
