"""Verdicts: each test, learning check and question of a figure, computed from its runs' statistics.

Nothing here formats text for the report beyond the one-line reason of a verdict;
report.py turns these results into markdown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..training.metrics import mean_ci95
from .claims import MARGIN_REL, STRONG_MARGIN_REL, Claim, Question, Test
from .data import RunData, statistic
from .specs import FigureSpec

HOLDS, FAILS, INCONCLUSIVE = "holds", "does not hold", "inconclusive"
NOT_RUN = "not run"  # a variant the test reads has no runs yet

VERDICT_RULES = f"""\
Each statistic is computed per seed (one training run), then averaged over seeds with a
95% Student-t confidence interval. Comparisons are paired by seed: d = statistic(A) -
statistic(B) for each seed present in both variants. The margin m is {MARGIN_REL:.0%} of the larger
|mean| of the two statistics (for "near zero", {MARGIN_REL:.0%} of the |mean| of the reference
statistic, or a fixed margin where stated).

- **greater** (A > B; "less" is the same with the sign of d flipped): *holds* if the CI of
  d lies above 0; *does not hold* if it lies below 0, or if it lies inside [-m, m] (the
  claimed difference is absent); *inconclusive* otherwise.
- **greater, strong** (the claim says "far", "much", "clearly", "excellent", "greatly" or
  "huge"): the claimed difference is a large one, so the CI of d must clear the strong margin
  M = {STRONG_MARGIN_REL:.0%} of the larger |mean| (A at least 4/3 of B where both are positive): *holds* if
  the CI lies above M; *does not hold* if it lies below M (a difference, if any, smaller than
  claimed); *inconclusive* otherwise.
- **similar** (A = B): *holds* if the CI of d lies inside [-m, m]; *does not hold* if the
  CI excludes 0 and |mean d| > m; *inconclusive* otherwise.
- **near zero** (A = 0): as "similar", with d = statistic(A).
- With fewer than 2 seeds, or an undefined statistic, the verdict is *inconclusive*."""


@dataclass
class TestResult:
    test: Test
    verdict: str
    reason: str
    a: tuple[float, float, float]  # mean, ci low, ci high of stat_a over seeds of variant a
    b: tuple[float, float, float] | None
    diff: tuple[float, float, float]
    margin: float
    seeds: int
    per_seed: tuple[float, ...] = ()  # the values the verdict is computed from (differences, or stat_a for near_zero)


def verdict(kind: str, d: list[float] | np.ndarray, margin: float, strong: bool = False) -> tuple[str, str]:
    """The verdict of one test from its per-seed values ``d`` and its margin (see VERDICT_RULES).

    With ``strong`` (greater/less only), ``margin`` is the strong margin the CI must clear.
    """
    x = np.asarray([v for v in d if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(x) < 2:
        return INCONCLUSIVE, f"only {len(x)} seed(s) with a defined value"
    flipped = kind == "less"
    if flipped:
        x = -x
        kind = "greater"
    m, lo, hi = mean_ci95(x)
    margin = abs(margin)
    # the report prints the difference A - B; for "A < B" the verdict reads B - A, so the reason names it
    # (else a reader sees a printed CI that contains the margin beside a reason saying it lies below it)
    ci = f"the CI of B - A ([{lo:.3g}, {hi:.3g}])" if flipped else "the CI of the difference"
    if kind == "greater" and strong:
        if lo > margin:
            return HOLDS, f"{ci} lies above the strong margin {margin:.3g}"
        if hi < 0:
            return FAILS, f"{ci} lies on the other side of 0: the reverse of the claim"
        if hi < margin:
            return FAILS, f"{ci} lies below the strong margin {margin:.3g}: not a large difference"
        return INCONCLUSIVE, f"{ci} includes the strong margin {margin:.3g}"
    if kind == "greater":
        if lo > 0:
            return HOLDS, f"{ci} lies above 0"
        if hi < 0:
            return FAILS, f"{ci} lies on the other side of 0"
        if -margin <= lo and hi <= margin:
            return FAILS, f"{ci} lies within +-{margin:.3g}: no difference"
        return INCONCLUSIVE, f"{ci} includes 0"
    if kind in ("similar", "near_zero"):
        if -margin <= lo and hi <= margin:
            return HOLDS, f"the CI lies within the margin +-{margin:.3g}"
        if (lo > 0 or hi < 0) and abs(m) > margin:
            return FAILS, f"the CI excludes 0 and |mean| {abs(m):.3g} exceeds the margin {margin:.3g}"
        return INCONCLUSIVE, f"the CI is not within the margin +-{margin:.3g}"
    raise ValueError(f"unknown test kind {kind!r}")


def seeds_to_decide(result: TestResult, most: int = 500) -> tuple[int, str] | None:
    """How many seeds would decide an undecided test if its per-seed values kept their measured
    mean and spread: the smallest n (up to ``most``) at which :func:`verdict` on n values of that
    mean and standard deviation is no longer inconclusive, and the verdict it would then give.
    None when the test is decided, has fewer than 2 finite values, or needs more than ``most``.

    An extrapolation (the 95% t-interval narrows as t(n-1)/sqrt(n)), to say what budget would
    settle a claim; not a verdict."""
    x = np.asarray(_finite(result.per_seed), dtype=np.float64)
    if result.verdict != INCONCLUSIVE or len(x) < 2:
        return None
    mean, sd = float(x.mean()), float(x.std(ddof=1))
    for n in range(len(x) + 1, most + 1):
        z = np.linspace(-1.0, 1.0, n)
        values = mean + sd * (z - z.mean()) / z.std(ddof=1)  # exactly this mean and standard deviation
        v, _ = verdict(result.test.kind, values, result.margin, strong=result.test.strong)
        if v != INCONCLUSIVE:
            return n, v
    return None


def _finite(values) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def _stat_by_seed(runs: dict[int, RunData], name: str) -> dict[int, float]:
    return {s: statistic(r, name) for s, r in runs.items()}


def evaluate_test(test: Test, runs: dict[str, dict[int, RunData]]) -> TestResult:
    """Compute one test's statistics and verdict from the runs of its figure."""
    nan3 = (float("nan"),) * 3
    if test.a not in runs or test.var_b not in runs:
        missing = [v for v in (test.a, test.var_b) if v not in runs]
        return TestResult(test, NOT_RUN, f"no runs of {', '.join(missing)}", nan3, None, nan3, float("nan"), 0)
    sa = _stat_by_seed(runs[test.a], test.stat_a)
    sb = _stat_by_seed(runs[test.var_b], test.st_b)
    ma = mean_ci95(_finite(sa.values()))
    mb = mean_ci95(_finite(sb.values()))
    if test.kind == "near_zero":
        d = [sa[s] for s in sorted(sa)]
        margin = test.margin_abs if test.margin_abs is not None else test.margin_fraction * abs(mb[0])
        b = mb if test.margin_abs is None else None
    else:
        common = sorted(set(sa) & set(sb))
        d = [sa[s] - sb[s] for s in common]
        margin = test.margin_fraction * max(abs(ma[0]), abs(mb[0]))
        b = mb
    if not math.isfinite(margin):
        margin = 0.0
    v, reason = verdict(test.kind, d, margin, strong=test.strong)
    return TestResult(test, v, reason, ma, b, mean_ci95(_finite(d)), margin, len(_finite(d)), tuple(d))


def evaluate_figure(spec: FigureSpec, runs) -> list[tuple[Claim, list[TestResult]]]:
    return [(claim, [evaluate_test(t, runs) for t in claim.tests]) for claim in spec.claims]


def evaluate_robustness(spec: FigureSpec, runs) -> list[tuple[Claim, list[TestResult]]]:
    """The figure's tests again with every variant replaced by its robustness twin (tests whose
    variants all have one); empty for a figure without twins."""
    twins = spec.robustness
    out = []
    for claim in spec.claims:
        tests = [t.with_variants(twins) for t in claim.tests if t.a in twins and t.var_b in twins]
        if tests:
            out.append((claim, [evaluate_test(t, runs) for t in tests]))
    return out


@dataclass
class LearningCheck:
    """Did one variant learn under this budget: its final team return against its initial one."""

    variant: str
    label: str
    result: TestResult
    rising: int  # seeds whose final return is above their initial one
    captures_initial: tuple[float, float, float]  # captures per game, mean and CI over seeds
    captures_final: tuple[float, float, float]


def learning_checks(spec: FigureSpec, runs) -> list[LearningCheck]:
    """Did each variant learn under this budget? Its final return against its initial one (the
    rules of VERDICT_RULES; for a reward that is negative while untrained, "above" still means
    learning), in how many seeds the final return is above the initial one, and its captures per
    game at both ends. Not a claim of the paper: a check that the budget was large enough."""
    out = []
    for v in spec.variants:
        if v.name in runs:
            r = evaluate_test(Test("greater", v.name, "final", stat_b="initial"), runs)
            caps = [mean_ci95(_finite(_stat_by_seed(runs[v.name], f"captures_{w}").values()))
                    for w in ("initial", "final")]
            out.append(LearningCheck(v.name, v.label, r, sum(x > 0 for x in _finite(r.per_seed)), *caps))
    return out


@dataclass
class QuestionRow:
    """One variant's answer to a question: its statistic over seeds and, for a ranking, the test
    of the leader against it (None for the leader, and for ``learns`` the learning check)."""

    variant: str
    label: str
    value: tuple[float, float, float]
    result: TestResult | None


def answer_question(q: Question, spec: FigureSpec, runs) -> list[QuestionRow]:
    """One of this project's questions, answered from the figure's main variants: for ``learns``
    each variant's learning check (value: final minus initial return); for ``highest`` the
    variants from the highest mean down, each after the first with the test "leader > it"."""
    variants = [v for v in spec.main_variants if v.name in runs]
    if q.kind == "learns":
        checks = {c.variant: c for c in learning_checks(spec, runs)}
        return [QuestionRow(v.name, v.label, checks[v.name].result.diff, checks[v.name].result) for v in variants]
    means = {v.name: mean_ci95(_finite(_stat_by_seed(runs[v.name], q.stat).values())) for v in variants}
    ranked = sorted(variants, key=lambda v: -means[v.name][0] if math.isfinite(means[v.name][0]) else math.inf)
    return [QuestionRow(v.name, v.label, means[v.name],
                        None if i == 0 else evaluate_test(Test("greater", ranked[0].name, q.stat, v.name, q.stat), runs))
            for i, v in enumerate(ranked)]
