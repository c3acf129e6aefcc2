"""The museum as a standard multi-agent environment, on engine/vector.py.

MuseumParallelEnv (PettingZoo's parallel API, every robot an agent), MuseumVectorEnv (N museums
per compiled call, auto-reset); `setting`, `make` and `make_env` build them from the config a job uses."""

from .build import SETTINGS, make, make_env, setting
from .parallel import MuseumParallelEnv
from .vectorized import MuseumVectorEnv

__all__ = ["SETTINGS", "MuseumParallelEnv", "MuseumVectorEnv", "make", "make_env", "setting"]
