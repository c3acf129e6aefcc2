"""Validation before simulation: every bad input fails at composition or in `validate`, with a
message naming the key (and the allowed values where the check has them), before anything runs.

One table drives both paths: in-process (compose + `to_schema`, every row) and the real CLI
(a handful of rows, single runs and `-m` sweeps, including a sweep where only one job is bad),
which must exit non-zero and leave the outputs root empty.
"""

from __future__ import annotations

import copy
import functools
import math
import typing
from dataclasses import fields, is_dataclass

import numpy as np
import pytest
from hydra.errors import HydraException

from museum_lab.config import compose, schema
from museum_lab.config.validate import FIGURES_DIR, QUICK_PREFIX, ConfigError, memory_bytes, to_schema, validate
from museum_lab.engine import kernel
from museum_lab.jobs import records, tree
from museum_lab.model import params
from museum_lab.report import aggregate

DOOR_IN_ROOM = "world.doors=[[2.0,2.0]]"
# id -> (overrides, substrings the message must contain: the key first, then the allowed range)
BAD = {
    # typo'd keys, one per group and at top level (Hydra: not in the struct)
    "typo world": (["world.sensro_range=1"], ["world.sensro_range"]),
    "typo targets": (["targets.cont=3"], ["targets.cont"]),
    "typo search_policy": (["search_policy.memroy=local"], ["search_policy.memroy"]),
    "typo tracker": (["tracker.good_rang=0.3"], ["tracker.good_rang"]),
    "typo metrics": (["metrics.heading=P"], ["metrics.heading"]),
    "typo top level": (["episode=3"], ["episode"]),
    # `+new.key=` passes Hydra; the schema merge must catch it and list the allowed keys
    "plus new top-level key": (["+new.key=1"], ["Key 'new' not in 'MuseumConfig'", "allowed: ['world'"]),
    "plus new scalar key": (["+seeds=3"], ["seeds", "allowed:"]),
    "plus new key world": (["+world.walls=4"], ["world.walls", "allowed: ['size'"]),
    "plus new key targets": (["+targets.colour=1"], ["targets.colour", "allowed:"]),
    "plus new key search_policy": (["+search_policy.budget=1"], ["search_policy.budget", "allowed:"]),
    "plus new key tracker": (["+tracker.reduction_rate=0.5"], ["tracker.reduction_rate", "'reduction_ratio'"]),
    "plus new key metrics": (["+metrics.extra=1"], ["metrics.extra", "allowed:"]),
    # wrong types
    "word for float": (["world.size=abc"], ["world.size", "Float"]),
    "float for int": (["world.robots=1.5"], ["world.robots", "Integer"]),
    "word for int": (["targets.count=three"], ["targets.count", "Integer"]),
    "word for optional float": (["tracker.good_range=far"], ["tracker.good_range", "Float"]),
    "word for bool": (["force=maybe"], ["force", "valid bool"]),
    "scalar for list": (["world.doors=3"], ["world.doors"]),
    "int inside float list": (["world.obstacles=[[1,1,0.5]]"], ["world.obstacles", "float"]),
    "unknown enum value": (["tracker.weighting=farthest"], ["tracker.weighting", "farther"]),
    "unknown memory value": (["search_policy.memory=global"], ["search_policy.memory", "shared"]),
    # unknown group options (Hydra lists the available ones)
    "unknown world option": (["world=bogus"], ["world/bogus", "search"]),
    "unknown targets option": (["targets=bogus"], ["targets/bogus", "doors"]),
    "unknown tracker option": (["tracker=bogus"], ["tracker/bogus", "conditional"]),
    "unknown search_policy option": (["search_policy=bogus"], ["search_policy/bogus", "shared"]),
    "unknown metrics option": (["metrics=bogus"], ["metrics/bogus", "trajectory"]),
    "unknown experiment": (["+experiment=bogus"], ["experiment/bogus", "tracking_goodrange"]),
    "typo'd group option": (["tracker=conditionl"], ["tracker/conditionl", "conditional"]),
    # non-positive sizes, rates and counts
    "zero sensor range": (["world.sensor_range=0"], ["world.sensor_range", "> 0"]),
    "negative sensor range": (["world.sensor_range=-0.5"], ["world.sensor_range", "> 0"]),
    "sensor range beyond diagonal": (["world.sensor_range=8"], ["world.sensor_range", "<= the arena diagonal (7.071 m)"]),
    "zero robot speed": (["world.robot_speed=0"], ["world.robot_speed", "> 0"]),
    "negative target speed": (["targets.speed=-0.1"], ["targets.speed", "> 0"]),
    "target crossing the arena per step": (["targets.speed=200"], ["targets.speed", "< world.size"]),
    "zero arena": (["world.size=0"], ["world.size", "> 0"]),
    "negative arena": (["world.size=-5"], ["world.size", "> 0"]),
    "nan arena": (["world.size=nan"], ["world.size", "> 0"]),
    "zero time step": (["world.dt=0"], ["world.dt", "> 0"]),
    "zero robot radius": (["world.robot_radius=0"], ["world.robot_radius", "> 0"]),
    "zero turn rate": (["targets.turn_rate=0"], ["targets.turn_rate", "> 0"]),
    "zero episodes": (["episodes=0"], ["episodes", ">= 1"]),
    "negative episodes": (["episodes=-1"], ["episodes", ">= 1"]),
    "zero steps": (["steps=0"], ["steps", ">= 1"]),
    "negative steps": (["steps=-5"], ["steps", ">= 1"]),
    "negative episode offset": (["episode_offset=-1"], ["episode_offset", ">= 0"]),
    "negative seed": (["seed=-1"], ["seed", ">= 0"]),
    "no robots": (["world.robots=0"], ["world.robots", ">= 1"]),
    "no targets": (["targets.count=0"], ["targets.count", ">= 1"]),
    "no targets for doors": (["targets=doors", "targets.count=0"], ["targets.count", ">= 1"]),
    # force breakpoints: Ro1 < Ro2 < Ro3 <= sensor range, Rr1 < Rr2
    "ro1 above ro2": (["tracker.ro1=0.35"], ["tracker.ro1/ro2/ro3", "ro1 < ro2 < ro3 <= world.sensor_range"]),
    "ro2 equal ro3": (["tracker.ro2=0.4"], ["tracker.ro1/ro2/ro3", "ro1 < ro2 < ro3"]),
    "ro3 beyond sensor": (["tracker.ro3=0.6"], ["tracker.ro1/ro2/ro3", "world.sensor_range (0.5)"]),
    "zero ro1": (["tracker.ro1=0"], ["tracker.ro1", "> 0"]),
    "rr1 above rr2": (["tracker.rr1=0.6"], ["tracker.rr1/rr2", "rr1 < rr2"]),
    "rr1 equal rr2": (["tracker.rr1=0.5"], ["tracker.rr1/rr2", "rr1 < rr2"]),
    # good range and reduction ratio
    "zero good range": (["tracker.good_range=0"], ["tracker.good_range", "(0, world.sensor_range=0.5]"]),
    "negative good range": (["tracker.good_range=-0.1"], ["tracker.good_range", "(0, world.sensor_range"]),
    "good range beyond sensor": (["tracker.good_range=0.9"], ["tracker.good_range", "(0, world.sensor_range"]),
    "reduction ratio above 1": (["tracker.reduction_ratio=1.5"], ["tracker.reduction_ratio", "[0, 1]"]),
    "negative reduction ratio": (["tracker.reduction_ratio=-0.1"], ["tracker.reduction_ratio", "[0, 1]"]),
    # grid: at least one cell, and cells no smaller than a robot diameter (5 m / 0.07 m -> 71)
    "zero grid": (["world.grid=0"], ["world.grid", "[1, 71]"]),
    "negative grid": (["world.grid=-3"], ["world.grid", "[1, 71]"]),
    "grid cells smaller than a robot": (["world.grid=72"], ["world.grid", "robot diameter"]),
    "grid far too fine": (["world.grid=1000"], ["world.grid", "[1, 71]"]),
    # preferred area (grid rows/cols) and doors inside the arena
    "preferred area beyond grid": (["targets.preferred_area=[5,12,5,7]"], ["targets.preferred_area", "< world.grid"]),
    "preferred area negative": (["targets.preferred_area=[-1,2,5,7]"], ["targets.preferred_area", "0 <= row0"]),
    "preferred area reversed": (["targets.preferred_area=[7,5,5,7]"], ["targets.preferred_area", "row0 <= row1"]),
    "preferred area too short": (["targets.preferred_area=[5,7,5]"], ["targets.preferred_area", "[row0, row1, col0, col1]"]),
    "door outside arena": (["world.doors=[[6.0,0.0]]"], ["world.doors[0]", "inside the arena"]),
    "door below arena": (["world.doors=[[1.0,-1.0]]"], ["world.doors[0]", "inside the arena"]),
    "door not on a wall": ([DOOR_IN_ROOM], ["world.doors[0]", "not on a wall"]),
    "doors scenario without doors": (["targets=doors", "world.doors=[]"], ["world.doors", "at least one door"]),
    # obstacles: inside the arena, disjoint, not covering start positions
    "obstacle covers a robot start": (["world.obstacles=[[1.0,1.0,0.5]]",
                                       "world.robot_starts=[[1.2,1.0],[3.0,3.0],[4.0,4.0]]"],
                                      ["world.robot_starts[0]", "inside an obstacle"]),
    "obstacle centre outside arena": (["world.obstacles=[[6.0,1.0,0.5]]"], ["world.obstacles[0]", "inside the arena"]),
    "obstacle crossing a wall": (["world.obstacles=[[0.2,2.5,0.5]]"], ["world.obstacles[0]", "distance to every wall"]),
    "overlapping obstacles": (["world.obstacles=[[2.0,2.5,0.5],[2.5,2.5,0.5]]"],
                              ["world.obstacles[1]", "overlaps world.obstacles[0]"]),
    "obstacle without radius": (["world.obstacles=[[1.0,1.0]]"], ["world.obstacles[0]", "[x, y, radius]"]),
    "obstacle of zero radius": (["world.obstacles=[[1.0,1.0,0.0]]"], ["world.obstacles[0] radius", "> 0"]),
    "robot starts miscounted": (["world.robot_starts=[[1.0,1.0]]"], ["world.robot_starts", "needs 3 entries"]),
    "robot start outside arena": (["world.robot_starts=[[1.0,1.0],[3.0,3.0],[9.0,4.0]]"],
                                  ["world.robot_starts[2]", "inside the arena"]),
    # preference and other unit intervals
    "preference above 1": (["targets.preference=1.5"], ["targets.preference", "[0, 1]"]),
    "negative preference": (["targets.preference=-0.1"], ["targets.preference", "[0, 1]"]),
    "time spread of 1": (["targets.time_spread=1.0"], ["targets.time_spread", "[0, 1)"]),
    "zero stay time at doors": (["targets=doors", "targets.stay_mean=0"], ["targets.stay_mean", "> 0"]),
    "zero memory increment": (["search_policy=local", "search_policy.preference_add=0"],
                              ["search_policy.preference_add", "> 0"]),
    "negative reselection period": (["search_policy.reselect_every=-1"], ["search_policy.reselect_every", ">= 0"]),
    "negative comm range": (["search_policy=shared", "comm.range=-1"], ["comm.range", ">= 0"]),
    "comm loss above 1": (["search_policy=shared", "comm.loss=1.5"], ["comm.loss", "[0, 1]"]),
    "comm delay past the episode": (["search_policy=shared", "steps=100", "comm.delay=100"],
                                    ["comm.delay", "below steps=100"]),
    "comm with a memory design": (["search_policy=shared", "memory_design=spread", "comm.loss=0.5"],
                                  ["comm", "goals=spread"]),
    "comm without shared memory": (["search_policy=local", "comm=lossy"], ["comm", "search_policy.memory=shared"]),
    "comm without communication": (["search_policy=shared_nocomm", "comm.range=1"],
                                   ["comm", "communication=false"]),
    "zero arrive radius": (["search_policy.arrive_radius=0"], ["search_policy.arrive_radius", "> 0"]),
    # metrics
    "unknown recorded metric": (["metrics.record=[P,Q]"], ["metrics.record", "allowed:"]),
    "unknown headline": (["metrics.headline=Q"], ["metrics.headline", "allowed:"]),
    "ci level of 1": (["metrics.ci_level=1.0"], ["metrics.ci_level", "(0, 1)"]),
    "negative trajectory period": (["metrics.trajectory_every=-1"], ["metrics.trajectory_every", ">= 0"]),
    "fresh ground after 0 steps": (["metrics.fresh_after=0"], ["metrics.fresh_after", ">= 1"]),
    "name with a slash": (["name=a/b"], ["name", "directory name"]),
    # what museum_lab.env observes
    "negative target cap": (["env.max_targets=-1"], ["env.max_targets", ">= 0"]),
    "negative robot cap": (["env.max_robots=-1"], ["env.max_robots", ">= 0"]),
    "robot cap beyond the swarm limit": (["env.max_robots=1000"], ["env.max_robots", "<= 999"]),
    "own memory without memory": (["env.memory=own"], ["env.memory", "search_policy.memory=local or shared"]),
    "team memory of local memories": (["search_policy=local", "env.memory=team"],
                                      ["env.memory", "memory=local, communication=True"]),
    "team memory without communication": (["search_policy=shared_nocomm", "env.memory=team"],
                                          ["env.memory", "communication=False"]),
    "zero action limit": (["env.action_limit=0"], ["env.action_limit", "> 0"]),
    "infinite action limit": (["env.action_limit=inf"], ["env.action_limit", "> 0"]),
    # values whose arithmetic in the checks overflowed (an OverflowError, and a job folder left behind)
    "subnormal robot radius": (["world.robot_radius=1e-320"], ["world.robot_radius", ">= 1e-06 m"]),
    "astronomic arena": (["world.doors=[]", "world.size=1e308"], ["world.size", "<= 10000 m"]),
    # a headline that is not recorded (the job ran, then failed on the missing summary entry)
    "headline not recorded": (["metrics.record=[pf]"], ["metrics.headline", "metrics.record=['pf']"]),
    # names that leave the outputs root or that aggregation skips
    "name dot dot": (["name=.."], ["name", "directory name"]),
    "name dot": (["name=."], ["name", "directory name"]),
    "hidden name": (["name=.hidden"], ["name", "not starting with '.'"]),
    "name of the figures folder": (["name=figures"], ["name", "'figures'"]),
    "name of the figures folder, capitalised": (["name=Figures"], ["name", "'figures'"]),
    "name of a quick run's figures folder": (["name=figures-quick-e2"], ["name", "'figures-quick'"]),
    "empty name": (["name=''"], ["name", "directory name"]),
    "name with a space": (["name='my run'"], ["name", "letters, digits"]),
    "name too long": ([f"name={'a' * 101}"], ["name", "1-100"]),
    # counts the engine's int64 parameters cannot hold
    "steps beyond int64": (["steps=1000000000000000000000000"], ["steps", "< 2**62"]),
    "trajectory period beyond int64": (["metrics.trajectory_every=100000000000000000000000"],
                                       ["metrics.trajectory_every", "< 2**62"]),
    # swarms whose cost explodes, and jobs whose arrays do not fit the memory limit
    "too many robots": (["world.robots=100000"], ["world.robots", "<= 1000"]),
    "too many targets": (["targets.count=100000"], ["targets.count", "<= 10000"]),
    "memory grid too fine": (["world.robot_radius=1e-5", "world.grid=100000"],
                             ["max_memory_gb", "world.grid^2", "above max_memory_gb=4"]),
    "trajectory too long": (["metrics.trajectory_every=1", "steps=100000000"],
                            ["max_memory_gb", "metrics.trajectory_every"]),
    "too many episodes kept": (["episodes=100000000"], ["max_memory_gb", "episodes x world.grid^2"]),
    "zero memory limit": (["max_memory_gb=0"], ["max_memory_gb", "> 0"]),
}


@pytest.fixture(scope="session")  # a helper over session fixtures
def rejection(compose_cfg):
    def rejection_(overrides) -> str:
        """The error a Python caller gets, with Hydra's OmegaConf cause (which carries key and type)."""
        with pytest.raises((HydraException, ConfigError)) as info:
            to_schema(compose_cfg(*overrides))
        e = info.value
        return f"{e}\n{e.__cause__ or ''}"

    return rejection_

def test_plain_names_are_accepted(compose_cfg):
    for name in ("tracking_goodrange", "run-2", "v1.5", "_scratch", "A" * 100):
        assert to_schema(compose_cfg(f"name={name}")).name == name


def test_the_reserved_names_are_the_figures_folders(tmp_path):
    assert FIGURES_DIR == aggregate.FIGURES_DIR
    assert tree.figures_dir(tmp_path) == tmp_path / FIGURES_DIR
    assert tree.figures_dir(tmp_path, 10, 20000).name.startswith(QUICK_PREFIX)


def test_a_job_above_the_memory_limit_runs_when_the_limit_is_raised(compose_cfg):
    assert to_schema(compose_cfg("metrics.trajectory_every=1", "steps=100000000", "max_memory_gb=1000"))


def test_the_memory_limit_is_not_part_of_what_a_job_simulates(compose_cfg):
    """Not hashed, so results computed before the key existed, or under another limit, still count."""
    default, raised = to_schema(compose_cfg()), to_schema(compose_cfg("max_memory_gb=64"))
    assert records.config_hash(default) == records.config_hash(raised)


def test_the_fresh_ground_period_is_part_of_what_a_job_computes(compose_cfg):
    """metrics.fresh_after changes fresh_rate: a job under another period is another job."""
    default, longer = to_schema(compose_cfg()), to_schema(compose_cfg("metrics.fresh_after=2000"))
    assert records.config_hash(default) != records.config_hash(longer)


def test_the_printed_headline_is_not_part_of_what_a_job_simulates(compose_cfg):
    """Fig. 3's sweep prints search steps, Fig. 6's P: their equal jobs stay one job (jobs/twins.py)."""
    p, ss = to_schema(compose_cfg()), to_schema(compose_cfg("metrics.headline=ss_new"))
    assert p.metrics.headline != ss.metrics.headline
    assert records.config_hash(p) == records.config_hash(ss)


def _numeric_keys(cls=schema.MuseumConfig, prefix=""):
    """(key, type) of every number in the schema."""
    hints = typing.get_type_hints(cls)
    for f in fields(cls):
        if is_dataclass(hints[f.name]):
            yield from _numeric_keys(hints[f.name], f"{prefix}{f.name}.")
        elif hints[f.name] in (int, float, typing.Optional[float]):
            yield f"{prefix}{f.name}", int if hints[f.name] is int else float


def _set(c: schema.MuseumConfig, key: str, value) -> schema.MuseumConfig:
    c = copy.deepcopy(c)
    *path, name = key.split(".")
    setattr(functools.reduce(getattr, path, c), name, value)
    return c


EXTREMES = {float: (1e-320, 5e-324, 1e308, -1e308, math.inf, -math.inf), int: (10 ** 30, -(10 ** 30), 2 ** 63)}
# Lists of numbers: each extreme as every coordinate, and as a radius.
LIST_EXTREMES = {"world.doors": (float, lambda v: [[v, 0.0]]), "world.obstacles": (float, lambda v: [[2.5, 2.5, v]]),
                 "world.robot_starts": (float, lambda v: [[v, v]] * 3),
                 "targets.preferred_area": (int, lambda v: [0, v, 0, v])}


def test_extreme_numbers_anywhere_are_rejected_as_config_errors_or_pack():
    """Nothing but a ConfigError leaves validation (Preflight stops a job only on that), whatever
    the number in whichever key, with and without doors; a config that passes packs for the engine.
    The values are typed as the schema merge leaves them."""
    keys = dict(_numeric_keys())
    assert {"world.robot_radius", "tracker.good_range", "steps", "max_memory_gb"} <= set(keys)
    cases = [(k, v) for k, kind in keys.items() for v in EXTREMES[kind]]
    cases += [(k, make(v)) for k, (kind, make) in LIST_EXTREMES.items() for v in EXTREMES[kind]]
    no_doors = _set(schema.MuseumConfig(), "world.doors", [])
    escaped = []
    for key, value in cases:
        for base in (schema.MuseumConfig(), no_doors):
            try:
                params.pack(to_schema(_set(base, key, value)))
            except ConfigError:
                pass
            except Exception as e:  # noqa: BLE001 - the point: nothing else may escape
                doors = "default" if base.world.doors else "[]"
                escaped.append(f"{key}={value!r} (doors={doors}): {type(e).__name__}: {e}")
    assert not escaped, "\n".join(escaped)


@pytest.mark.parametrize("comm", [(), ("search_policy=shared", "comm.delay=40")], ids=["perfect", "delayed"])
def test_the_memory_estimate_covers_what_an_episode_allocates(compose_cfg, comm):
    """memory_bytes counts at least every array kernel.new_state allocates, and not wildly more."""
    c = to_schema(compose_cfg("world.grid=71", "world.robots=20", "metrics.trajectory_every=10", "steps=1000", *comm))
    allocated = sum(a.nbytes for part in kernel.new_state(params.pack(c), 0)
                    for a in (part if isinstance(part, tuple) else (part,)) if isinstance(a, np.ndarray))
    kept = 16 * c.episodes * c.world.grid ** 2  # run.run keeps every episode's visits and memory
    estimate = sum(memory_bytes(c).values())
    assert allocated + kept <= estimate < 3 * (allocated + kept)


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_rejected_naming_the_key_and_range(rejection, case):
    overrides, expected = BAD[case]
    message = rejection(overrides)
    for part in expected:
        assert part in message, message


def test_an_unknown_group_option_is_one_line_with_the_nearest_option_or_the_options(compose_cfg):
    """What the command line prints (compose.error_message): the group's options, not its schema base."""
    def said(override: str) -> str:
        with pytest.raises(HydraException) as info:
            compose_cfg(override)
        return compose.error_message(info.value)

    assert said("tracker=conditionl") == "unknown option tracker/conditionl; did you mean tracker/conditional?"
    listed = said("tracker=bogus")
    assert listed.startswith("unknown option tracker/bogus; tracker has conditional, ") and "base_tracker" not in listed
    assert "\n" not in listed


def test_the_table_rows_are_bad_only_in_the_named_way(compose_cfg):
    """Each row breaks one thing: the same config without its last override is valid."""
    for case, (overrides, _) in BAD.items():
        if len(overrides) > 1:
            to_schema(compose_cfg(*overrides[:-1]))


# id -> (command line, row of BAD whose key the message must name)
TINY = ["episodes=1", "steps=10"]
CLI = {
    "single run, typo": (["world.sensro_range=1"], "typo world"),
    "single run, range": (["tracker.good_range=0.9"], "good range beyond sensor"),
    "sweep, one job out of range": (["-m", "+experiment=tracking_goodrange", "tracker.good_range=0.3,0.9"],
                                    "good range beyond sensor"),
    "sweep, one group option unknown": (["-m", "tracker=pure,bogus"], "unknown tracker option"),
    "sweep, plus key": (["-m", "hydra/launcher=basic", "+metrics.extra=1,2"], "plus new key metrics"),
    "single run, subnormal robot radius": (["world.robot_radius=1e-320"], "subnormal robot radius"),
    "single run, astronomic arena": (["world.size=1e308", "world.doors=[]"], "astronomic arena"),
    "single run, headline not recorded": (["metrics.record=[pf]"], "headline not recorded"),
    "single run, name ..": (["name=.."], "name dot dot"),
    "sweep, name ..": (["-m", "name=..", "seed=1,2"], "name dot dot"),
    "single run, name figures": (["name=figures"], "name of the figures folder"),
    "single run, hidden name": (["name=.hidden"], "hidden name"),
    "single run, memory grid too fine": (["world.robot_radius=1e-5", "world.grid=100000"], "memory grid too fine"),
    "single run, trajectory too long": (["metrics.trajectory_every=1", "steps=100000000"], "trajectory too long"),
    "single run, too many robots": (["world.robots=100000"], "too many robots"),
}


def _command(args):
    """The row's arguments plus TINY's overrides of keys the row leaves alone (short if not rejected)."""
    own = {a.split("=")[0] for a in args}
    return [*args, *(t for t in TINY if t.split("=")[0] not in own)]


@pytest.fixture(scope="module")
def cli_runs(finish_cli, start_cli, tmp_path_factory):
    """All command lines at once (each is an interpreter start-up), each with its own outputs root."""
    root = tmp_path_factory.mktemp("validation_cli")
    started = {case: (start_cli(_command(args), root / str(i)), root / str(i))
               for i, (case, (args, _)) in enumerate(CLI.items())}
    return {case: (finish_cli(proc), out) for case, (proc, out) in started.items()}


@pytest.mark.xdist_group("validation_cli")  # one worker: `cli_runs` (module scope) starts them all once
@pytest.mark.parametrize("case", list(CLI))
def test_cli_exits_nonzero_naming_the_key_and_writes_nothing(case, cli_runs):
    done, outputs = cli_runs[case]
    key = BAD[CLI[case][1]][1][0]
    assert done.returncode == 2, done.stdout + done.stderr  # Hydra's own composition errors too
    assert key in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
    assert list(outputs.iterdir()) == []  # no job dir, no multirun.yaml, no log
    assert sorted(p.name for p in outputs.parent.iterdir()) == sorted(str(i) for i in range(len(CLI)))  # name=..
    if "-m" in CLI[case][0]:
        # Preflight rejected the sweep (exit 2) before Hydra's sweeper wrote anything
        assert done.returncode == 2 and "[sweep job:" in done.stderr, done.stderr
