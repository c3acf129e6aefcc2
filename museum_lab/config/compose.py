"""The one place that turns conf/ into configs: compose a command line's config, expand a sweep
into its jobs' override lists and compose each job as its launcher would, and type them. Hydra's
private sweep expansion, override application and config repository are used here only."""

from __future__ import annotations

import contextlib
import functools
import multiprocessing
import pickle
import signal
import sys
import threading
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from omegaconf import DictConfig, OmegaConf, flag_override
from omegaconf.errors import OmegaConfBaseException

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


class Parsed:
    """What `reading_once` sessions parsed and merged, for a caller that plans several sweeps to
    hand to each one's session: config files are parsed again only when their text changed."""

    def __init__(self) -> None:
        self.configs: Dict[Tuple, Tuple[Optional[bytes], bytes]] = {}  # see _ReadOnce
        self.hydra: Dict[Tuple, bytes] = {}  # see _compose_from_defaults


@contextlib.contextmanager
def reading_once(parsed: Optional[Parsed] = None) -> Iterator[None]:
    """A session (`session`) in which each config file is parsed once, however many configs are
    composed in it: a sweep's own config and each of its group combinations read the same files,
    and parsing them is ~15 % of composing; Hydra's own configs, which every composition starts
    with, are merged once too (`_compose_from_defaults`). `parsed`: see `Parsed` (default: this
    session's own). Inside a running app's session, or another one: as that."""
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        yield
        return
    parsed = Parsed() if parsed is None else parsed
    with session(), _interpolation_maps_when_read():
        loader = GlobalHydra.instance().config_loader()
        loader.repository = _ReadOnce(loader.repository, parsed.configs)
        loader._compose_config_from_defaults_list = functools.partial(_compose_from_defaults, loader, parsed.hydra)
        yield


@contextlib.contextmanager
def _interpolation_maps_when_read() -> Iterator[None]:
    """Hydra 1.3 builds, for every config in a defaults tree, an OmegaConf map of the group choices
    known so far (`defaults_list._create_interpolation_map`, called by name), to resolve the
    interpolated defaults (`- tracker: ${...}`) of that config's own defaults list: a fifth of
    composing, and a config without such a default never reads it. Built only for one with."""
    from hydra._internal import defaults_list

    build = defaults_list._create_interpolation_map

    def when_read(overrides, defaults, self_added):
        # Its one reader resolves each child of the config that is an interpolation; every such
        # child is one of `defaults` (an options list's items cannot be one: Hydra refuses them).
        return build(overrides, defaults, self_added) if any(d.is_interpolation() for d in defaults) else None

    defaults_list._create_interpolation_map = when_read
    try:
        yield
    finally:
        defaults_list._create_interpolation_map = build


def _sources(repository) -> Tuple:
    """What a repository searches (a config's path names one config only in that)."""
    return tuple((s.provider, s.path) for s in repository.get_sources())


def _keep(cfg) -> bytes:
    """`cfg` pickled, for `_copy`."""
    return pickle.dumps(cfg, pickle.HIGHEST_PROTOCOL)


def _copy(pickled: bytes):
    """A copy of a config kept pickled (`_keep`): a deep copy, metadata and flags included
    (OmegaConf's own pickling), at a fifth of `copy.deepcopy`'s cost, most of a sweep's planning.
    Only of bytes this process pickled itself, or its forked helper (`Sweep.prepare`): never of
    anything read from a file (the one unpickling the package does, tested)."""
    return pickle.loads(pickled)


class _ReadOnce:
    """Hydra's config repository, each config parsed once. Hydra copies the repository at the start
    of every composition so that setting the search path changes only the copy: here a copy shares
    what was loaded, and setting its search path gives it a repository of its own. A config read
    from a file is kept with the file's text, and parsed again when the text is not the same; the
    package's and plugins' configs (installed files, the config store) stay as they are while the
    process runs. Each load is returned as a copy (`_copy`): Hydra merges what it loads into the
    config it composes and changes it there."""

    def __init__(self, repository, loaded: Dict[Tuple, Tuple[Optional[bytes], bytes]]) -> None:
        self._repository, self._loaded = repository, loaded

    def __getattr__(self, name: str):
        return getattr(self._repository, name)

    def __deepcopy__(self, memo) -> "_ReadOnce":
        return _ReadOnce(self._repository, self._loaded)

    def initialize_sources(self, config_search_path) -> None:
        from hydra._internal.config_repository import ConfigRepository

        self._repository = ConfigRepository(config_search_path=config_search_path)

    def text(self, config_path: str) -> Optional[bytes]:
        """The file the config is read from, as it is now (None: not a file)."""
        from hydra.core.object_type import ObjectType
        from hydra.plugins.config_source import ConfigSource

        source = self._repository._find_object_source(config_path, ObjectType.CONFIG)
        if source is None or source.scheme() != "file":
            return None
        path = Path(source.path) / ConfigSource._normalize_file_name(config_path)
        try:
            return path.read_bytes()
        except OSError:  # gone meanwhile: Hydra says so
            return None

    def load_config(self, config_path: str):
        key = (_sources(self._repository), config_path)
        text, kept = self._loaded.get(key, (None, None))
        now = self.text(config_path)
        if kept is None or now != text:
            text, kept = self._loaded[key] = now, _keep(self._repository.load_config(config_path))
        return _copy(kept)


def _compose_from_defaults(loader, merged: Dict[Tuple, bytes], defaults, repo) -> DictConfig:
    """`ConfigLoaderImpl._compose_config_from_defaults_list` as hydra-core 1.3 writes it (each
    default's config merged in order into an empty one, then leftover `defaults` lists removed),
    but the merge of the defaults list's start, Hydra's own configs, the same in every composition,
    is kept in `merged` by what it merged (the defaults, their files' texts): planning the paper's
    sweeps composes 21 configs, and this is an eighth of it. The configs are merged in one
    `merge_with` call each side of that point: OmegaConf then re-parents the whole config once,
    not after each (a third of merging); should one fail, all are merged again one at a time, for
    Hydra's error, which names the config."""
    own = next(k for k, d in enumerate([*defaults, None]) if d is None or not d.config_path.startswith("hydra/"))
    key = (_sources(repo),
           *((d.config_path, d.parent, d.package, d.is_self, d.primary, d.override_key,
              repo.delegate.text(d.config_path)) for d in defaults[:own]))
    start = own if own and key in merged else 0
    cfg = _copy(merged[key]) if start else OmegaConf.create()
    cfg._set_flag("no_deepcopy_set_nodes", None)  # kept while it was set

    def merge(part) -> None:
        cfg.merge_with(*[loader._load_single_config(default=d, repo=repo).config for d in part])

    try:
        with flag_override(cfg, "no_deepcopy_set_nodes", True):
            if start < own:
                merge(defaults[:own])
                merged[key] = _keep(cfg)
            merge(defaults[own:])
    except OmegaConfBaseException:
        cfg = _merged_one_by_one(loader, repo, defaults)
    _strip_defaults(cfg)
    return cfg


def _merged_one_by_one(loader, repo, defaults) -> DictConfig:
    """Hydra's loop: each default's config merged in turn, and the one that fails named."""
    from hydra.errors import ConfigCompositionException

    cfg = OmegaConf.create()
    with flag_override(cfg, "no_deepcopy_set_nodes", True):
        for default in defaults:
            try:
                cfg.merge_with(loader._load_single_config(default=default, repo=repo).config)
            except OmegaConfBaseException as e:
                raise ConfigCompositionException(f"In '{default.config_path}': {type(e).__name__} raised while"
                                                 f" composing config:\n{e}").with_traceback(sys.exc_info()[2])
    return cfg


def _strip_defaults(cfg) -> None:
    """Hydra's (see `_compose_from_defaults`)."""
    if isinstance(cfg, DictConfig):
        if cfg._is_missing() or cfg._is_none():
            return
        with flag_override(cfg, ["readonly", "struct"], False):
            if cfg._get_flag("HYDRA_REMOVE_TOP_LEVEL_DEFAULTS"):
                cfg._set_flag("HYDRA_REMOVE_TOP_LEVEL_DEFAULTS", None)
                cfg.pop("defaults", None)
        for _key, value in cfg.items_ex(resolve=False):
            _strip_defaults(value)


def compose(overrides: Sequence[str] = (), hydra_config: bool = False) -> DictConfig:
    """The config `python -m museum_lab <overrides>` composes (with its `hydra` node if asked)."""
    from hydra import compose as hydra_compose

    with session():
        return hydra_compose(config_name="config", overrides=list(overrides), return_hydra_config=hydra_config)


def error_message(e: Exception) -> str:
    """What composing a command line raised, for its user: Hydra's message (names the override,
    lists group options) without its search path, plus its OmegaConf cause (the type)."""
    text = str(e).split("Config search path")[0].strip()
    if e.__cause__ is not None:
        text += "\n" + str(e.__cause__).splitlines()[0]
    return text


def load(overrides: Sequence[str] = ()) -> MuseumConfig:
    """`compose` then validate: the typed config of one command line."""
    return to_schema(compose(overrides))


def sweep_job_overrides(cfg: DictConfig) -> List[List[str]]:
    """The override lists the basic sweeper launches for a composed config that has its `hydra`
    node (grid over hydra.sweeper.params and the command line's comma lists)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = OmegaConf.select(cfg, "hydra.sweeper.params") or {}
    args = [f"{k}={v}" for k, v in params.items()]
    args += list(OmegaConf.to_container(cfg.hydra.overrides.task, resolve=False))
    parsed = OverridesParser.create().parse_overrides(args)
    batches = BasicSweeper.split_arguments(parsed, None)
    return [list(job) for batch in batches for job in batch]


def multirun_config(overrides: Sequence[str]) -> DictConfig:
    """The sweep's own config (its `hydra` node included), as `python -m museum_lab <overrides> -m`
    composes it before its sweeper expands the jobs; Hydra's command line adds `hydra.mode` so."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    with session():
        return GlobalHydra.instance().hydra.compose_config(
            "config", [*overrides, "hydra.mode=MULTIRUN"], run_mode=RunMode.MULTIRUN)


def sweep_jobs(overrides: Sequence[str]) -> List[List[str]]:
    """The jobs `python -m museum_lab <overrides> -m` would run, as override lists."""
    return sweep_job_overrides(multirun_config(overrides))


class Sweep:
    """A basic sweep's jobs, each composed as its launcher composes it (`load_sweep_config`: the
    job's config with its `hydra` node) at a fraction of the cost: Hydra composes once per
    combination of config-group choices (0.1-0.2 s each), and a job's plain `key=value` overrides
    are applied to a copy with the function Hydra itself applies them with after composing."""

    def __init__(self, master: DictConfig) -> None:
        from hydra.core.override_parser.overrides_parser import OverridesParser

        self.master = master
        self.jobs = sweep_job_overrides(master)
        self._composed: Dict[Tuple[str, ...], bytes] = {}  # kept (`_keep`)
        self._parser = OverridesParser.create()
        self._parsed: Dict[str, tuple] = {}  # see _parse

    def prepare(self) -> None:
        """Compose the sweep's group combinations before its jobs are asked for, every other one in
        a forked copy of this process, on the core planning leaves idle: composing them is most of
        the time before a sweep's first job can start. Only in a process of one thread: a fork
        copies no other thread, and a lock one of them held would stay locked in the copy. A
        combination that fails to compose is left to `config`, which raises its error in job order."""
        if self.master.hydra.searchpath or threading.active_count() > 1:
            return
        with session():
            todo = [c for c in dict.fromkeys(self._split(job)[2] for job in self.jobs) if c not in self._composed]
            if len(todo) < 2:
                return
            theirs = todo[1::2]
            context = multiprocessing.get_context("fork")
            receive, send = context.Pipe(duplex=False)

            def compose_theirs() -> None:
                send.send([self._kept(c) for c in theirs])

            helper = context.Process(target=compose_theirs, daemon=True)
            # Started with SIGINT blocked, which it inherits for good: a Ctrl-C is this process's to
            # report (the helper would print a traceback). Here it is delivered once the block ends.
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                helper.start()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            send.close()  # the helper's end only: its death is then an EOFError here
            try:
                ours = [(c, self._kept(c)) for c in todo[0::2]]
                try:
                    ours += zip(theirs, receive.recv())
                except EOFError:  # the helper died: `config` composes its half
                    pass
            finally:
                helper.terminate()
                helper.join()
                receive.close()
            self._composed.update((c, kept) for c, kept in ours if kept is not None)

    def _parse(self, line: str) -> tuple:
        """An override parsed, and whether it chooses a config group; kept for the sweep's other
        jobs, up to a bound: each job of a sweep over a value has an override of its own."""
        from hydra.core.global_hydra import GlobalHydra

        if line not in self._parsed:
            if len(self._parsed) >= _PARSED_MAX:
                self._parsed.clear()
            (override,) = self._parser.parse_overrides([line])
            repository = GlobalHydra.instance().config_loader().repository
            # Hydra's own rule (defaults_list.Overrides): a group override names a group, not a dict.
            group = repository.group_exists(override.key_or_group) and not isinstance(override.value(), dict)
            self._parsed[line] = override, group
        return self._parsed[line]

    def _split(self, job: Sequence[str]) -> tuple:
        """The job's overrides parsed, which of them choose a config group, and those choices."""
        parsed = [self._parse(line) for line in job]
        return [o for o, _ in parsed], [g for _, g in parsed], tuple(o.input_line for o, g in parsed if g)

    def _compose(self, choices: Tuple[str, ...]) -> bytes:
        """The combination of group choices composed as the launcher composes it, kept (`_keep`)."""
        from hydra.core.global_hydra import GlobalHydra

        return _keep(GlobalHydra.instance().config_loader().load_sweep_config(self.master, list(choices)))

    def _kept(self, choices: Tuple[str, ...]) -> Optional[bytes]:
        """`_compose`, or None if the combination fails to compose."""
        try:
            return self._compose(choices)
        except Exception:
            return None

    def config(self, job: Sequence[str]) -> DictConfig:
        from hydra._internal.config_loader_impl import ConfigLoaderImpl, get_overrides_dirname
        from hydra.core.global_hydra import GlobalHydra

        with session():
            loader = GlobalHydra.instance().config_loader()
            if self.master.hydra.searchpath:  # groups may come from there: only a full compose sees them
                return loader.load_sweep_config(self.master, list(job))
            parsed, group, choices = self._split(job)
            if choices not in self._composed:
                self._composed[choices] = self._compose(choices)
            cfg = _copy(self._composed[choices])
            ConfigLoaderImpl._apply_overrides_to_config([o for o, g in zip(parsed, group) if not g], cfg)
            every = [self._parse(line)[0] for line in [*self.master.hydra.overrides.hydra, *job]]
            task = [o for o in every if not o.is_hydra_override()]
            cfg.hydra.overrides.hydra = [o.input_line for o in every if o.is_hydra_override()]
            cfg.hydra.overrides.task = [o.input_line for o in task]
            dirname = cfg.hydra.job.config.override_dirname
            cfg.hydra.job.override_dirname = get_overrides_dirname(
                overrides=task, exclude_keys=dirname.exclude_keys, item_sep=dirname.item_sep,
                kv_sep=dirname.kv_sep)
            return cfg
