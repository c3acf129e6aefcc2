"""How a command line runs and ends: every user error and Ctrl-C leaves as one line on stderr
and an exit code (2 for anything in the command or a config file, 1 for a disk, a folder or a
plug-in failing as it runs, 130 for Ctrl-C); tracebacks are for bugs, or for everything with
HYDRA_FULL_ERROR=1."""

from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Callable, Optional

import yaml
from hydra.errors import HydraException
from omegaconf.errors import OmegaConfBaseException

from ..config import compose
from ..config.plugins import PluginError
from ..config.validate import ConfigError
from . import batch, records


def or_exit(check, taken: Optional[str] = None):
    """Run the check and return what it returns; a user error leaves as one line on stderr and an
    exit code != 0 (raised in a callback, Hydra would only warn and go on). `taken`: see `user_error`."""
    try:
        return check()
    except Exception as e:
        exit_if_user_error(e, taken)
        raise


def fail(message: str, code: int = 2) -> None:
    print(f"museum_lab: {message}", file=sys.stderr, flush=True)
    raise SystemExit(code) from None


def user_error(e: BaseException, taken: Optional[str] = None) -> Optional[tuple]:
    """(one line, exit code) for an error the user can fix or an interruption, None for a bug.
    `taken`: what replaces another config's results in a folder, said as the command line takes it,
    when it is not the override force=true that records.FolderTaken advises (`reproduce`)."""
    if isinstance(e, KeyboardInterrupt):
        return "interrupted; complete jobs are kept, the same command resumes the rest", 130
    if isinstance(e, yaml.MarkedYAMLError) and e.problem_mark is not None:
        mark = e.problem_mark
        return f"YAML error in {mark.name}, line {mark.line + 1}: {': '.join(filter(None, (e.context, e.problem)))}", 2
    if isinstance(e, (HydraException, OmegaConfBaseException)):
        return compose.error_message(e), 2
    if isinstance(e, ConfigError):
        return f"invalid config: {e}", 2
    if isinstance(e, records.FolderTaken):
        return (str(e) if taken is None else f"{e.what}; {taken}"), 2
    if isinstance(e, PluginError):  # at run time: validation compiled it
        return f"{e}; the job was not written", 1
    if isinstance(e, OSError):  # a read-only or full disk, a folder that cannot be made...
        where = " -> ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
        return f"{e.strerror or e}{f': {where}' if where else ''} (HYDRA_FULL_ERROR=1 shows the traceback)", 1
    return None


def exit_if_user_error(e: BaseException, taken: Optional[str] = None) -> None:
    said = user_error(e, taken)
    if said is not None:
        fail(*said)


def guarded(command: Callable[[], Optional[int]], exiting: bool = False) -> int:
    """Run a command line: every user error and Ctrl-C leaves as one line on stderr and an exit
    code != 0; tracebacks are for bugs, or for everything with HYDRA_FULL_ERROR=1. A launcher's
    worker processes (joblib's, submitit_local's) learn its pid, to die with it (the pool's workers
    and their fork server die with their parents, whenever they were started). `exiting`: the
    process ends with the command (a command line's own process), so once interrupted it ignores
    SIGINT from then on; otherwise (tests, a notebook) Ctrl-C works again after it returns."""
    before = {k: os.environ.get(k) for k in ("HYDRA_FULL_ERROR", batch.COMMAND_PID)}
    full_error = before["HYDRA_FULL_ERROR"] == "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra then raises instead of printing a stack trace itself
    os.environ[batch.COMMAND_PID] = str(os.getpid())
    main_thread = threading.current_thread() is threading.main_thread()
    handler = signal.getsignal(signal.SIGINT) if main_thread else None
    try:
        return command() or 0
    except (Exception, KeyboardInterrupt) as e:
        if isinstance(e, KeyboardInterrupt) and main_thread:
            # The command is ending: another SIGINT meanwhile (Ctrl-C pressed again) would
            # interrupt the exit itself, and the process die by SIGINT right after its one line.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        if isinstance(e, KeyboardInterrupt):
            # A KeyboardInterrupt raised inside code exec'd from a string (scipy's and dataclasses'
            # imports are) sets CPython's "unhandled Ctrl-C" flag, and a `python -m` process then
            # ends by SIGINT whatever exit code it chose (3.11). Running any string clears it.
            exec("")
        if not full_error:
            exit_if_user_error(e)
        raise
    finally:  # as it was, for a caller in the same process (and what it starts later: SIG_IGN is inherited)
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        if not exiting and handler is not None:
            signal.signal(signal.SIGINT, handler)
