"""The museum as a standard multi-agent environment, on engine/vector.py.

MuseumParallelEnv (PettingZoo's parallel API, every robot an agent), MuseumVectorEnv (N museums
per compiled call, auto-reset), SingleAgentEnv (Gymnasium, one learning robot among robots on
their rules); `setting`, `make` and `make_env` build them from the config a job uses."""

from .build import SETTINGS, make, make_env, setting
from .parallel import MuseumParallelEnv
from .single import SingleAgentEnv
from .vectorized import MuseumVectorEnv

__all__ = ["SETTINGS", "MuseumParallelEnv", "MuseumVectorEnv", "SingleAgentEnv", "make", "make_env", "setting"]
