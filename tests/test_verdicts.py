"""Verdict rules, claims, questions, deviations and sweep summaries on synthetic runs with known answers."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from synthetic_runs import curve, fig11_verdicts, settle, write_run

from pursuit_marl.errors import ConfigError
from pursuit_marl.experiments.judging.run_statistics import load_figure, statistic
from pursuit_marl.experiments.judging.deviations import deviations
from pursuit_marl.experiments.reporting.report import build_report, write_report
from pursuit_marl.experiments.reporting.plots import plot_names
from pursuit_marl.experiments.specs.figures import BUDGETS, EXTRA, FIGURES, SWEEPS, FigureSpec, Variant, run_config
from pursuit_marl.experiments.reporting.sweep_summaries import grid_position, picks, sweep_rows
from pursuit_marl.experiments.judging.verdicts import (FAILS, HOLDS, INCONCLUSIVE, NO_EVIDENCE, NOT_TESTABLE, answer_question, evaluate_figure,
                                               evaluate_robustness, learning_checks, seeds_to_decide, verdict)
from pursuit_marl.training.metrics import mean_ci95


@pytest.mark.parametrize("kind,d,margin,strong,expected", [
    ("greater", [1.0, 1.2, 0.9], 0.1, False, HOLDS),
    ("greater", [-1.0, -1.2, -0.9], 0.1, False, FAILS),
    ("greater", [0.01, -0.01, 0.0], 0.5, False, FAILS),  # the claimed difference is absent
    ("greater", [2.0, -1.0, 0.5], 0.1, False, INCONCLUSIVE),
    ("less", [-1.0, -1.2, -0.9], 0.1, False, HOLDS),
    ("less", [1.0, 1.2, 0.9], 0.1, False, FAILS),
    # strong ("far", "much"): the CI must clear the strong margin, not merely 0
    ("greater", [1.0, 1.2, 0.9], 0.25, True, HOLDS),
    ("greater", [0.010, 0.012, 0.011], 0.25, True, FAILS),  # positive but tiny: not "far"
    ("greater", [0.3, 0.1, 0.5], 0.25, True, INCONCLUSIVE),  # the CI straddles the margin
    ("greater", [-1.0, -1.1, -0.9], 0.25, True, FAILS),
    ("less", [-1.0, -1.2, -0.9], 0.25, True, HOLDS),
    ("less", [-0.01, -0.012, -0.011], 0.25, True, FAILS),
    ("similar", [0.01, -0.02, 0.0], 0.5, False, HOLDS),
    ("similar", [3.0, 3.1, 2.9], 0.5, False, FAILS),
    ("similar", [0.6, -0.6, 0.2], 0.5, False, INCONCLUSIVE),
    ("near_zero", [0.0, 0.0, 0.0], 0.0, False, HOLDS),
    ("greater", [5.0], 0.1, False, INCONCLUSIVE),  # one seed: no CI
    ("greater", [1.0, float("nan")], 0.1, True, INCONCLUSIVE),
])
def test_verdict_rules(kind, d, margin, strong, expected):
    assert verdict(kind, d, margin, strong=strong)[0] == expected


def test_a_strong_claim_that_fails_says_whether_the_difference_is_small_or_reversed():
    small = verdict("greater", [0.05, 0.06, 0.07], 0.25, strong=True)
    reversed_ = verdict("greater", [-1.0, -1.1, -0.9], 0.25, strong=True)
    assert small[0] == reversed_[0] == FAILS
    assert "not a large difference" in small[1] and "reverse" not in small[1]
    assert "reverse of the claim" in reversed_[1]


def test_a_less_claim_names_the_interval_it_reads_the_other_way_round():
    # the report prints A - B; "A < B" is judged on B - A, so its reason prints that interval (the case
    # of fig6's cv test: A - B = 0.131 [-0.067, 0.33] printed beside "lies below the strong margin 0.206")
    d = [0.05, 0.10, 0.15, 0.20]
    _, lo, hi = mean_ci95(np.asarray(d))
    less = verdict("less", d, 0.206, strong=True)
    assert less[0] == FAILS and f"B - A ([{-hi:.3g}, {-lo:.3g}])" in less[1]
    greater = verdict("greater", [-x for x in d], 0.206, strong=True)  # the same verdict, read as printed
    assert greater[0] == less[0] and "B - A" not in greater[1]


def _result(kind, d, margin, strong=False):
    from pursuit_marl.experiments.specs.claims import Test
    from pursuit_marl.experiments.judging.verdicts import TestResult

    v, reason = verdict(kind, d, margin, strong=strong)
    nan3 = (float("nan"),) * 3
    return TestResult(Test(kind, "a", "final", "b", "final", strong=strong), v, reason, nan3, nan3, nan3, margin,
                      len(d), tuple(d))


def test_seeds_to_decide_extrapolates_the_measured_mean_and_spread():
    # mean 1, sd 2 over 3 seeds: inconclusive; the CI half-width t(n-1) * 2 / sqrt(n) first falls under the
    # mean at n = 18 (t(17) = 2.110: 0.995; at n = 17, t(16) = 2.120: 1.028), where "greater" then holds
    d = [-1.0, 1.0, 3.0]
    r = _result("greater", d, 0.1)
    assert r.verdict == INCONCLUSIVE
    assert seeds_to_decide(r) == (18, HOLDS)
    z17 = np.linspace(-1, 1, 17)
    assert verdict("greater", 1 + 2 * (z17 - z17.mean()) / z17.std(ddof=1), 0.1)[0] == INCONCLUSIVE
    # a "similar" claim whose mean difference is far outside its margin would be refuted with enough seeds
    far = _result("similar", [-5.0, 2.0, 9.0], 0.5)
    n, v = seeds_to_decide(far)
    assert far.verdict == INCONCLUSIVE and v == FAILS and n > 3
    # decided tests, and a mean on the boundary that never separates, give None
    assert seeds_to_decide(_result("greater", [1.0, 1.1, 1.2], 0.1)) is None
    assert seeds_to_decide(_result("greater", [-1.0, 0.0, 1.0], 0.0), most=50) is None


def test_the_report_lists_what_would_decide_its_open_tests(tmp_path):
    rng = np.random.default_rng(7)
    for seed in range(3):  # piecewise and exponential descent end about level: fig10's one test stays open
        for name in ("piecewise", "exponential"):
            write_run(tmp_path / "fig10" / name / f"seed{seed}", curve(40, 1, 5 + rng.normal(0, 2), 0.3, rng), seed=seed)
    text = build_report(tmp_path, tmp_path / "r.md")
    assert "What 3 seeds can and cannot decide" in text
    rows = [line for line in text.splitlines() if line.startswith("| fig10 | Piecewise descent: overall >")
            and "inconclusive" in line]
    # figure, test, quantity, CI now, sd, smallest effect, verdict, seeds needed (verdict): once per quantity
    assert len(rows) >= 1 and all(r.count("|") == 9 for r in rows)
    assert any(re.search(r"\| \d+ \((holds|does not hold)\) \|$|more than 500 \|$", r) for r in rows)


def test_far_claim_with_a_tiny_positive_difference_does_not_hold(tmp_path):
    far = FIGURES["fig11"].claims[3].quote
    tiny = fig11_verdicts(tmp_path / "tiny", dueling=101.0, others=100.0, noise=0.05, evaluations=40, rng_seed=4)
    assert tiny[far] == [FAILS, FAILS]
    # the same difference passes the plain rule: the strong margin is what decides
    runs = load_figure(tmp_path / "tiny", "fig11")
    d = [statistic(runs["dueling_dqn"][s], "overall") - statistic(runs["a2c"][s], "overall") for s in range(5)]
    assert min(d) > 0 and verdict("greater", d, 10.1)[0] == HOLDS
    large = fig11_verdicts(tmp_path / "large", dueling=150.0, others=100.0, noise=0.05, evaluations=40, rng_seed=4)
    assert large[far] == [HOLDS, HOLDS]


def _synthetic_fig5(root, dist_early, cent_early, dist_final, cent_final, noise=1.0, seeds=4) -> dict:
    rng = np.random.default_rng(0)
    for seed in range(seeds):
        for name in ("distributed", "centralised", "centralised_global"):
            early, final = (dist_early, dist_final) if name == "distributed" else (cent_early, cent_final)
            # flat at `early` over the first third, a ramp to `final` by half of the run, held there (a plateau)
            t = np.concatenate([np.full(30, early), np.linspace(early, final, 15), np.full(45, final)])
            write_run(root / "fig5" / name / f"seed{seed}", t + rng.normal(0, noise, 90), seed=seed)
    return {c.quote: [r.verdict for r in rs] for c, rs in evaluate_figure(FIGURES["fig5"], load_figure(root, "fig5"))}


def test_fig5_claims_on_synthetic_metrics(tmp_path):
    """The efficiency claim's tests: overall (area under the curve) twice, then early twice; the final one's two."""
    efficient, final_q = (c.quote for c in FIGURES["fig5"].claims if c.tests)
    v = _synthetic_fig5(tmp_path / "a", dist_early=80, cent_early=10, dist_final=100, cent_final=101)
    assert v == {efficient: [HOLDS] * 4, final_q: [HOLDS, HOLDS]}
    v = _synthetic_fig5(tmp_path / "b", dist_early=10, cent_early=50, dist_final=40, cent_final=100)
    assert v == {efficient: [FAILS] * 4, final_q: [FAILS, FAILS]}
    v = _synthetic_fig5(tmp_path / "c", dist_early=30, cent_early=30, dist_final=100, cent_final=80, noise=60, seeds=3)
    # too noisy to show a plateau: the final claim cannot be decided, whatever its intervals
    assert v == {efficient: [INCONCLUSIVE] * 4, final_q: [NOT_TESTABLE, NOT_TESTABLE]}
    # distributed early 10% above centralised: above 0, but not "far" (the strong margin is 25%)
    v = _synthetic_fig5(tmp_path / "d", dist_early=55, cent_early=50, dist_final=100, cent_final=100, noise=0.5)
    assert v[efficient][2:] == [FAILS, FAILS]


def test_fig4_compares_captures_and_hits_not_returns(tmp_path):
    """Sparse returns rise to zero and capture nothing; the graded reward captures and hits more."""
    rng = np.random.default_rng(1)
    n = 100
    for seed in range(3):
        for name, team, caps, hits in (
                ("sparse", settle(n, -60, 0, 0.5, rng), np.zeros(n), np.full(n, 2.0) + rng.normal(0, 0.1, n)),
                ("graded", settle(n, 5, 120, 2, rng), np.linspace(0, 1 + 0.1 * seed, n), curve(n, 2, 40, 1, rng)),
                # the robustness twins against scripted prey: nothing is captured, graded hits more
                ("sparse_flee", settle(n, -60, -1, 0.5, rng), np.zeros(n), np.full(n, 1.0)),
                ("graded_flee", settle(n, 1, 5, 0.05, rng), np.zeros(n), curve(n, 1, 5, 0.2, rng))):
            write_run(tmp_path / "fig4" / name / f"seed{seed}", team, seed=seed, captures=caps, hits=hits)
    runs = load_figure(tmp_path, "fig4")
    got = [[r.verdict for r in rs] for _, rs in evaluate_figure(FIGURES["fig4"], runs)]
    assert got == [[HOLDS], [HOLDS], [HOLDS], [HOLDS, HOLDS, HOLDS]]
    robust = {c.quote: [(r.test.a, r.verdict) for r in rs] for c, rs in evaluate_robustness(FIGURES["fig4"], runs)}
    remedy = next(c.quote for c in FIGURES["fig4"].claims if c.quote.startswith("In order to introduce"))
    # no captures on either side in any seed: zero variance, no evidence either way (not "does not hold")
    assert robust[remedy] == [("graded_flee", HOLDS), ("graded_flee", NO_EVIDENCE), ("graded_flee", HOLDS)]
    text = build_report(tmp_path, tmp_path / "r.md")
    section = text.split("(`fig4`)")[1].split("\n## ")[0]
    assert "Robustness:" in section and "captures per game: final | greedy |" in section
    assert "too sparse for the agents to learn" in section  # an untestable claim, listed with its reason


def test_learning_check_per_variant(tmp_path):
    """A rising curve is learning, also from a negative start; a flat one is not; the report says which."""
    rng = np.random.default_rng(3)
    for seed in range(3):
        write_run(tmp_path / "fig4" / "sparse" / f"seed{seed}", curve(60, -300, -15, 1.0, rng), seed=seed,
                  captures=np.linspace(0, 0.6, 60))
        write_run(tmp_path / "fig4" / "graded" / f"seed{seed}", curve(60, 0.5, 0.5, 0.2, rng), seed=seed)
    found = {c.variant: c for c in learning_checks(FIGURES["fig4"], load_figure(tmp_path, "fig4"))}
    assert found["sparse"].result.verdict == HOLDS and found["sparse"].rising == 3
    assert found["graded"].result.verdict in (FAILS, INCONCLUSIVE) and found["graded"].rising < 3
    assert found["sparse"].captures_final[0] == pytest.approx(np.linspace(0, 0.6, 60)[58:].mean())  # the last two
    labels = {v.name: v.label for v in FIGURES["fig4"].variants}
    text = build_report(tmp_path, tmp_path / "report.md")
    assert "Learning shown (final return above initial, under both intervals) by 1 of" in text
    assert f"fig4 {labels['sparse']}: yes (3 of 3 seeds end above their start)" in text
    assert f"fig4 {labels['graded']}: yes" not in text
    assert "Figures where some variant showed learning: 1 of 6 (fig4); where every variant did: 0 of 6 (none)." in text
    assert "Claim tests: " in text


def test_fig6_cooperation_claims_on_synthetic_metrics(tmp_path):
    """Unequal shares early, equal later, at a constant team return: P and the CV both fall."""
    n, N = 90, 4
    early = np.array([0.55, 0.25, 0.15, 0.05])
    shares = np.array([early + (np.full(N, 0.25) - early) * min(1.0, ep / 45) for ep in range(n)])
    rng = np.random.default_rng(2)
    for seed in range(3):
        write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", 40 + rng.normal(0, 1, n), shares,
                  seed=seed, n_predators=N)
    runs = load_figure(tmp_path, "fig6")
    assert statistic(runs["distributed"][0], "cv_later") == pytest.approx(0.0, abs=1e-9)
    (share_claim, share_res), (value_claim, value_res), (p_claim, p_res) = evaluate_figure(FIGURES["fig6"], runs)
    assert [r.verdict for r in p_res] == [HOLDS, HOLDS]  # flat team returns: plateaued, so the later stage is testable
    assert share_res[0].verdict == FAILS  # shares are far from equal over the whole run
    assert value_res[0].test.value == 2.7386 and value_res[0].verdict == FAILS  # P here is several times 2.74
    text = build_report(tmp_path, tmp_path / "report.md")
    assert "later (evaluations after 60-89 episodes)" in text and "P = 2.7386" in text


def test_p_that_grows_with_the_reward_does_not_show_the_claim_but_the_cv_does(tmp_path):
    """Shares move a little towards equal while the rewards grow tenfold: the raw P rises (it grows
    with the reward), the scale-free CV falls, but not by the "much" the claim needs."""
    n, N = 90, 4
    early, later = np.array([0.4, 0.3, 0.2, 0.1]), np.array([0.34, 0.26, 0.22, 0.18])
    rng = np.random.default_rng(5)
    for seed in range(3):
        shares = np.array([early + (later - early) * ep / (n - 1) for ep in range(n)])
        write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", settle(n, 10, 100, 1, rng),
                  shares, seed=seed, n_predators=N)
    (_, _), (_, _), (_, p_res) = evaluate_figure(FIGURES["fig6"], load_figure(tmp_path, "fig6"))
    p_test, cv_test = p_res
    assert p_test.verdict == FAILS and p_test.diff[0] > 0  # P rose
    assert cv_test.diff[0] < 0 and cv_test.verdict == HOLDS  # the CV fell by more than 25%


def test_fig6_without_any_reward_is_inconclusive(tmp_path):
    for seed in range(3):
        write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", np.zeros(30), seed=seed, n_predators=4)
    results = [r for _, rs in evaluate_figure(FIGURES["fig6"], load_figure(tmp_path, "fig6")) for r in rs]
    assert [r.verdict for r in results] == [INCONCLUSIVE] * 4


def test_interrupted_runs_are_reported_as_unfinished(tmp_path):
    rng = np.random.default_rng(3)
    for seed in range(2):
        write_run(tmp_path / "fig10" / "piecewise" / f"seed{seed}", curve(50, 0, 50, 1, rng), seed=seed)
    write_run(tmp_path / "fig10" / "exponential" / "seed0", curve(20, 0, 10, 1, rng), finished=False)
    section = build_report(tmp_path, tmp_path / "r.md").split("(`fig10`)")[1].split("\n## ")[0]
    assert "Unfinished runs" in section and "exponential/seed0 (20/20 episodes)" in section
    assert "**inconclusive** (only 1 seed(s) with a defined value)" in section


def test_a_report_of_zero_runs_is_an_error_and_writes_nothing(tmp_path):
    out = tmp_path / "docs" / "reproduction.md"
    with pytest.raises(ConfigError, match="no runs found under"):
        write_report(tmp_path / "resluts", out)
    (tmp_path / "results" / "fig4" / "graded" / "seed0").mkdir(parents=True)  # a directory without metrics
    with pytest.raises(ConfigError):
        write_report(tmp_path / "results", out)
    assert not out.exists() and not (tmp_path / "docs").exists()


def test_project_questions_rank_the_variants(tmp_path, monkeypatch):
    """A figure of this project's questions (as the `ctde` one will be) is data only: variants and questions."""
    from pursuit_marl.experiments.specs.figures import METHOD_QUESTIONS

    spec = FigureSpec("ctde", "Methods", "Methods compared", "paper-15x15-4v1",
                      (Variant("a", "Method A"), Variant("b", "Method B"), Variant("c", "Method C")),
                      origin="project", questions=METHOD_QUESTIONS)
    monkeypatch.setitem(FIGURES, "ctde", spec)
    rng = np.random.default_rng(6)
    for seed in range(5):
        for name, start, end in (("a", 0, 50), ("b", 0, 50), ("c", 5, 5)):
            write_run(tmp_path / "ctde" / name / f"seed{seed}", settle(60, start, end, 0.5, rng), seed=seed, n_predators=4,
                      config={"lr": {"a": 1e-3, "b": 2e-3, "c": 3e-3}[name]})  # three methods: three settings
    runs = load_figure(tmp_path, "ctde")
    ranking = answer_question(METHOD_QUESTIONS[1], spec, runs)
    assert {r.variant for r in ranking[:2]} == {"a", "b"} and ranking[0].result is None
    assert ranking[1].result.verdict != HOLDS and ranking[2].result.verdict == HOLDS  # A and B level, ahead of C
    leader, second = ranking[0].label, ranking[1].label
    text = build_report(tmp_path, tmp_path / "r.md")
    section = text.split("# This project's questions")[1]
    assert "this project's question, not the paper's" in section
    assert "Answer: learning shown by 2 of 3 (Method A, Method B)." in section
    assert (f"Answer: {leader} has the highest mean final; it is ahead of Method C (CI of the paired difference "
            f"above 0); it is not separated from {second}.") in section
    assert "ctde" not in text.split("# This project's questions")[0].split("## Summary")[1]  # not a paper claim


def test_schedule_check_is_plotted_against_cpu_minutes_and_answered(tmp_path):
    from pursuit_marl.experiments.reporting.plots import plot_figure

    spec = EXTRA["schedule"]
    rng = np.random.default_rng(7)
    for seed in range(3):
        write_run(tmp_path / "schedule" / "paper_schedule" / f"seed{seed}", settle(40, 0, 5, 0.05, rng), seed=seed,
                  n_predators=4, cpu_seconds_per_episode=22.5)
        write_run(tmp_path / "schedule" / "quick_schedule" / f"seed{seed}", settle(360, 0, 30, 1.0, rng), seed=seed,
                  n_predators=4, num_envs=16, cpu_seconds_per_episode=2.5)
    written = plot_figure(tmp_path, "schedule")
    assert tmp_path / "schedule" / "team_return.png" in written
    assert (tmp_path / "schedule" / "team_return.csv").read_text().startswith("cpu_minutes,variant,")
    text = build_report(tmp_path, tmp_path / "r.md")
    section = text.split("(`schedule`)")[1]
    assert f"Answer: {spec.variant('quick_schedule').label} has the highest mean final; it is ahead of" in section
    # 40 x 22.5 s and 360 x 2.5 s: each run stopped at its planned episodes after 15 CPU minutes
    assert (f"CPU minutes each run used (a run stops at its CPU budget or at its planned episodes, whichever comes "
            f"first): {spec.variant('paper_schedule').label}: 15.0-15.0; {spec.variant('quick_schedule').label}: "
            f"15.0-15.0.") in section


def test_deviations_list_each_difference_with_its_size(tmp_path):
    quick, paper = BUDGETS["quick"], BUDGETS["paper"]
    fig = FIGURES["fig11"]
    runs = {}
    for v in (fig.variant("dueling_dqn"), fig.variant("a2c")):
        cfg = run_config(fig, v, quick, 0).to_dict()
        # fixed learning rates, whatever the sweep picked: 7e-4 and 1e-3 against Table 2's 1e-4
        cfg["lr"] = 7e-4 if v.name == "a2c" else 1e-3
        write_run(tmp_path / "q" / "fig11" / v.name / "seed0", np.ones(32), config=cfg)
    runs = load_figure(tmp_path / "q", "fig11")
    found, same = deviations([(fig, runs)])
    rows = {d.setting.name: d for d in found}
    ratio = rows["transitions sampled per transition stored"]
    assert ("2.56", "1/500 of the paper's", ["fig11/dueling_dqn"]) in ratio.groups  # 64 x 256 / (400 x 16) vs 1,280
    assert ("1", "1/1,280 of the paper's", ["fig11/a2c"]) in ratio.groups  # on-policy: each transition once
    assert sorted(rows["learning rate"].groups) == [("0.0007", "7x the paper's", ["fig11/a2c"]),
                                                    ("0.001", "10x the paper's", ["fig11/dueling_dqn"])]
    assert [g[2] for g in rows["target update (updates between syncs)"].groups] == [["fig11/dueling_dqn"]]  # not A2C
    assert rows["games per run (episodes x worlds per episode)"].groups[0][:2] == ("512 of 2,000", "1/3.91 of the paper's")
    assert rows["network torso"].groups[0][0] == "mlp" and "reward decay (gamma)" in same
    # the prey learned for a period, then fixed, as the paper's: in a run of their own, against greedy predators
    assert rows["prey"].groups[0][0].startswith("learned for a period in a separate run")
    # a learner setting left to the algorithm (None in config.json) is reported as such
    write_run(tmp_path / "n" / "fig11" / "a2c" / "seed0", np.ones(4), config={"algo": "a2c", "lr": None})
    found, _ = deviations([(fig, load_figure(tmp_path / "n", "fig11"))])
    assert [g[0] for d in found if d.setting.name == "learning rate" for g in d.groups] == ["the algorithm's default"]
    # the paper budget deviates in nothing Table 2 or Algorithm 1 gives
    cfg = run_config(fig, fig.variant("dueling_dqn"), paper, 0).to_dict()
    write_run(tmp_path / "p" / "fig11" / "dueling_dqn" / "seed0", np.ones(5), config=cfg)
    found, same = deviations([(fig, load_figure(tmp_path / "p", "fig11"))])
    assert [d.setting.name for d in found] == ["prey"]  # its prey are the shared ones, as at every budget
    assert {"learning rate", "transitions sampled per transition stored", "network torso", "memory size "
            "(transitions per agent)", "games per run (episodes x worlds per episode)"} <= set(same)


def test_sweep_summary_picks_each_algorithms_best_setting(tmp_path):
    sweep = SWEEPS["sweep_fig11"]
    best = {"dueling_dqn": "dueling_dqn__lr=0.001__target_update=400", "a2c": "a2c__lr=0.003__n_steps=20"}
    rng = np.random.default_rng(8)
    for base, setting, v in sweep.entries():
        if base.name not in best:
            continue
        level = 50.0 if v.name == best[base.name] else 10.0 + 10 * rng.random()
        for seed in range(sweep.seeds):
            write_run(tmp_path / "results" / sweep.name / v.name / f"seed{seed}", np.full(32, level), seed=1000 + seed)
    rows = sweep_rows(tmp_path / "results", sweep)
    assert len(rows) == 12 and all(r.finished for r in rows)
    # a manifest that asked one setting for more seeds (reproduce --variants): only that one is unfinished
    manifest = tmp_path / "results" / sweep.name / "experiment.json"
    manifest.write_text(json.dumps({"budget": "quick", "seeds": {best["a2c"]: sweep.seeds + 1}}))
    assert [r.variant for r in sweep_rows(tmp_path / "results", sweep) if not r.finished] == [best["a2c"]]
    manifest.unlink()
    chosen = picks(rows)
    assert {k: r.variant for k, r in chosen.items()} == best
    # a tree of sweep runs only: the summary is written, the report is left alone
    assert write_report(tmp_path / "results", tmp_path / "docs" / "reproduction.md") == tmp_path / "docs" / "sweeps" / "fig11.md"
    assert not (tmp_path / "docs" / "reproduction.md").exists()
    write_run(tmp_path / "results" / "fig4" / "graded" / "seed0", np.ones(10))
    assert write_report(tmp_path / "results", tmp_path / "docs" / "reproduction.md") == tmp_path / "docs" / "reproduction.md"
    summary = (tmp_path / "docs" / "sweeps" / "fig11.md").read_text()
    assert "**Incomplete:** 18 of 30 settings" in summary
    assert "{'dueling_dqn': {'lr': 0.001, 'target_update': 400}, 'a2c': {'lr': 0.003, 'n_steps': 20}}" in summary
    assert "| A2C | `lr=0.003`, `n_steps=20` | 50 [50, 50] |" in summary
    # where each pick lies in its grid: a best value at the grid's end asks for a wider grid
    assert grid_position(sweep, chosen["dueling_dqn"]) == "`lr`: inside; `target_update`: 2 values, no inside"
    assert grid_position(sweep, chosen["a2c"]).startswith("`lr`: **on the edge** (highest tried: widen the grid)")
    assert "| `lr`: **on the edge** (highest tried: widen the grid); `n_steps`: 2 values, no inside |" in summary


def test_a_test_whose_variant_has_no_runs_is_not_run_not_inconclusive(tmp_path):
    """A figure half run: the tests reading the missing variant are counted as not run in the summary."""
    from pursuit_marl.experiments.specs.figures import CONCLUSION

    rng = np.random.default_rng(4)
    for seed in range(3):
        write_run(tmp_path / "fig10" / "piecewise" / f"seed{seed}", curve(20, 0, 10, 0.5, rng), seed=seed)
        write_run(tmp_path / "fig11" / "dueling_dqn" / f"seed{seed}", settle(20, 0, 50, 0.5, rng), seed=seed)
        write_run(tmp_path / "fig11" / "a2c" / f"seed{seed}", settle(20, 0, 5, 0.5, rng), seed=seed)
    text = build_report(tmp_path, tmp_path / "r.md")
    summary = text.split("## Summary")[1].split("## The protocol")[0]
    assert "| fig10 |" in summary and "Piecewise descent: overall > Exponential descent: overall | **not run** |" in summary
    assert "Distributed duelling DQN: overall > A2C: overall by 25% (strong) | **holds** |" in summary
    assert "Distributed duelling DQN: overall > DRQN: overall by 25% (strong) | **not run** |" in summary
    # two tests read only these variants: that one, and the conclusion's captures of Fig. 11's duelling DQN
    total = sum(len(c.tests) for s in [*FIGURES.values(), CONCLUSION] if s.origin == "paper" for c in s.claims)
    assert summary.count(f"not run: {total - 2})") == 2  # on the evaluations and on the training return


def test_a_comparison_of_methods_reports_each_ones_reward_and_cost(tmp_path):
    """ctde: the reward each method learns from (config.json, else the algorithm's default), its CPU minutes
    beside its final evaluation, and the evaluations plotted against CPU minutes; a figure of one algorithm
    has neither."""
    rng = np.random.default_rng(3)
    configs = {"dueling_dqn": {"algo": "dueling_dqn", "team_reward": True}, "vdn": {"algo": "vdn"},
               "ippo": {"algo": "ippo"}}
    for variant, cfg in configs.items():
        for seed in range(3):
            write_run(tmp_path / "ctde" / variant / f"seed{seed}", curve(12, 0, 20, 0.5, rng), seed=seed,
                      cpu_seconds_per_episode=6.0, config=cfg)
    for seed in range(3):
        write_run(tmp_path / "fig10" / "piecewise" / f"seed{seed}", curve(12, 0, 20, 0.5, rng), seed=seed,
                  cpu_seconds_per_episode=6.0)
    text = build_report(tmp_path, tmp_path / "r.md")
    ctde = text.split("(`ctde`)")[1]
    cost = ctde.split("What each method learns from")[1].split("Did this budget show learning")[0]
    rows = {line.split(" | ")[0]: line for line in cost.splitlines() if line.startswith("| ")}
    assert "| team (the sum of the predators' rewards) | 0.167 [0.167, 0.167] | 0.0167" in rows["| Distributed duelling DQN (the paper's)"]
    assert "| team (the sum of the predators' rewards) |" in rows["| VDN (shared agent network)"]  # its only reward
    assert "| own (each predator's reward) |" in rows["| IPPO (shared actor and critic)"]  # PPO's default
    assert "ctde-team_return_cpu" not in text  # no figures_dir: linked from the results tree
    assert "ctde/team_return_cpu.png" in text and "fig10/team_return_cpu.png" not in text
    assert "What each method learns from" not in text.split("(`fig10`)")[1].split("## ")[0]
    assert "team_return_cpu" in plot_names(FIGURES["ctde"], load_figure(tmp_path, "ctde"))
    assert "team_return_cpu" not in plot_names(FIGURES["fig10"], load_figure(tmp_path, "fig10"))


def test_a_table_of_costs_says_which_machine_each_method_ran_on(tmp_path):
    """CPU minutes compare only between runs of one machine: the cost table says so when every run shares
    one, and names which method ran where when they do not (a run resumed elsewhere lists both)."""
    rng = np.random.default_rng(5)
    amx = {"cpu": "Intel Xeon", "threads": 1, "torch": "2.13.0", "device": "cpu", "bfloat16": "autocast"}
    emulated = {**amx, "cpu": "AMD EPYC", "bfloat16": "emulated"}

    def write(machines: dict) -> str:
        for variant, machine in machines.items():
            for seed in range(2):
                write_run(tmp_path / "ctde" / variant / f"seed{seed}", curve(8, 0, 20, 0.5, rng), seed=seed,
                          cpu_seconds_per_episode=6.0, config={"algo": variant}, machine=machine)
        ctde = build_report(tmp_path, tmp_path / "r.md").split("(`ctde`)")[1]
        return ctde.split("What each method learns from")[1].split("Did this budget show learning")[0]

    cost = write({"dueling_dqn": None, "vdn": None})
    assert "The runs do not record the machine they trained on" in cost and "compare." not in cost
    shutil.rmtree(tmp_path / "ctde")
    cost = write({"dueling_dqn": amx, "vdn": amx})
    assert "Every run trained on one machine (Intel Xeon, 1 thread(s), torch 2.13.0, bfloat16 by autocast)" in cost
    shutil.rmtree(tmp_path / "ctde")
    cost = write({"dueling_dqn": amx, "vdn": emulated})
    assert "**The runs trained on different machines, so CPU minutes compare only within one:**" in cost
    assert "Intel Xeon, 1 thread(s), torch 2.13.0, bfloat16 by autocast: Distributed duelling DQN" in cost
    assert "AMD EPYC, 1 thread(s), torch 2.13.0, bfloat16 emulated (no bfloat16 units): VDN" in cost
    summary = tmp_path / "ctde" / "vdn" / "seed1" / "summary.json"
    summary.write_text(json.dumps({**json.loads(summary.read_text()), "machines": [amx, emulated]}))
    cost = build_report(tmp_path, tmp_path / "r.md").split("(`ctde`)")[1]
    assert "bfloat16 by autocast then AMD EPYC" in cost


def test_a_verdict_needs_the_t_and_the_bootstrap_interval_to_agree():
    """One seed far above the rest: the bootstrap interval clears 0, the t-interval does not: inconclusive."""
    from pursuit_marl.experiments.judging.verdicts import judge

    d = [0.4, 0.1, 0.3, 0.2, 9.0]
    j = judge("greater", d, 0.1)
    assert j.t[1] < 0 < j.boot[1]
    assert j.verdict == INCONCLUSIVE and "disagree" in j.reason and j.p_value is None
    agree = judge("greater", [1.0, 1.2, 0.9, 1.1, 1.05], 0.1)
    assert agree.verdict == HOLDS and agree.boot[1] > 0 and agree.p_value < 0.05 and "both intervals" in agree.reason
