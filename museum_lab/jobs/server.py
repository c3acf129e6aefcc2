"""Imported once in the pool's fork server (multiprocessing's forkserver preload, `batch._server`)
before it forks any worker: every worker starts with the job code imported and the kernel loaded
from the numba cache."""

from . import batch, run  # noqa: F401  (run: what a worker's pieces call)

batch.stop_with_the_command()  # the server dies with the command (a command already gone: its pipe ends it)
try:
    from ..engine.warm import warm

    warm()
except Exception:  # noqa: BLE001  a worker meets it again at its first piece and reports it with that job
    pass
