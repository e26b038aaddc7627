"""Mean and 95 % confidence interval over seeds (Student's t, two-sided)."""

from __future__ import annotations

import math

import numpy as np

# t_{0.975, df} for df = 1..30, from the standard table of Student's t distribution
# (e.g. NIST/SEMATECH e-Handbook of Statistical Methods, section 1.3.6.7.2)
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t_critical(df: int) -> float:
    return _T975[df - 1] if df <= len(_T975) else 1.96


def mean_ci(values: list[float]) -> tuple[float, float]:
    """(mean, half-width of the 95 % CI); the half-width is NaN for fewer than two values."""
    x = np.asarray([v for v in values if v == v], dtype=float)  # NaN (no data) left out
    if len(x) == 0:
        return float("nan"), float("nan")
    if len(x) == 1:
        return float(x[0]), float("nan")
    return float(x.mean()), t_critical(len(x) - 1) * float(x.std(ddof=1)) / math.sqrt(len(x))
