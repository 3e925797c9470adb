"""The report's statistics as a reviewer reads them (issue 44): claims on the training return as well as on the
evaluations, no verdict on data that cannot decide, intervals that stay in their quantity's range, findings
worded from the data."""

from __future__ import annotations

import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pursuit_marl.experiments.judging.inference import detectable_effect, range_ci95, t_quantile
from pursuit_marl.experiments.judging.outcomes import multiplicity
from pursuit_marl.experiments.judging.run_statistics import RunData, statistic, training_view, training_views
from pursuit_marl.experiments.judging.verdicts import (EVALUATION, HOLDS, NO_EVIDENCE, TRAINING, evaluate_figure,
                                                       evaluate_test)
from pursuit_marl.experiments.reporting.figure_verdicts import differ_reason
from pursuit_marl.experiments.specs.claims import Test as ClaimTest
from pursuit_marl.experiments.specs.figures import FIGURES
from pursuit_marl.training.metrics import mean_ci95

N = 8  # predators


def _run(seed: int, train, evals, episodes_at, greedy: float = 100.0, captures=None, variant: str = "v",
         num_envs: int = 16) -> RunData:
    """A run in memory: training return per episode ``train``, evaluations ``evals`` after ``episodes_at`` episodes."""
    train, evals = np.asarray(train, dtype=float), np.asarray(evals, dtype=float)
    caps = np.zeros(len(evals)) if captures is None else np.asarray(captures, dtype=float)
    w = 1 + 0.2 * np.arange(N) + 0.05 * seed * np.arange(N) ** 2
    w = w / w.sum()  # the predators' shares: unequal, and not the same in every seed
    metrics = {"team_return": train, "captures": np.zeros(len(train)), "hits_k1": np.abs(train),
               **{f"return_predator_{i}": train * w[i] for i in range(N)}}
    ev = {"team_return": evals, "captures": caps, "hits": np.abs(evals), "episode": np.asarray(episodes_at, float),
          "games_trained": np.asarray(episodes_at, float) * num_envs,
          **{f"return_predator_{i}": evals * w[i] for i in range(N)}}
    ref = {"greedy": {"team_return": greedy, "captures": 0.1}, "random": {"team_return": 0.3, "captures": 0.0}}
    return RunData("fig", variant, seed, Path(f"results/fig/{variant}/seed{seed}"), metrics,
                   {"num_envs": num_envs, "episodes": len(train)}, True, {"trained": ev}, {}, ref)


def test_the_training_view_averages_the_episodes_between_two_evaluations():
    r = _run(0, np.arange(10.0), [0.0, 1.0, 2.0], [0, 5, 10])
    v = training_view(r)
    assert v.quantity("").tolist() == [2.0, 7.0]  # episodes 0-4, then 5-9
    assert v.eval_games_trained.tolist() == [80.0, 160.0]
    assert statistic(v, "initial") == 2.0 and statistic(v, "final") == 4.5
    assert v.quantity("hits_").tolist() == [2.0, 7.0]  # the sum of hits_k, as eval.csv's hits
    assert training_view(_run(0, np.arange(20.0), [1.0], [0])).num_evaluations == 10  # no evaluations: ten blocks


def _fig4_converging(seeds: int = 5) -> dict:
    """The sparse reward's runs: evaluations at exactly 0 from the first point after training; a training return
    that rises gradually from -300 to about -10 (as the committed fig4/sparse runs do)."""
    at = list(range(0, 55, 5))
    runs = {"sparse": {}, "graded": {}}
    rng = np.random.default_rng(4)
    for s in range(seeds):
        train = -300 * np.exp(-np.arange(50) / (8 + s)) - 10 + rng.normal(0, 0.5, 50)
        runs["sparse"][s] = _run(s, train, [-250.0 - 5 * s] + [0.0] * 10, at, variant="sparse")
        runs["graded"][s] = _run(s, np.full(50, 3.0 + s), np.full(11, 3.0 + s), at, variant="graded")
    return runs


def test_a_convergence_the_evaluations_cannot_resolve_is_decided_on_the_training_return():
    runs = _fig4_converging()
    quote = "the reward gradually converges to zero"
    ev = {c.quote: rs for c, rs in evaluate_figure(FIGURES["fig4"], runs)}[quote][0]
    tr = {c.quote: rs for c, rs in evaluate_figure(FIGURES["fig4"], training_views(runs), TRAINING)}[quote][0]
    assert ev.quantity == EVALUATION and tr.quantity == TRAINING
    assert ev.verdict == NO_EVIDENCE and "resolution" in ev.reason and ev.p_value is None
    assert tr.verdict == HOLDS and tr.p_value is not None
    why = differ_reason(ev, tr)
    assert NO_EVIDENCE in why and EVALUATION in why
    assert differ_reason(tr, tr) == ""


def test_zero_variance_on_both_sides_is_no_evidence_and_stays_out_of_holms_family():
    at = [0, 5, 10]
    runs = {"a": {s: _run(s, np.full(10, 1.0 + s), [0, 1 + s, 2 + s], at, variant="a") for s in range(5)},
            "b": {s: _run(s, np.full(10, 2.0 + s), [0, 3 + s, 5 + 2 * s], at, variant="b") for s in range(5)}}
    captures = evaluate_test(ClaimTest("greater", "a", "captures_overall", "b", "captures_overall"), runs)
    returns = evaluate_test(ClaimTest("greater", "b", "overall", "a", "overall"), runs)
    assert captures.verdict == NO_EVIDENCE and "zero variance" in captures.reason and not captures.statistical
    assert returns.verdict == HOLDS and returns.statistical
    one = evaluate_test(ClaimTest("greater", "a", "captures_overall", "b", "overall"), runs)  # one side varies: a test
    assert one.verdict != NO_EVIDENCE
    m = multiplicity([SimpleNamespace(results=[captures, returns, one], training_results=[])])
    assert m.tests == 2 and m.no_evidence == 1 and m.status(captures) == "-"


@pytest.mark.parametrize("earns, no_evidence", [(5.0, True), (60.0, False)])
def test_p_of_a_team_that_earns_next_to_nothing_is_no_evidence(earns, no_evidence):
    at = list(range(0, 55, 5))
    rng = np.random.default_rng(2)
    runs = {"distributed": {s: _run(s, np.full(50, earns), earns * (1 + 0.1 * rng.normal(size=11)), at,
                                    greedy=100.0, variant="distributed") for s in range(5)}}
    r = evaluate_test(ClaimTest("similar", "distributed", "p_overall", value=2.7386), runs)
    assert (r.verdict == NO_EVIDENCE) is no_evidence
    if no_evidence:
        assert "next to nothing" in r.reason and f"{earns / 100:.0%}" in r.reason


def test_range_respecting_intervals_stay_in_range_and_agree_with_t_where_the_spread_is_small():
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = rng.exponential(rng.uniform(0.1, 100), size=5) * (rng.random(5) < 0.8)
        m, lo, hi = range_ci95(x)
        assert m == pytest.approx(x.mean()) and (lo >= 0 and lo <= m <= hi)
        m, lo, hi = range_ci95(-x)
        assert hi <= 0 and lo <= m <= hi
        shares = rng.dirichlet(np.ones(4), size=5)[:, 0]
        m, lo, hi = range_ci95(shares, upper=1.0)
        assert 0 <= lo <= m <= hi <= 1
    tight = 100 + rng.normal(0, 0.5, 5)
    assert range_ci95(tight) == pytest.approx(mean_ci95(tight), rel=1e-4)
    mixed = [-1.0, 2.0, 0.5, -0.3, 1.1]
    assert range_ci95(mixed) == mean_ci95(mixed)  # both signs: the t-interval
    assert mean_ci95([36.5, 0.1, 0.2, 150.0, 0.3])[1] < 0 < range_ci95([36.5, 0.1, 0.2, 150.0, 0.3])[1]


def test_the_smallest_detectable_effect_is_the_t_quantiles_sum_over_root_n():
    assert t_quantile(0.975, 4) == pytest.approx(2.776, abs=1e-3)
    assert t_quantile(0.8, 4) == pytest.approx(0.941, abs=1e-3)
    assert detectable_effect(2.0, 5) == pytest.approx((2.7764 + 0.9410) * 2.0 / math.sqrt(5), rel=1e-3)
    assert detectable_effect(1.0, 20) < detectable_effect(1.0, 5)
    assert math.isnan(detectable_effect(1.0, 1))


# ---------------------------------------------------------------------------- on the committed data


@pytest.fixture(scope="module")
def committed():
    from pursuit_marl.experiments.judging.outcomes import multiplicity as holm_of
    from pursuit_marl.experiments.reporting.findings import _greedy_line, _greedy_rows, _plateau_line
    from pursuit_marl.experiments.reporting.report import _outcomes
    from pursuit_marl.experiments.reporting.whole_tree import shared_runs

    root = Path(__file__).resolve().parents[1] / "results" / "quick"
    paper, _ = _outcomes(root)
    groups = shared_runs([(o.spec, o.runs) for o in paper if not any(v.source for v in o.spec.variants)])
    return SimpleNamespace(paper=paper, rows=_greedy_rows(paper, groups), line=_greedy_line(paper, groups),
                           plateau=_plateau_line(paper), m=holm_of(paper),
                           report=(root.parents[1] / "docs" / "reproduction.md").read_text())


def test_the_findings_name_every_team_not_separated_from_greedy_with_its_seeds_above_it(committed):
    open_ = [(n, c) for n, c in committed.rows if math.isfinite(c.end.of_greedy[0]) and c.end.of_greedy[2] >= 1.0]
    below = [n for n, c in committed.rows if math.isfinite(c.end.of_greedy[0]) and c.end.of_greedy[2] < 1.0]
    assert committed.line.startswith(f"**{len(below)} of {len(below) + len(open_)} learned teams end below")
    if open_:
        tail = committed.line.split("Not separated from greedy:")[1]
        for name, c in open_:
            assert name in tail
            for s, f in c.of_greedy_seeds:
                if f > 1.0:
                    assert f"seed {s} at" in tail
    assert "far below" not in committed.line and "Every learned team" not in committed.line


def test_rising_has_one_meaning_and_the_findings_say_which_verdicts_holm_keeps(committed):
    assert "seeds rising" not in committed.report  # the learning table's count is of seeds ending above their start
    assert "seeds ending above their start" in committed.report
    up = [c for o in committed.paper for c in o.learning if c.end.plateau.slope_t[1] > 0]
    assert f"in {len(up)} variants" in committed.plateau and "*upward trend*" in committed.plateau
    findings = committed.report.split("## Summary")[0]
    holm = next(line for line in findings.splitlines() if line.startswith("- **Multiplicity:**"))
    assert f"keeps {len(committed.m.survive)}" in holm
    assert f"does not keep {len(committed.m.decided) - len(committed.m.survive)}" in holm


def test_every_claim_row_gives_both_verdicts_and_why_where_they_differ(committed):
    table = committed.report.split("## Summary")[1].split("| figure | claim | about |")[1].split("\n\n")[0]
    rows = [line for line in table.splitlines() if re.match(r"\| (fig\d+|conclusion) \|", line)]
    pairs = [(e, t) for o in committed.paper for _, e, t in o.pairs()]
    assert len(rows) == len(pairs)
    for row, (e, t) in zip(rows, pairs):
        cells = [c.strip() for c in row.strip("|").split(" | ")]
        assert cells[4] == f"**{e.verdict}**" and cells[5] == f"**{t.verdict}**"
        assert (cells[-1] == "the same") == (e.verdict == t.verdict)
