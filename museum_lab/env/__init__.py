"""The museum as a standard multi-agent environment, on engine/vector.py.

MuseumParallelEnv (PettingZoo's parallel API, every robot an agent); `setting`, `make` and
`make_env` build it from the config a job uses."""

from .build import SETTINGS, make, make_env, setting
from .parallel import MuseumParallelEnv

__all__ = ["SETTINGS", "MuseumParallelEnv", "make", "make_env", "setting"]
