"""The environments' configs: the paper's two settings composed through conf/ as a job's are,
with Hydra overrides, and the parallel environment of a config."""

from __future__ import annotations

from typing import Any, Optional

from hydra.errors import HydraException

from ..config import compose
from ..config.schema import MuseumConfig
from ..config.validate import ConfigError
from .parallel import MuseumParallelEnv
from .spec import checked

# name -> the experiment whose world it is (conf/experiment/): Fig. 4's tracking world (9 random
# targets, 3 robots, the conditional tracker) and Fig. 6's door world (8 targets through doors,
# 4 robots, search and tracking together).
SETTINGS = {"tracking": "tracking_algorithms", "doors": "museum"}


def _value(v: Any) -> str:
    """`v` as a Hydra override's value."""
    if isinstance(v, bool):
        return str(v).lower()
    if v is None:
        return "null"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_value(x) for x in v) + "]"
    return str(v)


def setting(name: str, **overrides: Any) -> MuseumConfig:
    """The config of setting `name` (SETTINGS) with Hydra overrides, key=value as on a command
    line (`search_policy="shared"`, `steps=3000`, `**{"targets.preference": 0.5}`), validated."""
    if name not in SETTINGS:
        raise ValueError(f"unknown setting {name!r}; the settings are {list(SETTINGS)}")
    lines = [f"+experiment={SETTINGS[name]}", *(f"{k}={_value(v)}" for k, v in overrides.items())]
    try:
        cfg = compose.compose(lines)
    except HydraException as e:
        raise ConfigError(compose.error_message(e)) from None
    return checked(cfg)


def make(name: str, render_mode: Optional[str] = None, **overrides: Any) -> MuseumParallelEnv:
    """The parallel environment of `setting(name, **overrides)`."""
    return MuseumParallelEnv(setting(name, **overrides), render_mode)


def make_env(cfg: Any, render_mode: Optional[str] = None) -> MuseumParallelEnv:
    """The parallel environment of a MuseumConfig or a composed Hydra config (the job's)."""
    return MuseumParallelEnv(cfg, render_mode)
