"""The intervals and p-values the verdicts are read from: Student-t and percentile-bootstrap 95%
intervals of a mean, the p-value of the decision a t-interval makes, and Holm's correction.

Returns are heavy-tailed (a few seeds far above the rest), so every mean is given two intervals:
the Student-t one (``training.metrics.mean_ci95``) and a percentile bootstrap of the same values.
The bootstrap is deterministic: every call draws from a fresh generator seeded ``BOOTSTRAP_SEED``,
so an interval depends on its values alone, not on what was computed before it.

Where an interval is of a *level* (a team's return, its captures or hits per game, a fraction of greedy's
return: quantities of one sign), it is :func:`range_ci95`: the t-interval's standard error on the log scale
(the delta method), so that it never leaves the quantity's range; a difference between two variants, which
takes both signs, keeps the t-interval. ``RANGE_RULE`` says so in the report.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ...deprecations import module_getattr
from ...training.metrics import mean_ci95

BOOTSTRAP_SEED = 20240531
BOOTSTRAP_RESAMPLES = 10_000
HOLM_ALPHA = 0.05


def range_ci95(values: Sequence[float], upper: float | None = None) -> tuple[float, float, float]:
    """Mean and a 95% interval of the mean that stays in the quantity's range: for values of one sign (a return
    that only pays, or only costs; captures; a fraction), mean * exp(+-t * se / |mean|) (the t-interval of log
    |mean| by the delta method: the same width as the t-interval where se is small against the mean, skewed away
    from zero where it is not); with ``upper`` (values in [0, upper], e.g. shares), the same on the logit scale.
    Values of both signs (a reward that pays and costs) keep the t-interval; an all-zero mean is [0, 0]."""
    x = np.asarray(values, dtype=np.float64)
    m, lo, hi = mean_ci95(x)
    if len(x) < 2 or not math.isfinite(m) or (np.any(x > 0) and np.any(x < 0)):
        return m, lo, hi
    if m == 0.0:
        return 0.0, 0.0, 0.0
    half = hi - m  # t * se
    if upper is not None and 0.0 <= x.min() and x.max() <= upper:
        p = m / upper
        if p >= 1.0:
            return m, m, m
        z = math.log(p / (1 - p))
        w = half / upper / (p * (1 - p))
        return m, upper / (1 + math.exp(-(z - w))), upper / (1 + math.exp(-(z + w)))
    r = math.exp(half / abs(m))
    return (m, m / r, m * r) if m > 0 else (m, m * r, m / r)


RANGE_RULE = (
    "**Intervals of levels** (a team's return, captures or hits per game, a fraction of greedy's return, the "
    "reference teams' scores): these quantities have one sign (the graded reward only pays, the sparse one only "
    "costs; captures and fractions are never negative), and a Student-t interval of a skewed, one-signed mean "
    "over 5 seeds reaches past zero (a greedy return of 36.5 [-17.7, 90.7]). Each is the t-interval's standard "
    "error carried on the log scale (the delta method: mean × exp(±t·se/|mean|)), so it stays on the quantity's "
    "side of zero; shares of a team's return, in [0, 1], on the logit scale. Truncating the t-interval at 0 "
    "would keep its symmetric width where the data are skewed; the log scale is the usual interval of a "
    "positive quantity's mean, and equals the t-interval where the spread is small against the mean. Values of "
    "both signs (a difference between variants) keep the t-interval. A bootstrap over games was not possible: "
    "eval.csv keeps each evaluation's mean over its games, not the games.")


def t_quantile(q: float, dof: int) -> float:
    """The q-quantile (0.5 <= q < 1) of Student's t with ``dof`` degrees of freedom (bisection on the exact cdf)."""
    lo, hi = 0.0, 1e3
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if 1.0 - t_upper_tail(mid, dof) < q else (lo, mid)
    return (lo + hi) / 2


POWER = 0.8


def detectable_effect(sd: float, n: int, power: float = POWER) -> float:
    """How far beyond a test's boundary the mean of n per-seed values of standard deviation ``sd`` must lie for its
    95% t-interval to clear the boundary with probability ``power``: (t_.975 + t_power) sd / sqrt(n)."""
    if n < 2 or not math.isfinite(sd):
        return math.nan
    return (t_quantile(0.975, n - 1) + t_quantile(power, n - 1)) * sd / math.sqrt(n)


def bootstrap_ci95(values: Sequence[float], resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float, float, float]:
    """Mean and the 95% percentile-bootstrap interval of the mean: the 2.5% and 97.5% quantiles of the
    means of ``resamples`` resamples (with replacement, of the same size) of ``values``."""
    x = np.asarray(values, dtype=np.float64)
    if len(x) == 0:
        return (math.nan,) * 3
    if len(x) == 1:
        return float(x[0]), float(x[0]), float(x[0])
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = x[rng.integers(0, len(x), size=(resamples, len(x)))].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return float(x.mean()), float(lo), float(hi)


def t_abs_cdf(t: float, dof: int) -> float:
    """P(|T| <= t) for Student's t with an integer number of degrees of freedom (Abramowitz and Stegun
    26.7.3-4: exact finite sums in cos^2 of theta = atan(t / sqrt(dof)))."""
    if dof < 1:
        raise ValueError(f"degrees of freedom {dof}: need at least 1")
    if math.isinf(t):
        return 1.0
    theta = math.atan(abs(t) / math.sqrt(dof))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    if dof % 2 == 0:  # sin(theta) (1 + 1/2 c^2 + 1.3/(2.4) c^4 + ... up to c^(dof-2))
        term, total = 1.0, 1.0
        for k in range(1, dof // 2):
            term *= c2 * (2 * k - 1) / (2 * k)
            total += term
        return min(1.0, s * total)
    if dof == 1:
        return 2 * theta / math.pi
    term, total = 1.0, 1.0  # (2/pi)(theta + sin cos (1 + 2/3 c^2 + 2.4/(3.5) c^4 + ... up to c^(dof-3)))
    for k in range(1, (dof - 1) // 2):
        term *= c2 * (2 * k) / (2 * k + 1)
        total += term
    return min(1.0, 2 / math.pi * (theta + s * math.cos(theta) * total))


def t_upper_tail(t: float, dof: int) -> float:
    """P(T >= t) for Student's t with ``dof`` degrees of freedom."""
    half = (1.0 - t_abs_cdf(t, dof)) / 2
    return half if t >= 0 else 1.0 - half


def p_beyond(values: Sequence[float], bound: float, side: str, inclusive: bool = False) -> float:
    """The two-sided-equivalent p-value that the mean of ``values`` lies above (``side="above"``) or
    below (``"below"``) ``bound``: twice the one-sided t-test's p, so that it is under 0.05 exactly
    when the 95% t-interval lies beyond ``bound``. Values all equal (no spread) give 0 where they lie
    beyond the bound (or on it, with ``inclusive``: the bound of an equivalence margin), else 1."""
    x = np.asarray(values, dtype=np.float64)
    n = len(x)
    if n < 2:
        return 1.0
    mean, sd = float(x.mean()), float(x.std(ddof=1))
    gap = mean - bound if side == "above" else bound - mean
    if sd == 0.0:
        return 0.0 if gap > 0 or (inclusive and gap == 0) else 1.0
    return min(1.0, 2 * t_upper_tail(gap / (sd / math.sqrt(n)), n - 1))


def holm(p_values: Sequence[float], tests: int | None = None, alpha: float = HOLM_ALPHA) -> list[bool]:
    """Which of ``p_values`` Holm's step-down procedure rejects at family-wise level ``alpha`` among
    ``tests`` hypotheses (default: as many as p-values; the others' p-values are at or above alpha)."""
    m = len(p_values) if tests is None else tests
    if m < len(p_values):
        raise ValueError(f"{len(p_values)} p-values among {m} tests")
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    rejected = [False] * len(p_values)
    for rank, i in enumerate(order):
        if p_values[i] > alpha / (m - rank):
            break
        rejected[i] = True
    return rejected


# the Student-t interval is training.metrics.mean_ci95 (the one every table prints first)
__getattr__ = module_getattr(__name__, {"t_ci95": ("pursuit_marl.training.metrics.mean_ci95", mean_ci95)})
