"""The paper as the report (and the benchmark) uses it: its reference numbers, and its variants
in the order and with the names its figures give them."""

from __future__ import annotations

from typing import Iterable, List

PAPER_BEST_P = 4.36  # paper 3.3: best conditional P
PAPER_BEST_GOOD_FRACTION = 0.9  # paper 3.3: best good range is about 90 % of the sensor range
POLICY_ORDER = ["none", "local", "shared"]
POLICY_LABEL = {"none": "no memory", "local": "local memory (F)", "shared": "shared memory (G)"}
TRACKER_ORDER = ["pure", "weighted", "conditional", "parker"]
# beyond the paper, Fig. 8: no memory, the paper's shared memory, then the designs (conf/memory_design/);
# the designs that change the search's end (unwatched) after their own baseline, no memory with that end
DESIGN_ORDER = ["none", "paper", "searchers", "avoid", "spread", "spread+avoid", "none+unwatched", "unwatched",
                "spread+avoid+unwatched"]
UNWATCHED = "unwatched"


def design_baseline(design: str) -> str:
    """What a design of Fig. 8 is measured against: no memory with the same end of a search."""
    return "none+" + UNWATCHED if design.endswith(UNWATCHED) else "none"


def ordered(values: Iterable[str], order: List[str]) -> List[str]:
    """The distinct `values` in `order`, then any not in it sorted."""
    present = list(dict.fromkeys(values))
    return [v for v in order if v in present] + sorted(v for v in present if v not in order)
