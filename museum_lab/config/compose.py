"""The one place that turns conf/ into configs: compose a command line's config, expand a sweep
into its jobs' override lists and compose each job as Hydra's launchers compose it, and type them.
Hydra's public API only: its compose API, its override parser and its config loader's interface.

A sweep's jobs are composed once per combination of config-group choices (Hydra's composition
costs 0.1-0.2 s); a job's plain `key=value` overrides are then set on a copy of its combination's
config, as Hydra sets them after composing (tests/app/test_sweeps.py holds every job to what
Hydra's own `load_sweep_config` composes)."""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import itertools
import pickle
import re
import sys
from pathlib import Path
from typing import Dict, FrozenSet, Iterator, List, Sequence, Tuple

from omegaconf import DictConfig, OmegaConf, open_dict
from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

from . import schema
from .schema import MuseumConfig, register
from .validate import to_schema

# Absolute, so the app works from any working directory and outside `__main__`.
CONF_DIR = str(Path(__file__).resolve().parent.parent.parent / "conf")
_PARSED_MAX = 10_000  # overrides a sweep keeps parsed (Sweep._parse)


@contextlib.contextmanager
def session() -> Iterator[None]:
    """Hydra's compose API, initialised on conf/ unless a running app (or an enclosing session)
    already did; initialising costs ~0.05 s, so a caller composing many configs holds one."""
    from hydra import initialize_config_dir
    from hydra.core.config_store import ConfigStore
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        yield
        return
    if "museum_schema.yaml" not in ConfigStore.instance().repo:  # the app registers it as it loads (~0.04 s)
        register()
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3", job_name="museum_lab"):
        yield


def _parser():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create()


def _keep(cfg) -> bytes:
    """`cfg` pickled, for `_copy`."""
    return pickle.dumps(cfg, pickle.HIGHEST_PROTOCOL)


def _copy(pickled: bytes):
    """A copy of a config kept pickled (`_keep`): a deep copy, metadata and flags included
    (OmegaConf's own pickling), at a fifth of `copy.deepcopy`'s cost, most of a sweep's planning.
    Only of bytes this process pickled itself: never of anything read from a file (the one
    unpickling the package does, tested)."""
    return pickle.loads(pickled)


def compose(overrides: Sequence[str] = (), hydra_config: bool = False) -> DictConfig:
    """The config `python -m museum_lab <overrides>` composes (with its `hydra` node if asked)."""
    from hydra import compose as hydra_compose

    with session():
        return hydra_compose(config_name="config", overrides=list(overrides), return_hydra_config=hydra_config)


def error_message(e: Exception) -> str:
    """What composing a command line raised, for its user: an unknown key or group option with the
    nearest known one (a key in an override, or in a config file named with its line), else Hydra's
    message (names the override) without its search path, plus its OmegaConf cause (the type)."""
    cause = e.__cause__
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and isinstance(cause.parent_node, DictConfig):
        # An override of a key the struct lacks: Hydra's hint (`+key=`) would only move the error.
        return unknown_key(str(cause.full_key), list(cause.parent_node.keys()), "." not in str(cause.full_key))
    missing, options = getattr(e, "missing_cfg_file", None), getattr(e, "options", None)
    if missing and options is not None:  # Hydra's MissingConfigException: a group option not in conf/
        return unknown_option(missing, options)
    in_file = _IN_FILE.match(str(e))
    if in_file is not None:
        return _in_file(*in_file.groups())
    text = str(e).split("Config search path")[0].strip()
    if cause is not None:
        text += "\n" + str(cause).splitlines()[0]
    return text


# Hydra's message for an OmegaConf error merging a config file: its config path, error, full key.
_IN_FILE = re.compile(r"In '([^']+)': \w+ raised while composing config:\n(.*)\n(?:.*\n)*?\s*full_key: (\S+)")
_NOT_IN = re.compile(r"Key '[^']+' not in '(\w+)'")


def unknown_key(full_key: str, known: Sequence[str], top_level: bool) -> str:
    """`unknown key a.b; did you mean a.c?` (difflib's nearest of the node's `known` keys, and of
    the config groups at top level), else the node's keys."""
    parent, _, name = full_key.rpartition(".")
    # A group the config does not hold yet (experiment, scenario) is added with `+`.
    spelled = {**{g: f"+{g}" for g in (_groups() if top_level else ())}, **{k: f"{parent}.{k}".lstrip(".") for k in known}}
    near = difflib.get_close_matches(name, list(spelled), n=1)
    if near:
        return f"unknown key {full_key}; did you mean {spelled[near[0]]}?"
    return f"unknown key {full_key}; {parent or 'the config'} has {', '.join(known)}"


def unknown_option(missing: str, options: Sequence[str]) -> str:
    """`unknown option tracker/conditionl; did you mean tracker/conditional?` (difflib's nearest),
    else the group's options; its schema base (`base_<group>`, schema.register) is none of them."""
    group, _, name = missing.rpartition("/")
    real = [o for o in options if o != f"base_{group.rpartition('/')[2]}"]
    near = difflib.get_close_matches(name, real, n=1)
    if near:
        return f"unknown option {missing}; did you mean {group}/{near[0]}?"
    return f"unknown option {missing}; {group} has {', '.join(real)}"


def _groups() -> List[str]:
    """conf/'s config groups (`+experiment=` among them)."""
    return sorted(p.name for p in Path(CONF_DIR).iterdir() if p.is_dir())


def _in_file(config_path: str, error: str, full_key: str) -> str:
    """One line for an error in a config file: the file and the key's line, found by scanning the
    file for the key (Hydra names the config path and the key only)."""
    name = full_key.rpartition(".")[2]
    owner = _NOT_IN.match(error)
    node = getattr(schema, owner.group(1), None) if owner else None  # the schema dataclass lacking the key
    what = (unknown_key(full_key, [f.name for f in dataclasses.fields(node)], False)
            if dataclasses.is_dataclass(node) else f"{full_key}: {error}")
    for folder in _search_dirs():  # Hydra's order: the first folder holding the config wins
        file = Path(folder) / f"{config_path}.yaml"
        if file.is_file():
            lines = file.read_text().splitlines()
            line = next((i for i, text in enumerate(lines, 1) if re.match(rf"\s*{re.escape(name)}\s*:", text)), None)
            return f"{file}{f', line {line}' if line else ''}: {what}"
    return f"in config {config_path}: {what}"


def _search_dirs() -> List[str]:
    """The folders config files come from: conf/, then those of the command line's
    hydra.searchpath, as Hydra appends them (its own search path is gone once composing failed)."""
    folders = [CONF_DIR]
    for arg in sys.argv[1:]:
        if arg.startswith("hydra.searchpath="):
            with contextlib.suppress(Exception):  # Hydra reports an unparsable one itself
                (override,) = _parser().parse_overrides([arg])
                folders += [p[len("file://"):] for p in override.value() if str(p).startswith("file://")]
    return folders


def load(overrides: Sequence[str] = ()) -> MuseumConfig:
    """`compose` then validate: the typed config of one command line."""
    return to_schema(compose(overrides))


def _dirname(task: Sequence, dirname: DictConfig) -> str:
    """hydra.job.override_dirname of these task overrides, by the rule Hydra states for it
    (hydra.job.config.override_dirname: keys excluded, sorted, joined)."""
    lines = sorted(o.input_line for o in task if o.key_or_group not in dirname.exclude_keys)
    return re.sub("=", dirname.kv_sep, dirname.item_sep.join(lines))


def _record(cfg: DictConfig, every: Sequence) -> None:
    """Set the overrides a composed config records (hydra.overrides, hydra.job.override_dirname)
    to `every` parsed override of its command line, as Hydra records them."""
    task = [o for o in every if not o.is_hydra_override()]
    with open_dict(cfg.hydra):
        cfg.hydra.overrides.hydra = [o.input_line for o in every if o.is_hydra_override()]
        cfg.hydra.overrides.task = [o.input_line for o in task]
        cfg.hydra.job.override_dirname = _dirname(task, cfg.hydra.job.config.override_dirname)


def multirun_config(overrides: Sequence[str]) -> DictConfig:
    """The sweep's own config (its `hydra` node included), as `python -m museum_lab <overrides> -m`
    composes it before its sweeper expands the jobs: Hydra leaves the sweep overrides out of the
    composition and records them with the others; its command line adds `hydra.mode` so."""
    from hydra.errors import ConfigCompositionException

    every = _parser().parse_overrides([*overrides, "hydra.mode=MULTIRUN"])
    for o in every:
        if o.is_sweep_override() and o.is_hydra_override():
            raise ConfigCompositionException(f"Sweeping over Hydra's configuration is not supported : '{o.input_line}'")
    cfg = compose([o.input_line for o in every if not o.is_sweep_override()], hydra_config=True)
    _record(cfg, every)
    return cfg


def sweep_job_overrides(cfg: DictConfig) -> List[List[str]]:
    """The override lists Hydra's basic sweeper launches for a composed config that has its `hydra`
    node: the grid over hydra.sweeper.params and the command line's overrides, a later value of a
    key replacing an earlier one in its place, every discrete sweep expanded in order."""
    from hydra.errors import HydraException

    params = OmegaConf.select(cfg, "hydra.sweeper.params") or {}
    args = [f"{k}={v}" for k, v in params.items()]
    args += list(OmegaConf.to_container(cfg.hydra.overrides.task, resolve=False))
    choices: Dict[str, List[str]] = {}
    for o in _parser().parse_overrides(args):
        key = o.get_key_element()
        if not o.is_sweep_override():
            choices[key] = [f"{key}={o.get_value_element_as_str()}"]
        elif o.is_discrete_sweep():
            choices[key] = [f"{key}={v}" for v in o.sweep_string_iterator()]
        else:
            raise HydraException(f"{o.value_type.name} is not supported by Basic Sweeper")
    return [list(job) for job in itertools.product(*choices.values())]


def sweep_jobs(overrides: Sequence[str]) -> List[List[str]]:
    """The jobs `python -m museum_lab <overrides> -m` would run, as override lists."""
    return sweep_job_overrides(multirun_config(overrides))


class Sweep:
    """A basic sweep's jobs, each composed as Hydra's launchers compose it (`load_sweep_config`:
    the job's config with its `hydra` node): composed once per combination of group choices, a
    job's plain `key=value` overrides then set on a copy. A job with any other override (`+key`,
    `~key`, a package) is composed whole."""

    def __init__(self, master: DictConfig) -> None:
        self.master = master
        self.jobs = sweep_job_overrides(master)
        self._composed: Dict[Tuple[str, ...], bytes] = {}  # kept (`_keep`)
        self._parsed: Dict[str, tuple] = {}  # see _parse
        self._hydra = list(master.hydra.overrides.hydra)
        self._groups: Dict[str, FrozenSet[str]] = {}  # parent group -> the groups in it (see _is_group)

    def _is_group(self, key: str) -> bool:
        """Whether `key` names a config group (conf/, the search path, the config store), asked of
        Hydra's loader once per parent group: each question costs it a composition's set-up."""
        from hydra.core.global_hydra import GlobalHydra

        parent, _, name = key.rpartition("/")
        if parent not in self._groups:
            self._groups[parent] = frozenset(GlobalHydra.instance().config_loader().list_groups(parent))
        return name in self._groups[parent]

    def _parse(self, line: str) -> tuple:
        """An override parsed, and whether it chooses a config group; kept for the sweep's other
        jobs, up to a bound: each job of a sweep over a value has an override of its own."""
        if line not in self._parsed:
            if len(self._parsed) >= _PARSED_MAX:
                self._parsed.clear()
            (override,) = _parser().parse_overrides([line])
            # Hydra's own rule (defaults_list.Overrides): a group override names a group, not a dict.
            group = self._is_group(override.key_or_group) and not isinstance(override.value(), dict)
            self._parsed[line] = override, group
        return self._parsed[line]

    def config(self, job: Sequence[str]) -> DictConfig:
        from hydra.errors import ConfigCompositionException

        with session():
            parsed = [self._parse(line) for line in job]
            plain = [o for o, group in parsed if not group]
            if self.master.hydra.searchpath or any(o.is_add() or o.is_force_add() or o.is_delete()
                                                   or o.package is not None for o in plain):
                # Groups may come from the search path; the other overrides Hydra applies its own way.
                cfg = compose([*self._hydra, *job], hydra_config=True)
            else:
                choices = tuple(o.input_line for o, group in parsed if group)
                if choices not in self._composed:
                    self._composed[choices] = _keep(compose([*self._hydra, *choices], hydra_config=True))
                cfg = _copy(self._composed[choices])
                for o in plain:
                    try:
                        OmegaConf.update(cfg, o.key_or_group, o.value(), merge=True)
                    except (ConfigAttributeError, ConfigKeyError) as e:
                        raise ConfigCompositionException(f"Could not override '{o.key_or_group}'.\nTo append to your "
                                                         f"config use +{o.input_line}") from e
                    except OmegaConfBaseException as e:
                        raise ConfigCompositionException(f"Error merging override {o.input_line}") from e
                _record(cfg, [self._parse(line)[0] for line in [*self._hydra, *job]])
            OmegaConf.copy_cache(from_config=self.master, to_config=cfg)
            return cfg
