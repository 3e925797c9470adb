"""The reference teams in the report: read from each prey seed's references.json, matched to a run's world and
games, read as fractions of greedy's return across worlds; and the seeds fixed in advance that every test reads."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from synthetic_runs import settle, write_run

from pursuit_marl.env import PursuitConfig
from pursuit_marl.experiments.judging.run_statistics import load_figure, statistic
from pursuit_marl.experiments.judging.outcomes import figure_outcome
from pursuit_marl.experiments.reporting.plots import reference_bands
from pursuit_marl.experiments.running.reference_teams import REFERENCES_FILE, reference_of
from pursuit_marl.experiments.reporting.report import build_report
from pursuit_marl.experiments.specs.figures import FIGURES
from pursuit_marl.experiments.judging.verdicts import FAILS, HOLDS, evaluate_figure

PRESET = "paper-20x20-8v2"


def _row(team_return: float) -> dict:
    return {"team_return": team_return, "captures": 0.0, "hits": team_return / 3}


def _references(results, world_dir: str, seed: int, env: dict, greedy: float, random: float = 0.3) -> None:
    world = json.loads(json.dumps(PursuitConfig.preset(PRESET, **env).to_dict()))
    d = results / "prey" / world_dir / f"seed{seed}"
    d.mkdir(parents=True, exist_ok=True)
    entry = {"world": world, "games": 128, "first_seed": 0, "greedy": _row(greedy), "random": _row(random)}
    (d / REFERENCES_FILE).write_text(json.dumps({"entries": [entry]}))


def _config(env: dict, world_dir: str) -> dict:
    return {"preset": PRESET, "env": env, "eval_games": 128, "prey": "learned",
            "prey_checkpoint": f"results/prey/{world_dir}/seed{{seed}}"}


def _fig9(results, seeds: int = 5):
    """With obstacles the learned team scores twice as much as without, against prey that greedy predators
    score four times as much against: as fractions of greedy's return, it does worse."""
    rng = np.random.default_rng(1)
    for seed in range(seeds):
        for name, env, world_dir, greedy, level in (("obstacles40", {"num_obstacles": 40}, f"{PRESET}-obstacles40", 400.0, 20.0),
                                                    ("no_obstacles", {"num_obstacles": 0}, PRESET, 100.0, 10.0)):
            _references(results, world_dir, seed, env, greedy * (1 + 0.01 * seed))
            write_run(results / "fig9" / name / f"seed{seed}", settle(11, 0, level, 0.05, rng), seed=seed,
                      config=_config(env, world_dir))


def test_a_run_reads_the_references_of_its_own_world_prey_seed_and_games(tmp_path):
    _fig9(tmp_path)
    runs = load_figure(tmp_path, "fig9")
    assert runs["obstacles40"][2].reference_value("greedy") == 400.0 * 1.02
    assert runs["no_obstacles"][2].reference_value("greedy") == 100.0 * 1.02
    assert runs["no_obstacles"][2].reference_value("random") == 0.3
    # another number of evaluation games, or a reward mode the file has no entry for: no reference
    assert reference_of(tmp_path, {**_config({"num_obstacles": 0}, PRESET), "seed": 2, "eval_games": 64}) is None
    sparse = {**_config({"num_obstacles": 0, "reward_mode": "sparse"}, PRESET), "seed": 2}
    assert reference_of(tmp_path, sparse) is None
    run = runs["no_obstacles"][3]
    assert statistic(run, "final_vs_greedy") == pytest.approx(statistic(run, "final") / (100.0 * 1.03))


def test_fig9_compares_worlds_as_fractions_of_greedy(tmp_path):
    _fig9(tmp_path)
    runs = load_figure(tmp_path, "fig9")
    assert statistic(runs["obstacles40"][0], "final") > statistic(runs["no_obstacles"][0], "final")
    assert statistic(runs["obstacles40"][0], "final_vs_greedy") < statistic(runs["no_obstacles"][0], "final_vs_greedy")
    results = [r for _, rs in evaluate_figure(FIGURES["fig9"], runs) for r in rs]
    assert [r.test.stat_a for r in results] == ["overall_vs_greedy", "early_vs_greedy"]
    assert [r.verdict for r in results] == [FAILS, FAILS]  # the reverse: a harder prey does not decide it
    assert all(r.diff[2] < 0 for r in results)


def test_every_figure_table_and_plot_carries_the_references(tmp_path):
    _fig9(tmp_path)
    bands = reference_bands(FIGURES["fig9"], load_figure(tmp_path, "fig9"))
    assert [(team, words) for team, words, _ in bands] == [("greedy", "40 obstacles"), ("random", "40 obstacles"),
                                                          ("greedy", "0 obstacles"), ("random", "0 obstacles")]
    assert bands[0][2][0] == np.mean([400.0 * (1 + 0.01 * s) for s in range(5)])
    text = build_report(tmp_path, tmp_path / "r.md")
    section = text.split("(`fig9`)")[1].split("\n## ")[0]
    row = next(line for line in section.splitlines() if line.startswith("| 40 random obstacles | ") and "%" in line)
    assert "| 408 [" in row and "| 0.3 [0.3, 0.3] |" in row  # greedy's mean over the seeds read, and random's
    # the greedy line counts the teams whose interval of final / greedy lies below 100%: here both variants
    assert re.search(r"\*\*(\d+) of \1 learned teams end below the scripted greedy predators\*\*", text.split("## Summary")[0])


def test_every_test_reads_the_seeds_fixed_in_advance(tmp_path):
    """A tree topped up with 3 more seeds that reverse the result: the quick budget's 5 decide, the others are
    named as unread."""
    (tmp_path / "fig10").mkdir()
    (tmp_path / "fig10" / "experiment.json").write_text(json.dumps({"figure": "fig10", "budget": "quick", "seeds": 8}))
    rng = np.random.default_rng(2)
    for seed in range(8):
        ahead = seed < 5
        for name, level in (("piecewise", 50.0 if ahead else 0.0), ("exponential", 10.0 if ahead else 500.0)):
            write_run(tmp_path / "fig10" / name / f"seed{seed}", settle(11, 0, level, 0.5, rng), seed=seed)
    outcome = figure_outcome(tmp_path, FIGURES["fig10"])
    assert outcome.seeds_fixed == 5 and sorted(outcome.runs["piecewise"]) == [0, 1, 2, 3, 4]
    assert outcome.claims[0][1][0].verdict == HOLDS and outcome.claims[0][1][0].seeds == 5
    assert outcome.unread_seeds == {"piecewise": 3, "exponential": 3}
    section = build_report(tmp_path, tmp_path / "r.md").split("(`fig10`)")[1].split("\n## ")[0]
    assert "the first 5 of each variant (0-4), the quick budget's count, fixed in advance" in section
    assert "(+3)" in section and "none of them is read" in section
