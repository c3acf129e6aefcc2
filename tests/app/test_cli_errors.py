"""Every user error on the real CLI is one line on stderr (no traceback) and an exit code != 0,
and leaves nothing complete behind: an unknown key in an override or in a config file (the nearest
known key, the file and line), a Python without the dependencies, a YAML syntax error in a config
file, an impossible launcher setting, an outputs folder that cannot be written, Ctrl-C part-way through a sweep, an invalid
value given to animate."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from museum_lab.engine.warm import warm
from museum_lab.jobs import records

TINY = ["episodes=1", "steps=10"]


def one_line(done: subprocess.CompletedProcess) -> str:
    assert done.stderr.splitlines() == [done.stderr.strip()], done.stderr
    return done.stderr.strip()


def test_a_yaml_syntax_error_in_a_config_file_names_the_file_and_line(finish_cli, start_cli, tmp_path):
    conf, out = tmp_path / "my_conf", tmp_path / "outputs"
    (conf / "tracker").mkdir(parents=True)
    (conf / "tracker" / "broken.yaml").write_text("defaults: [conditional]\nname: broken\ngood_range: [0.4\n")
    done = finish_cli(start_cli(["tracker=broken", f"hydra.searchpath=[file://{conf}]", *TINY], out))
    assert done.returncode == 2
    assert one_line(done).startswith(f"museum_lab: YAML error in {conf / 'tracker' / 'broken.yaml'}, line ")
    assert list(out.iterdir()) == []


MODES = {"run": [], "sweep": ["-m"], "hydra-sweep": ["hydra/launcher=basic", "-m"]}
UNKNOWN = [
    ("tracker.good_rang=0.4", "unknown key tracker.good_rang; did you mean tracker.good_range?"),
    ("episods=3", "unknown key episods; did you mean episodes?"),
    ("experimnt=museum", "unknown key experimnt; did you mean +experiment?"),  # a group not in the config yet
    ("tracker.zzzz=1", "unknown key tracker.zzzz; tracker has name, weighting, reduction_ratio, good_range,"),
]


# Every override in a single run and the first in each kind of sweep by default; the rest: slow.
@pytest.mark.parametrize("mode, override, said", [
    pytest.param(MODES[m], o, said, id=f"{m}-{o}", marks=[pytest.mark.slow] if m != "run" and k else [])
    for m in MODES for k, (o, said) in enumerate(UNKNOWN)])
def test_an_override_of_an_unknown_key_names_the_nearest_known_one(finish_cli, start_cli, tmp_path, mode, override, said):
    out = tmp_path / "outputs"
    done = finish_cli(start_cli([override, *TINY, *mode], out))
    assert done.returncode == 2
    assert one_line(done).startswith(f"museum_lab: {said}")  # not Hydra's "To append to your config use +..."
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("mode", [pytest.param(v, id=m, marks=[pytest.mark.slow] if m == "hydra-sweep" else [])
                                  for m, v in MODES.items()])
def test_an_unknown_key_in_a_config_file_names_the_file_and_line(finish_cli, start_cli, tmp_path, mode):
    conf, out = tmp_path / "my_conf", tmp_path / "outputs"
    (conf / "tracker").mkdir(parents=True)
    (conf / "tracker" / "my.yaml").write_text("defaults: [conditional]\nname: my\n\ngood_rang: 0.4\n")
    done = finish_cli(start_cli(["tracker=my", f"hydra.searchpath=[file://{conf}]", *TINY, *mode], out))
    assert done.returncode == 2
    assert one_line(done) == (f"museum_lab: {conf / 'tracker' / 'my.yaml'}, line 4: "
                              "unknown key tracker.good_rang; did you mean tracker.good_range?")
    assert list(out.iterdir()) == []


def test_a_python_without_the_dependencies_says_what_to_do_in_one_line(tmp_path):
    """As `python -m museum_lab --help` outside .venv: here the venv's Python with hydra hidden."""
    hide_hydra = textwrap.dedent("""
        import importlib.abc, runpy, sys

        class Refuse(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.partition(".")[0] == "hydra":
                    raise ModuleNotFoundError(f"No module named {name!r}", name=name)

        sys.meta_path.insert(0, Refuse())
        sys.argv = ["museum_lab", "--help"]
        runpy.run_module("museum_lab", run_name="__main__", alter_sys=True)
    """)
    done = subprocess.run([sys.executable, "-c", hide_hydra], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    line = one_line(done)
    assert line.startswith(f"museum_lab: {sys.executable} lacks the dependency 'hydra'; run `make venv` and "
                           "`source .venv/bin/activate`"), line
    assert done.stdout == ""


def test_zero_joblib_workers_are_refused_naming_the_key_before_the_sweep_starts(finish_cli, start_cli, tmp_path):
    out = tmp_path / "outputs"
    done = finish_cli(start_cli(["-m", "hydra.launcher.n_jobs=0", *TINY], out))
    assert done.returncode == 2
    assert one_line(done).startswith("museum_lab: invalid config: hydra.launcher.n_jobs: must be a number of worker")
    assert list(out.iterdir()) == []  # not even multirun.yaml


def run_on_read_only(args, outputs: Path) -> subprocess.CompletedProcess:
    """The CLI with `outputs` read-only: by its mode, or for root (whom modes do not stop) by a
    read-only bind mount in a mount namespace of its own."""
    outputs.mkdir()
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(outputs))
    command = [sys.executable, "-m", "museum_lab", *args]
    if os.geteuid() == 0:
        if not shutil.which("unshare") or subprocess.run(["unshare", "-m", "true"]).returncode != 0:
            pytest.skip("root, and no mount namespace to make a folder read-only in")
        command = ["unshare", "-m", "--propagation", "private", "sh", "-c",
                   'mount --bind "$0" "$0" && mount -o remount,ro,bind "$0" "$0" && exec "$@"', str(outputs), *command]
    else:
        outputs.chmod(0o555)
    try:
        return subprocess.run(command, env=env, cwd=outputs.parent, capture_output=True, text=True, timeout=180)
    finally:
        outputs.chmod(0o755)


@pytest.mark.parametrize("mode", [[], ["-m"]], ids=["run", "sweep"])
def test_an_outputs_folder_that_cannot_be_written_is_one_line_naming_it(tmp_path, mode):
    out = tmp_path / "outputs"
    done = run_on_read_only([*mode, *TINY], out)
    assert done.returncode == 1, done.stderr
    line = one_line(done)
    assert line.startswith("museum_lab: ") and f"{out / 'single'}" in line, line
    assert "Read-only file system" in line or "Permission denied" in line, line
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("mode", [[], ["-m"], ["hydra/launcher=basic", "-m"]], ids=["run", "sweep", "hydra-sweep"])
def test_an_outputs_root_that_is_a_file_is_one_line_in_a_dry_run_as_in_the_real_run(tmp_path, mode):
    """A dry run said `would be computed`, the real run failed `Not a directory` after planning."""
    root = tmp_path / "outputs"
    root.write_text("not a folder")
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(root))
    runs = [subprocess.Popen([sys.executable, "-m", "museum_lab", *TINY, *dry, *mode], env=env, cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for dry in (["dry_run=true"], [])]
    said = []
    for proc in runs:
        out, err = proc.communicate(timeout=180)
        done = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
        assert done.returncode == 1 and done.stdout == "", done
        said.append(one_line(done))
    job = root / ("single/episodes=1,steps=10" if not mode else "single")
    assert said[0] == said[1], said
    assert said[0].startswith(f"museum_lab: cannot make {job}") and said[0].endswith(f": {root} is not a folder")
    assert root.read_text() == "not a folder"


def as_in_a_terminal() -> None:
    """A foreground command's SIGINT disposition, whatever this suite inherited: a suite started in
    the background by a shell (`make test &`) has SIGINT ignored, and its processes with it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


# Pressed twice: the second comes while the command is ending (the one line, then death by
# SIGINT, until the exit ignored it); a single press can be delivered so too under load.
@pytest.mark.parametrize("launcher,presses", [("parallel", 1), ("basic", 1), ("parallel", 2)])
def test_ctrl_c_in_a_sweep_is_one_line_and_leaves_nothing_half_done_looking_complete(finish_cli, start_cli, tmp_path,
                                                                                    launcher, presses):
    warm()  # compiled and cached first: a Ctrl-C inside numba's compiler prints llvmlite's own complaint
    out = tmp_path / "outputs"
    # Some 3 s an episode, 9 of them: still running when the Ctrl-C comes, even on a fast quiet machine.
    proc = start_cli(["-m", f"hydra/launcher={launcher}", "name=ctrl_c", "episodes=3", "steps=20000000", "seed=1,2,3"],
                     out, start_new_session=True, preexec_fn=as_in_a_terminal)
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline and not list(out.glob("ctrl_c/*/.hydra/config.yaml")):
        time.sleep(0.1)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    time.sleep(1)  # into the first episodes
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C on a terminal does: the whole foreground group
    if presses == 2:
        time.sleep(0.15)  # about when the command prints its line and ends (measured: always -2 before the fix)
        with contextlib.suppress(ProcessLookupError):  # done already
            os.killpg(proc.pid, signal.SIGINT)
    done = finish_cli(proc)
    assert done.returncode == 130
    assert one_line(done) == "museum_lab: interrupted; complete jobs are kept, the same command resumes the rest"
    for job in out.glob("ctrl_c/*/"):
        assert not (job / records.SUMMARY_FILE).exists() or records.check(job).complete, job


def test_a_ctrl_c_caught_inside_code_run_from_a_string_still_exits_130(tmp_path):
    """The Ctrl-C lands where it lands, e.g. in an import that scipy runs through exec(): caught
    there, CPython still marks it unhandled and ends a `python -m` process by SIGINT (-2) after
    the one line, unless the mark is cleared (the single-press failures of this test file)."""
    (tmp_path / "ki_in_exec.py").write_text(
        "import sys\nfrom museum_lab.app import guarded\n"
        "sys.exit(guarded(lambda: exec('raise KeyboardInterrupt'), exiting=True))\n")
    done = subprocess.run([sys.executable, "-m", "ki_in_exec"], cwd=tmp_path, capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(tmp_path)), timeout=60)
    assert done.returncode == 130 and "interrupted" in one_line(done), (done.returncode, done.stderr)


def test_after_a_ctrl_c_in_its_process_the_caller_and_what_it_starts_take_ctrl_c_again():
    """An ignored SIGINT is inherited: left so, every process a test (or a notebook) started later
    would ignore Ctrl-C. Only a command line's own process (`exiting`) keeps ignoring it."""
    from museum_lab import app

    def pressed():
        raise KeyboardInterrupt

    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own, as in a terminal
    try:
        with pytest.raises(SystemExit) as stop:
            app.guarded(pressed)
        assert stop.value.code == 130 and signal.getsignal(signal.SIGINT) is signal.default_int_handler
        child = subprocess.Popen([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"],
                                 stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline() == "up\n"
        child.send_signal(signal.SIGINT)
        assert child.wait(timeout=30) != 0, "the child ignored Ctrl-C"
        with pytest.raises(SystemExit):
            app.guarded(pressed, exiting=True)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


def test_animate_with_an_invalid_value_says_which_in_one_line(tmp_path):
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "outputs"))
    done = subprocess.run([sys.executable, "-m", "museum_lab.animate", "episodes=-1"], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert one_line(done) == "python -m museum_lab.animate: episodes: must be >= 1, got -1"
    assert list(tmp_path.iterdir()) == []
