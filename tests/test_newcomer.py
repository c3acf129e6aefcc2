"""What a new user meets first, on the real CLI: animate refuses Hydra settings it cannot honour."""

from __future__ import annotations

import os
import subprocess
import sys


def test_animate_refuses_hydra_settings_instead_of_ignoring_them(tmp_path):
    env = dict(os.environ, MUSEUM_LAB_OUTPUTS=str(tmp_path / "outputs"))
    done = subprocess.run([sys.executable, "-m", "museum_lab.animate", "steps=100", f"hydra.run.dir={tmp_path / 'x'}"],
                          env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [f"python -m museum_lab.animate: hydra.run.dir={tmp_path / 'x'}: animate runs "
                                        "no Hydra job, so hydra settings do nothing; --out PATH says where the GIF goes"]
    assert sorted(p.name for p in tmp_path.iterdir()) == []
