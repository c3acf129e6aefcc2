"""The sweep path that runs many jobs on one pool: a job run in pieces gives the bytes of one run."""

from __future__ import annotations

import numpy as np
import pytest

from museum_lab.config import compose
from museum_lab.jobs import run


@pytest.mark.parametrize("overrides", [
    ["episodes=5", "steps=400"],
    ["+experiment=search_memory", "search_policy=shared", "episodes=4", "steps=600", "metrics=trajectory"],
])
def test_a_job_run_in_pieces_assembles_to_the_tables_of_one_run(overrides):
    c = compose.load([*overrides, "progress=false"])
    whole = run.run(c)
    pieces = [run.episodes(c, first, n) for first, n in ((3, c.episodes - 3), (0, 1), (1, 2))]  # out of order
    parts = run.assemble(c, pieces)
    assert parts.episodes.to_csv(index=False) == whole.episodes.to_csv(index=False)
    assert parts.summary == whole.summary
    assert sorted(parts.arrays) == sorted(whole.arrays)
    for k, a in whole.arrays.items():
        assert parts.arrays[k].dtype == a.dtype and np.array_equal(parts.arrays[k], a), k
    assert parts.wall_s == pytest.approx(sum(p.wall_s for p in pieces))
