"""Paired comparison statistics of nominal and stochastic trials (pure functions).

Trials are paired by seed: trial i of the nominal and of the stochastic plan of a gait and
scenario saw the same push and the same debris. For paired metrics ``a`` (nominal) and ``b``
(stochastic), the improvement is ``100 (mean(a) - mean(b)) / mean(a)`` (positive: the stochastic
plan is better, i.e. lower); its 95 % interval is a percentile bootstrap over pairs, and the
p-value is the two-sided Wilcoxon signed-rank test of the paired differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PairedComparison:
    n: int
    nominal: float
    stochastic: float
    improvement_pct: float
    ci_low: float
    ci_high: float
    p_value: float


def improvement_pct(a: np.ndarray, b: np.ndarray) -> float:
    """``100 (mean(a) - mean(b)) / mean(a)``; NaN if ``mean(a)`` is 0."""
    ma = float(np.mean(a))
    return float("nan") if ma == 0 else 100.0 * (ma - float(np.mean(b))) / ma


def bootstrap_improvement_ci(
    a: np.ndarray, b: np.ndarray, n_boot: int = 10_000, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of :func:`improvement_pct`, resampling pairs."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = a.size
    if n < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    ma, mb = a[idx].mean(axis=1), b[idx].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        imp = 100.0 * (ma - mb) / ma
    imp = imp[np.isfinite(imp)]
    alpha = (1.0 - level) / 2.0
    return float(np.quantile(imp, alpha)), float(np.quantile(imp, 1.0 - alpha))


def paired_p_value(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of ``a - b`` (1.0 when all differences are 0)."""
    from scipy.stats import wilcoxon

    d = np.asarray(a, float) - np.asarray(b, float)
    if d.size < 2 or np.all(d == 0):
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def compare_paired(a: np.ndarray, b: np.ndarray, seed: int = 0) -> PairedComparison:
    """All statistics of one gait x scenario x metric cell."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    lo, hi = bootstrap_improvement_ci(a, b, seed=seed)
    return PairedComparison(
        n=int(a.size),
        nominal=float(np.mean(a)) if a.size else float("nan"),
        stochastic=float(np.mean(b)) if b.size else float("nan"),
        improvement_pct=improvement_pct(a, b) if a.size else float("nan"),
        ci_low=lo,
        ci_high=hi,
        p_value=paired_p_value(a, b),
    )
