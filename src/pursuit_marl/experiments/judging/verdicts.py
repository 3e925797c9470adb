"""Verdicts: each test, learning check and question of a figure, computed from its runs' statistics.

A verdict is read from two 95% intervals of the same per-seed values (inference.py): the Student-t
one and a percentile bootstrap; where the two disagree the verdict is *inconclusive*. A test about
the end of learning (``claims.NEEDS_PLATEAU``) whose variants have not plateaued (plateau.py) is
*not testable at this budget*, whatever its intervals say. Nothing here formats text for the report
beyond the one-line reason of a verdict; the report's modules turn these results into markdown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..specs.claims import MARGIN_REL, NEEDS_PLATEAU, STRONG_MARGIN_REL, STRONG_WORDS, Claim, Question, Test
from .run_statistics import RunData, stage_slice, statistic
from ...training.metrics import mean_ci95
from .inference import bootstrap_ci95, p_beyond, range_ci95
from .plateau import PLATEAU_SHARE, Plateau, enough, gradual_seeds, plateau_of
from ..specs.figures import FigureSpec

HOLDS, FAILS, INCONCLUSIVE = "holds", "does not hold", "inconclusive"
NOT_TESTABLE = "not testable at this budget"  # a claim about the end of learning on runs still rising
NOT_RUN = "not run"  # a variant the test reads has no runs yet
NO_EVIDENCE = "no evidence at this budget"  # data that cannot decide (NO_EVIDENCE_RULE): not a verdict, not in Holm's family
DECIDED = (HOLDS, FAILS)
EVALUATION, TRAINING = "ε=0 evaluations", "training return"  # the two quantities every claim is tested on
EARNS_NEXT_TO_NOTHING = 0.25  # of the greedy team's return: below it, a statistic of the predators' shares says nothing

NO_EVIDENCE_RULE = f"""\
**No evidence at this budget** (not a verdict; such a test is left out of Holm's correction): a test whose data
cannot decide either way, by one of three rules fixed before reading the verdicts:

- *zero variance*: every seed gives the same value on each side the test compares (0 captures against 0 in
  every seed), so the intervals have no width and the t-test's p-value is 0 or 1 whatever the truth;
- *a team that earns next to nothing*: a statistic of how the team's return is shared among its predators
  (P, CV) of a variant whose team return over that stage is below {EARNS_NEXT_TO_NOTHING:.0%} of the scripted
  greedy team's on the same prey and games (the seeds' mean): P grows with the rewards, and the shares of a
  return of a few hits are the noise of those hits, not a way of cooperating;
- *below the curve's resolution*: a claim of gradual convergence on a curve that is already at its final value at
  its first point after training in every seed (the approach, if any, lies between two points)."""

_STRONG_LIST = ", ".join(f'"{w}"' for w in STRONG_WORDS if w != "clear")
VERDICT_RULES = f"""\
Each statistic is computed per seed (one training run), then averaged over seeds with two 95%
intervals of the mean: a Student-t interval and a percentile bootstrap (10,000 resamples from a
fixed generator seed, so the report rebuilds exactly). Comparisons are paired by seed: d =
statistic(A) - statistic(B) for each seed present in both variants (against a value the paper
reports, d = statistic(A) - value). The margin m is {MARGIN_REL:.0%} of the larger |mean| of the two
(for "near zero", {MARGIN_REL:.0%} of the |mean| of the reference statistic, or a fixed margin where stated).
Each rule below is applied to both intervals: **the verdict is the one they agree on, else
*inconclusive***.

- **greater** (A > B; "less" is the same with the sign of d flipped): *holds* if the interval of
  d lies above 0; *does not hold* if it lies below 0, or if it lies inside [-m, m] (the
  claimed difference is absent); *inconclusive* otherwise.
- **greater, strong** (the claim says {_STRONG_LIST}): the claimed difference is a large one, so the
  interval of d must clear the strong margin M = {STRONG_MARGIN_REL:.0%} of the larger |mean| (A at least 4/3 of
  B where both are positive): *holds* if it lies above M; *does not hold* if it lies below M (a
  difference, if any, smaller than claimed); *inconclusive* otherwise.
- **similar** (A = B): *holds* if the interval of d lies inside [-m, m]; *does not hold* if it
  excludes 0 and |mean d| > m; *inconclusive* otherwise.
- **near zero** (A = 0): as "similar", with d = statistic(A).
- With fewer than 2 seeds, or an undefined statistic, the verdict is *inconclusive*.
- A test about the end of learning (final, convergence) on a variant that has not plateaued is
  *not testable at this budget* (the plateau rule below)."""


class Decision(NamedTuple):
    """What one interval decides: the verdict, its reason, and the bounds it cleared (bound, side,
    inclusive), from which the decision's p-value is computed (none for an undecided one)."""

    verdict: str
    reason: str
    cleared: tuple[tuple[float, str, bool], ...] = ()


def ci_decision(kind: str, interval: tuple[float, float, float], margin: float, strong: bool = False,
                flipped: bool = False, name: str = "the CI") -> Decision:
    """The verdict one interval (mean, low, high) of d gives under VERDICT_RULES. ``kind`` is greater,
    similar or near_zero (a "less" test arrives here flipped, with ``flipped`` set to name it B - A)."""
    m, lo, hi = interval
    margin = abs(margin)
    ci = f"{name} of B - A ([{lo:.3g}, {hi:.3g}])" if flipped else f"{name} of the difference"
    if kind == "greater" and strong:
        if lo > margin:
            return Decision(HOLDS, f"{ci} lies above the strong margin {margin:.3g}", ((margin, "above", False),))
        if hi < 0:
            return Decision(FAILS, f"{ci} lies on the other side of 0: the reverse of the claim", ((0.0, "below", False),))
        if hi < margin or hi == margin == 0.0:  # at a zero margin: no difference at all (nothing on either side)
            return Decision(FAILS, f"{ci} lies below the strong margin {margin:.3g}: not a large difference",
                            ((margin, "below", margin == 0.0),))
        return Decision(INCONCLUSIVE, f"{ci} includes the strong margin {margin:.3g}")
    within = ((-margin, "above", True), (margin, "below", True))
    if kind == "greater":
        if lo > 0:
            return Decision(HOLDS, f"{ci} lies above 0", ((0.0, "above", False),))
        if hi < 0:
            return Decision(FAILS, f"{ci} lies on the other side of 0", ((0.0, "below", False),))
        if -margin <= lo and hi <= margin:
            return Decision(FAILS, f"{ci} lies within +-{margin:.3g}: no difference", within)
        return Decision(INCONCLUSIVE, f"{ci} includes 0")
    if kind in ("similar", "near_zero"):
        if -margin <= lo and hi <= margin:
            return Decision(HOLDS, f"{name} lies within the margin +-{margin:.3g}", within)
        if (lo > 0 or hi < 0) and abs(m) > margin:
            return Decision(FAILS, f"{name} excludes 0 and |mean| {abs(m):.3g} exceeds the margin {margin:.3g}",
                            ((0.0, "above" if lo > 0 else "below", False),))
        return Decision(INCONCLUSIVE, f"{name} is not within the margin +-{margin:.3g}")
    raise ValueError(f"unknown test kind {kind!r}")


@dataclass(frozen=True)
class Judgement:
    """Both intervals of d, what each decides, the verdict they agree on and its p-value."""

    verdict: str
    reason: str
    t: tuple[float, float, float]
    boot: tuple[float, float, float]
    p_value: float | None  # of the decision (t-test, two-sided-equivalent); None if undecided


def _finite(values) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def judge(kind: str, d, margin: float, strong: bool = False) -> Judgement:
    """The verdict of one test from its per-seed values ``d`` and its margin (see VERDICT_RULES): the
    t-interval's and the bootstrap interval's decisions, the verdict where they agree, and the p-value
    of the t-test behind it (the largest over the bounds the interval cleared)."""
    x = np.asarray(_finite(d), dtype=np.float64)
    nan3 = (math.nan,) * 3
    if len(x) < 2:
        t = mean_ci95(x) if len(x) else nan3
        return Judgement(INCONCLUSIVE, f"only {len(x)} seed(s) with a defined value", t, t, None)
    flipped = kind == "less"
    kind_ = "greater" if flipped else kind
    x_ = -x if flipped else x
    t, boot = mean_ci95(x_), bootstrap_ci95(x_)
    by_t = ci_decision(kind_, t, margin, strong, flipped)
    by_boot = ci_decision(kind_, boot, margin, strong, flipped, name="the bootstrap interval")
    t_out, boot_out = (t, boot) if not flipped else (_neg(t), _neg(boot))  # reported as A - B
    if by_t.verdict != by_boot.verdict:
        reason = (f"the t-interval and the bootstrap interval disagree: {by_t.reason} ({by_t.verdict}); "
                  f"{by_boot.reason} ({by_boot.verdict})")
        return Judgement(INCONCLUSIVE, reason, t_out, boot_out, None)
    p = max(p_beyond(x_, b, side, inclusive) for b, side, inclusive in by_t.cleared) if by_t.cleared else None
    return Judgement(by_t.verdict, by_t.reason + (", under both intervals" if by_t.cleared else ""), t_out, boot_out, p)


def _neg(t: tuple[float, float, float]) -> tuple[float, float, float]:
    return -t[0], -t[2], -t[1]


def verdict(kind: str, d, margin: float, strong: bool = False) -> tuple[str, str]:
    """(verdict, reason) of one test from its per-seed values (:func:`judge`)."""
    j = judge(kind, d, margin, strong)
    return j.verdict, j.reason


def t_verdict(kind: str, d, margin: float, strong: bool = False) -> str:
    """The verdict of the t-interval alone (what the power estimate extrapolates)."""
    x = np.asarray(_finite(d), dtype=np.float64)
    if len(x) < 2:
        return INCONCLUSIVE
    flipped = kind == "less"
    return ci_decision("greater" if flipped else kind, mean_ci95(-x if flipped else x), margin, strong).verdict


@dataclass(frozen=True)
class VariantEnd:
    """Where one variant the test reads ends, beside the reference teams on the same prey and games."""

    plateau: Plateau
    final: tuple[float, float, float]  # team return per game, last two evaluations: mean and t-interval
    greedy: tuple[float, float, float]
    random: tuple[float, float, float]
    of_greedy: tuple[float, float, float]  # final / greedy per seed
    greedy_captures: tuple[float, float, float]


def variant_end(runs: dict[int, RunData]) -> VariantEnd:
    seeds = [runs[s] for s in sorted(runs)]
    return VariantEnd(plateau_of(seeds), range_ci95(_finite(statistic(r, "final") for r in seeds)),
                      range_ci95(_finite(r.reference_value("greedy") for r in seeds)),
                      range_ci95(_finite(r.reference_value("random") for r in seeds)),
                      range_ci95(_finite(statistic(r, "final_vs_greedy") for r in seeds)),
                      range_ci95(_finite(r.reference_value("greedy", "captures") for r in seeds)))


@dataclass
class TestResult:
    test: Test
    verdict: str
    reason: str
    a: tuple[float, float, float]  # mean, ci low, ci high of stat_a over seeds of variant a
    b: tuple[float, float, float] | None
    diff: tuple[float, float, float]  # d = A - B: mean and t-interval
    margin: float
    seeds: int
    per_seed: tuple[float, ...] = ()  # the values the verdict is computed from (differences, or stat_a for near_zero)
    boot: tuple[float, float, float] = (math.nan,) * 3  # d: mean and percentile-bootstrap interval
    p_value: float | None = None  # of a decided verdict (its t-test); None where no statistical decision was made
    ends: dict[str, VariantEnd] = field(default_factory=dict)  # each variant read -> where it ends
    quantity: str = EVALUATION  # what the statistics were read from: the ε=0 evaluations or the training return

    @property
    def statistical(self) -> bool:
        """Whether the verdict came from the intervals (not from a plateau or a rule on the curve's shape)."""
        return self.seeds >= 2 and (self.verdict == INCONCLUSIVE or (self.verdict in DECIDED and self.p_value is not None))

    @property
    def no_evidence(self) -> bool:
        return self.verdict == NO_EVIDENCE


def _stat_by_seed(runs: dict[int, RunData], name: str) -> dict[int, float]:
    return {s: statistic(r, name) for s, r in runs.items()}


def _differences(test: Test, runs) -> tuple[list[float], float, tuple, tuple | None]:
    """The per-seed values a test judges, its margin, and the means of its two sides (B None against a value)."""
    sa = _stat_by_seed(runs[test.a], test.stat_a)
    ma = range_ci95(_finite(sa.values()))
    if test.value is not None:
        d = [sa[s] - test.value for s in sorted(sa)]
        return d, test.margin_fraction * max(abs(ma[0]), abs(test.value)), ma, (test.value,) * 3
    sb = _stat_by_seed(runs[test.var_b], test.st_b)
    mb = range_ci95(_finite(sb.values()))
    if test.kind == "near_zero":
        margin = test.margin_abs if test.margin_abs is not None else test.margin_fraction * abs(mb[0])
        return [sa[s] for s in sorted(sa)], margin, ma, (mb if test.margin_abs is None else None)
    common = sorted(set(sa) & set(sb))
    return [sa[s] - sb[s] for s in common], test.margin_fraction * max(abs(ma[0]), abs(mb[0])), ma, mb


def evaluate_test(test: Test, runs: dict[str, dict[int, RunData]], labels: dict[str, str] | None = None,
                  gate: bool = True, quantity: str = EVALUATION) -> TestResult:
    """Compute one test's statistics, intervals and verdict from the runs of its figure (the seeds given; their
    evaluations, or their training views for ``quantity`` TRAINING); with ``gate``, a final or convergence test on
    a variant without a plateau is not testable at this budget; data that cannot decide are no evidence."""
    nan3 = (float("nan"),) * 3
    read = list(dict.fromkeys(v for v, _ in test.reads()))
    missing = [v for v in read if v not in runs]
    if missing:
        return TestResult(test, NOT_RUN, f"no runs of {', '.join(missing)}", nan3, None, nan3, float("nan"), 0,
                          quantity=quantity)
    d, margin, ma, mb = _differences(test, runs)
    margin = margin if math.isfinite(margin) else 0.0
    j = judge(test.kind, d, margin, strong=test.strong)
    ends = {v: variant_end(runs[v]) for v in read}
    result = TestResult(test, j.verdict, j.reason, ma, mb, j.t, margin, len(_finite(d)), tuple(d), j.boot,
                        j.p_value, ends, quantity)
    if gate and test.topic in NEEDS_PLATEAU:
        _gate_on_plateau(result, runs, labels or {})
    if result.verdict in DECIDED + (INCONCLUSIVE,):
        why = _no_evidence(test, runs, labels or {})
        if why:
            result.verdict, result.reason, result.p_value = NO_EVIDENCE, why, None
    return result


def _constant(values) -> bool:
    x = _finite(values)
    return len(x) >= 2 and max(x) == min(x)


def _no_evidence(test: Test, runs, labels: dict[str, str]) -> str | None:
    """Why a test's data cannot decide (NO_EVIDENCE_RULE), or None: zero variance on every side it compares, or
    a statistic of the predators' shares (P, CV) of a team that earns next to nothing."""
    sides = list(dict.fromkeys(test.reads()))  # for "near zero" the second side is the margin's scale
    values = {(v, st): _stat_by_seed(runs[v], st) for v, st in sides}
    if all(_constant(x.values()) for x in values.values()):
        said = " against ".join(f"{labels.get(v, v)}: {st} = {_finite(values[(v, st)].values())[0]:.3g}"
                                for v, st in sides)
        return f"zero variance: every seed gives the same value on each side ({said}): a comparison of constants"
    poor = []
    for v, st in test.reads():
        if st.startswith(("p_", "cv_")):
            share = _share_of_greedy(runs[v], st.split("_", 1)[1])
            if math.isfinite(share) and share < EARNS_NEXT_TO_NOTHING:
                poor.append(f"{labels.get(v, v)} earns {share:.0%} of greedy's return over that stage")
    if poor:
        return (f"a team that earns next to nothing ({'; '.join(dict.fromkeys(poor))}, below "
                f"{EARNS_NEXT_TO_NOTHING:.0%}): its {test.stat_a} is the noise of a few hits, not a way of cooperating")
    return None


def _share_of_greedy(seeds: dict[int, RunData], stage: str) -> float:
    """A variant's team return per game over a stage, as a share of greedy's on the same games (seeds' means)."""
    mine, greedy = [], []
    for r in seeds.values():
        y = r.quantity("")[stage_slice(r.num_evaluations, stage)]
        if len(y) and math.isfinite(r.reference_value("greedy")):
            mine.append(float(np.mean(y)))
            greedy.append(r.reference_value("greedy"))
    return float(np.mean(mine) / np.mean(greedy)) if mine and np.mean(greedy) > 0 else math.nan


def _gate_on_plateau(result: TestResult, runs, labels: dict[str, str]) -> None:
    """Not testable where a variant whose end the test reads has not plateaued; a convergence that is a
    step at the first evaluation after training does not hold (a stand-still, not a convergence)."""
    test = result.test
    flat = [v for v in test.end_variants() if not result.ends[v].plateau.plateaued]
    if flat:
        why = "; ".join(f"{labels.get(v, v)}: {result.ends[v].plateau.describe()}" for v in flat)
        result.verdict, result.p_value = NOT_TESTABLE, None
        result.reason = f"no plateau ({why})"
        return
    if test.topic == "convergence" and result.verdict in DECIDED:
        seen, seeds = gradual_seeds([runs[test.a][s] for s in sorted(runs[test.a])], result.margin)
        flat = sum(_flat_after_training(runs[test.a][s].quantity("")) for s in runs[test.a])
        if not enough(seen, seeds) and flat == seeds:
            result.verdict, result.p_value = NO_EVIDENCE, None
            result.reason = (f"below the curve's resolution: in {flat} of {seeds} seeds every point after training "
                             f"already equals the final value (the approach, if any, lies before the first point "
                             f"after training)")
        elif not enough(seen, seeds):
            result.verdict, result.p_value = FAILS, None
            result.reason = (f"no decay to see: the first evaluation after training is already within the margin "
                             f"+-{result.margin:.3g} of the final value in {seeds - seen} of {seeds} seeds (a step, not "
                             f"a gradual convergence; at least {PLATEAU_SHARE:.0%} of the seeds must show the approach)")


def _flat_after_training(y: np.ndarray) -> bool:
    """Whether a curve's every point after the first equals its final value (nothing left to see approaching)."""
    return len(y) >= 3 and bool(np.all(y[1:] == np.mean(y[-2:])))


def seeds_to_decide(result: TestResult, most: int = 500) -> tuple[int, str] | None:
    """How many seeds would decide an undecided test if its per-seed values kept their measured mean and
    spread: the smallest n (up to ``most``) at which the t-interval's verdict is no longer inconclusive, and
    that verdict. None when the test is decided, has fewer than 2 finite values, or needs more than ``most``.

    A power estimate for a future budget (the 95% t-interval narrows as t(n-1)/sqrt(n)), not a plan to add
    seeds to this one: every test here reads the budget's seeds fixed in advance."""
    x = np.asarray(_finite(result.per_seed), dtype=np.float64)
    if result.verdict != INCONCLUSIVE or len(x) < 2:
        return None
    mean, sd = float(x.mean()), float(x.std(ddof=1))
    for n in range(len(x) + 1, most + 1):
        z = np.linspace(-1.0, 1.0, n)
        values = mean + sd * (z - z.mean()) / z.std(ddof=1)  # exactly this mean and standard deviation
        v = t_verdict(result.test.kind, values, result.margin, strong=result.test.strong)
        if v != INCONCLUSIVE:
            return n, v
    return None


def evaluate_figure(spec: FigureSpec, runs, quantity: str = EVALUATION) -> list[tuple[Claim, list[TestResult]]]:
    """Every claim's tests on the runs given (their evaluations, or their training views for TRAINING)."""
    labels = {v.name: v.label for v in spec.variants}
    return [(claim, [evaluate_test(t, runs, labels, quantity=quantity) for t in claim.tests])
            for claim in spec.claims if claim.tests]


def evaluate_robustness(spec: FigureSpec, runs) -> list[tuple[Claim, list[TestResult]]]:
    """The figure's tests again with every variant replaced by its robustness twin (tests whose
    variants all have one); empty for a figure without twins."""
    twins = spec.robustness
    labels = {v.name: v.label for v in spec.variants}
    out = []
    for claim in spec.claims:
        tests = [t.with_variants(twins) for t in claim.tests if all(v in twins for v, _ in t.reads())]
        if tests:
            out.append((claim, [evaluate_test(t, runs, labels) for t in tests]))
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
    end: VariantEnd | None = None
    of_greedy_seeds: tuple[tuple[int, float], ...] = ()  # (seed, final / greedy) per seed read


def learning_checks(spec: FigureSpec, runs) -> list[LearningCheck]:
    """Did each variant learn under this budget? Its final return against its initial one (the
    rules of VERDICT_RULES; for a reward that is negative while untrained, "above" still means
    learning), in how many seeds the final return is above the initial one, its captures per game at
    both ends, and where it ends (plateau, references). Not a claim of the paper: a check that the budget
    was large enough, which needs no plateau (a rising run has learned at least this much)."""
    out = []
    for v in spec.variants:
        if v.name in runs:
            r = evaluate_test(Test("greater", v.name, "final", stat_b="initial"), runs, gate=False)
            caps = [range_ci95(_finite(_stat_by_seed(runs[v.name], f"captures_{w}").values())) for w in ("initial", "final")]
            fractions = tuple((s, statistic(runs[v.name][s], "final_vs_greedy")) for s in sorted(runs[v.name]))
            out.append(LearningCheck(v.name, v.label, r, sum(x > 0 for x in _finite(r.per_seed)), *caps,
                                     r.ends.get(v.name), fractions))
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
    means = {v.name: range_ci95(_finite(_stat_by_seed(runs[v.name], q.stat).values())) for v in variants}
    ranked = sorted(variants, key=lambda v: -means[v.name][0] if math.isfinite(means[v.name][0]) else math.inf)
    labels = {v.name: v.label for v in spec.variants}
    return [QuestionRow(v.name, v.label, means[v.name],
                        None if i == 0 else evaluate_test(Test("greater", ranked[0].name, q.stat, v.name, q.stat), runs,
                                                          labels))
            for i, v in enumerate(ranked)]
