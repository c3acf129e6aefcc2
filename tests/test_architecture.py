"""docs/architecture.md says which files a new target motion, a new metric or a new tracker rule
touches. Check it on a copy of the package: add a throwaway variant of each by editing only those
files, then the engine (compiled afresh; by default run as plain Python, compiled in the slow
test) and the reference must still agree bit for bit, and the variant must change the numbers it
should."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# file -> (anchor, replacement); every edit of the recipe, nothing else
EDITS = {
    # a target motion: targets that stop at the end of their first leg ("halt")
    "museum_lab/config/schema.py": [
        ("    preference: float = 0.0", "    halt: bool = False\n    preference: float = 0.0"),
        ('    "pf",  # measured preference factor', '    "observed_fraction",\n    "pf",  # measured preference factor'),
    ],
    "museum_lab/model/params.py": [
        ("ADD SUB ARRIVE2", "ADD SUB ARRIVE2 HALT"),
        ("    fp[F.ARRIVE2] = arrive * arrive", "    fp[F.ARRIVE2] = arrive * arrive\n    fp[F.HALT] = float(t.halt)"),
    ],
    "museum_lab/model/motion.py": [
        ("    if u01(rng) < fp[F.PREF]:", "    if now > 0 and fp[F.HALT] > 0.0:\n        tvx[j] = 0.0\n        tvy[j] = 0.0\n"
                                        "        leg_end[j] = NEVER\n        return\n    if u01(rng) < fp[F.PREF]:"),
    ],
    # a metric: the fraction of the targets inside that some robot observes
    "museum_lab/model/metrics.py": [
        ("    m[M.CLOSE_STEPS] = acc[A.CLOSE]", "    m[M.CLOSE_STEPS] = acc[A.CLOSE]\n    if acc[A.INSIDE] > 0:\n"
                                              "        m[M.OBSERVED_FRACTION] = acc[A.OBSERVED] / acc[A.INSIDE]"),
    ],
}

# a tracker rule: the weight shared by nearness (the nearest watcher 1, one twice as far 1/2)
TRACKER_EDITS = {
    "museum_lab/config/schema.py": [
        ("    nearby = 2  # Parker", "    nearness = 3  # a robot's weight is dmin / d\n    nearby = 2  # Parker"),
    ],
    "museum_lab/model/rules.py": [
        ("    if rule == Weighting.nearby and n_sensing >= 2:",
         "    if rule == Weighting.nearness and d > 0.0:\n        return dmin / d\n"
         "    if rule == Weighting.nearby and n_sensing >= 2:"),
    ],
}
TRACKER_OPTION = ("conf/tracker/nearness.yaml", "defaults:\n  - weighted\nname: nearness\nweighting: nearness\n")

TRACKER_CHECK = textwrap.dedent("""
    import numpy as np
    from museum_lab.config import compose
    from museum_lab.engine import kernel
    from museum_lab.model import params, reference
    from museum_lab.model.params import M

    out = {}
    for tracker in ("pure", "weighted", "nearness"):
        p = params.pack(compose.load(["steps=600", "world.sensor_range=2.0", f"tracker={tracker}"]))
        k, r = kernel.run_episode(p, 5), reference.run_episode(p, 5)
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(k, r)), tracker
        out[tracker] = k[0]
    assert out["nearness"][M.P] > 0
    assert not any(np.array_equal(out["nearness"], out[t], equal_nan=True) for t in ("pure", "weighted"))
    print("ok")
""")

CHECK = textwrap.dedent("""
    import numpy as np
    from museum_lab.config import compose
    from museum_lab.engine import kernel
    from museum_lab.model import params, reference
    from museum_lab.model.params import M

    out = {}
    for halt in ("false", "true"):
        p = params.pack(compose.load(["steps=400", "targets.turn_rate=3.0", f"targets.halt={halt}", "metrics.trajectory_every=1"]))
        k, r = kernel.run_episode(p, 5), reference.run_episode(p, 5)
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(k, r)), halt
        out[halt] = k
    moved = np.abs(np.diff(out["true"][4][-50:, :, :2], axis=0)).sum()
    assert moved == 0.0, f"halted targets still move: {moved}"
    assert not np.array_equal(out["true"][4], out["false"][4])
    frac = out["false"][0][M.OBSERVED_FRACTION]
    assert 0.0 < frac <= 1.0 and abs(frac - out["false"][0][M.P] / 9) < 1e-12, frac
    print("ok")
""")


def run_recipe(tmp_path: Path, edits=EDITS, check=CHECK, new_file=None, **env: str) -> subprocess.CompletedProcess:
    """Apply a recipe's edits (and its new option file) to a copy of the package and run its check on it."""
    copy = tmp_path / "repo"
    shutil.copytree(REPO / "museum_lab", copy / "museum_lab", ignore=shutil.ignore_patterns(".numba_cache", "__pycache__"))
    shutil.copytree(REPO / "conf", copy / "conf")
    if new_file is not None:
        (copy / new_file[0]).write_text(new_file[1])
    for rel, anchors in edits.items():
        path = copy / rel
        text = path.read_text()
        for anchor, new in anchors:
            assert text.count(anchor) == 1, f"{rel}: the recipe's anchor {anchor!r} is gone; update docs/architecture.md"
            text = text.replace(anchor, new)
        path.write_text(text)
    documented = (REPO / "docs" / "architecture.md").read_text()
    assert all(f"`{rel.removeprefix('museum_lab/')}" in documented for rel in edits), "a touched file is not in the recipe"
    env = dict(os.environ, PYTHONPATH=str(copy), MUSEUM_LAB_CACHE_DIR=str(tmp_path / "cache"), **env)
    return subprocess.run([sys.executable, "-c", check], cwd=copy, env=env, capture_output=True, text=True, timeout=600)


def test_a_new_target_motion_and_a_new_metric_touch_only_the_documented_files(tmp_path):
    """The engine's code run as plain Python (numba's NUMBA_DISABLE_JIT): the edited model rules
    reach the engine through its imports, in a second instead of a cold compile of the copy. That
    the edits also compile in nopython mode: the slow test below."""
    res = run_recipe(tmp_path, NUMBA_DISABLE_JIT="1")
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr[-3000:]


@pytest.mark.slow  # ~15-25 s cold compile of the copy; the recipe itself: the test above, by default
def test_the_recipe_compiles_and_the_compiled_engine_matches_the_reference(tmp_path):
    res = run_recipe(tmp_path)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr[-3000:]


def test_a_new_tracker_rule_touches_two_python_files_and_an_option_file(tmp_path):
    """docs/architecture.md's "a tracker rule": an enum value and the rule in model/rules.py; the
    engine and the reference reach it through the same `weight` (as plain Python here)."""
    res = run_recipe(tmp_path, TRACKER_EDITS, TRACKER_CHECK, TRACKER_OPTION, NUMBA_DISABLE_JIT="1")
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr[-3000:]


@pytest.mark.slow  # a cold compile of the copy
def test_the_tracker_rule_recipe_compiles_and_matches_the_reference(tmp_path):
    res = run_recipe(tmp_path, TRACKER_EDITS, TRACKER_CHECK, TRACKER_OPTION)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr[-3000:]
