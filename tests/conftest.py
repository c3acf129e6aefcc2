"""Shared helpers for the model tests: configs come from the real YAML groups (so a test also checks
the files users run), hand-built situations from `reference.Episode`, the CLI from a subprocess
that writes only into a tmp outputs root."""

from __future__ import annotations

import copy
import functools
import os
import subprocess
import sys
from pathlib import Path
from typing import Iterable, Sequence, Tuple

import numpy as np
import pytest
from hydra.core.global_hydra import GlobalHydra

from museum_lab.config import compose
from museum_lab.engine import kernel
from museum_lab.config.validate import to_schema
from museum_lab.model import params, reference
from museum_lab.model.params import OUTPUT_NAMES



@functools.lru_cache(maxsize=None)
def _composed(overrides: Tuple[str, ...]):
    GlobalHydra.instance().clear()
    return compose.compose(overrides)


def compose_cfg(*overrides: str):
    """The composed config for `python -m museum_lab <overrides>` (a private copy)."""
    return copy.deepcopy(_composed(tuple(overrides)))


@functools.lru_cache(maxsize=None)
def _packed(overrides: Tuple[str, ...]) -> params.KernelParams:
    return params.pack(to_schema(_composed(overrides)))


def make_params(*overrides: str) -> params.KernelParams:
    """Kernel parameters for `python -m museum_lab <overrides>` (private array copies)."""
    packed = _packed(tuple(overrides))
    return packed._replace(**{k: v.copy() for k, v in packed._asdict().items() if isinstance(v, np.ndarray)})


def hand_episode(*overrides: str, robots: Sequence[Tuple[float, float]],
                 targets: Iterable[Tuple[float, float, int]] = ()) -> reference.Episode:
    """A reference episode with robots at `robots` (searching, goal = own position, so no goal
    pull) and targets at (x, y, state). With no targets, one is parked outside the museum."""
    targets = list(targets) or [(0.0, 0.0, params.Where.OUTSIDE)]
    ep = reference.Episode(make_params(*overrides, f"world.robots={len(robots)}",
                                       f"targets.count={len(targets)}"), seed=0)
    ep.rx, ep.ry = [float(x) for x, _ in robots], [float(y) for _, y in robots]
    ep.gx, ep.gy = list(ep.rx), list(ep.ry)
    ep.mode = [params.Mode.SEARCH] * ep.R
    ep.tgt.x, ep.tgt.y = [float(t[0]) for t in targets], [float(t[1]) for t in targets]
    ep.tgt.state = [int(t[2]) for t in targets]
    return ep


def experiment_configs(experiment: str) -> list:
    """The validated config of every job `python -m museum_lab +experiment=<experiment> -m` runs."""
    jobs = compose.sweep_jobs([f"+experiment={experiment}"])
    with compose.session():
        sweep = compose.Sweep(compose.multirun_config([f"+experiment={experiment}"]))
        return [to_schema(sweep.config(job)) for job in jobs]


def forces_now(ep: reference.Episode):
    """Every robot's total force (Eq. 2, robots, walls, obstacles) in the episode's current state,
    after the mode switch as in a step (a robot that senses a target tracks it)."""
    sensed, count, dmin = ep.sense(0)
    ep.switch_modes(0, sensed)
    return ep.forces(sensed, count, dmin)


def run_kernel(p: params.KernelParams, seed: int = 0):
    return dict(zip(OUTPUT_NAMES, kernel.run_episode(p, seed)))


def episode_metrics(p: params.KernelParams, episodes: int, seed: int = 0) -> np.ndarray:
    """Metrics of episodes 0..n-1 (episodes x N_METRICS), seeded as `run.run` seeds them."""
    return np.stack([kernel.run_episode(p, params.episode_seed(seed, e))[0] for e in range(episodes)])


def start_cli(args: Sequence[str], outputs: Path, module: str = "museum_lab", **popen) -> subprocess.Popen:
    """`python -m museum_lab <args>` (or another `module`: museum_lab.reproduce, ...) with the
    outputs root in `outputs`, started in `outputs` so nothing can land in the repository.
    Started, not waited for: the CLI tests run several interpreters at once. `popen`: more Popen
    arguments (start_new_session=True for a process group a test can signal as a terminal would)."""
    outputs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(outputs))
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=outputs, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


def finish_cli(proc: subprocess.Popen) -> subprocess.CompletedProcess:
    out, err = proc.communicate(timeout=180)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


class InlineExecutor:
    """An executor running each piece when submitted, in this process, recording what it was
    given: the pool's path (`batch.Pool`) without worker processes."""

    def __init__(self):
        self.pieces = []

    def shutdown(self, **how):
        pass

    def submit(self, fn, *args):
        import concurrent.futures

        self.pieces.append(args)
        future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args))
        except Exception as e:
            future.set_exception(e)
        return future


def sweep_in_process(args: Sequence[str], outputs: Path) -> str:
    """`python -m museum_lab.sweep <args>` (each `+experiment=` as `python -m museum_lab
    +experiment=E <other args> -m` runs it on the pool) in this process, its pieces run inline,
    writing into `outputs`: the same job folders and files, without an interpreter start, worker
    pool or numba cache load per sweep (test_sweeps.py checks the pool against Hydra's launchers).
    Returns what it printed; a non-zero exit code fails."""
    import contextlib
    import io

    from museum_lab import app
    from museum_lab.jobs import batch

    outputs.mkdir(parents=True, exist_ok=True)
    said = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(said):
        mp.setattr(app.launch, "OUTPUTS_DIR", str(outputs))
        mp.setattr(batch.Pool, "_pool", staticmethod(lambda workers: InlineExecutor()))
        code = app.sweeps_main(list(args))
    assert code == 0, said.getvalue()
    return said.getvalue()


@pytest.fixture(scope="session", autouse=True)
def _one_kernel_compile_for_all_workers(tmp_path_factory):
    """Under pytest-xdist (`make test`: `pytest -n 2 --dist loadgroup`): the first worker here
    compiles the kernel into the numba cache (cold in a fresh clone) while the others wait, then
    load it, so neither the workers nor the CLIs they start compile it again alongside. Serially,
    the first test that needs it does."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    import fcntl

    from museum_lab.engine.warm import warm

    lock = tmp_path_factory.getbasetemp().parent / "kernel-compile.lock"  # shared by the workers
    with open(lock, "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            warm()
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


# The helpers above, as fixtures: tests ask for them by name instead of importing conftest.
def _as_fixture(helper):
    @pytest.fixture(scope="session", name=helper.__name__)
    def fixture():
        return helper

    return fixture


for _helper in (compose_cfg, make_params, hand_episode, experiment_configs, forces_now, run_kernel, episode_metrics, start_cli, finish_cli,
                sweep_in_process, InlineExecutor):
    globals()[f"_{_helper.__name__}_fixture"] = _as_fixture(_helper)
