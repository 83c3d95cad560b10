"""Paired comparison of two arms of a campaign cell (pure functions).

Trials are paired by index: trial ``i`` of every arm of a cell met the same push and the same
debris (common random numbers). For the paired metrics ``a`` (baseline arm) and ``b`` (compared
arm), shape ``(n,)`` each, lower being better:

* mean difference ``D = mean(a - b)`` (positive: the compared arm is better);
* relative improvement ``I = 100 D / mean(a)`` [%];
* its 95 % interval: :func:`scipy.stats.bootstrap`, paired (a pair is resampled as a whole), BCa;
* ``p``: two-sided paired permutation test of ``D`` (:func:`scipy.stats.permutation_test`,
  ``permutation_type='samples'``: the two trials of a pair swap arms, i.e. the differences flip
  sign; exact up to 13 pairs). ``D = 0`` is ``I = 0``: the interval and ``p`` are about the same
  statistic, the mean, so ``p < 0.05`` goes with an interval that (nearly always) excludes 0;
* a *deterministic* cell has the same difference in every pair (zero variance of the
  differences, e.g. every trial identical when nothing is random): its improvement is exact, it
  counts as one effective sample (``n_eff = 1``) and has no interval and no ``p``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: Resamples of the bootstrap and of the permutation test.
N_RESAMPLES = 9999
CONFIDENCE = 0.95
#: Differences whose spread is below this fraction of the metric's scale count as equal.
DETERMINISTIC_RTOL = 1e-12


@dataclass(frozen=True)
class PairedComparison:
    """Statistics of ``n`` pairs (see the module docstring); NaN where undefined."""

    n: int
    n_eff: int
    baseline: float
    compare: float
    mean_difference: float
    improvement_pct: float
    ci_low: float
    ci_high: float
    p_value: float
    deterministic: bool

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def improvement_pct(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """``100 (mean(a) - mean(b)) / mean(a)`` along ``axis``; NaN where ``mean(a)`` is 0."""
    ma = np.mean(a, axis=axis)
    mb = np.mean(b, axis=axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(ma == 0, np.nan, 100.0 * (ma - mb) / np.where(ma == 0, 1.0, ma))
    return float(out) if np.ndim(out) == 0 else out


def _mean_difference(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(a - b, axis=axis)


def is_deterministic(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether every pair has the same difference (at least 2 pairs)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 2:
        return False
    d = a - b
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), np.finfo(float).tiny)
    return float(np.ptp(d)) <= DETERMINISTIC_RTOL * scale


def improvement_ci(
    a: np.ndarray, b: np.ndarray, seed: int = 0, n_resamples: int = N_RESAMPLES
) -> tuple[float, float]:
    """Paired BCa bootstrap interval (95 %) of :func:`improvement_pct`; NaNs if undefined."""
    from scipy.stats import bootstrap

    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 2 or is_deterministic(a, b) or np.mean(a) == 0:
        return float("nan"), float("nan")
    with np.errstate(divide="ignore", invalid="ignore"):
        res = bootstrap(
            (a, b),
            improvement_pct,
            paired=True,
            vectorized=True,
            n_resamples=n_resamples,
            confidence_level=CONFIDENCE,
            method="BCa",
            rng=np.random.default_rng(seed),
        )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def mean_difference_p_value(
    a: np.ndarray, b: np.ndarray, seed: int = 0, n_resamples: int = N_RESAMPLES
) -> float:
    """Two-sided paired permutation p-value of ``mean(a - b) = 0``; NaN if undefined."""
    from scipy.stats import permutation_test

    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 2 or is_deterministic(a, b):
        return float("nan")
    res = permutation_test(
        (a, b),
        _mean_difference,
        permutation_type="samples",
        vectorized=True,
        n_resamples=n_resamples,
        alternative="two-sided",
        rng=np.random.default_rng(seed),
    )
    return float(res.pvalue)


def compare_paired(a: np.ndarray, b: np.ndarray, seed: int = 0) -> PairedComparison:
    """Every statistic of one cell and metric: baseline ``a`` against compared ``b``, ``(n,)``."""
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples need equal lengths, got {a.size} and {b.size}")
    n = int(a.size)
    nan = float("nan")
    if n == 0:
        return PairedComparison(0, 0, nan, nan, nan, nan, nan, nan, nan, False)
    deterministic = is_deterministic(a, b)
    lo, hi = improvement_ci(a, b, seed=seed)
    return PairedComparison(
        n=n,
        n_eff=1 if deterministic else n,
        baseline=float(np.mean(a)),
        compare=float(np.mean(b)),
        mean_difference=float(np.mean(a - b)),
        improvement_pct=improvement_pct(a, b),
        ci_low=lo,
        ci_high=hi,
        p_value=mean_difference_p_value(a, b, seed=seed),
        deterministic=deterministic,
    )
