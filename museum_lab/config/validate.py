"""Value checks run once, at the boundary, before any simulation.

`to_schema` merges a composed config into the dataclass schema (unknown keys and wrong types fail
there, naming the key) and `validate` adds what a type cannot express: ranges, orderings,
geometry. Every error is a ConfigError whose message starts with the full key path.
"""

from __future__ import annotations

import enum
import functools
import math
import re
import typing
from dataclasses import fields, is_dataclass
from typing import Any, Dict, List, Optional, Union

from omegaconf import Container, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

from .plugins import HOOKS, check as check_plugin, load_error
from .schema import METRIC_NAMES, Goals, Memory, MuseumConfig, ObservedMemory, Occupied, TargetKind


# Bounds that keep every check's arithmetic finite: Preflight stops a job only on a ConfigError, and
# Hydra turns any other exception in a callback (an OverflowError) into a warning and runs the job.
MAX_SIZE = 1e4  # m: far beyond any building
MIN_ROBOT_RADIUS = 1e-6  # m: world.size / (2 * robot_radius) stays finite
# Cost per step grows with the square of the swarm in a crowded arena (5 m: 1.6 ms a step at 1000
# robots, 0.14 s at 10000, i.e. hours per episode); targets cost linearly (21 ms at 10000).
MAX_ROBOTS = 1_000
MAX_TARGETS = 10_000
MAX_COUNT = 1 << 62  # step counts and periods are int64 in the kernel, where 1 << 62 means "never"
# One folder level under the outputs root: no separators, no '.'/'..', nothing hidden (aggregation
# skips dot-folders), no leading '-' (read as an option by shell tools).
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")
FIGURES_DIR = "figures"  # the paper-scale figures' own folder under outputs/, never aggregated
QUICK_PREFIX = "figures-quick"  # a quick run's figures: <QUICK_PREFIX>-e<episodes>-s<steps>, never aggregated either


class ConfigError(ValueError):
    """A config value that cannot be simulated; the message names the key."""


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
        if "hydra" in cfg or cfg._get_parent() is not None:
            cfg = without_hydra(cfg)
        cfg = OmegaConf.to_container(cfg, resolve=True)
    cfg = {k: v for k, v in dict(cfg).items() if k != "hydra"}
    obj = exact(cfg)
    if obj is not None:
        validate(obj)
        return obj
    try:
        merged = OmegaConf.merge(_schema(), cfg)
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


def without_hydra(cfg: DictConfig) -> DictConfig:
    """A composed config without its `hydra` node, as Hydra's copy-and-delete makes a job's config,
    without copying that node: interpolations into it fail, as in a job."""
    return OmegaConf.masked_copy(cfg, [k for k in cfg.keys() if k != "hydra"])


def task_config(cfg: DictConfig) -> Union[Dict[str, Any], DictConfig]:
    """What a job's config.yaml holds of a composed config: `without_hydra`'s, as a plain container
    (enums by name, as `OmegaConf.to_yaml` writes them) when none of its values is an
    interpolation, which is then the same read without copying the config (a fifth of the cost);
    else `without_hydra`'s config itself, where an interpolation into the node fails as in a job."""
    plain = {k: OmegaConf.to_container(v, enum_to_str=True) if isinstance(v, Container)
             else v.name if isinstance(v, enum.Enum) else v
             for k, v in cfg.items_ex(resolve=False, keys=[k for k in cfg.keys() if k != "hydra"])}
    return without_hydra(cfg) if _interpolates(plain) else plain


def _interpolates(value: Any) -> bool:
    """Whether a plain container holds a value OmegaConf would resolve (`${...}`, escaped or not),
    or anything but the plain values it unpacks to."""
    if isinstance(value, dict):
        return any(_interpolates(v) for v in value.values())
    if isinstance(value, list):
        return any(_interpolates(v) for v in value)
    return "${" in value if isinstance(value, str) else not isinstance(value, (int, float, type(None)))


def exact(d: Any, cls: type = MuseumConfig) -> Optional[Any]:
    """`d` as the schema's dataclass `cls` when it holds exactly its keys, each value of exactly its
    type (enums by name or as members, no interpolation), as a typed composed config, Hydra's
    config.yaml of one and a config's JSON record do; else None. Then the merge into the schema
    decides what `d` means (it converts, fills defaults, resolves) or names what is wrong: the same
    result where both apply, without the merge's deep copies (~25 ms a config). No value checks."""
    if not isinstance(d, dict) or d.keys() != _hints(cls).keys():
        return None
    out = {}
    for key, kind in _hints(cls).items():
        ok, out[key] = _exactly(kind, d[key])
        if not ok:
            return None
    return cls(**out)


def _exactly(kind: Any, v: Any) -> tuple:
    """(whether `v` is exactly of type `kind`, `v` as the schema holds it)."""
    if is_dataclass(kind):
        obj = exact(v, kind)
        return obj is not None, obj
    if isinstance(kind, type) and issubclass(kind, enum.Enum):
        if isinstance(v, kind):
            return True, v
        return (True, kind[v]) if type(v) is str and v in kind.__members__ else (False, None)
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin is typing.Union and type(None) in args:  # Optional[X]
        return (True, None) if v is None else _exactly(next(a for a in args if a is not type(None)), v)
    if origin is list:
        if type(v) is not list:
            return False, None
        items = [_exactly(args[0], x) for x in v]
        return all(ok for ok, _ in items), [x for _, x in items]
    if kind in (float, int, bool, str):  # type(): a bool is no int, an int no float, to OmegaConf
        return type(v) is kind and not (kind is str and "${" in v), v
    return False, None


@functools.lru_cache(maxsize=None)
def _hints(cls: type) -> Dict[str, Any]:
    return typing.get_type_hints(cls)


@functools.lru_cache(maxsize=None)
def _schema() -> DictConfig:
    """The schema as a structured config, built once (half of a `to_schema`): merging copies it."""
    return OmegaConf.structured(MuseumConfig)


def validate(c: MuseumConfig) -> None:
    """Value checks a type cannot express. Raises ConfigError naming the key."""
    w, t, s, tr, m = c.world, c.targets, c.search_policy, c.tracker, c.metrics
    for key in ("size", "dt", "sensor_range", "robot_speed", "robot_radius", "turn_rate_max"):
        _positive(f"world.{key}", getattr(w, key))
    if w.size > MAX_SIZE:
        _fail("world.size", f"must be <= {MAX_SIZE:g} m, got {w.size}")
    if w.robot_radius < MIN_ROBOT_RADIUS:
        _fail("world.robot_radius", f"must be >= {MIN_ROBOT_RADIUS:g} m, got {w.robot_radius}")
    # A memory cell smaller than the robot itself cannot be told apart by where the robot is.
    max_grid = math.floor(w.size / (2.0 * w.robot_radius))
    if not 1 <= w.grid <= max_grid:
        _fail("world.grid", f"must be in [1, {max_grid}] (cells of world.size/grid at least a robot diameter, "
              f"2 * world.robot_radius = {2.0 * w.robot_radius} m), got {w.grid}")
    if not 1 <= w.robots <= MAX_ROBOTS:
        _fail("world.robots", f"must be >= 1 and <= {MAX_ROBOTS}, got {w.robots}")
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

    if not 1 <= t.count <= MAX_TARGETS:
        _fail("targets.count", f"must be >= 1 (P needs targets) and <= {MAX_TARGETS}, got {t.count}")
    _positive("targets.speed", t.speed)
    if t.speed * w.dt >= w.size:
        _fail("targets.speed", f"{t.speed} m/s moves {t.speed * w.dt} m per step (world.dt), must be < world.size")
    _positive("targets.turn_rate", t.turn_rate)
    _unit("targets.preference", t.preference)
    _unit("targets.pause_prob", t.pause_prob)
    if t.pause_prob > 0.0:
        _positive("targets.pause_mean", t.pause_mean)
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
    # With scale_to_sensor the breakpoints and the good range are given for that sensor range.
    if tr.scale_to_sensor is not None:
        _positive("tracker.scale_to_sensor", tr.scale_to_sensor)
    k = 1.0 if tr.scale_to_sensor is None else w.sensor_range / tr.scale_to_sensor
    scaled = "" if k == 1.0 else f" (scaled by world.sensor_range / tracker.scale_to_sensor = {k:g})"
    if not tr.ro1 < tr.ro2 < tr.ro3 <= w.sensor_range / k:
        _fail("tracker.ro1/ro2/ro3", f"need ro1 < ro2 < ro3 <= world.sensor_range ({w.sensor_range}){scaled}, "
              f"got {tr.ro1}, {tr.ro2}, {tr.ro3}")
    _unit("tracker.edge_pull", tr.edge_pull)
    if not tr.rr1 < tr.rr2:
        _fail("tracker.rr1/rr2", f"need rr1 < rr2, got {tr.rr1}, {tr.rr2}")
    _unit("tracker.reduction_ratio", tr.reduction_ratio)
    if tr.good_range is not None and not 0.0 < tr.good_range * k <= w.sensor_range:
        _fail("tracker.good_range", f"must be in (0, world.sensor_range={w.sensor_range}]{scaled} or null, "
              f"got {tr.good_range}")

    _positive("search_policy.preference_add", s.preference_add)
    _positive("search_policy.preference_sub", s.preference_sub)
    if s.reselect_every < 0:
        _fail("search_policy.reselect_every", f"must be >= 0 steps (0 = only on arrival), got {s.reselect_every}")
    if s.arrive_radius is not None:
        _positive("search_policy.arrive_radius", s.arrive_radius)
    _positive("search_policy.walk_turn_rate", s.walk_turn_rate)
    if s.impl is not None and s.memory is not Memory.local:
        _fail("search_policy.impl", f"scores the local memory F: needs search_policy.memory=local, got {s.memory.name}")
    if c.policy.impl is not None:
        _check_policy(c)
    for hook, spec in zip(HOOKS, (tr.impl, s.impl)):
        if spec is not None:
            err = check_plugin(spec, hook)
            if err:
                _fail(hook.key, err)

    unknown = sorted(set(m.record) - set(METRIC_NAMES))
    if unknown:
        _fail("metrics.record", f"unknown metric(s) {unknown}; allowed: {list(METRIC_NAMES)}")
    if m.headline not in METRIC_NAMES:
        _fail("metrics.headline", f"unknown metric {m.headline!r}; allowed: {list(METRIC_NAMES)}")
    if m.headline not in m.record:
        _fail("metrics.headline", f"{m.headline!r} is printed for every job, so metrics.record must "
              f"include it, got metrics.record={list(m.record)}")
    if not 0.0 < m.ci_level < 1.0:
        _fail("metrics.ci_level", f"must be in (0, 1), got {m.ci_level}")
    if m.trajectory_every < 0:
        _fail("metrics.trajectory_every", f"must be >= 0, got {m.trajectory_every}")
    if m.fresh_after < 1:
        _fail("metrics.fresh_after", f"must be >= 1 step, got {m.fresh_after}")

    e = c.env
    for key, most in (("max_targets", MAX_TARGETS), ("max_robots", MAX_ROBOTS - 1)):
        cap = getattr(e, key)
        if cap is not None and not 0 <= cap <= most:
            _fail(f"env.{key}", f"must be >= 0 and <= {most} or null (all of them), got {cap}")
    if e.memory is ObservedMemory.own and s.memory is Memory.none:
        _fail("env.memory", "own observes the robot's table F: needs search_policy.memory=local or shared, got none")
    if e.memory is ObservedMemory.team and not (s.memory is Memory.shared and s.communication):
        _fail("env.memory", "team observes the team table G: needs search_policy.memory=shared with "
              f"search_policy.communication=true, got memory={s.memory.name}, communication={s.communication}")
    if e.memory is ObservedMemory.team and c.comm.imperfect():
        _fail("env.memory", "team observes the team table G over every robot's F, which imperfect communication "
              "(comm) leaves no robot holding: use own, or comm=perfect")
    if e.action_limit is not None:
        _positive("env.action_limit", e.action_limit)

    if c.episodes < 1:
        _fail("episodes", f"must be >= 1, got {c.episodes}")
    if c.steps < 1:
        _fail("steps", f"must be >= 1, got {c.steps}")
    if c.episode_offset < 0:
        _fail("episode_offset", f"must be >= 0, got {c.episode_offset}")
    if c.seed < 0:
        _fail("seed", f"must be >= 0, got {c.seed}")
    _check_comm(c)
    for key, value in (("steps", c.steps), ("episodes", c.episodes), ("episode_offset", c.episode_offset),
                       ("search_policy.reselect_every", s.reselect_every),
                       ("metrics.trajectory_every", m.trajectory_every), ("metrics.fresh_after", m.fresh_after)):
        if value >= MAX_COUNT:
            _fail(key, f"must be < 2**62, got {value}")
    lower = c.name.lower()  # case-insensitive file systems
    if not _NAME.fullmatch(c.name) or lower == FIGURES_DIR or lower.startswith(QUICK_PREFIX):
        _fail("name", f"must be a plain directory name of 1-100 letters, digits, '_', '.' or '-', not starting "
              f"with '.', '-' or {QUICK_PREFIX!r} and not {FIGURES_DIR!r} (the figures' folders), got {c.name!r}")
    _positive("max_memory_gb", c.max_memory_gb)
    need = memory_bytes(c)
    total = sum(need.values())
    if total > c.max_memory_gb * 1e9:
        part = max(need, key=need.get)
        _fail("max_memory_gb", f"the job needs about {total / 1e9:.3g} GB of arrays, above max_memory_gb="
              f"{c.max_memory_gb:g} ({part}: {need[part] / 1e9:.3g} GB); reduce them or raise max_memory_gb")


def _check_comm(c: MuseumConfig) -> None:
    """comm's ranges, and that an imperfect setting has a shared memory to act on."""
    k, s = c.comm, c.search_policy
    if k.range is not None and not k.range >= 0.0:
        _fail("comm.range", f"must be >= 0 m or null (unlimited), got {k.range}")
    _unit("comm.loss", k.loss)
    if not 0 <= k.delay < c.steps:
        _fail("comm.delay", f"must be >= 0 steps and below steps={c.steps}, got {k.delay}")
    if k.imperfect() and (s.goals is not Goals.team or s.occupied is not Occupied.ignore):
        _fail("comm", f"imperfect communication leaves each robot its own G, for the paper's one team goal: not "
              f"combinable with search_policy.goals={s.goals.name}, occupied={s.occupied.name}")
    if k.imperfect() and not (s.memory is Memory.shared and s.communication):
        _fail("comm", f"range, loss and delay act on the messages of shared memory: need search_policy.memory=shared "
              f"with communication=true, got memory={s.memory.name}, communication={str(s.communication).lower()}")


def _check_policy(c: MuseumConfig) -> None:
    """What a policy job needs of its config before its factory is built (jobs/run.py: `checked`
    builds it and asks it for actions on a probe observation)."""
    for key, spec in (("tracker.impl", c.tracker.impl), ("search_policy.impl", c.search_policy.impl)):
        if spec is not None:
            _fail("policy.impl", f"a policy drives the robots instead of the rules, whose plug-ins then do nothing: "
                  f"not combinable with {key}={spec}")
    if c.metrics.trajectory_every != 0:
        _fail("metrics.trajectory_every", f"must be 0 with a policy (policy.impl={c.policy.impl}): its episodes run "
              f"as one batch that records no trajectory, got {c.metrics.trajectory_every}")
    err = load_error(c.policy.impl, "policy")
    if err:
        _fail("policy.impl", f"{err} (a 'module:factory', museum_lab/policies/__init__.py says what it is called with)")


def check_launcher(launcher: Any) -> None:
    """The launcher setting Hydra passes on unchecked: joblib takes n_jobs=0 and fails with a
    traceback only once the sweep has started."""
    if "Joblib" in str(launcher.get("_target_")) and launcher.get("n_jobs") == 0:
        _fail("hydra.launcher.n_jobs", "must be a number of worker processes >= 1, or negative to count back "
              "from the number of cores (-1: all of them), got 0")


def memory_bytes(c: MuseumConfig) -> Dict[str, int]:
    """The largest arrays a job holds at once, in bytes, by what sizes them: one episode's state
    (kernel.new_state) plus the first episode's trajectory and every episode's visits and memory,
    which run.run keeps and stacks; a policy job's batch holds every episode's state at once.
    Vectors of robots and targets are left out: within the bounds on world.robots and
    targets.count they are a few MB."""
    w, C = c.world, c.world.grid ** 2
    every = c.metrics.trajectory_every
    frames = 0 if every == 0 else (c.steps - 1) // every + 1  # as params.n_frames
    box = 2 * int(w.sensor_range / (w.size / w.grid)) + 3  # cells a robot may observe, per side
    reach = max(w.sensor_range, c.tracker.rr2, 2.0 * w.robot_radius)
    grids = 8 * (w.robots * (5 * C + box * box) + 7 * C + box * box)
    need = {
        # F1, F2, seen, looked, held per robot and cell, the observable-cell lists; ~7 arrays per cell
        "memory grids (world.robots x world.grid^2)": grids,
        # robot cells a reach wide: a list, then an array (counted also where small swarms skip it)
        "robot neighbour grid ((world.size / sensor or repulsion reach)^2)": 16 * int(w.size / reach) ** 2,
        # each robot's copies of the tables, and the tables sent in the last comm.delay + 1 steps
        "messages (comm: world.robots^2 x world.grid^2, comm.delay)":
            16 * w.robots * C * (w.robots + c.comm.delay + 1) if c.comm.imperfect() else 0,
        # positions of robots and targets, and the memory grid, per frame: being filled and kept
        "trajectory (steps / metrics.trajectory_every frames)":
            16 * frames * (3 * (w.robots + c.targets.count) + C),
        "per-episode visits and memory (episodes x world.grid^2)": 32 * c.episodes * C,
    }
    if c.policy.impl is not None:
        # each museum's grids, its robots' seen-target tables (state.py: saw_step, saw_phase) and
        # observation rows (as engine/observe.py's Layout.size: 7 own slots, 7 a target, 4 a robot)
        e = c.env
        row = (7 + 7 * (c.targets.count if e.max_targets is None else e.max_targets)
               + 4 * (w.robots - 1 if e.max_robots is None else e.max_robots) + (C if e.memory else 0))
        need["policy batch (episodes x (memory grids + world.robots x (2 x targets.count + observation)))"] = \
            c.episodes * (grids + 8 * w.robots * (2 * c.targets.count + row))
    return need


def _check_point(key: str, p: List[float], size: float) -> None:
    if len(p) < 2 or not all(0.0 <= v <= size for v in p[:2]):
        _fail(key, f"{list(p)} must be inside the arena [0, {size}] x [0, {size}]")


def _in_obstacle(p: List[float], obstacles: List[List[float]]) -> bool:
    return any((p[0] - o[0]) ** 2 + (p[1] - o[1]) ** 2 < o[2] ** 2 for o in obstacles)


def _obstacle_area(obstacles: List[List[float]]) -> float:
    return sum(math.pi * o[2] ** 2 for o in obstacles if len(o) == 3)
