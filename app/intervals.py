"""Binomial confidence intervals for success rates (dashboard statistics, the experiment)."""

from __future__ import annotations

import math


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval (95 % for z = 1.96) of ``successes`` in ``n`` trials.

    ``centre = (p̂ + z²/2n) / (1 + z²/n)``, ``half = z·sqrt(p̂(1−p̂)/n + z²/4n²) / (1 + z²/n)``
    with ``p̂ = s/n``; ``(0, 1)`` when ``n = 0``.
    """
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # exact bounds at the edges (round-off would give 1e-17 instead of 0)
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return lo, hi
