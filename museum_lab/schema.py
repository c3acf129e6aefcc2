"""Config schema: the dataclasses Hydra composes into, and the value checks run before any simulation.

Hydra/OmegaConf reject unknown keys and wrong types against these dataclasses; `validate` adds the
checks a type cannot express (ranges, orderings, geometry) and catches `+new.key=` additions, which
Hydra lets through struct mode. Every error names the full key path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass
from enum import Enum
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException


class ConfigError(ValueError):
    """A config value that cannot be simulated; the message names the key."""


class TargetKind(Enum):
    random = 0  # tracking scenario: always inside, random headings, reflecting walls
    doors = 1  # searching scenario: enter/leave through doors


class Weighting(Enum):
    none = 0  # pure potential field: every attraction has weight 1
    farther = 1  # paper: reduce only the robot farther than another robot sensing the target
    nearby = 2  # Parker: reduce whenever another robot senses the target


class Memory(Enum):
    none = 0  # random-waypoint search
    local = 1  # each robot's own F
    shared = 2  # global G (Eq. 1)


class TieBreak(Enum):
    nearest = 0  # nearest grid centre, then lowest index
    index = 1  # lowest grid index


class TimeDistribution(Enum):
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


@dataclass
class TargetsConfig:
    kind: TargetKind = TargetKind.random
    count: int = 9
    speed: float = 0.1  # m/s, constant
    turn_rate: float = 0.1  # 1/s, Poisson rate of heading changes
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
    impl: Optional[str] = None  # "module:function": a user's weight rule (museum_lab/plugins.py)


@dataclass
class SearchPolicyConfig:
    name: str = "none"
    memory: Memory = Memory.none
    preference_add: float = 0.1
    preference_sub: float = 0.05
    communication: bool = True  # shared memory without communication falls back to local
    tie_break: TieBreak = TieBreak.nearest
    reselect_every: int = 25  # steps between goal re-selections while searching; 0 = only on arrival
    arrive_radius: Optional[float] = None  # m; null = half a grid cell
    impl: Optional[str] = None  # "module:function": a user's local selection score (plugins.py)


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
)


@dataclass
class MetricsConfig:
    headline: str = "P"  # printed per job
    record: List[str] = field(default_factory=lambda: list(METRIC_NAMES))
    ci_level: float = 0.95
    trajectory_every: int = 0  # record positions every k steps for plots (0 = off)


@dataclass
class MuseumConfig:
    world: WorldConfig = field(default_factory=WorldConfig)
    targets: TargetsConfig = field(default_factory=TargetsConfig)
    search_policy: SearchPolicyConfig = field(default_factory=SearchPolicyConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    name: str = "single"  # experiment name: the first level under outputs/
    episodes: int = 40
    episode_offset: int = 0  # first episode index; seeds depend on (seed, index) only
    steps: int = 45000
    seed: int = 0
    force: bool = False  # recompute even when complete results exist
    progress: bool = True  # progress bar over episodes on a terminal


def register() -> None:
    ConfigStore.instance().store(name="museum_schema", node=MuseumConfig)


def _fail(key: str, msg: str) -> None:
    raise ConfigError(f"{key}: {msg}")


def _positive(key: str, value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        _fail(key, f"must be > 0, got {value}")


def _unit(key: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        _fail(key, f"must be in [0, 1], got {value}")


def to_schema(cfg: Any) -> MuseumConfig:
    """Merge a composed config (hydra key ignored) into the schema and return the dataclass.

    Merging into a fresh structured config is what catches `+tracker.typo=1`: Hydra's `+` opens
    struct mode for the addition, but the schema has no such field.
    """
    if isinstance(cfg, MuseumConfig):
        validate(cfg)
        return cfg
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.masked_copy(cfg, [k for k in cfg.keys() if k != "hydra"])
        cfg = OmegaConf.to_container(cfg, resolve=True)
    cfg = {k: v for k, v in dict(cfg).items() if k != "hydra"}
    try:
        merged = OmegaConf.merge(OmegaConf.structured(MuseumConfig), cfg)
        obj = OmegaConf.to_object(merged)
    except OmegaConfBaseException as e:
        key = getattr(e, "full_key", None)
        msg = str(getattr(e, "msg", e)).splitlines()[0]
        owner = getattr(e, "object_type", None)
        if isinstance(e, ConfigKeyError) and is_dataclass(owner):
            msg += f"; allowed: {[f.name for f in fields(owner)]}"
        raise ConfigError(f"{key or 'config'}: {msg}") from None
    validate(obj)
    return obj


def validate(c: MuseumConfig) -> None:
    """Value checks a type cannot express. Raises ConfigError naming the key."""
    w, t, s, tr, m = c.world, c.targets, c.search_policy, c.tracker, c.metrics
    for key in ("size", "dt", "sensor_range", "robot_speed", "robot_radius"):
        _positive(f"world.{key}", getattr(w, key))
    # A memory cell smaller than the robot itself cannot be told apart by where the robot is.
    max_grid = math.floor(w.size / (2.0 * w.robot_radius))
    if not 1 <= w.grid <= max_grid:
        _fail("world.grid", f"must be in [1, {max_grid}] (cells of world.size/grid at least a robot diameter, "
              f"2 * world.robot_radius = {2.0 * w.robot_radius} m), got {w.grid}")
    if w.robots < 1:
        _fail("world.robots", f"must be >= 1, got {w.robots}")
    if w.sensor_range > w.size * math.sqrt(2):
        _fail("world.sensor_range",
              f"must be <= the arena diagonal ({w.size * math.sqrt(2):.3f} m), got {w.sensor_range}")
    for i, d in enumerate(w.doors):
        _check_point(f"world.doors[{i}]", d, w.size)
        if not any(abs(v) < 1e-9 or abs(v - w.size) < 1e-9 for v in d):
            _fail(f"world.doors[{i}]", f"{d} is not on a wall (x or y must be 0 or {w.size})")
    for i, o in enumerate(w.obstacles):
        if len(o) != 3:
            _fail(f"world.obstacles[{i}]", f"must be [x, y, radius], got {o}")
        _check_point(f"world.obstacles[{i}]", o[:2], w.size)
        _positive(f"world.obstacles[{i}] radius", o[2])
        # Robots and targets are pushed out of an obstacle onto its rim: that rim must lie in the
        # arena and outside every other obstacle, or they end up in a wall or another obstacle.
        if o[2] > min(o[0], o[1], w.size - o[0], w.size - o[1]):
            _fail(f"world.obstacles[{i}]", f"{o} must lie inside the arena (radius <= distance to every wall)")
        for k, q in enumerate(w.obstacles[:i]):
            if math.hypot(o[0] - q[0], o[1] - q[1]) < o[2] + q[2]:
                _fail(f"world.obstacles[{i}]", f"{o} overlaps world.obstacles[{k}] {q}; obstacles must be disjoint")
    if w.robot_starts:
        if len(w.robot_starts) != w.robots:
            _fail("world.robot_starts", f"needs {w.robots} entries (world.robots), got {len(w.robot_starts)}")
        for i, p in enumerate(w.robot_starts):
            _check_point(f"world.robot_starts[{i}]", p, w.size)
            if _in_obstacle(p, w.obstacles):
                _fail(f"world.robot_starts[{i}]", f"{p} lies inside an obstacle")
    elif _obstacle_area(w.obstacles) >= 0.9 * w.size * w.size:
        _fail("world.obstacles", "cover (almost) the whole arena: no room for random start positions")

    if t.count < 1:
        _fail("targets.count", f"must be >= 1 (P needs targets), got {t.count}")
    _positive("targets.speed", t.speed)
    if t.speed * w.dt >= w.size:
        _fail("targets.speed", f"{t.speed} m/s moves {t.speed * w.dt} m per step (world.dt), must be < world.size")
    _positive("targets.turn_rate", t.turn_rate)
    _unit("targets.preference", t.preference)
    if len(t.preferred_area) != 4:
        _fail("targets.preferred_area", f"must be [row0, row1, col0, col1], got {t.preferred_area}")
    r0, r1, c0, c1 = t.preferred_area
    if not (0 <= r0 <= r1 < w.grid and 0 <= c0 <= c1 < w.grid):
        _fail("targets.preferred_area", f"{t.preferred_area} must satisfy 0 <= row0 <= row1 < world.grid "
              f"({w.grid}) and the same for columns")
    if t.kind is TargetKind.doors:
        if not w.doors:
            _fail("world.doors", "targets.kind=doors needs at least one door")
        _positive("targets.stay_mean", t.stay_mean)
        _positive("targets.absence_mean", t.absence_mean)
    if not 0.0 <= t.time_spread < 1.0:
        _fail("targets.time_spread", f"must be in [0, 1), got {t.time_spread}")

    for key in ("ro1", "ro2", "ro3", "rr1", "rr2"):
        _positive(f"tracker.{key}", getattr(tr, key))
    if not tr.ro1 < tr.ro2 < tr.ro3 <= w.sensor_range:
        _fail("tracker.ro1/ro2/ro3", f"need ro1 < ro2 < ro3 <= world.sensor_range ({w.sensor_range}), "
              f"got {tr.ro1}, {tr.ro2}, {tr.ro3}")
    if not tr.rr1 < tr.rr2:
        _fail("tracker.rr1/rr2", f"need rr1 < rr2, got {tr.rr1}, {tr.rr2}")
    _unit("tracker.reduction_ratio", tr.reduction_ratio)
    if tr.good_range is not None and not 0.0 < tr.good_range <= w.sensor_range:
        _fail("tracker.good_range", f"must be in (0, world.sensor_range={w.sensor_range}] or null, got {tr.good_range}")

    _positive("search_policy.preference_add", s.preference_add)
    _positive("search_policy.preference_sub", s.preference_sub)
    if s.reselect_every < 0:
        _fail("search_policy.reselect_every", f"must be >= 0 steps (0 = only on arrival), got {s.reselect_every}")
    if s.arrive_radius is not None:
        _positive("search_policy.arrive_radius", s.arrive_radius)
    if s.impl is not None and s.memory is not Memory.local:
        _fail("search_policy.impl", f"scores the local memory F: needs search_policy.memory=local, got {s.memory.name}")
    for key, spec in (("tracker.impl", tr.impl), ("search_policy.impl", s.impl)):
        if spec is not None:
            from .plugins import check  # imports numba: only when a plug-in is named

            err = check(spec)
            if err:
                _fail(key, err)

    unknown = sorted(set(m.record) - set(METRIC_NAMES))
    if unknown:
        _fail("metrics.record", f"unknown metric(s) {unknown}; allowed: {list(METRIC_NAMES)}")
    if m.headline not in METRIC_NAMES:
        _fail("metrics.headline", f"unknown metric {m.headline!r}; allowed: {list(METRIC_NAMES)}")
    if not 0.0 < m.ci_level < 1.0:
        _fail("metrics.ci_level", f"must be in (0, 1), got {m.ci_level}")
    if m.trajectory_every < 0:
        _fail("metrics.trajectory_every", f"must be >= 0, got {m.trajectory_every}")

    if c.episodes < 1:
        _fail("episodes", f"must be >= 1, got {c.episodes}")
    if c.steps < 1:
        _fail("steps", f"must be >= 1, got {c.steps}")
    if c.episode_offset < 0:
        _fail("episode_offset", f"must be >= 0, got {c.episode_offset}")
    if c.seed < 0:
        _fail("seed", f"must be >= 0, got {c.seed}")
    if not c.name or "/" in c.name:
        _fail("name", f"must be a non-empty directory name, got {c.name!r}")


def _check_point(key: str, p: List[float], size: float) -> None:
    if len(p) < 2 or not all(0.0 <= v <= size for v in p[:2]):
        _fail(key, f"{list(p)} must be inside the arena [0, {size}] x [0, {size}]")


def _in_obstacle(p: List[float], obstacles: List[List[float]]) -> bool:
    return any((p[0] - o[0]) ** 2 + (p[1] - o[1]) ** 2 < o[2] ** 2 for o in obstacles)


def _obstacle_area(obstacles: List[List[float]]) -> float:
    return sum(math.pi * o[2] ** 2 for o in obstacles if len(o) == 3)
