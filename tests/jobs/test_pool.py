"""The pool's processes: workers forked from a fork server with the kernel loaded, Ctrl-C left to
the command, the server started early and stopped when nothing will run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from museum_lab.jobs import records


def _sigint_blocked() -> bool:
    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])


def test_the_pools_workers_leave_ctrl_c_to_the_command():
    """Ctrl-C signals the whole process group: the workers start with SIGINT blocked (the command
    stops them), so none prints a traceback from the middle of its start-up, and the command
    itself holds it back until they are started, then takes it."""
    from museum_lab.jobs import batch, forking

    with forking.ctrl_c_for_this_process_only():
        executor = batch.Pool._pool(2)
        seen = [executor.submit(_sigint_blocked) for _ in range(4)]
        blocked_meanwhile = _sigint_blocked()  # no worker start may lift it (multiprocessing's tracker did)
    try:
        assert blocked_meanwhile and not _sigint_blocked()
        assert [f.result(timeout=60) for f in seen] == [True] * 4
    finally:
        executor.shutdown(wait=True)
        forking.stop_server()


def _as_forked() -> tuple:
    """(pid, its parent, whether the kernel was loaded and the job code imported before this call,
    the signal it gets when its parent dies)."""
    import ctypes

    from museum_lab.engine import kernel

    death = ctypes.c_int()
    ctypes.CDLL(None).prctl(2, ctypes.byref(death))  # PR_GET_PDEATHSIG
    return (os.getpid(), os.getppid(), bool(kernel.simulate_episode.signatures), "museum_lab.jobs.run" in sys.modules,
            death.value)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").exists() and Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"


def test_the_pools_workers_are_forked_with_the_kernel_loaded_and_end_with_the_pool():
    """One fork server loads the kernel for every worker (~1 s of CPU each otherwise), started
    before any job is composed (`prestart`); closing the pool ends the workers and the server."""
    from multiprocessing import forkserver

    from museum_lab.jobs import batch, forking

    forking.prestart()
    server = forkserver._forkserver._forkserver_pid
    assert server is not None and _alive(server)
    pool = batch.Pool()
    pool._executor = batch.Pool._pool(2)
    seen = [pool._executor.submit(_as_forked) for _ in range(4)]
    try:
        results = [f.result(timeout=60) for f in seen]
    finally:
        pool.close()
    assert {parent for _, parent, *_ in results} == {server}
    assert all(loaded and imported and death == signal.SIGKILL for _, _, loaded, imported, death in results)
    assert forkserver._forkserver._forkserver_pid is None
    assert not any(_alive(pid) for pid in {server, *(pid for pid, *_ in results)})


def _elsewhere_as_forked() -> tuple:
    return (*_as_forked(), _sigint_blocked())


def test_elsewhere_runs_a_call_forked_from_the_server_and_stops_only_a_server_it_started():
    """`batch.elsewhere` (the pictures' episode re-runs): the call runs in a child of the fork
    server, with the kernel loaded and Ctrl-C left to the command; a server it had to start is
    stopped after, one that ran before (the sweeps', kept by `Pool.close(keep_server=True)`) is not."""
    from multiprocessing import forkserver

    from museum_lab.jobs import batch, forking

    pid, parent, loaded, imported, death, blocked = batch.elsewhere(_elsewhere_as_forked)
    assert pid != os.getpid() and parent != os.getpid() and not _alive(parent)  # its server, stopped
    assert loaded and imported and death == signal.SIGKILL and blocked
    assert forkserver._forkserver._forkserver_pid is None

    forking.prestart()
    pool = batch.Pool()
    pool._executor = batch.Pool._pool(1)
    pool._executor.submit(os.getpid).result(timeout=60)
    pool.close(keep_server=True)
    server = forkserver._forkserver._forkserver_pid
    try:
        assert server is not None and _alive(server)
        assert batch.elsewhere(_elsewhere_as_forked)[1] == server
        assert forkserver._forkserver._forkserver_pid == server and _alive(server)
    finally:
        forking.stop_server()
    assert not _alive(server)


def _blas_as_forked() -> tuple:
    """(whether scipy.linalg was imported before this call, numba's answer to its BLAS probe, a
    dot product numba compiles here)."""
    import numba
    import numba.np.arraymath

    before = "scipy.linalg" in sys.modules
    dot = numba.njit(lambda a: np.dot(a, a))
    return before, numba.np.arraymath._HAVE_BLAS, float(dot(np.arange(3.0)))


def test_the_fork_server_loads_the_kernel_without_numbas_blas_probe_and_its_workers_compile_as_anywhere():
    """The probe imports scipy.linalg (~0.5 s of the server's start), which the kernel never needs;
    a worker still has numba's own answer to it and compiles BLAS calls (a plug-in's)."""
    import numba.np.arraymath

    from museum_lab.jobs import batch, forking

    forking.prestart()
    pool = batch.Pool()
    pool._executor = batch.Pool._pool(1)
    try:
        before, have_blas, dot = pool._executor.submit(_blas_as_forked).result(timeout=120)
    finally:
        pool.close()
    assert not before
    assert have_blas is numba.np.arraymath._HAVE_BLAS is True  # this process's numba probed for real
    assert dot == 5.0


def test_a_sweep_command_line_starts_the_fork_server_before_its_imports():
    """`python -m museum_lab ... -m` and `make figures`'s `python -m museum_lab.reproduce` start it
    before importing Hydra, OmegaConf, numpy or the app (~0.5 s), on the core they leave idle; any
    other command line does not."""
    probe = textwrap.dedent("""
        import runpy, sys
        from museum_lab.jobs import forking
        seen = []
        forking.prestart = lambda: seen.append([m for m in ("hydra", "omegaconf", "numpy", "museum_lab.app")
                                                if m in sys.modules])
        sys.argv = sys.argv[1:]
        try:
            runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
        except SystemExit:
            pass
        print("prestarted:", seen)
        """)

    def prestarted(*args: str) -> str:
        done = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=120)
        return done.stdout.splitlines()[-1]

    assert prestarted("museum_lab", "--help", "-m") == "prestarted: [[]]"
    assert prestarted("museum_lab", "--help") == "prestarted: []"
    assert prestarted("museum_lab.reproduce", "--help") == "prestarted: [[]]"


def test_a_fork_server_started_early_is_stopped_when_the_sweep_last_found_every_job_complete(
        tmp_path, monkeypatch, InlineExecutor):
    from multiprocessing import forkserver

    from museum_lab import app
    from museum_lab.jobs import batch, forking

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda n: InlineExecutor()))
    sweep = ["+experiment=tracking_goodrange", "episodes=2", "steps=200", "tracker.good_range=0.3,0.4"]
    assert app.sweeps_main(sweep) == 0
    forking.prestart()
    assert forkserver._forkserver._forkserver_pid is not None
    app.launch.prestart(sweep)
    assert forkserver._forkserver._forkserver_pid is None


def test_a_worker_whose_fork_server_died_before_its_start_ends_at_once():
    """Named, not looked up: a worker forked just before the server was killed has init as its
    parent by the time it starts, and would otherwise take the queued pieces, orphaned."""
    done = subprocess.run([sys.executable, "-c", "from museum_lab.jobs import forking; "
                                                 "forking.die_with(1); print('working')"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "working" not in done.stdout


def test_a_sweep_asking_for_another_number_of_workers_gets_its_own_and_the_last_ones_finish_what_they_have(
        tmp_path, monkeypatch):
    from museum_lab import app
    from museum_lab.jobs import batch

    made = []

    def executor(workers):
        made.append((workers, real(workers)))
        return made[-1][1]

    real = batch.Pool._pool
    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(executor))
    plans = [app.launch.pool_plan(["+experiment=tracking_goodrange", "tracker.good_range=0.3", f"steps={steps}",
                             "episodes=2", f"hydra.launcher.n_jobs={n}"]) for steps, n in ((200, 1), (300, 1), (400, 2))]
    pool = batch.Pool()
    try:
        for plan in plans:
            pool.add(plan.name, plan.jobs, plan.n_jobs)
        assert [n for n, _ in made] == [1, 2]  # the first kept for both sweeps of its size
        assert pool.wait()
        workers = [pid for _, e in made for pid in e.pids()]
    finally:
        pool.close()
    assert all(records.check(job.dir).complete for plan in plans for job in plan.jobs)
    assert workers and not any(_alive(pid) for pid in workers)


def test_the_fork_server_is_started_before_composing_unless_the_sweep_last_found_every_job_complete(
        tmp_path, monkeypatch, capsys, InlineExecutor):
    from museum_lab import app
    from museum_lab.jobs import batch, forking

    monkeypatch.setattr(app.launch, "OUTPUTS_DIR", str(tmp_path))
    monkeypatch.setattr(batch.Pool, "_pool", staticmethod(lambda n: InlineExecutor()))
    started = []
    monkeypatch.setattr(forking, "prestart", lambda: started.append(True))
    sweep = ["+experiment=tracking_goodrange", "episodes=2", "steps=200", "tracker.good_range=0.3,0.4"]

    assert app.sweeps_main(sweep) == 0 and started  # nothing remembered: it will run
    started.clear()
    assert app.sweeps_main(sweep) == 0 and not started  # recalled, every job complete: nothing composed
    jobs = sorted(d for d in (tmp_path / "tracking_goodrange").iterdir() if d.is_dir())
    (jobs[0] / records.SUMMARY_FILE).unlink()
    assert app.sweeps_main(sweep) == 0 and started  # a job of the remembered plan incomplete
    started.clear()
    monkeypatch.setattr(app.launch.plans, "recall", lambda *a: None)  # stale, as after an edit of the code or conf/
    assert app.sweeps_main(sweep) == 0 and not started  # and every job complete: most likely nothing runs
