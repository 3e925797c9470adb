"""The report's statistics on synthetic runs, each checked against an independent statement of it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synthetic_runs import write_run

from pursuit_marl.experiments.specs.claims import STATISTICS
from pursuit_marl.experiments.judging.run_statistics import (cooperation_table, eval_curve, load_figure, stage_slices, statistic,
                                           trained_stages, training_curve, window)


def _one(tmp_path, **kw):
    write_run(tmp_path / "fig6" / "distributed" / "seed0", **kw)
    return load_figure(tmp_path, "fig6")["distributed"][0]


def test_windows_and_stages():
    """Over a run's evaluations: the one before training, the first third of those after it (the untrained
    one is in no stage of learning), the last two."""
    assert window(11, "initial") == slice(0, 1) and window(11, "final") == slice(9, 11)
    assert window(11, "early") == slice(1, 5) and window(1, "final") == slice(0, 1)
    assert stage_slices(2100) == [slice(0, 700), slice(700, 1400), slice(1400, 2100)]
    assert stage_slices(3) == [slice(0, 1), slice(1, 2), slice(2, 3)]
    assert trained_stages(11) == [slice(1, 4), slice(4, 8), slice(8, 11)]  # ten evaluations after training


def test_captures_and_hits_per_game(tmp_path):
    """Captures and hits per game from the evaluations against the shared prey, not from training."""
    n = 20
    captures = np.arange(n) * 0.1
    run = _one(tmp_path, team=np.ones(n), captures=captures, hits=np.arange(n, dtype=float), n_predators=4)
    run.metrics["captures"] = np.full(n, 99.0)  # training's captures are not what a statistic reads
    assert statistic(run, "captures_final") == pytest.approx(np.mean(captures[18:]))
    assert statistic(run, "captures_initial") == pytest.approx(captures[0])
    hits = np.arange(n, dtype=float)
    # the area under the evaluation curve over the games trained, over their span (evaluations 1 game apart)
    assert statistic(run, "hits_overall") == pytest.approx(np.trapezoid(hits, np.arange(n)) / (n - 1))
    assert statistic(run, "hits_early") == pytest.approx(np.mean(hits[1:8]))  # 19 after training: the first 7


def test_the_statistics_read_the_evaluations_against_the_trained_prey(tmp_path):
    """Not the training returns, not the evaluations against fleeing prey: changing either changes nothing."""
    run = _one(tmp_path, team=np.linspace(1, 10, 12), n_predators=4)
    before = {k: statistic(run, k) for k in ("initial", "final", "early", "overall")}
    run.metrics["team_return"] = run.metrics["team_return"] * 0 - 5
    run.evals["flee"]["team_return"] = run.evals["flee"]["team_return"] * 0 + 1000
    assert {k: statistic(run, k) for k in before} == before
    assert before["initial"] == 1 and before["final"] == pytest.approx(np.mean(np.linspace(1, 10, 12)[-2:]))
    run.evals["trained"]["team_return"] = run.evals["trained"]["team_return"] + 1
    assert statistic(run, "final") == pytest.approx(before["final"] + 1)


def test_cooperative_capability_is_per_game_and_the_cv_is_scale_free(tmp_path):
    """P is the population std of the predators' mean returns per game (the paper's scale, not per
    step); the CV of the shares equals std(shares) / mean(shares) and does not change when every
    reward doubles, while P doubles."""
    rng = np.random.default_rng(0)
    n, N = 30, 4
    shares = rng.dirichlet(np.ones(N), size=n)
    team = rng.uniform(10, 50, n)
    run = _one(tmp_path / "a", team=team, per_agent_share=shares, n_predators=N, max_steps=400)
    per_agent = team[:, None] * shares  # (n, N) returns per game
    for stage, sl in zip(("early", "middle", "later"), trained_stages(n)):  # thirds of the evaluations after training
        R = per_agent[sl].mean(axis=0)
        mu = sum(R) / N
        p = math.sqrt(sum((r - mu) ** 2 for r in R) / N)  # eq. 12 with the square (NOTES.md item 1)
        assert statistic(run, f"p_{stage}") == pytest.approx(p, rel=1e-5)
        s = R / R.sum()
        assert statistic(run, f"cv_{stage}") == pytest.approx(np.std(s) / np.mean(s), rel=1e-5)
    doubled = _one(tmp_path / "b", team=2 * team, per_agent_share=shares, n_predators=N)
    assert statistic(doubled, "p_overall") == pytest.approx(2 * statistic(run, "p_overall"), rel=1e-5)
    assert statistic(doubled, "cv_overall") == pytest.approx(statistic(run, "cv_overall"), rel=1e-5)
    # P does not depend on the game length (it was per step before)
    longer = _one(tmp_path / "c", team=team, per_agent_share=shares, n_predators=N, max_steps=800)
    assert statistic(longer, "p_overall") == pytest.approx(statistic(run, "p_overall"), rel=1e-5)


def test_undefined_cooperation_statistics_are_nan(tmp_path):
    run = _one(tmp_path, team=np.zeros(12), n_predators=4)
    assert all(math.isnan(statistic(run, f"{k}_{s}")) for k in ("p", "cv") for s in ("early", "later", "overall"))
    assert statistic(run, "final") == 0.0


def test_every_listed_statistic_is_computed(tmp_path):
    run = _one(tmp_path, team=np.linspace(1, 10, 30), n_predators=4, captures=np.ones(30))
    assert math.isnan(statistic(run, "final_vs_greedy"))  # no reference teams for its prey: no fraction of greedy
    run.reference = {"greedy": {"team_return": 40.0}, "random": {"team_return": 0.1}}
    for name in STATISTICS:
        assert math.isfinite(statistic(run, name)), name
    assert statistic(run, "final_vs_greedy") == pytest.approx(statistic(run, "final") / 40.0)
    with pytest.raises(KeyError):
        statistic(run, "captures_last")


def test_curves_count_games_and_cpu_minutes(tmp_path):
    for seed, rate in ((0, 6.0), (1, 12.0)):
        write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", np.arange(20, dtype=float) + seed,
                  n_predators=4, num_envs=16, cpu_seconds_per_episode=rate)
    runs = load_figure(tmp_path, "fig6")["distributed"]
    c = training_curve(runs, fraction=0.0)  # no smoothing
    assert list(c["x"][:3]) == [16, 32, 48] and c["x"][-1] == 20 * 16  # games = episodes x worlds
    assert c["mean"][0] == pytest.approx(0.5)
    e = eval_curve(runs)  # evaluation k follows k episodes: games trained before it
    assert list(e["x"][:3]) == [0, 16, 32] and e["mean"][0] == pytest.approx(0.5)
    t = training_curve(runs, fraction=0.0, x_axis="cpu_minutes")
    assert t["x"][-1] == pytest.approx(20 * 6.0 / 60)  # up to the shortest seed's CPU time
    i = 100
    by_hand = [np.interp(t["x"][i], (np.arange(20) + 1) * rate / 60, np.arange(20) + seed)
               for seed, rate in ((0, 6.0), (1, 12.0))]
    assert t["mean"][i] == pytest.approx(np.mean(by_hand))
    te = eval_curve(runs, x_axis="cpu_minutes")  # evaluation k at the CPU time after k episodes
    assert te["x"][-1] == pytest.approx(19 * 6.0 / 60)
    by_hand = [np.interp(te["x"][10], np.arange(20) * rate / 60, np.arange(20) + seed)
               for seed, rate in ((0, 6.0), (1, 12.0))]
    assert te["mean"][10] == pytest.approx(np.mean(by_hand))
    del runs[0].metrics["cpu_time"]
    with pytest.raises(ValueError, match="cpu_time"):
        training_curve(runs, x_axis="cpu_minutes")


def test_cooperation_table_has_p_and_cv_per_stage(tmp_path):
    shares = np.array([0.4, 0.3, 0.2, 0.1])
    for seed in range(3):
        write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", np.full(30, 40.0 + seed), shares,
                  seed=seed, n_predators=4)
    table = cooperation_table(load_figure(tmp_path, "fig6")["distributed"])
    assert [r["period"] for r in table["rows"]] == ["overall", "early", "middle", "later"]
    cv = np.std(shares) / np.mean(shares)
    for r in table["rows"]:
        assert r["CV"][0] == pytest.approx(cv) and r["shares"][0][0] == pytest.approx(0.4)
        assert r["P"][0] == pytest.approx(np.mean([np.std((40.0 + s) * shares) for s in range(3)]))


def test_the_bootstrap_interval_is_deterministic_and_depends_on_the_values_alone():
    from pursuit_marl.experiments.judging.inference import bootstrap_ci95

    x = [0.5, 1.2, 0.8, 40.3, 0.9]  # heavy-tailed: one seed far above the rest
    first = bootstrap_ci95(x)
    np.random.default_rng().random(100)  # other draws in between change nothing: a generator of its own
    assert bootstrap_ci95(x) == first and bootstrap_ci95(list(reversed(x)))[1:] == pytest.approx(first[1:], abs=5)
    m, lo, hi = first
    assert m == pytest.approx(np.mean(x)) and min(x) <= lo < m < hi <= max(x)
    # the percentile interval follows the skew: more room above the mean than below, unlike the t-interval
    assert hi - m > m - lo


def test_t_tail_and_p_values_agree_with_the_t_interval():
    from pursuit_marl.experiments.judging.inference import holm, p_beyond, t_abs_cdf
    from pursuit_marl.training.metrics import mean_ci95, t975

    for dof in (1, 2, 3, 4, 7, 12, 20):
        assert t_abs_cdf(t975(dof), dof) == pytest.approx(0.95, abs=2e-4)  # the table's quantiles
    rng = np.random.default_rng(4)
    for _ in range(50):
        x = rng.normal(rng.uniform(-1, 1), 1.0, 5)
        _, lo, hi = mean_ci95(x)
        if min(abs(lo), abs(hi)) > 1e-3:  # off the boundary (the table's quantiles have 4 digits)
            assert (p_beyond(x, 0.0, "above") < 0.05) == (lo > 0)
            assert (p_beyond(x, 0.0, "below") < 0.05) == (hi < 0)
    assert p_beyond([2.0, 2.0, 2.0], 0.0, "above") == 0.0 and p_beyond([0.0, 0.0], 0.0, "below", inclusive=True) == 0.0
    # Holm at 5% over 4 tests: 0.01 <= 0.05/4, 0.015 <= 0.05/3, then 0.03 > 0.05/2 stops the rest
    assert holm([0.04, 0.01, 0.015, 0.03]) == [False, True, True, False]
    assert holm([0.004, 0.02], tests=10) == [True, False]  # 0.004 <= 0.05/10; 0.02 > 0.05/9
