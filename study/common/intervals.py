"""Intervals and paired tests for success rates (shared by the studies that count outcomes).

- :func:`wilson`: the Wilson score interval of a success rate (SciPy's ``binomtest``);
- :func:`sign_test`: the exact two-sided sign test of paired comparisons (McNemar's exact test when the
  pairs are outcomes): under "no difference" each discordant pair favours either side with probability 1/2.
"""

from __future__ import annotations

import math

from scipy.stats import binomtest

__all__ = ["wilson", "sign_test"]


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of ``successes / n`` (``(nan, nan)`` for ``n = 0``).

    Raises
    ------
    ValueError
        ``successes`` outside ``[0, n]`` or a confidence outside ``(0, 1)``.
    """
    if not (0 <= successes <= n):
        raise ValueError(f"wilson: successes must be in [0, n], got {successes} of {n}")
    if not 0 < confidence < 1:
        raise ValueError(f"wilson: confidence must be in (0, 1), got {confidence!r}")
    if n == 0:
        return math.nan, math.nan
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def sign_test(a_better: int, b_better: int) -> float | None:
    """Two-sided exact p-value that ``a`` and ``b`` differ, from the pairs each does better in (ties left out).

    ``None`` without a discordant pair (no evidence either way).
    """
    if a_better < 0 or b_better < 0:
        raise ValueError(f"sign_test: counts must be >= 0, got {a_better}, {b_better}")
    n = a_better + b_better
    return float(binomtest(a_better, n).pvalue) if n else None
