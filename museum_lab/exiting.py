"""How a command line's own process ends (`python -m museum_lab...`)."""

from __future__ import annotations

import atexit
import os
import sys
import threading
from typing import NoReturn, Optional


def end_process(code: Optional[int]) -> NoReturn:
    """Exit with `code` once the atexit handlers have run (logging's flush, multiprocessing's
    finalizers), without the interpreter's teardown of every module and object: ~0.3 s once
    pandas, Hydra and scipy are loaded, a twentieth of a small sweep (mypy ends so too). Nothing
    of the package needs that teardown: it writes and closes every file in `with` blocks. While a
    thread that is no daemon still runs (its join is part of the teardown), or when the output
    cannot be flushed: as `sys.exit`."""
    code = code or 0
    if any(t is not threading.main_thread() and not t.daemon for t in threading.enumerate()):
        sys.exit(code)
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe or stream: Python's own exit says so
        sys.exit(code)
    os._exit(code)
