"""What the figures' plots decide before drawing (positions), on tiny synthetic tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from museum_lab.report import plots


def test_policies_at_one_pf_are_set_side_by_side_centred_on_it():
    t = pd.DataFrame({"search_policy": ["none", "local", "shared"] * 2, "pf": [1.0] * 3 + [3.0] * 3})
    x = plots.dodged(t, ["none", "local", "shared"])
    for pf in (1.0, 3.0):
        at = x[(t["pf"] == pf).to_numpy()]
        assert len(set(at)) == 3 and np.mean(at) == pytest.approx(pf)
    assert list(x[:3]) == sorted(x[:3])  # in the policies' order
