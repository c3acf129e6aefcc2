"""The fork server the pool's workers are forked from (multiprocessing's forkserver, preloading
`jobs/server.py`): started, stopped, and Ctrl-C kept from the processes it starts; and how a
process a command starts dies with it (`die_with`). The standard library only, so that `python -m
museum_lab ... -m` can start the server before its own imports (~0.5 s)."""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
from typing import Iterator

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with(parent: int) -> None:
    """In a process `parent` started: ask Linux to SIGKILL this one when `parent` ends, however
    it ends (a plain `kill`, SIGKILL, a hangup); end at once if it has ended already. Linux
    signals the death of the thread that started this process: start it from `parent`'s main
    thread. SIGKILL, as if killed with it: the results written so far stay and a job half done
    never looks complete (metrics.json is last). Elsewhere than on Linux: nothing."""
    if not sys.platform.startswith("linux"):
        return
    if os.getppid() == parent:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # gone before the request took effect: none would come
        os._exit(1)


@contextlib.contextmanager
def ctrl_c_for_this_process_only() -> Iterator[None]:
    """SIGINT blocked while workers may be started (in `submit`): they inherit the mask, so Ctrl-C
    on the terminal, which signals the whole process group, interrupts this process alone (one
    line, then `close` kills the workers) instead of printing a worker's traceback, say from the
    middle of its imports. A Ctrl-C meanwhile is delivered once the block ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    # Started before the block: the fork server's start launches the resource tracker, and
    # multiprocessing's (Python 3.11) unblocks SIGINT after launching it, which left this process
    # and every later worker open to it.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def compiled() -> bool:
    """The kernel is in the numba cache (no numba imported to tell)."""
    from ..engine.cachedir import cache_dir, compiled as in_cache

    return in_cache(cache_dir())


def running() -> bool:
    """A fork server was started by this process and has not been stopped (it may have died)."""
    from multiprocessing import forkserver

    return forkserver._forkserver._forkserver_pid is not None


def server():
    """Start the fork server unless it runs (it imports `jobs/server.py` first): the workers' start
    method, and the server's pid. (Python 3.11 has no public call for the pid, nor for
    `stop_server`'s `_stop`, the one multiprocessing's own tests use.)"""
    from multiprocessing import forkserver

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([f"{__package__}.server"])
    forkserver.ensure_running()
    return context, forkserver._forkserver._forkserver_pid


def prestart() -> None:
    """Start the fork server now, if the kernel is compiled (else the first submit compiles it
    first, then starts the server): call it once a sweep will probably run a job, before composing
    it. `stop_server` ends it; `Pool.close` does."""
    if compiled():
        with ctrl_c_for_this_process_only():
            server()


def stop_server() -> None:
    """End the fork server, if one runs, at once (it may still be loading the kernel). The next
    pool in this process (tests, a notebook) starts a new one, with the code and environment of
    then."""
    from multiprocessing import forkserver

    running = forkserver._forkserver
    if running._forkserver_pid is not None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(running._forkserver_pid, signal.SIGKILL)
        running._stop()
