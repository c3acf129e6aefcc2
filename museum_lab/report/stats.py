"""Interval estimates for the report: 95 % t-intervals over episodes, the paired difference of two
settings (episodes matched by seed), the Welch interval of a linear combination of means, the sign
an interval gives a difference, equivalence within margins (TOST), the p-values of these
decisions and Holm's correction of a family of them."""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Tuple

import numpy as np
import pandas as pd

from scipy.special import stdtr

from ..jobs.run import summarize, t_quantile

LEVEL = 0.95
WELCH = "Welch, seeds differ"  # a Diff's method when the seeds differ
ALPHA = 1 - LEVEL  # each decision's error rate: a difference at 95 %, equivalence by two one-sided tests at 5 %
SEED = "episode_seed"  # the episode table's seed column (aggregate renames episodes.csv's `seed`)


def mean_ci(v) -> Tuple[float, float, int]:
    """Mean, t-interval half-width and count of the finite values (as in the jobs' summaries)."""
    s = summarize(np.asarray(v, dtype=float), LEVEL)
    return s["mean"], s["ci"], s["n"]


def lincomb(samples: Sequence[np.ndarray], coefs: Sequence[float]) -> "Diff":
    """sum(c_i * mean_i) over independent samples with its Welch t-interval."""
    samples = [np.asarray(s, dtype=float) for s in samples]
    samples = [s[np.isfinite(s)] for s in samples]
    n = int(sum(s.size for s in samples))
    if any(s.size < 2 for s in samples):
        return Diff(math.nan, math.nan, n, WELCH)
    est = float(sum(c * s.mean() for c, s in zip(coefs, samples)))
    parts = [c * c * s.var(ddof=1) / s.size for c, s in zip(coefs, samples)]
    var = sum(parts)
    if var == 0:
        return Diff(est, 0.0, n, WELCH, se=0.0, df=math.inf)
    df = var * var / sum(p * p / (s.size - 1) for p, s in zip(parts, samples))
    return Diff(est, float(t_quantile(0.5 + LEVEL / 2, df) * math.sqrt(var)), n, WELCH, se=math.sqrt(var), df=df)


class Diff(NamedTuple):
    """A difference (or contrast) of means with its 95 % t half-width; or, unsigned, a mean itself
    (claim 4a's P, set against the paper's band)."""
    est: float
    half: float
    n: int  # episodes paired; unpaired: all finite values
    method: str  # "paired" | WELCH | "one sample"
    signed: bool = True  # a difference: printed with its sign
    se: float = math.nan  # the estimate's standard error and its t degrees of freedom: other levels' intervals
    df: float = math.nan

    def interval(self, level: float) -> Tuple[float, float]:
        """The t-interval at `level` (nan without a standard error)."""
        if not (math.isfinite(self.se) and self.df > 0):
            return math.nan, math.nan
        half = t_quantile(0.5 + level / 2, self.df) * self.se if self.se > 0 else 0.0
        return self.est - half, self.est + half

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
        return one_sample(frame.to_numpy() @ np.asarray(coefs, dtype=float), "paired")
    return lincomb([s.to_numpy() for s in series], coefs)


def one_sample(values, method: str, signed: bool = True) -> Diff:
    """The mean of the finite values with its 95 % t-interval (n − 1 degrees of freedom)."""
    s = summarize(np.asarray(values, dtype=float), LEVEL)
    n = s["n"]
    return Diff(s["mean"], s["ci"], n, method, signed, s["std"] / math.sqrt(n) if n > 1 else math.nan, n - 1)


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


def equivalence_interval(d: Diff, alpha: float = ALPHA) -> Tuple[float, float]:
    """The (1 − 2·alpha) interval: inside ±margin exactly when both one-sided tests of TOST (the
    difference ≤ −margin, and ≥ +margin) are rejected at `alpha`."""
    return d.interval(1 - 2 * alpha)


def inside(d: Diff, lo: float, hi: float, alpha: float = ALPHA) -> bool:
    """lo < mean < hi shown by two one-sided t-tests at `alpha` (TOST; lo = −inf: the upper one alone,
    non-inferiority)."""
    low, high = equivalence_interval(d, alpha)
    return lo < low and high < hi


def _above(d: Diff, x: float) -> float:
    """One-sided p of the mean > x: P(T > (est − x) / se) under mean = x."""
    if not math.isfinite(d.se) or not d.df > 0:
        return math.nan
    if d.se == 0:  # no spread: the estimate is the mean
        return 0.0 if d.est > x else 1.0 if d.est < x else 0.5
    return float(stdtr(d.df, -(d.est - x) / d.se))


def p_differs(d: Diff) -> float:
    """Two-sided p of the difference against 0: below ALPHA exactly when the 95 % interval excludes 0."""
    return 2 * min(_above(d, 0.0), 1 - _above(d, 0.0))


def p_inside(d: Diff, lo: float, hi: float) -> float:
    """TOST's p of lo < mean < hi, the larger of the two one-sided p's: below alpha exactly when
    the (1 − 2·alpha) interval lies inside (lo, hi)."""
    return max(_above(d, lo), 1 - _above(d, hi))


def p_outside(d: Diff, lo: float, hi: float) -> float:
    """One-sided p of the mean below lo or above hi, whichever side the estimate is on: below
    alpha exactly when the (1 − 2·alpha) interval lies wholly on that side."""
    return 1 - _above(d, lo) if d.est < lo else _above(d, hi)


def holm(ps: Sequence[float], alpha: float = ALPHA) -> list:
    """Holm's step-down over a family: whether each p is rejected at family-wise `alpha`. Every
    entry counts in the family; a nan (no decision made) is never rejected."""
    ps = [p if math.isfinite(p) else math.inf for p in ps]
    out, m = [False] * len(ps), len(ps)
    for rank, i in enumerate(sorted(range(m), key=lambda i: ps[i])):
        if ps[i] > alpha / (m - rank):
            break
        out[i] = True
    return out
