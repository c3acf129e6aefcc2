"""Interval estimates for the report: 95 % t-intervals over episodes, the Welch interval of a
linear combination of means, and the sign an interval gives a difference."""

from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np
from scipy import stats

from ..jobs.run import summarize

LEVEL = 0.95


def mean_ci(v) -> Tuple[float, float, int]:
    """Mean, t-interval half-width and count of the finite values (as in the jobs' summaries)."""
    s = summarize(np.asarray(v, dtype=float), LEVEL)
    return s["mean"], s["ci"], s["n"]


def lincomb(samples: Sequence[np.ndarray], coefs: Sequence[float]) -> Tuple[float, float]:
    """Estimate and Welch t half-width of sum(c_i * mean_i) over independent samples."""
    samples = [np.asarray(s, dtype=float) for s in samples]
    samples = [s[np.isfinite(s)] for s in samples]
    if any(s.size < 2 for s in samples):
        return math.nan, math.nan
    est = float(sum(c * s.mean() for c, s in zip(coefs, samples)))
    parts = [c * c * s.var(ddof=1) / s.size for c, s in zip(coefs, samples)]
    var = sum(parts)
    if var == 0:
        return est, 0.0
    df = var * var / sum(p * p / (s.size - 1) for p, s in zip(parts, samples))
    return est, float(stats.t.ppf(0.5 + LEVEL / 2, df) * math.sqrt(var))


def sign(est: float, half: float) -> str:
    """Whether the interval est ± half lies above 0, below it, or contains it."""
    if not math.isfinite(est) or not math.isfinite(half):
        return "not enough data"
    if est - half > 0:
        return "higher"
    if est + half < 0:
        return "lower"
    return "not distinguishable"
