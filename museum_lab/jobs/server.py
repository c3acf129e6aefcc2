"""Imported once in the pool's fork server (multiprocessing's forkserver preload, `forking.server`)
before it forks any worker: every worker starts with the job code imported and the kernel loaded
from the numba cache."""

import importlib.util
import os
import sys

from . import batch, forking, run  # noqa: F401  (batch, run: what a worker runs)

_BLAS = "scipy.linalg.cython_blas"


def _load() -> None:
    """Load the kernel without numba's BLAS probe. When numba first compiles or loads anything, it
    imports scipy.linalg to learn whether BLAS is there (`numba.np.arraymath._HAVE_BLAS`): ~0.5 s,
    a third of this process's start, which the first worker waits for. The kernel calls no BLAS.
    The probe is answered "no" while the kernel loads, then given the answer it would have found,
    so that a plug-in a worker compiles (np.convolve reads it; np.dot imports scipy.linalg when
    compiled) is compiled as in any other process."""
    from ..engine.warm import warm

    if _BLAS in sys.modules:
        warm()
        return
    sys.modules[_BLAS] = None  # importing it raises ImportError
    try:
        warm()
    finally:
        del sys.modules[_BLAS]
        from numba.np import arraymath

        arraymath._HAVE_BLAS = importlib.util.find_spec("scipy") is not None


# The server dies with the process that started it (the command), whatever the environment says.
# Its workers hold the server's "alive" pipe open, so without this they and it would outlive the
# command, each waiting for the other. A command gone already: the pipe's end stops the server,
# which has forked none yet.
forking.die_with(os.getppid())
try:
    _load()
except Exception:  # noqa: BLE001  a worker meets it again at its first piece and reports it with that job
    pass
