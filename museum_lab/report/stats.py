"""Interval estimates for the report: 95 % t-intervals over episodes, the paired difference of two
settings (episodes matched by seed), the Welch interval of a linear combination of means, and the
sign an interval gives a difference."""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Tuple

import numpy as np
import pandas as pd

from ..jobs.run import summarize, t_quantile

LEVEL = 0.95
SEED = "episode_seed"  # the episode table's seed column (aggregate renames episodes.csv's `seed`)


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
    return est, float(t_quantile(0.5 + LEVEL / 2, df) * math.sqrt(var))


class Diff(NamedTuple):
    """A difference (or contrast) of means with its 95 % t half-width; or, unsigned, a mean itself
    (claim 4a's P, set against the paper's band)."""
    est: float
    half: float
    n: int  # episodes paired; unpaired: all finite values
    method: str  # "paired" | "Welch, seeds differ" | "one sample"
    signed: bool = True  # a difference: printed with its sign

    def estimate(self, digits: int = 3) -> str:
        """`+1.250 ± 0.500` (a mean: `3.734 ± 0.030`)."""
        if not math.isfinite(self.est):
            return "n/a"
        half = f" ± {self.half:.{digits}f}" if math.isfinite(self.half) else " (no CI)"
        return f"{self.est:{'+' if self.signed else ''}.{digits}f}{half}"

    def text(self, digits: int = 3) -> str:
        """`+1.250 ± 0.500 (paired, n = 40)`."""
        return f"{self.estimate(digits)} ({self.method}, n = {self.n})"


def contrast(tables: Sequence[pd.DataFrame], coefs: Sequence[float], column: str) -> Diff:
    """sum(c_i * mean of `column` in table i), paired by episode seed.

    Settings run on the same seeds face the same targets (the targets' own random stream), so the
    per-episode combination removes the episode-to-episode variance they share. Tables whose seeds
    differ cannot be paired: then the Welch interval of independent samples, and `method` says so.
    Episodes where any table's value is missing (e.g. no completed search) drop out of the pairs."""
    # The column alone, indexed by seed: set_index would copy every column of the episode table.
    series = [pd.Series(t[column].to_numpy(dtype=float), index=pd.Index(t[SEED])) for t in tables]
    seeds = [s.index for s in series]
    if all(s.is_unique for s in seeds) and all(set(s) == set(seeds[0]) for s in seeds):
        frame = pd.concat(series, axis=1, keys=range(len(series))).dropna()
        mean, half, n = mean_ci(frame.to_numpy() @ np.asarray(coefs, dtype=float))
        return Diff(mean, half, n, "paired")
    est, half = lincomb([s.to_numpy() for s in series], coefs)
    return Diff(est, half, int(sum(np.isfinite(s.to_numpy()).sum() for s in series)), "Welch, seeds differ")


def paired(a: pd.DataFrame, b: pd.DataFrame, column: str) -> Diff:
    """mean(a) − mean(b) of `column` over the episodes the two settings share (see `contrast`)."""
    return contrast([a, b], [1, -1], column)


def sign(est: float, half: float) -> str:
    """Whether the interval est ± half lies above 0, below it, or contains it."""
    if not math.isfinite(est) or not math.isfinite(half):
        return "not enough data"
    if est - half > 0:
        return "higher"
    if est + half < 0:
        return "lower"
    return "not distinguishable"
