"""95 % intervals for the claims the project makes over seeds: Student t on the mean, on a
paired difference (the same winds under two policies), and on an unpaired one (Welch). Every
campaign, bench script and experiment takes its intervals from here, so that one claim is
never tested with two rules (the normal 1.96 is 41 % too narrow with 5 seeds: t is 2.776)."""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

LEVEL = 0.95


def half_width(x) -> float:
    """Half width of the Student-t interval on the mean of x (NaN with fewer than two values)."""
    x = np.asarray(x, float)
    if x.size < 2:
        return float("nan")
    return float(stats.t.ppf(0.5 + LEVEL / 2, x.size - 1) * np.std(x, ddof=1) / math.sqrt(x.size))


def mean_half_width(x) -> tuple[float, float]:
    """(mean, half width of the Student-t interval), for tables that print mean ± half width."""
    x = np.asarray(x, float)
    return float(np.mean(x)), half_width(x)


def ci95(x) -> tuple[float, list | None]:
    """Mean and Student-t 95 % interval [lo, hi] (None with fewer than two values)."""
    x = np.asarray(x, float)
    mean = float(np.mean(x))
    if x.size < 2:
        return mean, None
    h = half_width(x)
    return mean, [mean - h, mean + h]


def paired_ci95(a, b) -> tuple[float, list | None]:
    """Mean of a - b and its interval, a and b paired element by element (by seed)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples need the same shape, got {a.shape} and {b.shape}")
    return ci95(a - b)


def welch_ci95(a, b) -> tuple[float, list | None]:
    """Mean of a minus mean of b and its Welch interval (unpaired, unequal variances)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = float(np.mean(a) - np.mean(b))
    if a.size < 2 or b.size < 2:
        return d, None
    va, vb = np.var(a, ddof=1) / a.size, np.var(b, ddof=1) / b.size
    se = math.sqrt(va + vb)
    if se == 0.0:
        return d, [d, d]
    dof = (va + vb) ** 2 / (va ** 2 / (a.size - 1) + vb ** 2 / (b.size - 1))
    h = float(stats.t.ppf(0.5 + LEVEL / 2, dof) * se)
    return d, [d - h, d + h]
