"""Every figure's outcomes, computed once from a results tree: the runs its tests read (each variant's
seeds fixed in advance), the learning checks, the claims' test results with their plateau tests and
reference teams. The report's markdown (reporting/figure_verdicts.py, reporting/findings.py) and its
machine-readable record (reporting/verdicts_record.py) are written from these, so the two cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..specs.claims import Claim
from ..running.manifest import fixed_seed_count, load_manifest
from .run_statistics import RunData, first_seeds, load_figure, training_views
from .inference import HOLM_ALPHA, holm
from ..specs.figures import FigureSpec
from .verdicts import (DECIDED, TRAINING, LearningCheck, TestResult, evaluate_figure, evaluate_robustness,
                       learning_checks)


@dataclass
class FigureOutcome:
    spec: FigureSpec
    runs: dict[str, dict[int, RunData]]  # the seeds every test reads
    seeds_in_tree: dict[str, int]  # how many seeds each variant has in the tree
    budget: str
    seeds_fixed: int | None  # the budget's seed count, fixed in advance (None: every seed, no budget recorded)
    learning: list[LearningCheck]
    claims: list[tuple[Claim, list[TestResult]]]
    robustness: list[tuple[Claim, list[TestResult]]]
    training: list[tuple[Claim, list[TestResult]]]  # the claims' tests again on the training return, in their order

    @property
    def results(self) -> list[TestResult]:
        """The claims' tests on the ε=0 evaluations."""
        return [r for _, rs in self.claims for r in rs]

    @property
    def training_results(self) -> list[TestResult]:
        """The same tests on the training return (the quantity the paper plots), one per evaluation result."""
        return [r for _, rs in self.training for r in rs]

    def pairs(self) -> list[tuple[Claim, TestResult, TestResult]]:
        """(claim, on the evaluations, on the training return) of every test."""
        return [(c, e, t) for (c, es), (_, ts) in zip(self.claims, self.training) for e, t in zip(es, ts)]

    @property
    def unread_seeds(self) -> dict[str, int]:
        """Variant -> the seeds the tree holds beyond those the tests read (top-ups no test may use)."""
        read = {v: len(s) for v, s in self.runs.items()}
        return {v: n - read.get(v, 0) for v, n in self.seeds_in_tree.items() if n > read.get(v, 0)}


def spec_runs(results: Path, spec: FigureSpec) -> tuple[dict[str, dict[int, RunData]], str]:
    """Every run of a spec's variants (a variant with a ``source`` is read from that figure), and the figure
    whose manifest says the budget."""
    sourced = {v.name: v.source for v in spec.variants if v.source}
    if not sourced:
        return load_figure(results, spec.name), spec.name
    loaded: dict[str, dict] = {}
    runs = {}
    for name, source in sourced.items():
        figure, variant = source.split("/", 1)
        runs_of = loaded.setdefault(figure, load_figure(results, figure))
        if variant in runs_of:
            runs[name] = runs_of[variant]
    return runs, next(iter(sourced.values())).split("/", 1)[0]


def figure_outcome(results: str | Path, spec: FigureSpec) -> FigureOutcome:
    """One figure's outcomes: its runs cut to the seeds fixed in advance, then every verdict on them."""
    everything, budget_figure = spec_runs(Path(results), spec)
    count = fixed_seed_count(results, budget_figure)
    runs = first_seeds(everything, count)
    budget = load_manifest(results, budget_figure).get("budget", "unknown")
    return FigureOutcome(spec, runs, {v: len(s) for v, s in everything.items()}, budget, count,
                         learning_checks(spec, runs) if runs else [], evaluate_figure(spec, runs),
                         evaluate_robustness(spec, runs), evaluate_figure(spec, training_views(runs), TRAINING))


@dataclass(frozen=True)
class Multiplicity:
    """Holm's correction over the paper's claim tests that got a statistical verdict."""

    tests: int  # tests with a statistical verdict (holds, does not hold or inconclusive from the intervals)
    decided: list[TestResult]
    survive: list[TestResult]
    no_evidence: int = 0  # tests whose data cannot decide: left out of the family

    def status(self, r: TestResult) -> str:
        """'survives', 'does not survive' (a decided verdict Holm's correction does not keep) or '-' (no family)."""
        if any(r is x for x in self.survive):
            return "survives"
        return "does not survive" if any(r is x for x in self.decided) else "-"


def multiplicity(outcomes: list[FigureOutcome]) -> Multiplicity:
    """Which decided verdicts survive Holm's step-down correction at HOLM_ALPHA among every statistical test, on
    both quantities (the ε=0 evaluations and the training return: one family); tests with no evidence are not in it."""
    every = [r for o in outcomes for r in o.results + o.training_results]
    tested = [r for r in every if r.statistical]
    decided = [r for r in tested if r.verdict in DECIDED and r.p_value is not None]
    keep = holm([r.p_value for r in decided], len(tested), HOLM_ALPHA)
    return Multiplicity(len(tested), decided, [r for r, k in zip(decided, keep) if k],
                        sum(r.no_evidence for r in every))
