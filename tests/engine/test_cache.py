"""numba cache faults: a damaged on-disk cache is recovered from (warning, delete, recompile), a
cache that cannot be written is switched off (one warning, compiled in memory), and neither changes
a number.

What numba 0.68 does by itself with a damaged entry (each case below was tried): a truncated or
empty `.nbi` raises `UnpicklingError`/`EOFError` from `_load_index`, a truncated or empty `.nbc`
the same from `_load_data`, and garbage inside a `.nbc` an LLVM "bitcode parsing error"; every
later run fails the same way until the files are deleted. `museum_lab.engine.cache.recover` turns these
into a warning and a recompile.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest

from museum_lab.engine import cache, kernel
from museum_lab.engine.warm import warm


def halve(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def empty(p: Path) -> None:
    p.write_bytes(b"")


def scramble(p: Path) -> None:
    """Flip bytes in the middle: the pickle still parses, the bitcode inside does not."""
    b = bytearray(p.read_bytes())
    mid = len(b) // 2
    b[mid:mid + 64] = bytes(x ^ 0xFF for x in b[mid:mid + 64])
    p.write_bytes(bytes(b))


def python(code: str, cache_root: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUSEUM_LAB_CACHE_DIR=str(cache_root))
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=900)


# -- every kind of damage, on small cached functions (compiles in well under a second) ----------
DAMAGE = {"nbi_halved": (".nbi", halve), "nbc_halved": (".nbc", halve), "nbi_empty": (".nbi", empty),
          "nbc_empty": (".nbc", empty), "nbc_scrambled": (".nbc", scramble)}
# One function and one cache directory per kind of damage, so each recovery is seen on its own.
TINY = "\n".join(["import os, sys, numba", "from museum_lab.engine.cache import recover",
                  "root = os.environ['MUSEUM_LAB_CACHE_DIR']"]
                 + [textwrap.dedent(f"""
                    numba.config.CACHE_DIR = os.path.join(root, "{name}")

                    @numba.njit(cache=True)
                    def {name}(x):
                        return x * {i + 2}.5 + 1.0

                    @recover(numba.config.CACHE_DIR)
                    def call_{name}(x):
                        return {name}(x)
                    """) for i, name in enumerate(DAMAGE)]
                 + ["print(*[globals()['call_' + n](3.0) for n in sys.argv[1:]])"])


def test_each_kind_of_damaged_entry_is_deleted_with_a_warning_and_recompiled(tmp_path):
    (tmp_path / "tinykernels.py").write_text(TINY)
    run = f"import sys; sys.argv[1:] = {list(DAMAGE)}; import tinykernels"
    first = python(run, tmp_path / "cache", tmp_path)
    assert first.returncode == 0, first.stderr
    for name, (suffix, damage) in DAMAGE.items():
        files = list((tmp_path / "cache" / name).rglob(f"*{suffix}"))
        assert len(files) == 1, name
        damage(files[0])
        # Truncation is visible in the pickle structure; scrambled bitcode only to LLVM.
        assert bool(cache.damaged_files(str(tmp_path / "cache" / name))) == (damage is not scramble)

    second = python(run, tmp_path / "cache", tmp_path)
    assert second.returncode == 0, second.stderr
    assert second.stdout == first.stdout  # same numbers
    assert second.stderr.count("damaged numba cache") == len(DAMAGE), second.stderr
    assert cache.damaged_files(str(tmp_path / "cache")) == []
    third = python(run, tmp_path / "cache", tmp_path)  # the rewritten cache loads cleanly
    assert third.returncode == 0 and third.stdout == first.stdout and "damaged" not in third.stderr


def test_errors_that_are_not_cache_faults_pass_through_and_delete_nothing(tmp_path):
    entry = tmp_path / "kernel.f-1.py311.nbi"
    entry.write_bytes(b"")

    @cache.recover(str(tmp_path))
    def fails():
        raise ValueError("a bug in the model, not in the cache")

    with pytest.raises(ValueError, match="a bug in the model"):
        fails()
    assert entry.exists()


# -- a cache that cannot be written: one warning, then compiled without a disk cache --------------
# Two functions, so a failed save of the first (compiled while typing the second) must not end the call.
WRITE = textwrap.dedent("""
    import os, numba
    from museum_lab.engine.cache import recover
    numba.config.CACHE_DIR = os.environ["MUSEUM_LAB_CACHE_DIR"]

    @numba.njit(cache=True)
    def inner(x):
        return x * 2.5

    @numba.njit(cache=True)
    def outer(x):
        return inner(x) + inner(x + 1.0)

    @recover(numba.config.CACHE_DIR)
    def call(x):
        return outer(x)

    print(call(3.0), call(4.0))
    """)
# A disk that fills up after the first call's check: every numba cache write fails with ENOSPC.
DISK_FULL = textwrap.dedent("""
    import errno
    from numba.core import caching

    def full(self, path):
        raise OSError(errno.ENOSPC, "No space left on device", path)

    caching.IndexDataCacheFile._open_for_write = full
    """)
UNWRITABLE = "cannot write the numba cache"


def test_a_cache_dir_that_cannot_be_made_warns_once_and_compiles_without_a_cache(tmp_path):
    """numba by itself would quietly cache in a `__pycache__` beside the sources instead."""
    (tmp_path / "writekernels.py").write_text(WRITE)
    (tmp_path / "not_a_dir").write_text("")  # as a read-only or missing mount: makedirs fails
    done = python("import writekernels", tmp_path / "not_a_dir" / "cache", tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["17.5", "22.5"]
    assert done.stderr.count(UNWRITABLE) == 1 and "NotADirectoryError" in done.stderr, done.stderr
    assert list(tmp_path.rglob("*.nb[ic]")) == []


def test_a_full_disk_while_saving_warns_once_and_compiles_without_a_cache(tmp_path):
    """Without the switch, deleting and retrying failed the same way: every run failed."""
    (tmp_path / "writekernels.py").write_text(WRITE)
    done = python(DISK_FULL + "import writekernels", tmp_path / "cache", tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["17.5", "22.5"]
    assert done.stderr.count(UNWRITABLE) == 1 and "No space left on device" in done.stderr, done.stderr
    assert "damaged" not in done.stderr
    assert list(tmp_path.rglob("*.nb[ic]")) == []


def test_the_kernel_entry_point_is_guarded():
    """kernel.run_episode must stay wrapped by cache.recover (the hook is one decorator line)."""
    assert kernel.run_episode.__code__.co_filename == cache.__file__
    assert kernel.run_episode.__wrapped__.__module__ == "museum_lab.engine.kernel"


# -- the real kernel, through MUSEUM_LAB_CACHE_DIR ------------------------------------------------
@pytest.mark.parametrize("given", [["NUMBA_CACHE_DIR"], ["MUSEUM_LAB_CACHE_DIR"],
                                   ["NUMBA_CACHE_DIR", "MUSEUM_LAB_CACHE_DIR"]])
def test_the_engine_caches_in_the_root_given_by_either_variable_under_its_sources_hash(tmp_path, given):
    """numba reads NUMBA_CACHE_DIR itself, and the engine's own setting replaced it unsaid."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "MUSEUM_LAB_CACHE_DIR")}
    env.update({name: str(tmp_path / name) for name in given})
    code = "from museum_lab.engine.jit import numba; print(numba.config.CACHE_DIR)"
    said = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120,
                          check=True).stdout.strip()
    assert Path(said).parent == tmp_path / given[-1]  # MUSEUM_LAB_CACHE_DIR, when set, wins
    assert Path(said).name == Path(numba.config.CACHE_DIR).name  # the same sources, the same hash


EPISODE = ("from museum_lab.engine import kernel; from museum_lab.model.params import pack; "
           "from museum_lab.config.schema import MuseumConfig; "
           "print(''.join(a.tobytes().hex() for a in kernel.run_episode(pack(MuseumConfig(steps=500)), 11)))")


@pytest.fixture
def warm_cache_copy(tmp_path):
    """A copy of this checkout's warm kernel cache (compiling it afresh takes tens of seconds)."""
    warm()
    src = Path(numba.config.CACHE_DIR)
    root = tmp_path / "cache"
    shutil.copytree(src, root / src.name)
    return root


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["simulate_episode index halved", "every file halved"])
def test_kernel_with_a_truncated_cache_warns_recompiles_and_gives_the_same_numbers(warm_cache_copy, tmp_path, damage):
    before = python(EPISODE, warm_cache_copy, tmp_path)
    assert before.returncode == 0, before.stderr
    files = [p for p in warm_cache_copy.rglob("*.nb[ic]")
             if damage.startswith("every") or (p.name.startswith("kernel.simulate_episode-") and p.suffix == ".nbi")]
    assert files
    for p in files:
        halve(p)
    after = python(EPISODE, warm_cache_copy, tmp_path)
    assert after.returncode == 0, after.stderr
    assert "damaged numba cache" in after.stderr and "simulate_episode" in after.stderr
    assert after.stdout == before.stdout
    assert cache.damaged_files(str(warm_cache_copy)) == []


@pytest.mark.slow
@pytest.mark.parametrize("variable", ["MUSEUM_LAB_CACHE_DIR", "NUMBA_CACHE_DIR"])
def test_cli_with_an_unwritable_cache_warns_once_and_gives_the_same_numbers(finish_cli, start_cli, tmp_path,
                                                                           monkeypatch, variable):
    package = Path(kernel.__file__).resolve().parent.parent
    before = set(package.rglob("*.nb[ic]"))
    warm()
    runs = {}
    for label, cache_root in (("cached", None), ("uncached", tmp_path / "not_a_dir" / "cache")):
        for name in ("MUSEUM_LAB_CACHE_DIR", "NUMBA_CACHE_DIR"):
            monkeypatch.delenv(name, raising=False)
        if cache_root is not None:
            (tmp_path / "not_a_dir").write_text("")
            monkeypatch.setenv(variable, str(cache_root))
        runs[label] = (start_cli(["episodes=2", "steps=300"], tmp_path / label), tmp_path / label)
    out = {}
    for label, (proc, outputs) in runs.items():
        done = finish_cli(proc)
        assert done.returncode == 0, done.stderr
        assert done.stderr.count(UNWRITABLE) == (label == "uncached"), done.stderr
        assert (f"{UNWRITABLE} in {tmp_path / 'not_a_dir' / 'cache'}" in done.stderr) == (label == "uncached")
        out[label] = next(outputs.rglob("episodes.csv")).read_text()
    assert out["uncached"] == out["cached"]
    assert set(package.rglob("*.nb[ic]")) <= before | set(Path(numba.config.CACHE_DIR).rglob("*.nb[ic]"))
