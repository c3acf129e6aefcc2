"""The one place that turns conf/ into configs: compose a command line's config, expand a sweep
into its jobs' override lists, and type them. Hydra's private sweep expansion is used here only."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator, List, Sequence

from omegaconf import DictConfig, OmegaConf

from .schema import MuseumConfig, register
from .validate import to_schema

# Absolute, so the app works from any working directory and outside `__main__`.
CONF_DIR = str(Path(__file__).resolve().parent.parent.parent / "conf")


@contextlib.contextmanager
def _hydra() -> Iterator[None]:
    """Hydra's compose API, initialised on conf/ unless a running app already did."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        yield
        return
    register()
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3", job_name="museum_lab"):
        yield


def compose(overrides: Sequence[str] = (), hydra_config: bool = False) -> DictConfig:
    """The config `python -m museum_lab <overrides>` composes (with its `hydra` node if asked)."""
    from hydra import compose as hydra_compose

    with _hydra():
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


def sweep_jobs(overrides: Sequence[str]) -> List[List[str]]:
    """The jobs `python -m museum_lab <overrides> -m` would run, as override lists."""
    return sweep_job_overrides(compose(overrides, hydra_config=True))
