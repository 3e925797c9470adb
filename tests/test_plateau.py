"""The plateau test before any claim about the end of learning, on constructed curves whose answer is known,
and what it does to the verdicts and to verdicts.json."""

from __future__ import annotations

import json

import numpy as np
import pytest
from synthetic_runs import settle, write_run

from pursuit_marl.experiments.judging.run_statistics import load_figure
from pursuit_marl.experiments.judging.plateau import gradual_seeds, plateau_of, reaches_gradually, seed_slope
from pursuit_marl.experiments.reporting.report import write_report
from pursuit_marl.experiments.specs.figures import FIGURES
from pursuit_marl.experiments.judging.verdicts import FAILS, HOLDS, NO_EVIDENCE, NOT_TESTABLE, evaluate_figure

GAMES = np.arange(11) * 80.0  # eleven evaluations, as the quick budget's runs: before training, then every 80 games


def _state(y) -> str:
    return seed_slope(np.asarray(y, dtype=float), GAMES).state


def test_a_rising_curve_has_not_plateaued():
    assert _state(np.linspace(0, 10, 11)) == "rising"


def test_a_flat_curve_has_plateaued():
    assert _state(np.full(11, 7.0)) == "plateaued"


def test_a_noisy_flat_curve_has_plateaued_when_the_noise_is_small_and_not_when_it_is_large():
    rng = np.random.default_rng(0)
    level = np.full(11, 100.0)
    assert _state(level + rng.normal(0, 1.0, 11)) == "plateaued"  # 1% noise: the slope is known within +-5%
    assert _state(level + rng.normal(0, 60.0, 11)) == "not shown"  # 60%: neither level nor rising can be shown


def test_a_step_has_plateaued_but_is_not_a_gradual_convergence():
    """0.0 from the first evaluation after training: level (so a final claim is testable), but no decay is seen."""
    step = np.concatenate([[-269.0], np.zeros(10)])
    assert _state(step) == "plateaued"
    assert not reaches_gradually(step, margin=26.9)
    decay = np.concatenate([[-269.0], -269.0 * 0.5 ** np.arange(1, 11)])
    assert reaches_gradually(decay, margin=26.9) and _state(decay) == "plateaued"


def test_the_slope_reads_the_second_half_of_training_only():
    """A run that rose over its first half and stayed level since has plateaued; its last point alone does not decide."""
    y = np.concatenate([np.linspace(0, 50, 5), np.full(6, 50.0)])
    fit = seed_slope(y, GAMES)
    assert fit.points == 6 and fit.slope == pytest.approx(0.0) and fit.state == "plateaued"


def _fig11(root, rising: bool, seeds: int = 5):
    """Duelling DQN ends far below the others (the paper's "a bit lower", and then some): either still rising
    in every seed, or level over the second half."""
    rng = np.random.default_rng(3)
    for seed in range(seeds):
        for v in FIGURES["fig11"].variants:
            end = 20.0 if v.name == "dueling_dqn" else 60.0
            y = np.linspace(0, end, 11) if rising else settle(11, 0, end, 0.0, rng)
            write_run(root / "fig11" / v.name / f"seed{seed}", y + rng.normal(0, 0.05, 11), seed=seed)
    runs = load_figure(root, "fig11")
    return {c.quote: rs for c, rs in evaluate_figure(FIGURES["fig11"], runs)}


def test_a_final_claim_on_rising_runs_cannot_be_decided(tmp_path):
    lower = "the final reward of distributed duelling DQN is a bit lower than the double-DQN and naive DQN algorithms"
    rising = _fig11(tmp_path / "rising", rising=True)[lower]
    # both intervals put duelling below: decided, were the runs not still rising
    assert all(r.diff[2] < 0 and r.boot[2] < 0 for r in rising)
    assert [r.verdict for r in rising] == [NOT_TESTABLE, NOT_TESTABLE]
    assert all("no plateau" in r.reason and "rising" in r.reason and r.p_value is None for r in rising)
    level = _fig11(tmp_path / "level", rising=False)[lower]
    assert [r.verdict for r in level] == [HOLDS, HOLDS]
    # a claim about the whole run needs no plateau: decided on the rising runs
    overall = _fig11(tmp_path / "rising2", rising=True)[
        "The A2C and the DRQN algorithms all perform far worse than the distributed duelling DQN algorithm"]
    assert [r.verdict for r in overall] == [FAILS, FAILS]


def test_gradual_convergence_needs_a_decay_one_can_see(tmp_path):
    """Fig. 4: the sparse return reaches 0 at the first evaluation after training (a step) or over several."""
    converges = "the reward gradually converges to zero"
    shapes = ("step", "flat", "decay")
    for shape in shapes:
        for seed in range(5):
            wobble = 0.5 * np.sin(np.arange(10) + seed)  # within the margin, but not constant: a step one can see
            y = (np.concatenate([[-269.0], wobble]) if shape == "step"
                 else np.concatenate([[-269.0], np.zeros(10)]) if shape == "flat"
                 else np.concatenate([[-269.0], -269.0 * (1 + 0.01 * seed) * 0.5 ** np.arange(1, 11)]))
            for name in ("sparse", "graded"):
                write_run(tmp_path / shape / "fig4" / name / f"seed{seed}", y if name == "sparse" else np.full(11, 5.0),
                          seed=seed)
    got = {shape: {c.quote: rs for c, rs in evaluate_figure(FIGURES["fig4"], load_figure(tmp_path / shape, "fig4"))}
           for shape in shapes}
    step, flat, decay = (got[s][converges][0] for s in shapes)
    assert step.verdict == FAILS and "a step, not a gradual convergence" in step.reason
    # exactly the final value from the first point after training: below the curve's resolution, no evidence
    assert flat.verdict == NO_EVIDENCE and "below the curve's resolution" in flat.reason and flat.p_value is None
    assert decay.verdict == HOLDS
    runs = load_figure(tmp_path / "flat", "fig4")["sparse"]
    assert gradual_seeds([runs[s] for s in sorted(runs)], 26.9) == (0, 5)
    assert plateau_of([runs[s] for s in sorted(runs)]).plateaued


def test_verdicts_json_has_the_shape_and_no_final_verdict_without_a_plateau(tmp_path):
    _fig11(tmp_path / "results", rising=True)
    write_report(tmp_path / "results", tmp_path / "docs" / "reproduction.md")
    record = json.loads((tmp_path / "docs" / "verdicts.json").read_text())
    assert set(record) == {"tests"} and record["tests"]
    keys = {"figure", "claim", "kind", "test", "quantity", "statistic", "seeds", "t_ci95", "bootstrap_ci95", "verdict",
            "no_evidence", "reason", "holm", "p_value", "variants"}
    assert [e["quantity"] for e in record["tests"]] == ["evaluation", "training return"] * (len(record["tests"]) // 2)
    for entry in record["tests"]:
        assert set(entry) == keys
        assert entry["no_evidence"] == (entry["verdict"] == NO_EVIDENCE)
        assert entry["holm"] in (None, "survives", "does not survive")
        assert (entry["holm"] is None) == (entry["p_value"] is None or entry["verdict"] not in ("holds", "does not hold"))
        assert entry["kind"] in ("early", "overall", "final", "convergence", "value")
        assert entry["test"] in ("greater", "strong", "similar")
        for v in entry["variants"].values():
            assert set(v) == {"plateau", "final", "greedy", "random"} and set(v["plateau"]) == {"seeds_plateaued", "seeds"}
        ends = [v for v in entry["variants"].values() if v["plateau"]["seeds_plateaued"] < 4]
        if entry["kind"] in ("final", "convergence") and ends:
            assert entry["verdict"] in (NOT_TESTABLE, "not run"), entry
    fig11 = [e for e in record["tests"] if e["figure"] == "fig11"]
    # "a bit lower" is recorded as B - A, so that its intervals are of the quantity the claim says is positive
    lower = [e for e in fig11 if e["claim"].startswith("the final reward")][0]
    assert lower["statistic"].startswith("double_dqn.final - dueling_dqn.final") and lower["t_ci95"][0] > 0
    assert lower["variants"]["dueling_dqn"]["plateau"] == {"seeds_plateaued": 0, "seeds": 5}
